#include <rgbdflow/calib/rig_calibration.hpp>

#include <ceres/ceres.h>
#include <ceres/manifold.h>
#include <fmt/format.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include <algorithm>
#include <map>
#include <memory>
#include <numeric>
#include <random>
#include <stdexcept>

namespace rgbdflow::calib {

namespace {

Eigen::Vector3d world_point(const RigidTransform& t, double scale, const Eigen::Vector3d& p) {
  return t.apply(scale * p);
}

// The views of each tick, by camera: at most one view per camera and tick (the first).
using TickViews = std::map<std::uint64_t, std::vector<const TriangleView*>>;

TickViews group_by_tick(const std::vector<TriangleView>& views, std::size_t cameras) {
  TickViews ticks;
  for (const TriangleView& v : views) {
    if (v.camera < 0 || static_cast<std::size_t>(v.camera) >= cameras)
      throw std::invalid_argument(fmt::format("a view names camera index {} of {}", v.camera, cameras));
    auto& at = ticks[v.tick];
    if (at.empty()) at.assign(cameras, nullptr);
    if (!at[static_cast<std::size_t>(v.camera)]) at[static_cast<std::size_t>(v.camera)] = &v;
  }
  return ticks;
}

// Markers of a whose distance to the mapped markers of b is within the threshold.
int inlier_markers(const RigidTransform& a_from_b, const Triangle& a, const Triangle& b, double threshold) {
  int n = 0;
  for (int m = 0; m < 3; ++m) n += (a[m] - a_from_b.apply(b[m])).norm() <= threshold;
  return n;
}

// One marker observation of the joint problem.
struct Observation {
  int camera;
  int point;  // index of the (tick, marker) point
  Eigen::Vector3d p;
  std::uint64_t tick;
  int marker;
};

struct MarkerResidual {
  Eigen::Vector3d p;
  template <typename T>
  bool operator()(const T* q, const T* t, const T* s, const T* x, T* r) const {
    const Eigen::Map<const Eigen::Quaternion<T>> rot(q);
    const Eigen::Matrix<T, 3, 1> w = rot * (p.cast<T>() * s[0]) + Eigen::Map<const Eigen::Matrix<T, 3, 1>>(t);
    for (int i = 0; i < 3; ++i) r[i] = w[i] - x[i];
    return true;
  }
};

// The parameters of the joint problem: per camera a quaternion (Eigen order x y z w), a
// translation and a depth scale; per (tick, marker) a world point.
struct Parameters {
  std::vector<std::array<double, 4>> q;
  std::vector<std::array<double, 3>> t;
  std::vector<double> s;
  std::vector<std::array<double, 3>> x;

  RigidTransform transform(int c) const {
    const auto& a = q[static_cast<std::size_t>(c)];
    RigidTransform r;
    r.R = Eigen::Quaterniond(a[3], a[0], a[1], a[2]).normalized().toRotationMatrix();
    r.T = Eigen::Vector3d(t[static_cast<std::size_t>(c)].data());
    return r;
  }
  void set_transform(int c, const RigidTransform& r) {
    const Eigen::Quaterniond qq(r.R);
    q[static_cast<std::size_t>(c)] = {qq.x(), qq.y(), qq.z(), qq.w()};
    t[static_cast<std::size_t>(c)] = {r.T.x(), r.T.y(), r.T.z()};
  }
  Eigen::Vector3d residual(const Observation& o) const {
    return world_point(transform(o.camera), s[static_cast<std::size_t>(o.camera)], o.p) -
           Eigen::Vector3d(x[static_cast<std::size_t>(o.point)].data());
  }
};

struct SolveOutcome {
  int iterations = 0;
  double cost = 0.0;
};

// Solves for the cameras in `free_camera` and every point; the anchor and cameras without
// observations stay as they are.
SolveOutcome solve(Parameters& par, const std::vector<Observation>& obs, const std::vector<bool>& free_camera,
                   bool refine_scale, double cauchy_scale, std::unique_ptr<ceres::Problem>* out_problem = nullptr) {
  ceres::Problem::Options po;
  po.manifold_ownership = ceres::TAKE_OWNERSHIP;
  po.loss_function_ownership = ceres::TAKE_OWNERSHIP;
  auto problem = std::make_unique<ceres::Problem>(po);
  ceres::LossFunction* loss = cauchy_scale > 0 ? new ceres::CauchyLoss(cauchy_scale) : nullptr;
  // With loss_function_ownership TAKE_OWNERSHIP one loss object may be shared by many blocks.
  std::vector<bool> used(par.q.size(), false);
  for (const Observation& o : obs) {
    const auto c = static_cast<std::size_t>(o.camera);
    auto* cost = new ceres::AutoDiffCostFunction<MarkerResidual, 3, 4, 3, 1, 3>(new MarkerResidual{o.p});
    problem->AddResidualBlock(cost, loss, par.q[c].data(), par.t[c].data(), &par.s[c],
                              par.x[static_cast<std::size_t>(o.point)].data());
    used[c] = true;
  }
  for (std::size_t c = 0; c < par.q.size(); ++c) {
    if (!used[c]) continue;
    problem->SetManifold(par.q[c].data(), new ceres::EigenQuaternionManifold);
    if (!free_camera[c]) {
      problem->SetParameterBlockConstant(par.q[c].data());
      problem->SetParameterBlockConstant(par.t[c].data());
    }
    if (!free_camera[c] || !refine_scale) problem->SetParameterBlockConstant(&par.s[c]);
  }
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::SPARSE_SCHUR;
  so.num_threads = 2;
  so.max_num_iterations = 100;
  so.function_tolerance = 1e-12;
  so.parameter_tolerance = 1e-12;
  so.gradient_tolerance = 1e-14;
  ceres::Solver::Summary summary;
  ceres::Solve(so, problem.get(), &summary);
  if (!summary.IsSolutionUsable())
    throw std::runtime_error("calibrate-rig: the joint refinement failed: " + summary.message);
  if (out_problem) *out_problem = std::move(problem);
  return {static_cast<int>(summary.iterations.size()), summary.final_cost};
}

// Per camera, the RMS distance of its markers from the mean of the other cameras' same markers.
std::vector<double> consensus_rms(const std::vector<Observation>& obs, const std::vector<RigidTransform>& transforms,
                                  const std::vector<double>& scales, std::size_t cameras) {
  std::map<int, std::vector<const Observation*>> by_point;
  for (const Observation& o : obs) by_point[o.point].push_back(&o);
  std::vector<double> sum(cameras, 0.0);
  std::vector<int> n(cameras, 0);
  for (const auto& [pt, list] : by_point) {
    if (list.size() < 2) continue;
    Eigen::Vector3d total = Eigen::Vector3d::Zero();
    std::vector<Eigen::Vector3d> w;
    for (const Observation* o : list) {
      const auto c = static_cast<std::size_t>(o->camera);
      w.push_back(world_point(transforms[c], scales[c], o->p));
      total += w.back();
    }
    for (std::size_t i = 0; i < list.size(); ++i) {
      const Eigen::Vector3d others = (total - w[i]) / static_cast<double>(list.size() - 1);
      const auto c = static_cast<std::size_t>(list[i]->camera);
      sum[c] += (w[i] - others).squaredNorm();
      ++n[c];
    }
  }
  std::vector<double> rms(cameras, std::numeric_limits<double>::quiet_NaN());
  for (std::size_t c = 0; c < cameras; ++c)
    if (n[c] > 0) rms[c] = std::sqrt(sum[c] / n[c]);
  return rms;
}

// The world frame of the floor: z up (the side of the cameras), origin below the start of the
// path, x along its first `axis_length` metres. Returns the map from the solve's frame into it.
RigidTransform floor_gauge(const std::map<std::uint64_t, Eigen::Vector3d>& centres,
                           const std::vector<Eigen::Vector3d>& points, const Eigen::Vector3d& cameras_mean,
                           const CalibrationOptions& options) {
  if (points.size() < 3 || centres.size() < 2)
    throw std::invalid_argument("world frame 'floor': too few marker points to fit the floor plane");
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : points) mean += p;
  mean /= static_cast<double>(points.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : points) cov += (p - mean) * (p - mean).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
  Eigen::Vector3d up = eig.eigenvectors().col(0);  // the smallest spread: the plane's normal
  if (eig.eigenvalues()(1) < 1e-6 * static_cast<double>(points.size()))
    throw std::invalid_argument("world frame 'floor': the path is a line, not a plane (drive a curve)");
  if (up.dot(cameras_mean - mean) < 0) up = -up;
  const auto onto_plane = [&](const Eigen::Vector3d& v) { return Eigen::Vector3d(v - up * up.dot(v)); };
  const Eigen::Vector3d start = centres.begin()->second;
  Eigen::Vector3d x_axis = Eigen::Vector3d::Zero();
  for (const auto& [tick, c] : centres) {
    const Eigen::Vector3d d = onto_plane(c - start);
    if (d.norm() >= options.floor_axis_length) {
      x_axis = d.normalized();
      break;
    }
  }
  if (x_axis.isZero())
    throw std::invalid_argument(fmt::format(
        "world frame 'floor': the path never gets {} m from its start (floor_axis_length)", options.floor_axis_length));
  const Eigen::Vector3d origin = start - up * (up.dot(start - mean)) - up * options.marker_height;
  Eigen::Matrix3d axes;  // columns: the world axes in the solve's frame
  axes.col(0) = x_axis;
  axes.col(1) = up.cross(x_axis);
  axes.col(2) = up;
  return {axes.transpose(), -(axes.transpose() * origin)};
}

}  // namespace

Triangle canonical_order(const Triangle& t) {
  const Eigen::Vector3d centre = (t[0] + t[1] + t[2]) / 3.0;
  Eigen::Vector3d up = (t[1] - t[0]).cross(t[2] - t[0]);
  if (up.dot(-centre) < 0) up = -up;  // towards the camera
  const Eigen::Vector3d left = up.cross(t[0] - (t[1] + t[2]) / 2.0);
  if ((t[1] - t[2]).dot(left) >= 0) return t;
  return {t[0], t[2], t[1]};
}

RigidTransform absolute_orientation(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst) {
  if (src.size() != dst.size() || src.size() < 3)
    throw std::invalid_argument("absolute_orientation: needs >= 3 matched points");
  Eigen::Matrix3Xd a(3, src.size()), b(3, dst.size());
  for (std::size_t i = 0; i < src.size(); ++i) {
    a.col(static_cast<Eigen::Index>(i)) = src[i];
    b.col(static_cast<Eigen::Index>(i)) = dst[i];
  }
  const Eigen::Matrix4d m = Eigen::umeyama(a, b, false);
  return {m.topLeftCorner<3, 3>(), m.topRightCorner<3, 1>()};
}

std::optional<PairEstimate> estimate_pair(const std::vector<Triangle>& in_a, const std::vector<Triangle>& in_b,
                                          const CalibrationOptions& options) {
  if (in_a.size() != in_b.size()) throw std::invalid_argument("estimate_pair: the triangle lists differ in length");
  const int n = static_cast<int>(in_a.size());
  PairEstimate best;
  best.shared_ticks = n;
  if (n == 0) return std::nullopt;
  const auto fit_on = [&](const RigidTransform& guess) {
    std::vector<Eigen::Vector3d> src, dst;
    for (int k = 0; k < n; ++k)
      for (int m = 0; m < 3; ++m)
        if ((in_a[k][m] - guess.apply(in_b[k][m])).norm() <= options.inlier_threshold) {
          src.push_back(in_b[k][m]);
          dst.push_back(in_a[k][m]);
        }
    return src.size() >= 3 ? std::optional(absolute_orientation(src, dst)) : std::nullopt;
  };
  // Hypotheses from single triangles: every tick when there are few, else a seeded sample.
  std::mt19937_64 rng(options.seed);
  const int tries = std::min(n, options.ransac_iterations);
  int best_score = -1;
  RigidTransform best_t;
  for (int i = 0; i < tries; ++i) {
    const int k = n <= options.ransac_iterations ? i : static_cast<int>(rng() % static_cast<std::uint64_t>(n));
    const RigidTransform h = absolute_orientation({in_b[k].begin(), in_b[k].end()}, {in_a[k].begin(), in_a[k].end()});
    int score = 0;
    for (int j = 0; j < n; ++j) score += inlier_markers(h, in_a[j], in_b[j], options.inlier_threshold);
    if (score > best_score) {
      best_score = score;
      best_t = h;
    }
  }
  // Refit on the inliers until they settle.
  for (int round = 0; round < 5; ++round) {
    const auto refit = fit_on(best_t);
    if (!refit) break;
    best_t = *refit;
  }
  for (int j = 0; j < n; ++j)
    best.inlier_ticks += inlier_markers(best_t, in_a[j], in_b[j], options.inlier_threshold) == 3;
  best.a_from_b = best_t;
  if (best.inlier_ticks < options.min_shared_ticks) return std::nullopt;
  return best;
}

RigCalibrationResult calibrate_rig(const std::vector<std::string>& ids, const std::vector<RigidTransform>& initial,
                                   const std::vector<TriangleView>& views,
                                   const std::vector<ReferenceMarkers>& reference, const CalibrationOptions& options) {
  const std::size_t nc = ids.size();
  if (initial.size() != nc) throw std::invalid_argument("calibrate_rig: one initial transform per camera");
  if (!(options.inlier_threshold > 0) || !(options.robust_scale > 0) || options.min_shared_ticks < 3 ||
      options.ransac_iterations < 1)
    throw std::invalid_argument(
        "calibrate_rig: inlier_threshold and robust_scale must be > 0, min_shared_ticks >= 3, ransac_iterations >= 1");
  RigCalibrationResult result;
  result.cameras.resize(nc);
  for (std::size_t c = 0; c < nc; ++c) {
    result.cameras[c].id = ids[c];
    result.cameras[c].camera_to_world = initial[c];
  }
  std::vector<TriangleView> ordered(views);
  for (TriangleView& v : ordered) v.markers = canonical_order(v.markers);
  const TickViews ticks = group_by_tick(ordered, nc);
  for (const auto& [tick, at] : ticks)
    for (std::size_t c = 0; c < nc; ++c) result.cameras[c].views += at[c] != nullptr;

  // 1. Pairwise estimates.
  std::vector<std::vector<std::optional<PairEstimate>>> pair(nc, std::vector<std::optional<PairEstimate>>(nc));
  std::vector<int> connectivity(nc, 0);
  for (std::size_t a = 0; a < nc; ++a)
    for (std::size_t b = a + 1; b < nc; ++b) {
      std::vector<Triangle> ta, tb;
      for (const auto& [tick, at] : ticks)
        if (at[a] && at[b]) {
          ta.push_back(at[a]->markers);
          tb.push_back(at[b]->markers);
        }
      pair[a][b] = estimate_pair(ta, tb, options);
      if (!pair[a][b]) continue;
      PairEstimate rev = *pair[a][b];
      rev.a_from_b = rev.a_from_b.inverse();
      pair[b][a] = rev;
      connectivity[a] += pair[a][b]->inlier_ticks;
      connectivity[b] += pair[a][b]->inlier_ticks;
      result.cameras[a].neighbours.push_back(ids[b]);
      result.cameras[b].neighbours.push_back(ids[a]);
    }

  // 2. The anchor and a maximum spanning tree from it (Prim).
  int anchor = -1;
  if (!options.reference_camera.empty()) {
    const auto it = std::find(ids.begin(), ids.end(), options.reference_camera);
    if (it == ids.end())
      throw std::invalid_argument(fmt::format("reference camera '{}' is not in the rig", options.reference_camera));
    anchor = static_cast<int>(it - ids.begin());
  } else if (options.world == WorldFrame::kCamera) {
    throw std::invalid_argument("world frame 'camera' needs a reference camera");
  } else {
    anchor = static_cast<int>(std::max_element(connectivity.begin(), connectivity.end()) - connectivity.begin());
  }
  if (connectivity[static_cast<std::size_t>(anchor)] == 0)
    throw std::invalid_argument(
        options.reference_camera.empty()
            ? std::string("no two cameras saw the marker triangle at enough of the same ticks (min_shared_ticks)")
            : fmt::format("reference camera '{}' shares no views with another camera",
                          ids[static_cast<std::size_t>(anchor)]));
  result.anchor = ids[static_cast<std::size_t>(anchor)];
  std::vector<RigidTransform> start(initial);
  std::vector<bool> in_tree(nc, false);
  in_tree[static_cast<std::size_t>(anchor)] = true;
  for (;;) {
    int best_a = -1, best_b = -1, best_w = 0;
    for (std::size_t a = 0; a < nc; ++a)
      for (std::size_t b = 0; b < nc; ++b)
        if (in_tree[a] && !in_tree[b] && pair[a][b] && pair[a][b]->inlier_ticks > best_w) {
          best_w = pair[a][b]->inlier_ticks;
          best_a = static_cast<int>(a);
          best_b = static_cast<int>(b);
        }
    if (best_b < 0) break;
    const auto ua = static_cast<std::size_t>(best_a), ub = static_cast<std::size_t>(best_b);
    start[ub] = start[ua] * pair[ua][ub]->a_from_b;
    in_tree[ub] = true;
  }
  for (std::size_t c = 0; c < nc; ++c) {
    if (in_tree[c]) continue;
    result.cameras[c].note = result.cameras[c].views == 0
                                 ? "never saw the marker triangle; left as it was"
                                 : fmt::format(
                                       "saw the triangle at {} ticks but never at enough of the same ticks as "
                                       "the calibrated cameras; left as it was",
                                       result.cameras[c].views);
  }

  // 3. The joint problem: points for markers seen by two or more calibrated cameras.
  std::vector<Observation> obs;
  std::map<std::pair<std::uint64_t, int>, int> point_of;
  for (const auto& [tick, at] : ticks) {
    int seen = 0;
    for (std::size_t c = 0; c < nc; ++c) seen += at[c] && in_tree[c];
    if (seen < 2) continue;
    ++result.ticks_shared;
    for (std::size_t c = 0; c < nc; ++c) {
      if (!at[c] || !in_tree[c]) continue;
      ++result.cameras[c].shared_views;
      for (int m = 0; m < 3; ++m) {
        const auto key = std::make_pair(tick, m);
        const auto [it, fresh] = point_of.emplace(key, static_cast<int>(point_of.size()));
        obs.push_back({static_cast<int>(c), it->second, at[c]->markers[static_cast<std::size_t>(m)], tick, m});
      }
    }
  }
  Parameters par;
  par.q.resize(nc);
  par.t.resize(nc);
  par.s.assign(nc, 1.0);
  par.x.assign(point_of.size(), {0.0, 0.0, 0.0});
  for (std::size_t c = 0; c < nc; ++c) par.set_transform(static_cast<int>(c), start[c]);
  {  // Initial points: the mean of the cameras' views.
    std::vector<Eigen::Vector3d> sum(point_of.size(), Eigen::Vector3d::Zero());
    std::vector<int> count(point_of.size(), 0);
    for (const Observation& o : obs) {
      sum[static_cast<std::size_t>(o.point)] += start[static_cast<std::size_t>(o.camera)].apply(o.p);
      ++count[static_cast<std::size_t>(o.point)];
    }
    for (std::size_t i = 0; i < sum.size(); ++i) {
      const Eigen::Vector3d m = sum[i] / count[i];
      par.x[i] = {m.x(), m.y(), m.z()};
    }
  }
  std::vector<bool> free_camera(in_tree);
  free_camera[static_cast<std::size_t>(anchor)] = false;
  result.iterations += solve(par, obs, free_camera, options.refine_depth_scale, options.robust_scale).iterations;

  // Outliers: markers further than the threshold from the robust solution; then plain least
  // squares over the inliers, of which the covariance is computed.
  std::vector<Observation> inliers;
  for (const Observation& o : obs) {
    if (par.residual(o).norm() <= options.inlier_threshold)
      inliers.push_back(o);
    else
      ++result.cameras[static_cast<std::size_t>(o.camera)].outliers;
  }
  {  // Points left with a single observation carry no information: drop them.
    std::map<int, int> count;
    for (const Observation& o : inliers) ++count[o.point];
    inliers.erase(
        std::remove_if(inliers.begin(), inliers.end(), [&](const Observation& o) { return count[o.point] < 2; }),
        inliers.end());
  }
  // The points of the final solve, and the cameras that still have observations of them.
  std::vector<bool> solved_point(point_of.size(), false);
  for (const Observation& o : inliers) solved_point[static_cast<std::size_t>(o.point)] = true;
  std::vector<bool> has_inliers(nc, false);
  for (const Observation& o : inliers) has_inliers[static_cast<std::size_t>(o.camera)] = true;
  for (std::size_t c = 0; c < nc; ++c)
    if (in_tree[c] && !has_inliers[c]) {
      in_tree[c] = free_camera[c] = false;
      par.set_transform(static_cast<int>(c), initial[c]);
      par.s[c] = 1.0;
      result.cameras[c].note = "none of its markers agreed with the other cameras; left as it was";
    }
  std::unique_ptr<ceres::Problem> problem;
  result.iterations += solve(par, inliers, free_camera, options.refine_depth_scale, 0.0, &problem).iterations;

  // Covariance of each free camera's transform, scaled by the residual variance.
  {
    double sq = 0.0;
    for (const Observation& o : inliers) sq += par.residual(o).squaredNorm();
    int unknowns = 3 * static_cast<int>(std::count(solved_point.begin(), solved_point.end(), true));
    for (std::size_t c = 0; c < nc; ++c) unknowns += free_camera[c] ? 6 + (options.refine_depth_scale ? 1 : 0) : 0;
    const int dof = 3 * static_cast<int>(inliers.size()) - unknowns;
    const double sigma2 = dof > 0 ? sq / dof : 0.0;
    ceres::Covariance::Options co;
    co.algorithm_type = ceres::SPARSE_QR;
    co.num_threads = 2;
    ceres::Covariance covariance(co);
    std::vector<std::pair<const double*, const double*>> blocks;
    for (std::size_t c = 0; c < nc; ++c)
      if (free_camera[c]) {
        blocks.emplace_back(par.q[c].data(), par.q[c].data());
        blocks.emplace_back(par.q[c].data(), par.t[c].data());
        blocks.emplace_back(par.t[c].data(), par.t[c].data());
      }
    if (!blocks.empty() && covariance.Compute(blocks, problem.get())) {
      for (std::size_t c = 0; c < nc; ++c) {
        if (!free_camera[c]) continue;
        Eigen::Matrix<double, 3, 3, Eigen::RowMajor> qq, qt, tt;
        covariance.GetCovarianceBlockInTangentSpace(par.q[c].data(), par.q[c].data(), qq.data());
        covariance.GetCovarianceBlockInTangentSpace(par.q[c].data(), par.t[c].data(), qt.data());
        covariance.GetCovarianceBlockInTangentSpace(par.t[c].data(), par.t[c].data(), tt.data());
        auto& cov = result.cameras[c].covariance;
        cov.block<3, 3>(0, 0) = qq;
        cov.block<3, 3>(0, 3) = qt;
        cov.block<3, 3>(3, 0) = qt.transpose();
        cov.block<3, 3>(3, 3) = tt;
        // Ceres' quaternion tangent delta is half the rotation vector (Plus = [cos|d|, sin|d| d/|d|] * q,
        // a rotation by 2|d| about the world axis d): rotation rows and columns scale by 2.
        cov.block<3, 6>(0, 0) *= 2.0;
        cov.block<6, 3>(0, 0) *= 2.0;
        cov *= sigma2;
      }
    }
  }

  // 4. The gauge.
  std::vector<RigidTransform> solved(nc);
  for (std::size_t c = 0; c < nc; ++c) solved[c] = par.transform(static_cast<int>(c));
  RigidTransform gauge;
  switch (options.world) {
    case WorldFrame::kRig: {
      std::vector<Eigen::Vector3d> src, dst;
      for (const Observation& o : inliers) {
        const auto c = static_cast<std::size_t>(o.camera);
        src.push_back(world_point(solved[c], par.s[c], o.p));
        dst.push_back(initial[c].apply(o.p));
      }
      gauge = absolute_orientation(src, dst);
      break;
    }
    case WorldFrame::kCamera:
      gauge = initial[static_cast<std::size_t>(anchor)] * solved[static_cast<std::size_t>(anchor)].inverse();
      break;
    case WorldFrame::kFloor: {
      std::map<std::uint64_t, std::array<int, 3>> tick_points;
      for (const auto& [key, idx] : point_of) {
        auto& tp = tick_points.try_emplace(key.first, std::array<int, 3>{-1, -1, -1}).first->second;
        tp[static_cast<std::size_t>(key.second)] = idx;
      }
      std::map<std::uint64_t, Eigen::Vector3d> centres;
      std::vector<Eigen::Vector3d> pts;
      for (const auto& [tick, tp] : tick_points) {
        if (std::any_of(tp.begin(), tp.end(),
                        [&](int i) { return i < 0 || !solved_point[static_cast<std::size_t>(i)]; }))
          continue;
        Eigen::Vector3d c = Eigen::Vector3d::Zero();
        for (int i : tp) {
          pts.emplace_back(par.x[static_cast<std::size_t>(i)].data());
          c += pts.back();
        }
        centres[tick] = c / 3.0;
      }
      Eigen::Vector3d cam_mean = Eigen::Vector3d::Zero();
      int ncal = 0;
      for (std::size_t c = 0; c < nc; ++c)
        if (in_tree[c]) {
          cam_mean += solved[c].T;
          ++ncal;
        }
      gauge = floor_gauge(centres, pts, cam_mean / ncal, options);
      break;
    }
    case WorldFrame::kReference: {
      std::vector<Eigen::Vector3d> src, dst;
      for (const ReferenceMarkers& r : reference)
        for (int m = 0; m < 3; ++m) {
          const auto it = point_of.find({r.tick, m});
          if (it == point_of.end() || !solved_point[static_cast<std::size_t>(it->second)]) continue;
          src.emplace_back(par.x[static_cast<std::size_t>(it->second)].data());
          dst.push_back(r.world[static_cast<std::size_t>(m)]);
        }
      if (src.size() < 3)
        throw std::invalid_argument(
            "world frame 'reference': fewer than 3 reference marker positions at ticks two cameras saw");
      gauge = absolute_orientation(src, dst);
      break;
    }
  }
  result.gauge = gauge;
  Eigen::Matrix<double, 6, 6> rotate = Eigen::Matrix<double, 6, 6>::Zero();
  rotate.block<3, 3>(0, 0) = gauge.R;
  rotate.block<3, 3>(3, 3) = gauge.R;
  std::vector<double> scales(nc, 1.0);
  for (std::size_t c = 0; c < nc; ++c) {
    if (!in_tree[c]) continue;
    CameraCalibration& cc = result.cameras[c];
    cc.calibrated = true;
    cc.camera_to_world = gauge * solved[c];
    cc.depth_scale = par.s[c];
    scales[c] = par.s[c];
    cc.covariance = rotate * cc.covariance * rotate.transpose();
  }
  std::vector<RigidTransform> final_t(nc);
  for (std::size_t c = 0; c < nc; ++c) final_t[c] = result.cameras[c].camera_to_world;
  const auto before = consensus_rms(inliers, initial, std::vector<double>(nc, 1.0), nc);
  const auto after = consensus_rms(inliers, final_t, scales, nc);
  for (std::size_t c = 0; c < nc; ++c) {
    result.cameras[c].rms_before = before[c];
    result.cameras[c].rms_after = after[c];
  }
  return result;
}

std::vector<Eigen::Matrix<double, 6, 6>> world_covariances(
    const RigCalibrationResult& result, const std::vector<Eigen::Matrix<double, 6, 6>>& input_covariance,
    WorldFrame world) {
  using Matrix6d = Eigen::Matrix<double, 6, 6>;
  const std::size_t nc = result.cameras.size();
  if (input_covariance.size() != nc)
    throw std::invalid_argument("world_covariances: one input covariance per camera expected");
  Matrix6d frame = Matrix6d::Zero();  // G
  Eigen::Vector3d pivot = Eigen::Vector3d::Zero();
  if (world == WorldFrame::kRig) {
    Matrix6d info = Matrix6d::Zero();
    bool exact = false;
    int n = 0;
    for (std::size_t c = 0; c < nc; ++c) {
      if (!result.cameras[c].calibrated) continue;
      pivot += result.cameras[c].camera_to_world.T;
      ++n;
      const Eigen::LDLT<Matrix6d> ldlt(input_covariance[c]);
      if (ldlt.info() != Eigen::Success || !ldlt.isPositive() || ldlt.vectorD().minCoeff() <= 0.0) {
        exact = true;  // a camera known exactly (or along some axis) pins the frame there
        continue;
      }
      info += ldlt.solve(Matrix6d::Identity());
    }
    if (n > 0) pivot /= n;
    if (n > 0 && !exact) frame = info.inverse();
  } else if (world == WorldFrame::kCamera) {
    for (std::size_t c = 0; c < nc; ++c)
      if (result.cameras[c].id == result.anchor) {
        frame = input_covariance[c];
        pivot = result.cameras[c].camera_to_world.T;
      }
  }
  std::vector<Matrix6d> out(nc);
  for (std::size_t c = 0; c < nc; ++c) {
    const CameraCalibration& cc = result.cameras[c];
    if (!cc.calibrated) {
      out[c] = input_covariance[c];
      continue;
    }
    const Eigen::Vector3d d = cc.camera_to_world.T - pivot;
    Matrix6d J = Matrix6d::Identity();
    J.block<3, 3>(3, 0) << 0.0, d.z(), -d.y(), -d.z(), 0.0, d.x(), d.y(), -d.x(), 0.0;  // -[d]x
    out[c] = cc.covariance + J * frame * J.transpose();
    out[c] = 0.5 * (out[c] + out[c].transpose());
  }
  return out;
}

}  // namespace rgbdflow::calib

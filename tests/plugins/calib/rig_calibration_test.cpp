// Rig calibration from marker triangles: synthetic rigs whose true transforms are known, so
// every result is compared with the transforms the observations were made from.
#include <rgbdflow/calib/rig_calibration.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace rgbdflow::calib {
namespace {

constexpr double kDeg = M_PI / 180.0;

// A camera at `eye` looking at `target` (OpenCV axes: x right, y down, z forward; world z up).
RigidTransform look_at(const Eigen::Vector3d& eye, const Eigen::Vector3d& target) {
  const Eigen::Vector3d f = (target - eye).normalized();
  const Eigen::Vector3d r = f.cross(Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d d = f.cross(r);
  RigidTransform t;
  t.R.col(0) = r;
  t.R.col(1) = d;
  t.R.col(2) = f;
  t.T = eye;
  return t;
}

RigidTransform perturbed(const RigidTransform& t, double deg, const Eigen::Vector3d& axis, const Eigen::Vector3d& dt) {
  return {t.R * Eigen::AngleAxisd(deg * kDeg, axis.normalized()).toRotationMatrix(), t.T + dt};
}

double angle_deg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a.transpose() * b).angle() / kDeg;
}

struct Scene {
  std::vector<std::string> ids{"a", "b", "c", "d"};
  std::vector<RigidTransform> truth;
  std::vector<ReferenceMarkers> reference;  // world markers at every tick
  Scene() {
    truth = {look_at({0, 0, 2.5}, {2, 2, 0}), look_at({4, 0, 2.4}, {2, 2, 0}), look_at({4, 4, 2.6}, {2, 2, 0}),
             look_at({0, 4, 2.5}, {2, 2, 0})};
  }
  // The robot drives a circle of radius 1 m about (2, 2), markers at height 0.3 m.
  Triangle world_markers(int tick) const {
    const double a = 0.02 * tick, yaw = a + M_PI / 2;
    const Eigen::Vector3d c(2 + std::cos(a), 2 + std::sin(a), 0.3);
    const Eigen::Matrix3d r = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    return {c + r * Eigen::Vector3d(0.15, 0, 0), c + r * Eigen::Vector3d(-0.12, 0.12, 0),
            c + r * Eigen::Vector3d(-0.12, -0.12, 0)};
  }
  // Views of every camera at every tick (camera `hidden` sees nothing), with noise of `sigma` m
  // per coordinate and a depth scale per camera.
  std::vector<TriangleView> views(int ticks, double sigma, std::uint64_t seed, int hidden = -1,
                                  const std::vector<double>& depth_scale = {}) {
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> noise(0.0, sigma);
    std::vector<TriangleView> v;
    reference.clear();
    for (int k = 0; k < ticks; ++k) {
      const Triangle w = world_markers(k);
      reference.push_back({static_cast<std::uint64_t>(k), w});
      for (int c = 0; c < static_cast<int>(truth.size()); ++c) {
        if (c == hidden) continue;
        TriangleView tv;
        tv.tick = static_cast<std::uint64_t>(k);
        tv.camera = c;
        const double s = depth_scale.empty() ? 1.0 : depth_scale[static_cast<std::size_t>(c)];
        for (int m = 0; m < 3; ++m)
          tv.markers[m] = truth[c].inverse().apply(w[m]) / s + Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
        v.push_back(tv);
      }
    }
    return v;
  }
  std::vector<RigidTransform> initial() const {  // 1-2 cm and 0.5-1 degree off
    return {perturbed(truth[0], 0.5, {1, 2, 3}, {0.01, -0.005, 0.004}),
            perturbed(truth[1], 1.0, {-1, 0, 2}, {-0.01, 0.015, 0.0}),
            perturbed(truth[2], 0.7, {0, 1, -1}, {0.0, 0.01, -0.012}),
            perturbed(truth[3], 0.9, {2, -1, 0}, {0.008, 0.008, 0.008})};
  }
};

TEST(AbsoluteOrientation, RecoversAKnownTransform) {
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, -2, 0.5).normalized()).toRotationMatrix();
  const Eigen::Vector3d T(0.3, -1.2, 2.0);
  std::vector<Eigen::Vector3d> src{{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {1, 2, 3}}, dst;
  for (const auto& p : src) dst.push_back(R * p + T);
  const RigidTransform t = absolute_orientation(src, dst);
  EXPECT_LT((t.R - R).norm(), 1e-12);
  EXPECT_LT((t.T - T).norm(), 1e-12);
  EXPECT_THROW(absolute_orientation({src[0], src[1]}, {dst[0], dst[1]}), std::invalid_argument);
}

TEST(CanonicalOrder, PutsTheBackLeftMarkerSecond) {
  // A camera 2 m above the robot looking straight down (camera x = world x, camera y = world -y,
  // camera z = world -z). The robot heads along world +x: its left is world +y, camera -y.
  const Eigen::Vector3d front(0.15, 0, 2), left(-0.12, -0.12, 2), right(-0.12, 0.12, 2);
  const Triangle a = canonical_order({front, left, right}), b = canonical_order({front, right, left});
  for (const Triangle& t : {a, b}) {
    EXPECT_EQ(t[0], front);
    EXPECT_EQ(t[1], left);
    EXPECT_EQ(t[2], right);
  }
}

TEST(EstimatePair, IgnoresWrongTriangles) {
  Scene s;
  std::vector<Triangle> a, b;
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int k = 0; k < 60; ++k) {
    const Triangle w = s.world_markers(k);
    Triangle ta, tb;
    for (int m = 0; m < 3; ++m) {
      ta[m] = s.truth[0].inverse().apply(w[m]);
      tb[m] = s.truth[1].inverse().apply(w[m]);
    }
    if (k % 3 == 0)  // a third of b's triangles are somewhere else (a wrong blob triple)
      for (auto& p : tb) p += Eigen::Vector3d(u(rng), u(rng), 0.5 * u(rng));
    a.push_back(ta);
    b.push_back(tb);
  }
  CalibrationOptions opt;
  const auto e = estimate_pair(a, b, opt);
  ASSERT_TRUE(e.has_value());
  const RigidTransform expected = s.truth[0].inverse() * s.truth[1];
  EXPECT_LT((e->a_from_b.R - expected.R).norm(), 1e-9);
  EXPECT_LT((e->a_from_b.T - expected.T).norm(), 1e-9);
  EXPECT_EQ(e->inlier_ticks, 40);
  EXPECT_EQ(e->shared_ticks, 60);
  opt.min_shared_ticks = 41;
  EXPECT_FALSE(estimate_pair(a, b, opt).has_value());
}

TEST(CalibrateRig, NoiseFreeRecoversEveryTransformWithTheReferenceCameraKept) {
  Scene s;
  auto init = s.initial();
  init[0] = s.truth[0];  // the reference camera is where the rig says
  auto views = s.views(300, 0.0, 1);
  // The detector does not know left from right at the back: every other view has them swapped.
  for (std::size_t i = 0; i < views.size(); i += 2) std::swap(views[i].markers[1], views[i].markers[2]);
  CalibrationOptions opt;
  opt.world = WorldFrame::kCamera;
  opt.reference_camera = "a";
  const auto r = calibrate_rig(s.ids, init, views, {}, opt);
  EXPECT_EQ(r.anchor, "a");
  EXPECT_EQ(r.ticks_shared, 300);
  for (std::size_t c = 0; c < 4; ++c) {
    SCOPED_TRACE(s.ids[c]);
    const auto& cc = r.cameras[c];
    EXPECT_TRUE(cc.calibrated);
    EXPECT_LT((cc.camera_to_world.T - s.truth[c].T).norm(), 1e-7);
    EXPECT_LT(angle_deg(cc.camera_to_world.R, s.truth[c].R), 1e-6);
    EXPECT_EQ(cc.views, 300);
    EXPECT_EQ(cc.outliers, 0);
    EXPECT_LT(cc.rms_after, 1e-7);
    EXPECT_GT(cc.rms_before, 5e-3);  // the initial transforms disagree by centimetres
    EXPECT_EQ(cc.neighbours.size(), 3u);
  }
}

TEST(CalibrateRig, NoisyWithOutliersStaysWithinAMillimetre) {
  Scene s;
  auto views = s.views(600, 0.003, 2);
  // 5% of the views: one marker is a wrong blob 10-40 cm away.
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(0.1, 0.4);
  int injected = 0;
  for (std::size_t i = 0; i < views.size(); i += 20, ++injected)
    views[i].markers[i % 3] += u(rng) * Eigen::Vector3d(1, -1, 0.5).normalized();
  CalibrationOptions opt;
  opt.world = WorldFrame::kReference;
  const auto r = calibrate_rig(s.ids, s.initial(), views, s.reference, opt);
  int outliers = 0;
  for (std::size_t c = 0; c < 4; ++c) {
    SCOPED_TRACE(s.ids[c]);
    const auto& cc = r.cameras[c];
    EXPECT_LT((cc.camera_to_world.T - s.truth[c].T).norm(), 1e-3);
    EXPECT_LT(angle_deg(cc.camera_to_world.R, s.truth[c].R), 0.05);
    // Residual of one camera against the mean of three: sqrt(3 + 3/3) sigma = 6 mm.
    EXPECT_NEAR(cc.rms_after, std::sqrt(4.0) * 0.003, 0.0015);
    outliers += cc.outliers;
  }
  // Every wrong marker is rejected; a few good ones in the noise tail may go with them.
  EXPECT_GE(outliers, injected);
  EXPECT_LE(outliers, injected + 20);
}

TEST(CalibrateRig, CameraThatNeverSeesTheRobotIsReportedAndLeftAsItWas) {
  Scene s;
  const auto init = s.initial();
  const auto views = s.views(200, 0.0, 3, /*hidden=*/2);
  CalibrationOptions opt;
  opt.world = WorldFrame::kReference;
  const auto r = calibrate_rig(s.ids, init, views, s.reference, opt);
  EXPECT_FALSE(r.cameras[2].calibrated);
  EXPECT_EQ(r.cameras[2].views, 0);
  EXPECT_NE(r.cameras[2].note.find("never saw"), std::string::npos);
  EXPECT_EQ((r.cameras[2].camera_to_world.T - init[2].T).norm(), 0.0);
  for (int c : {0, 1, 3}) EXPECT_LT((r.cameras[c].camera_to_world.T - s.truth[c].T).norm(), 1e-7);
}

TEST(CalibrateRig, CameraThatSeesTheRobotAloneIsReported) {
  Scene s;
  auto views = s.views(200, 0.0, 4);
  // Camera d sees the robot only at ticks 1000.. when nobody else does.
  for (auto& v : views)
    if (v.camera == 3) v.tick += 1000;
  CalibrationOptions opt;
  const auto r = calibrate_rig(s.ids, s.initial(), views, {}, opt);
  EXPECT_FALSE(r.cameras[3].calibrated);
  EXPECT_NE(r.cameras[3].note.find("200 ticks"), std::string::npos);
  EXPECT_TRUE(r.cameras[0].calibrated && r.cameras[1].calibrated && r.cameras[2].calibrated);
}

TEST(CalibrateRig, NoSharedViewsAtAllIsAnError) {
  Scene s;
  auto views = s.views(50, 0.0, 4);
  for (auto& v : views) v.tick += 1000 * static_cast<std::uint64_t>(v.camera);
  EXPECT_THROW(calibrate_rig(s.ids, s.initial(), views, {}, {}), std::invalid_argument);
  CalibrationOptions opt;
  opt.reference_camera = "zz";
  EXPECT_THROW(calibrate_rig(s.ids, s.initial(), s.views(50, 0.0, 4), {}, opt), std::invalid_argument);
}

TEST(CalibrateRig, RigFrameKeepsASelfConsistentRig) {
  // A rig that is right up to one rigid motion of the whole room: refining in its own frame must
  // give it back, whatever camera anchors the solve.
  Scene s;
  const RigidTransform g{Eigen::AngleAxisd(0.4 * kDeg, Eigen::Vector3d(0, 0, 1)).toRotationMatrix(), {0.01, 0.02, 0}};
  std::vector<RigidTransform> init;
  for (const auto& t : s.truth) init.push_back(g * t);
  const auto views = s.views(300, 0.0, 6);
  CalibrationOptions opt;  // kRig
  const auto r = calibrate_rig(s.ids, init, views, {}, opt);
  for (std::size_t c = 0; c < 4; ++c) {
    EXPECT_LT((r.cameras[c].camera_to_world.T - init[c].T).norm(), 1e-7);
    EXPECT_LT(angle_deg(r.cameras[c].camera_to_world.R, init[c].R), 1e-6);
    EXPECT_LT(r.cameras[c].rms_before, 1e-7);
  }
}

TEST(CalibrateRig, FloorFrameHasZUpTheOriginBelowTheStartAndXAlongTheFirstMetre) {
  Scene s;
  const auto views = s.views(400, 0.0, 7);
  CalibrationOptions opt;
  opt.world = WorldFrame::kFloor;
  opt.marker_height = 0.3;
  opt.floor_axis_length = 1.0;
  const auto r = calibrate_rig(s.ids, s.initial(), views, {}, opt);
  // By hand: the path's centre starts at (3, 2, 0.3) (the triangle centre is 0.03 m behind the
  // circle point along the heading, +y at the start); the first centre 1 m away along the circle
  // gives the x axis. Build that frame from the reference centres and compare.
  const auto centre = [&](int k) {
    const Triangle w = s.world_markers(k);
    return Eigen::Vector3d((w[0] + w[1] + w[2]) / 3.0);
  };
  const Eigen::Vector3d start = centre(0);
  Eigen::Vector3d x = Eigen::Vector3d::Zero();
  for (int k = 1; k < 400; ++k) {
    Eigen::Vector3d d = centre(k) - start;
    d.z() = 0;
    if (d.norm() >= 1.0) {
      x = d.normalized();
      break;
    }
  }
  Eigen::Matrix3d axes;
  axes << x, Eigen::Vector3d::UnitZ().cross(x), Eigen::Vector3d::UnitZ();
  const RigidTransform room_to_floor{axes.transpose(), -(axes.transpose() * Eigen::Vector3d(start.x(), start.y(), 0))};
  for (std::size_t c = 0; c < 4; ++c) {
    const RigidTransform expected = room_to_floor * s.truth[c];
    EXPECT_LT((r.cameras[c].camera_to_world.T - expected.T).norm(), 1e-6);
    EXPECT_LT(angle_deg(r.cameras[c].camera_to_world.R, expected.R), 1e-5);
  }
  opt.floor_axis_length = 5.0;  // the circle is 2 m across
  EXPECT_THROW(calibrate_rig(s.ids, s.initial(), views, {}, opt), std::invalid_argument);
}

TEST(CalibrateRig, DepthScaleIsRecoveredWhenAsked) {
  Scene s;
  const std::vector<double> scale{1.0, 1.02, 0.985, 1.0};
  const auto views = s.views(400, 0.0, 8, -1, scale);
  CalibrationOptions opt;
  opt.world = WorldFrame::kReference;
  opt.reference_camera = "a";
  const auto plain = calibrate_rig(s.ids, s.initial(), views, s.reference, opt);
  opt.refine_depth_scale = true;
  const auto scaled = calibrate_rig(s.ids, s.initial(), views, s.reference, opt);
  for (std::size_t c = 0; c < 4; ++c) {
    EXPECT_NEAR(scaled.cameras[c].depth_scale, scale[c], 1e-6);
    EXPECT_LT((scaled.cameras[c].camera_to_world.T - s.truth[c].T).norm(), 1e-6);
  }
  EXPECT_GT((plain.cameras[1].camera_to_world.T - s.truth[1].T).norm(), 0.01);  // a 2% scale error is centimetres
  EXPECT_EQ(plain.cameras[1].depth_scale, 1.0);
}

TEST(CalibrateRig, ReportedUncertaintyMatchesTheSpreadOverRepeats) {
  // Monte Carlo: 40 noise draws; the spread of camera b's translation about the truth (relative
  // to the anchor a, whose transform is exact) against the sigma the solver reports.
  Scene s;
  CalibrationOptions opt;
  opt.world = WorldFrame::kCamera;
  opt.reference_camera = "a";
  auto init = s.initial();
  init[0] = s.truth[0];
  double sq_t = 0, sq_r = 0, rep_t = 0, rep_r = 0;
  const int repeats = 40;
  for (int i = 0; i < repeats; ++i) {
    const auto r = calibrate_rig(s.ids, init, s.views(80, 0.004, 100 + static_cast<std::uint64_t>(i)), {}, opt);
    const auto& b = r.cameras[1];
    sq_t += (b.camera_to_world.T - s.truth[1].T).squaredNorm();
    sq_r += std::pow(Eigen::AngleAxisd(b.camera_to_world.R * s.truth[1].R.transpose()).angle(), 2);
    rep_t += b.sigma_translation() * b.sigma_translation();
    rep_r += b.sigma_rotation() * b.sigma_rotation();
  }
  const double ratio_t = std::sqrt(sq_t / rep_t), ratio_r = std::sqrt(sq_r / rep_r);
  EXPECT_GT(ratio_t, 0.7);
  EXPECT_LT(ratio_t, 1.4);
  EXPECT_GT(ratio_r, 0.7);
  EXPECT_LT(ratio_r, 1.4);
}

TEST(WorldCovariances, AddTheWorldFramesUncertaintyMovedToEachCamera) {
  using Matrix6d = Eigen::Matrix<double, 6, 6>;
  // a (the anchor, at the origin) and b (2 m along x) calibrated, c not; b is known to 1e-6
  // (each axis, rotation and translation) relative to a. Every input: rotation 1e-4, translation 4e-4.
  RigCalibrationResult r;
  r.anchor = "a";
  r.cameras.resize(3);
  r.cameras[0].id = "a";
  r.cameras[1].id = "b";
  r.cameras[2].id = "c";
  r.cameras[0].calibrated = r.cameras[1].calibrated = true;
  r.cameras[1].camera_to_world.T = {2, 0, 0};
  r.cameras[1].covariance = 1e-6 * Matrix6d::Identity();
  Matrix6d in = Matrix6d::Zero();
  in.diagonal() << 1e-4, 1e-4, 1e-4, 4e-4, 4e-4, 4e-4;
  const std::vector<Matrix6d> input{in, in, 3.0 * in};

  // The anchor keeps its pose: the frame is as uncertain as the anchor was. At b, 2 m away, a frame
  // rotation theta_z moves b by 2 theta_z along y, theta_y by -2 theta_y along z.
  auto w = world_covariances(r, input, WorldFrame::kCamera);
  EXPECT_TRUE(w[0].isApprox(in, 1e-12));
  EXPECT_NEAR(w[1](0, 0), 1e-6 + 1e-4, 1e-15);         // rotation
  EXPECT_NEAR(w[1](3, 3), 1e-6 + 4e-4, 1e-15);         // translation x: no lever arm
  EXPECT_NEAR(w[1](4, 4), 1e-6 + 4e-4 + 4e-4, 1e-15);  // y: + (2 m)^2 1e-4
  EXPECT_NEAR(w[1](5, 5), 1e-6 + 4e-4 + 4e-4, 1e-15);  // z
  EXPECT_NEAR(w[1](4, 2), 2e-4, 1e-15);                // t_y with theta_z
  EXPECT_NEAR(w[1](5, 1), -2e-4, 1e-15);               // t_z with theta_y
  EXPECT_TRUE(w[2].isApprox(3.0 * in, 1e-12));         // not calibrated: as it came

  // The existing rig's frame: the fit to a and b, half their covariance, about their mean (1, 0, 0).
  w = world_covariances(r, input, WorldFrame::kRig);
  EXPECT_NEAR(w[0](0, 0), 0.5e-4, 1e-15);
  EXPECT_NEAR(w[0](4, 4), 2e-4 + 0.5e-4, 1e-15);  // 1 m lever arm
  EXPECT_NEAR(w[1](4, 4), 1e-6 + 2e-4 + 0.5e-4, 1e-15);
  EXPECT_NEAR(w[1](3, 3), 1e-6 + 2e-4, 1e-15);
  // An input known exactly pins the frame.
  w = world_covariances(r, {Matrix6d::Zero(), in, in}, WorldFrame::kRig);
  EXPECT_TRUE(w[1].isApprox(r.cameras[1].covariance, 1e-12));
  // Floor and reference frames: the relative covariance only.
  w = world_covariances(r, input, WorldFrame::kFloor);
  EXPECT_TRUE(w[0].isZero());
  EXPECT_TRUE(w[1].isApprox(r.cameras[1].covariance, 1e-12));
  EXPECT_THROW(world_covariances(r, {in}, WorldFrame::kRig), std::invalid_argument);
}

}  // namespace
}  // namespace rgbdflow::calib

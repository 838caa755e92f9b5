#include <rgbdflow/markers/robot_pose.hpp>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <limits>

namespace rgbdflow::markers {

namespace {
// The depth range of a blob's foreground behind its 20th percentile z20, m: 8 cm (a marker disc
// 8 cm across seen at 60 degrees spans 7 cm of depth) plus four sigmas of the Kinect's axial
// noise, 1.425e-3 z^2 (Khoshelham & Elberink 2012; its quantisation steps are as large at range);
// a step to the background behind an object is larger.
float foreground_depth(float z20) { return 0.08f + 4.0f * 1.425e-3f * z20 * z20; }
}  // namespace

Marker marker_from_blob(const Blob& blob, const cv::Mat& labels, const cv::Mat& xyz, std::vector<float>& scratch,
                        int min_depth_pixels) {
  Marker m;
  m.pixel = blob.centroid;
  m.area = blob.area;
  m.box = blob.box;
  scratch.clear();
  // Sums for the fit of the rays (x/z, y/z) over (1, du, dv), du = u - centroid_u: the normal
  // matrix A and the right-hand sides; centred on the centroid, the intercept is its ray.
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d bx = Eigen::Vector3d::Zero(), by = Eigen::Vector3d::Zero();
  for (int v = blob.box.y; v < blob.box.y + blob.box.height; ++v) {
    const int* lab = labels.ptr<int>(v);
    const cv::Vec3f* p = xyz.ptr<cv::Vec3f>(v);
    for (int u = blob.box.x; u < blob.box.x + blob.box.width; ++u) {
      if (lab[u] != blob.label || !(p[u][2] > 0.0f)) continue;
      scratch.push_back(p[u][2]);
      const Eigen::Vector3d f(1.0, u - m.pixel.x(), v - m.pixel.y());
      A.noalias() += f * f.transpose();
      bx += f * (p[u][0] / p[u][2]);
      by += f * (p[u][1] / p[u][2]);
    }
  }
  m.depth_pixels = static_cast<int>(scratch.size());
  if (scratch.empty() || m.depth_pixels < std::max(1, min_depth_pixels)) return m;
  // The foreground: a coloured object stands in front of what its edge pixels see past it, so
  // only the depths within kForegroundDepth of the blob's 20th percentile count.
  if (scratch.size() >= 5) {
    auto q = scratch.begin() + static_cast<std::ptrdiff_t>(scratch.size() / 5);
    std::nth_element(scratch.begin(), q, scratch.end());
    const float limit = *q + foreground_depth(*q);
    scratch.erase(std::remove_if(scratch.begin(), scratch.end(), [limit](float z) { return z > limit; }),
                  scratch.end());
  }
  const std::size_t n = scratch.size();
  auto mid = scratch.begin() + static_cast<std::ptrdiff_t>(n / 2);
  std::nth_element(scratch.begin(), mid, scratch.end());
  double z = *mid;
  if (n % 2 == 0) z = 0.5 * (z + *std::max_element(scratch.begin(), mid));
  // The pixels' spread in u and v (the covariance of their positions): a 2D fit needs both.
  const Eigen::Matrix2d spread = A.bottomRightCorner<2, 2>() / A(0, 0) -
                                 (A.block<2, 1>(1, 0) / A(0, 0)) * (A.block<2, 1>(1, 0) / A(0, 0)).transpose();
  double rx = bx(0) / A(0, 0), ry = by(0) / A(0, 0);  // the mean ray
  double pixel_solid_angle = 0.0;
  if (spread.determinant() > 0.05 && spread.diagonal().minCoeff() > 0.2) {
    const Eigen::LDLT<Eigen::Matrix3d> ldlt(A);
    const Eigen::Vector3d cx = ldlt.solve(bx), cy = ldlt.solve(by);
    if (cx.allFinite() && cy.allFinite()) {
      rx = cx(0);
      ry = cy(0);
      // d(ray)/d(u, v): the footprint of one pixel on the plane z = 1.
      pixel_solid_angle = std::abs(cx(1) * cy(2) - cx(2) * cy(1));
    }
  }
  m.point = {rx * z, ry * z, z};
  m.metric_area = blob.area * pixel_solid_angle * z * z;
  m.valid = true;
  return m;
}

TripleMatch select_triangle(const std::vector<Marker>& c, const TriangleModel& model, double tolerance,
                            int max_candidates) {
  // Valid candidates only, in their order (largest blobs first).
  std::array<int, 64> ids{};
  int n = 0;
  for (int i = 0; i < static_cast<int>(c.size()) && n < std::min(max_candidates, 64); ++i)
    if (c[i].valid) ids[n++] = i;
  const double m01 = model.distance(0, 1), m02 = model.distance(0, 2), m12 = model.distance(1, 2);
  static constexpr std::array<std::array<int, 3>, 6> kPerms{
      {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}}};
  TripleMatch best;
  double best_cost = std::numeric_limits<double>::infinity();
  for (int a = 0; a < n; ++a)
    for (int b = a + 1; b < n; ++b)
      for (int d = b + 1; d < n; ++d) {
        const std::array<int, 3> t{ids[a], ids[b], ids[d]};
        for (const auto& p : kPerms) {
          // Candidate t[p[k]] plays model marker k.
          const auto& q0 = c[t[p[0]]].point;
          const auto& q1 = c[t[p[1]]].point;
          const auto& q2 = c[t[p[2]]].point;
          const double e01 = (q0 - q1).norm() - m01, e02 = (q0 - q2).norm() - m02, e12 = (q1 - q2).norm() - m12;
          if (std::abs(e01) > tolerance || std::abs(e02) > tolerance || std::abs(e12) > tolerance) continue;
          const double cost = std::sqrt((e01 * e01 + e02 * e02 + e12 * e12) / 3.0);
          if (cost < best_cost) {
            best_cost = cost;
            best.found = true;
            best.index = {t[p[0]], t[p[1]], t[p[2]]};
            best.cost = cost;
          }
        }
      }
  return best;
}

RobotPose pose_from_markers(const Eigen::Vector3d& front, const Eigen::Vector3d& back_a,
                            const Eigen::Vector3d& back_b) {
  RobotPose pose;
  pose.markers = 3;
  pose.position = (front + back_a + back_b) / 3.0;
  const Eigen::Vector3d to_front = front - pose.position;
  Eigen::Vector3d z = (back_a - front).cross(back_b - front);
  if (!(to_front.norm() > 1e-9) || !(z.norm() > 1e-12)) return pose;  // degenerate: no measurement
  z.normalize();
  if (z.dot(pose.position) > 0.0) z = -z;  // towards the camera
  const Eigen::Vector3d x = (to_front - to_front.dot(z) * z).normalized();
  pose.heading = x;
  pose.orientation.col(0) = x;
  pose.orientation.col(1) = z.cross(x);
  pose.orientation.col(2) = z;
  pose.valid = true;
  return pose;
}

}  // namespace rgbdflow::markers

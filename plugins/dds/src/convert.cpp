// Conversions between rgbdflow messages and the IDL structs; conventions in rgbdflow/dds/convert.hpp.
#include <rgbdflow/dds/convert.hpp>

#include <fmt/format.h>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>

namespace rgbdflow::dds {

RosTime to_ros_time(double stamp_s) {
  double sec = std::floor(stamp_s);
  auto nsec = static_cast<std::int64_t>(std::llround((stamp_s - sec) * 1e9));
  if (nsec >= 1000000000) {
    sec += 1;
    nsec -= 1000000000;
  }
  RosTime t{};
  t.sec = static_cast<std::int32_t>(sec);
  t.nanosec = static_cast<std::uint32_t>(nsec);
  return t;
}

double from_ros_time(const RosTime& t) { return static_cast<double>(t.sec) + static_cast<double>(t.nanosec) * 1e-9; }

RosQuaternion to_ros(const Eigen::Quaterniond& q) {
  RosQuaternion r{};
  r.x = q.x();
  r.y = q.y();
  r.z = q.z();
  r.w = q.w();
  return r;
}

Eigen::Quaterniond from_ros(const RosQuaternion& q) { return Eigen::Quaterniond(q.w, q.x, q.y, q.z); }

CameraEstimateMsg to_camera_estimate(const TrackEstimate& e, const std::string& camera_id, int camera_index) {
  CameraEstimateMsg m{};
  m.header.stamp = to_ros_time(e.stamp);
  m.header.frame_id = const_cast<char*>(camera_id.c_str());
  m.tick = e.tick;
  m.camera_id = const_cast<char*>(camera_id.c_str());
  m.camera_index = camera_index;
  m.valid = e.valid;
  m.measured = e.measured;
  for (int i = 0; i < 6; ++i) m.x[i] = e.x[i];
  to_row_major(e.P, m.covariance);
  for (int i = 0; i < 3; ++i) m.measurement[i] = e.measurement[i];
  to_row_major(e.rotation, m.rotation);
  m.distance = e.distance;
  to_row_major(e.K, m.k);
  m.measurement_share = e.measurement_share;
  m.has_truth = e.truth && e.truth->valid;
  if (m.has_truth) {
    const GroundTruth& t = *e.truth;
    m.truth_position = {t.position.x(), t.position.y(), t.position.z()};
    m.truth_velocity = {t.velocity.x(), t.velocity.y(), t.velocity.z()};
    m.truth_orientation = to_ros(t.orientation);
    m.truth_yaw = t.yaw;
    m.truth_visible_mask = t.visible_mask;
  } else {
    m.truth_orientation.w = 1.0;
  }
  return m;
}

ReceivedEstimate from_camera_estimate(const CameraEstimateMsg& m) {
  ReceivedEstimate r;
  r.camera_id = m.camera_id ? m.camera_id : "";
  r.camera_index = m.camera_index;
  r.tick = m.tick;
  r.stamp = from_ros_time(m.header.stamp);
  auto e = std::make_shared<TrackEstimate>();
  e->stamp = r.stamp;
  e->valid = m.valid;
  e->measured = m.measured;
  for (int i = 0; i < 6; ++i) e->x[i] = m.x[i];
  from_row_major(m.covariance, e->P);
  for (int i = 0; i < 3; ++i) e->measurement[i] = m.measurement[i];
  from_row_major(m.rotation, e->rotation);
  e->distance = m.distance;
  from_row_major(m.k, e->K);
  e->measurement_share = m.measurement_share;
  if (m.has_truth) {
    auto t = std::make_shared<GroundTruth>();
    t->stamp = r.stamp;
    t->valid = true;
    t->position = {m.truth_position.x, m.truth_position.y, m.truth_position.z};
    t->velocity = {m.truth_velocity.x, m.truth_velocity.y, m.truth_velocity.z};
    t->orientation = from_ros(m.truth_orientation);
    t->yaw = m.truth_yaw;
    t->visible_mask = m.truth_visible_mask;
    e->truth = std::move(t);
  }
  r.estimate = std::move(e);
  return r;
}

namespace {
bool all_finite(const double* v, int n) {
  return std::all_of(v, v + n, [](double x) { return std::isfinite(x); });
}
}  // namespace

std::string estimate_problem(const CameraEstimateMsg& m, int expected_index) {
  if (m.header.stamp.nanosec >= 1000000000u)
    return fmt::format("stamp nanosec {} is not below 1e9", m.header.stamp.nanosec);
  if (m.camera_index != expected_index)
    return fmt::format("camera_index {} is not the rig's index {} of this camera", m.camera_index, expected_index);
  if (m.has_truth &&
      (!std::isfinite(m.truth_position.x) || !std::isfinite(m.truth_position.y) || !std::isfinite(m.truth_position.z) ||
       !std::isfinite(m.truth_velocity.x) || !std::isfinite(m.truth_velocity.y) || !std::isfinite(m.truth_velocity.z) ||
       !std::isfinite(m.truth_orientation.x) || !std::isfinite(m.truth_orientation.y) ||
       !std::isfinite(m.truth_orientation.z) || !std::isfinite(m.truth_orientation.w) || !std::isfinite(m.truth_yaw)))
    return "non-finite ground truth";
  if (!m.valid) return "";
  if (!all_finite(m.x, 6)) return "non-finite state";
  if (!all_finite(m.covariance, 36)) return "non-finite covariance";
  if (!all_finite(m.k, 9) || !all_finite(m.measurement, 3) || !all_finite(m.rotation, 9) || !std::isfinite(m.distance))
    return "non-finite K, measurement, rotation or distance";
  if (!(m.measurement_share >= 0.0 && m.measurement_share <= 1.0))
    return fmt::format("measurement_share {} is not in [0, 1]", m.measurement_share);
  Eigen::Matrix<double, 6, 6> P;
  from_row_major(m.covariance, P);
  const double scale = P.cwiseAbs().maxCoeff();
  if ((P - P.transpose()).cwiseAbs().maxCoeff() > 1e-9 * scale) return "covariance is not symmetric";
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> eig(0.5 * (P + P.transpose()),
                                                                       Eigen::EigenvaluesOnly);
  if (eig.info() != Eigen::Success || eig.eigenvalues().minCoeff() < -1e-9 * scale)
    return "covariance is not positive semi-definite";
  return "";
}

RosPoseWithCovarianceStamped to_pose(const FusedEstimate& f, const std::string& frame_id, double orientation_variance) {
  RosPoseWithCovarianceStamped m{};
  m.header.stamp = to_ros_time(f.stamp);
  m.header.frame_id = const_cast<char*>(frame_id.c_str());
  m.pose.pose.position = {f.position.x(), f.position.y(), f.position.z()};
  m.pose.pose.orientation = to_ros(f.orientation.normalized());
  const auto cov = pose_covariance(f.P, orientation_variance);
  std::copy(cov.begin(), cov.end(), m.pose.covariance);
  return m;
}

std::vector<RosTransformStamped> to_transforms(const Rig& rig, const std::string& world_frame, double stamp_s) {
  std::vector<RosTransformStamped> out;
  out.reserve(rig.cameras.size());
  for (const CameraSpec& c : rig.cameras) {
    RosTransformStamped t{};
    t.header.stamp = to_ros_time(stamp_s);
    t.header.frame_id = const_cast<char*>(world_frame.c_str());
    t.child_frame_id = const_cast<char*>(c.id.c_str());
    const RigidTransform& T = c.camera_to_world;
    t.transform.translation = {T.T.x(), T.T.y(), T.T.z()};
    t.transform.rotation = to_ros(Eigen::Quaterniond(T.R).normalized());
    out.push_back(t);
  }
  return out;
}

}  // namespace rgbdflow::dds

// rgbdflow/pose_covariance.hpp: the fused position covariance as the 6x6 pose covariance of ROS
// (geometry_msgs/PoseWithCovariance), shared by the DDS publisher (dds.publish_pose) and the
// trajectory files (eval.trajectory's fused_covariance.txt).
//
// The 6x6 is over (x, y, z, rotation about X, Y, Z), row-major: covariance[6 r + c]. The position
// block (rows/columns 0..2) is the fused 3x3 P, the cross terms are 0, and the orientation block
// is diagonal with `orientation_variance`. The fused orientation is the best camera's measured one
// and has no covariance of its own; geometry_msgs defines no "unknown" marker for
// PoseWithCovariance (the -1 in element 0 of sensor_msgs/Imu marks a whole matrix as unknown, and
// a zero matrix means "covariance unknown" for the whole pose), so the position block stays usable
// and the orientation gets a variance so large (kUnknownOrientationVariance) that filters
// (robot_localization, ...) give it no weight.
#pragma once

#include <Eigen/Core>

#include <array>
#include <cstddef>

namespace rgbdflow {

inline constexpr double kUnknownOrientationVariance = 1e6;  // rad^2

inline std::array<double, 36> pose_covariance(const Eigen::Matrix3d& position_P, double orientation_variance) {
  std::array<double, 36> out{};
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) out[static_cast<std::size_t>(r * 6 + c)] = position_P(r, c);
  for (int i = 3; i < 6; ++i) out[static_cast<std::size_t>(i * 6 + i)] = orientation_variance;
  return out;
}

}  // namespace rgbdflow

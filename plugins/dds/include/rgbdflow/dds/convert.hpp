// rgbdflow/dds/convert.hpp: rgbdflow messages <-> the IDL structs of types.hpp (plain functions,
// no DDS calls), and the ROS conventions they follow.
//
// Conventions
//   - Stamps: a message's `stamp` (seconds, the capture's clock) becomes builtin_interfaces/Time
//     {sec = floor(stamp), nanosec = round((stamp - sec) 1e9)}, carried into sec when it rounds to
//     1e9; negative stamps keep 0 <= nanosec < 1e9 (ROS). Never the time of sending.
//   - Quaternions: ROS order x y z w (Eigen's coeffs() order, not its constructor's w x y z).
//   - Matrices: row-major (ROS), so covariance[6 r + c] = P(r, c).
//   - PoseWithCovariance.covariance: rgbdflow::pose_covariance (rgbdflow/pose_covariance.hpp),
//     the fused 3x3 P and `orientation_variance` (default kUnknownOrientationVariance = 1e6 rad^2)
//     on the orientation diagonal; that header says why.
//   - TF: the rig's camera_to_world of camera c is the transform with header.frame_id = world
//     frame and child_frame_id = the camera id (it maps camera points into the world, as
//     tf2 parent <- child transforms do).
#pragma once

#include <rgbdflow/dds/types.hpp>
#include <rgbdflow/messages.hpp>
#include <rgbdflow/pose_covariance.hpp>
#include <rgbdflow/rig.hpp>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace rgbdflow::dds {

RosTime to_ros_time(double stamp_s);
double from_ros_time(const RosTime& t);

RosQuaternion to_ros(const Eigen::Quaterniond& q);
Eigen::Quaterniond from_ros(const RosQuaternion& q);

// A row-major copy of an Eigen matrix into `out` (rows*cols doubles) and back.
template <typename M>
void to_row_major(const M& m, double* out) {
  for (int r = 0; r < m.rows(); ++r)
    for (int c = 0; c < m.cols(); ++c) out[r * m.cols() + c] = m(r, c);
}
template <typename M>
void from_row_major(const double* in, M& m) {
  for (int r = 0; r < m.rows(); ++r)
    for (int c = 0; c < m.cols(); ++c) m(r, c) = in[r * m.cols() + c];
}

// One camera's estimate as a CameraEstimate_. The struct's strings point into `camera_id`, which
// must outlive it (it is written, then dropped). tick: the capture's tick (the message's tick).
CameraEstimateMsg to_camera_estimate(const TrackEstimate& e, const std::string& camera_id, int camera_index);

// What a received CameraEstimate_ holds, as rgbdflow messages.
struct ReceivedEstimate {
  std::string camera_id;
  int camera_index = -1;
  std::uint64_t tick = 0;
  double stamp = 0.0;
  std::shared_ptr<TrackEstimate> estimate;  // stamp set; its truth set when has_truth
  // Set by EstimateReceiver (0 otherwise), Unix time in s: when the writer wrote the sample (the
  // writer's clock: DDS's source timestamp) and when this process took it from the reader.
  double written = 0.0;
  double received = 0.0;
};
ReceivedEstimate from_camera_estimate(const CameraEstimateMsg& m);

// Why a received CameraEstimate_ that decoded fine must not be used ("" when it may): a stamp
// with nanosec >= 1e9 (not a builtin_interfaces/Time), a camera_index that is not
// `expected_index` (the receiving rig's index of the topic's camera: the hosts' rigs differ), and
// for valid estimates a non-finite x, covariance, K, measurement, rotation or distance, a
// covariance that is not symmetric (|P - P^T| > 1e-9 max|P|) or not positive semi-definite (an
// eigenvalue < -1e-9 max|P|), or a non-finite ground truth. Estimates with valid = false are not
// used by the fusion, so their numbers are not checked. Stamps are not checked by value: 0 is the
// simulator's first tick, and a stamp behind the stream is the synchroniser's (late); a stamp
// far ahead is the receiver's (ReceiverOptions::max_stamp_jump_s).
std::string estimate_problem(const CameraEstimateMsg& m, int expected_index);

// The fused estimate as a PoseWithCovarianceStamped_ (header.frame_id points into `frame_id`,
// which must outlive it). The stamp is the fused estimate's (the capture's).
RosPoseWithCovarianceStamped to_pose(const FusedEstimate& f, const std::string& frame_id,
                                     double orientation_variance = kUnknownOrientationVariance);

// The rig's extrinsics as TransformStamped_ (one per camera, child_frame_id = camera id,
// header.frame_id = world_frame, stamp = stamp_s). The strings point into the rig and world_frame.
std::vector<RosTransformStamped> to_transforms(const Rig& rig, const std::string& world_frame, double stamp_s);

}  // namespace rgbdflow::dds

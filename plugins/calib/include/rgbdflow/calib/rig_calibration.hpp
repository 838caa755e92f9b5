// rgbdflow/calib/rig_calibration.hpp: every camera's camera-to-world transform from the robot's
// own markers (docs/algorithms.md §9, docs/rig-format.md "Calibrating a rig").
//
// Plain library, no framework types. Input: the marker triangles that the cameras saw (camera
// frame, front marker first), tick by tick. Steps:
//   1. per pair of cameras, the transform between their frames from the ticks both saw the
//      triangle: closed-form absolute orientation (Eigen::umeyama) inside a RANSAC loop over
//      ticks, refitted on the inliers;
//   2. a maximum spanning tree of the pairs (weighted by inlier ticks) from the anchor camera
//      chains the pairs into one initial transform per camera;
//   3. a joint refinement with Ceres: each marker at each shared tick is a 3D point that every
//      camera that saw it must agree on; first with a Cauchy loss (false detections do not pull),
//      then plain least squares over the inliers, which gives each transform's covariance;
//   4. the gauge (the world frame) fixed as the user chooses: the existing rig's frame, one
//      reference camera, the floor on which the robot drives, or reference marker positions.
// Cameras that never share a view with the others are reported and keep their transforms.
#pragma once

#include <rgbdflow/camera_model.hpp>

#include <Eigen/Core>

#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <vector>

namespace rgbdflow::calib {

using Triangle = std::array<Eigen::Vector3d, 3>;  // marker points, [0] the front marker

// One camera's view of the marker triangle at one tick (its IR camera frame, metres).
struct TriangleView {
  std::uint64_t tick = 0;
  int camera = 0;  // index into the camera list of the calibration
  Triangle markers{Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()};
};

// Where the markers really were at one tick, in the world frame wanted (a motion-capture
// system, a surveyed path, the simulator's ground truth).
struct ReferenceMarkers {
  std::uint64_t tick = 0;
  Triangle world{Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()};
};

enum class WorldFrame {
  kRig,        // refine in the existing rig's frame: the least-squares fit to its transforms
  kCamera,     // one camera (CalibrationOptions::reference_camera) keeps its transform
  kFloor,      // z up from the floor the robot drives on; origin and x from its first metre
  kReference,  // the frame of ReferenceMarkers
};

struct CalibrationOptions {
  WorldFrame world = WorldFrame::kRig;
  // kCamera: the camera that keeps its transform. Otherwise the camera held fixed during the
  // solve ("" = the one that shares the most views); the uncertainties are relative to it.
  std::string reference_camera;
  double marker_height = 0.0;       // kFloor: height of the marker plane above the floor, m
  double floor_axis_length = 1.0;   // kFloor: path length that defines the x axis, m
  bool refine_depth_scale = false;  // also fit a depth scale per camera (the anchor keeps 1)
  double inlier_threshold = 0.03;   // m: a marker further from the others' consensus is an outlier
  double robust_scale = 0.01;       // m: scale of the Cauchy loss of the robust solve
  int min_shared_ticks = 10;        // inlier ticks for a pair of cameras to count as connected
  int ransac_iterations = 200;
  std::uint64_t seed = 1;  // RANSAC sampling
};

struct CameraCalibration {
  std::string id;
  bool calibrated = false;  // false: left as it was (see `note`)
  std::string note;
  RigidTransform camera_to_world;  // the result; the input where not calibrated
  double depth_scale = 1.0;        // z_new = depth_scale * z (1 unless refine_depth_scale)
  int views = 0;                   // ticks at which the camera saw the triangle
  int shared_views = 0;            // of those, ticks another calibrated camera saw it too
  int outliers = 0;                // marker observations left out of the final solve
  double rms_before = std::numeric_limits<double>::quiet_NaN();  // m, see calibrate_rig
  double rms_after = std::numeric_limits<double>::quiet_NaN();
  // Covariance of the transform relative to the anchor: [rotation (rad), translation (m)], the
  // true transform being R = exp([theta]x) R, T = T + t (theta about the world axes through the
  // camera centre; rig.hpp's camera_to_world_covariance). Zero for the anchor.
  Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Zero();
  std::vector<std::string> neighbours;  // cameras it shares enough views with

  double sigma_translation() const { return std::sqrt(covariance.block<3, 3>(3, 3).trace()); }  // m
  double sigma_rotation() const { return std::sqrt(covariance.block<3, 3>(0, 0).trace()); }     // rad
};

struct RigCalibrationResult {
  std::vector<CameraCalibration> cameras;  // in the order of the input ids
  std::string anchor;                      // the camera held fixed in the solve
  int ticks_shared = 0;                    // ticks seen by two or more calibrated cameras
  int iterations = 0;                      // Ceres iterations, both solves
  RigidTransform gauge;                    // applied to the solution to fix the world frame
};

// The triangle with its back markers in a fixed order: [1] on the robot's left, [2] on its right,
// seen from above (the markers lie on the robot's top, so "up" is the side of the camera, at the
// origin of `in_camera`'s frame). The detector tells the front marker from the back ones by the
// triangle's shape, but the two back markers are alike; calibrate_rig orders every view so.
Triangle canonical_order(const Triangle& in_camera);

// The transform that maps the points of b onto those of a (a = R b + T): RANSAC over whole
// triangles, refitted on the inlier markers (distance <= inlier_threshold). nullopt when fewer
// than min_shared_ticks triangles agree.
struct PairEstimate {
  RigidTransform a_from_b;
  int inlier_ticks = 0;
  int shared_ticks = 0;
};
std::optional<PairEstimate> estimate_pair(const std::vector<Triangle>& in_a, const std::vector<Triangle>& in_b,
                                          const CalibrationOptions& options);

// Least-squares rigid transform with dst ~ R src + T (Umeyama, no scale); needs >= 3 points.
RigidTransform absolute_orientation(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst);

// Calibrates the cameras `ids` whose current transforms are `initial` from `views` (their back
// markers in any order: see canonical_order); `reference` (world frame, z up, back left marker
// [1]) is needed for WorldFrame::kReference. rms_before / rms_after: per camera, the RMS distance of
// its inlier markers (in the world) from the mean of the other cameras' same markers at the
// same tick, with the initial and with the calibrated transforms. Throws std::invalid_argument
// for unusable input (no camera pair shares views, an unknown reference camera, a floor path
// shorter than floor_axis_length, ...).
RigCalibrationResult calibrate_rig(const std::vector<std::string>& ids, const std::vector<RigidTransform>& initial,
                                   const std::vector<TriangleView>& views,
                                   const std::vector<ReferenceMarkers>& reference, const CalibrationOptions& options);

// Each camera's covariance in the world frame as written (rig.hpp's camera_to_world_covariance):
// its covariance relative to the anchor plus the world frame's own uncertainty G moved to the
// camera, first order: J G J^T, J = [[I, 0], [-[T_c - p]x, I]] for a frame rotation about p.
// `input_covariance` (one per camera): how well the transforms the calibration started from were
// known. kRig: the frame is the fit to those transforms, G = (sum C_i^-1)^-1 over the calibrated
// cameras (0 when any of them is exact), about their mean position; kCamera: the anchor's input
// covariance, about the anchor; kFloor, kReference: G = 0 (the frame is as good as the path or the
// reference markers, which the solve does not model). Cameras not calibrated keep their input.
std::vector<Eigen::Matrix<double, 6, 6>> world_covariances(
    const RigCalibrationResult& result, const std::vector<Eigen::Matrix<double, 6, 6>>& input_covariance,
    WorldFrame world);

}  // namespace rgbdflow::calib

// fusion_stage.hpp: the adapter shared by fusion.ci, fusion.naive and fusion.nearest_camera over
// CovarianceIntersection (covariance_intersection.hpp has the rules).
//
// Per tick, for every camera c of the rig with a valid TrackEstimate (camera frame):
//   position x_c = R_c x + T_c, covariance R_c P_pos R_c^T + E_c(x_c) (P_pos the 3 x 3 position
//   block, E_c what the uncertainty of the camera's extrinsics adds: extrinsic_point_covariance),
//   K_c -> R_c K_c R_c^T, Z_c = estimate.distance, with (R_c, T_c) = rig camera_to_world
//   (the calibrated extrinsics); cameras without a valid estimate (or unconnected) get weight 0.
// Output (world frame): the fused position and covariance (param covariance, on ticks where a
// camera measured: "split", the default, the covariance of the fused position with each camera's
// error split into its own part, independent of the other cameras' (the extrinsics' E_c and the
// share TrackEstimate::measurement_share of the track's covariance that comes from the
// measurement noise), and the rest, which the cameras may share in any correlation (the motion
// model's part: FusionOutput::covariance_split); "independent", the cameras' errors all taken as
// independent; "intersection", the rule's P; on ticks of prediction only, whose errors the cameras
// share, the rule's P whatever the choice), FusedEstimate.weights one per rig
// camera (CI rules: sum 1 over the cameras used; naive: 1 for each camera used;
// nearest_camera: 1 for the chosen one), cameras_used, the orientation of the camera with the
// largest weight (first on ties) moved into the world (R_c * rotation, as a quaternion), the
// truth and stamp of the first input that has them. No camera: valid = false, weights all 0;
// with hold_last the position and covariance of the last valid fused estimate are carried (still
// valid = false, so consumers can show a "last known" position), else position 0, P = I.
// Status (FusedEstimate::status, coast_s): "measured" when a fused camera measured the robot this
// tick; "coasting" when the cameras' tracks are predictions only, coast_s = the stamp minus the
// stamp of the last measured tick (or of the first tick with an estimate, before any measured); "lost" (valid = false,
// nothing reported) once coast_s exceeds max_coast_s or the largest position standard deviation (sqrt of P's largest
// eigenvalue) exceeds max_sigma_m, and from then on until a camera measures again; also when no camera has a track.
#pragma once

#include <rgbdflow/fusion/covariance_intersection.hpp>
#include <rgbdflow/messages.hpp>
#include <rgbdflow/stage_spec.hpp>

#include <memory>
#include <optional>
#include <vector>

namespace rgbdflow::fusion {

// Which covariance a fused estimate reports (the mean is the same).
enum class FusedCovariance {
  kSplit,         // of the fused mean, each camera's error split into its own and a shared part
  kIndependent,   // of the fused mean, the cameras' errors taken as independent (FusionOutput)
  kIntersection,  // the rule's own P (CI: an upper bound for any correlation between the cameras)
};

// The fusion stages' parameters.
struct FusionStageOptions {
  WeightRule rule = WeightRule::kPKZ;  // fusion.ci only; the other stages fix their rule
  FusedCovariance covariance = FusedCovariance::kSplit;
  bool hold_last = false;
  // The coasting bounds the tuning procedure chose for the robust filter's tracks, which fusion
  // fuses by default (graphs/tuning.json; plugins/filters/src/tuning.hpp): 60 ticks at 30 Hz with
  // at most 1% of the coasting ticks beyond three sigma (2.017 s), and the accuracy reported
  // ticks must have (the percentile of the coasting sigmas is larger).
  double max_coast_s = 2.017;  // s of prediction only before the track is declared lost
  double max_sigma_m = 0.02;   // m: largest position standard deviation still reported
};

// Ports "estimates" (per camera, in) and "fused" (out) and the hold_last parameter; fusion.ci adds
// the rule. Each stage's declare() names it and calls this one.
class FusionStage : public StageOf<FusionStageOptions> {
 public:
  // rule empty: read from the "rule" parameter.
  explicit FusionStage(std::optional<WeightRule> rule) : fixed_rule_(rule) {}
  void declare(StageSpec<FusionStageOptions>& s) override;
  void configure(const FusionStageOptions& options, const StageContext& ctx) override;
  void process(StageIO& io) override;

 private:
  std::optional<WeightRule> fixed_rule_;
  PerCameraInput<TrackEstimate> estimates_;
  Output<FusedEstimate> fused_;
  std::shared_ptr<const Rig> rig_;
  CovarianceIntersection ci_;
  std::vector<CameraEstimate> inputs_;
  std::vector<std::shared_ptr<const TrackEstimate>> est_;  // this tick's inputs
  FusionOutput out_;
  bool hold_last_ = false;
  FusedCovariance covariance_ = FusedCovariance::kSplit;
  double max_coast_s_ = 2.017, max_sigma_m_ = 0.02;
  bool lost_ = true;      // declared lost, and no camera has measured since
  bool started_ = false;  // an estimate has been seen
  double last_measured_stamp_ = 0.0;
  bool have_last_ = false;
  Eigen::Vector3d last_position_ = Eigen::Vector3d::Zero();
  Eigen::Matrix3d last_P_ = Eigen::Matrix3d::Identity();
};

}  // namespace rgbdflow::fusion

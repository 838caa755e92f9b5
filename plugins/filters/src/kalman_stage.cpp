// filters.kalman: linear Kalman filter on the constant-velocity model (docs/algorithms.md §5;
// KalmanFilter, Joseph form), the baseline of the paper's KF rows, or on the
// constant-acceleration model (motion_model), one track per camera.
// Inputs:  pose     PoseMeasurement  camera frame; valid=false = no measurement this tick
// Outputs: estimate TrackEstimate    filtered x_{k|k}, P_{k|k} (prediction while coasting;
//                                    output=predicted: F x, F P F^T + Q); K = K_n, distance = Z_n
// Params:  fps 30, motion_model constant_velocity|constant_acceleration, accel_psd (CV), jerk_psd
//          (CA), init_acceleration_sigma (CA), noise depth_model|fixed, measurement_sigma, measurement_scale,
//          axial_coefficient, lateral_px, sigma_floor, noise_update_ratio, init_position_sigma,
//          init_velocity_sigma, max_coast 60, gate 8, output current|predicted (track_stage.cpp)
// Track life, noise model and outputs: track_filter.hpp.
// Example: {"id": "kf_${camera}", "stage": "filters.kalman", "params": {"accel_psd": 0.5}}
#include "track_stage.hpp"

#include <rgbdflow/plugin.hpp>

namespace rgbdflow::filters {

class KalmanStage final : public TrackStage {
 public:
  KalmanStage() : TrackStage(FilterKind::kKalman) {}
  void declare(StageSpec<TrackStageOptions>& s) override {
    s.stage("filters.kalman",
            "linear Kalman filter on a constant-velocity or -acceleration model (baseline), per camera");
    TrackStage::declare(s);
  }
};

}  // namespace rgbdflow::filters

RGBDFLOW_REGISTER_STAGE(rgbdflow::filters::KalmanStage);

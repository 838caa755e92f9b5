// filters.robust_hinf: robust mixed Kalman/H-infinity filter on the constant-velocity model
// (paper sec. V.B, eqs. 16-41; docs/algorithms.md §4; RobustHinfFilter) or on the
// constant-acceleration model (motion_model), one track per camera.
// Inputs:  pose     PoseMeasurement  camera frame; valid=false = no measurement this tick
// Outputs: estimate TrackEstimate    state AT this tick: F^-1 x_{k+1|k}, F^-1 P F^-T (the library
//                                    filter is a one-step predictor; output=predicted gives its raw
//                                    x_{k+1|k}, P); K = the camera's residual covariance K_n,
//                                    distance = |position| (Z_n), truth and rotation passed on
// Params:  fps 30, motion_model constant_velocity|constant_acceleration, accel_psd (CV), jerk_psd
//          (CA), init_acceleration_sigma (CA), noise depth_model|fixed, measurement_sigma, measurement_scale,
//          axial_coefficient, lateral_px, sigma_floor, noise_update_ratio, init_position_sigma,
//          init_velocity_sigma, max_coast 60, gate 8, output current|predicted (track_stage.cpp);
//          theta 0.5 (H-infinity bound), theta_fraction 0.5 (theta per step inside the existence
//          bound, robust_hinf_filter.hpp; 0 = fixed), alpha 0.1 (alpha_k), n 0.05 (N = n I), m1 0.01
//          (M1 = m1 I), s2 10 (Pt_0 = s2 I), pt_bound_fraction 0.5 (the Pt remedy); I of the
//          model's state size (6 CV, 9 CA)
// Track life, noise model and outputs: track_filter.hpp. Condition failures (RobustHinfStatus)
// fall back to the Kalman step of the library and are logged at finish (count, first tick).
// Example: {"id": "rf_${camera}", "stage": "filters.robust_hinf", "params": {"theta": 0.5}}
#include "track_stage.hpp"

#include <rgbdflow/plugin.hpp>

namespace rgbdflow::filters {

class RobustHinfStage final : public TrackStage {
 public:
  RobustHinfStage() : TrackStage(FilterKind::kRobustHinf) {}
  void declare(StageSpec<TrackStageOptions>& s) override {
    using O = TrackStageOptions;
    using T = RobustHinfTuning;
    s.stage(
        "filters.robust_hinf",
        "robust mixed Kalman/H-infinity filter (paper V.B) on a constant-velocity or -acceleration model, per camera");
    TrackStage::declare(s);
    s.param("theta", &O::rf, &T::theta).exclusive_minimum(0).describe("H-infinity bound theta");
    s.param("theta_fraction", &O::rf, &T::theta_fraction)
        .minimum(0)
        .exclusive_maximum(1)
        .describe("per step, theta_k = min(theta, f / sqrt(lambda_max(L P L^T))): eq. 37 holds at every step "
                  "(0: theta fixed, a step outside the bound falls back to the Kalman step)");
    s.param("alpha", &O::rf, &T::alpha).exclusive_minimum(0).describe("uncertainty scaling alpha_k");
    s.param("n", &O::rf, &T::n).minimum(0).describe("model uncertainty N = n I (I6 CV, I9 CA)");
    s.param("m1", &O::rf, &T::m1).minimum(0).describe("model uncertainty M1 = m1 I (I6 CV, I9 CA)");
    s.param("s2", &O::rf, &T::s2).exclusive_minimum(0).describe("initial Pt = s2 I (I6 CV, I9 CA), m^2");
    s.param("pt_bound_fraction", &O::rf, &T::pt_bound_fraction)
        .minimum(0)
        .exclusive_maximum(1)
        .describe("Pt bound (fraction of alpha / n^2); 0 = off");
  }
};

}  // namespace rgbdflow::filters

RGBDFLOW_REGISTER_STAGE(rgbdflow::filters::RobustHinfStage);

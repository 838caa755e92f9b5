// tuning.hpp: the one tuning procedure for the tracking filters (the same for RF and KF).
//
// First, the measurement model's incidence exponent is fitted to the raw measurements
// (fit_incidence_exponent below) and used by every filter of the grid.
// Procedure: run the track filter (track_filter.hpp, i.e. exactly what the filter stages run)
// over one recorded sequence of measurements (with gaps) and ground-truth positions in the same
// (camera) frame, for every point of a grid, and keep the point with the smallest position RMS
//     rms = sqrt( sum_k |x_k - truth_k|^2 / n ),
// over the ticks k where the filter has a valid estimate and truth exists (x_k the stage's output
// at tick k, "current" or "predicted" as configured). Grid axes:
//     KF and RF: psd x measurement_scale (multiplies R's sigmas), where psd is the process-noise
//                density of the configuration's motion model: accel_psd (m^2/s^3) for constant
//                velocity, jerk_psd (m^2/s^5) for constant acceleration
//     RF only:   x theta x alpha x n_scale (N = n_scale * base n)
//     IMM:       accel_psd (the quiet mode) x manoeuvre_psd (only values above accel_psd) x
//                switch_probability x measurement_scale; the robust filter's theta, alpha and N
//                are the base configuration's (the tune stage passes the tuned constant-velocity
//                RF: the IMM's modes are that filter)
// (the RF axes are ignored for the KF, the jerk_psd axis for constant velocity and the IMM, and
// the accel_psd axis for constant acceleration). Ties keep the first point in grid order.
// The truth is in the camera's true frame throughout (TuningSample::truth), so that the rig's own
// errors, which the rig's uncertainty accounts for, enter neither the score nor what follows.
// Then the covariance the tuned filter reports is calibrated: over the same ticks, NEES_k = e_k^T P_k^-1 e_k (P_k the 3
// x 3 position block), and
//     covariance_scale = q95(NEES_k) / 7.81473  (q95: the 95th percentile, nearest rank; 7.81473
//                        the 95% point of chi-square with 3 dof),
// so that 95% of the ticks are within the 95% bound with the scaled covariance, as they are for
// a consistent one. For the IMM, whose reported covariance is s A_k + D_k (A_k the modes' part,
// D_k their spread, which is not scaled; track_filter.hpp), the NEES does not scale as 1/s: the
// scale is the smallest s with at least the same number of ticks, ceil(0.95 n), within the bound
// (bisection in log s over [1e-6, 1e6]; the same s as above when every D_k is zero).
// The coasting study below sees the covariance as the stages report it (covariance_scale
// applied by TrackFilter).
// Last, the coasting bounds of the fusion (fusion.ci max_coast_s and max_sigma_m), with the tuned
// filter and its covariance_scale: full occlusions are simulated on the same sequence, a gap of
// max_coast + 1 ticks (every measurement removed) in every `period` ticks, at `offsets` phases
// spread over the period (so that gaps start everywhere along the path), and on every coasting
// tick (a valid estimate without a measurement, d ticks after the last one; natural gaps count
// too) the error against the truth is tested against three sigma on
// each axis (beyond_three_sigma, rgbdflow/chi_square.hpp). Then
//     D = the largest d such that, over every coasting tick with d' <= D, at most
//         max_exceed_rate (1%) are beyond three sigma;
//     max_coast_s = (D + 1/2) dt (half a tick more: the D-th tick is reported whatever the
//         rounding of the stamps);
//     max_sigma_m = min(the 99th percentile of the position sigma (sqrt of P's largest
//         eigenvalue) over those ticks, beyond which the covariance was hardly checked;
//         required_sigma_m, the accuracy reported ticks must have: a prediction less sure than
//         that is of no use to the robot, however honest its covariance).
// D = 0 (max_coast_s 0: lost on the first tick without a measurement) when even d = 1 fails. Tune on a
// scenario that is NOT the evaluation one (other seed, other motion), then put the chosen values
// into the graphs or the stage defaults.
#pragma once

#include "track_filter.hpp"

#include <Eigen/Core>

#include <cstdint>
#include <limits>
#include <span>
#include <vector>

namespace rgbdflow::filters {

struct TuningSample {
  bool measured = false;
  Eigen::Vector3d measurement = Eigen::Vector3d::Zero();
  bool has_truth = false;
  Eigen::Vector3d truth = Eigen::Vector3d::Zero();  // in the camera frame, through the camera's true pose
  // The world's vertical in this camera's frame (zero: unknown). The procedure's filter takes it
  // on every tick (TrackFilter::set_up), so each camera's ticks use that camera's vertical.
  Eigen::Vector3d up = Eigen::Vector3d::Zero();
  // The measurement's axial-sigma factor (hole_noise_factor of its markers' depth holes), as the
  // track stages pass it to their filters.
  double axial_factor = 1.0;
};

// The grid axes; the defaults are the filters.tune stage's.
struct TuningGrid {
  std::vector<double> accel_psd{0.01, 0.03, 0.1, 0.3, 1.0, 3.0};       // m^2/s^3, constant velocity
  std::vector<double> jerk_psd{0.01, 0.03, 0.1, 0.3, 1.0, 3.0, 10.0};  // m^2/s^5, constant acceleration
  std::vector<double> measurement_scale{0.25, 0.5, 1.0, 2.0, 4.0};
  std::vector<double> theta{0.3, 0.5, 0.8};                             // RF only
  std::vector<double> alpha{0.05, 0.1, 0.2};                            // RF only
  std::vector<double> n_scale{0.5, 1.0, 2.0};                           // RF only
  std::vector<double> manoeuvre_psd{0.3, 1.0, 3.0, 10.0, 30.0, 100.0};  // m^2/s^3, IMM
  std::vector<double> switch_probability{0.01, 0.03, 0.1};              // per tick, IMM
  // Not an axis: the accuracy reported ticks must have, which caps max_sigma_m (m; 2 cm, the
  // fused RMS the tracker is to deliver on the ticks it reports).
  double required_sigma_m = 0.02;
};

struct TuningPoint {
  MotionModelKind motion_model = MotionModelKind::kConstantVelocity;
  // accel_psd is 0 for constant acceleration, jerk_psd 0 for constant velocity and the IMM,
  // manoeuvre_psd and switch_probability 0 except for the IMM.
  double accel_psd = 0, jerk_psd = 0, measurement_scale = 0, theta = 0, alpha = 0, n_scale = 0;
  double manoeuvre_psd = 0, switch_probability = 0;
  double rms = 0;  // m; +inf when no tick had an estimate and truth
  std::size_t ticks_estimated = 0;
};

struct TuningResult {
  TrackFilterConfig best;  // the base config with the best grid point applied
  TuningPoint best_point;
  std::vector<TuningPoint> points;  // every grid point, in grid order
};

// The depth model's incidence exponent k (track_filter.hpp) from the raw measurements, before any
// filter: per measured tick with truth and a known `up`, the error along the ray
// e_a = (y - truth) . u (u = y / |y|, the truth in the camera's true frame), and the variance
// model e_a ~ N(0, exp(a + b log z + g log(1 / cos i))), cos i = |u . up|, fitted by maximum
// likelihood (Fisher scoring of the gamma GLM with log link on e_a^2 + (0.1 mm)^2, from the least
// squares fit of log e_a^2); k = g / 2 (the exponent of the sigma), clamped to [0, 3]. The depth
// enters the fit so that the incidence, which grows with the distance on a ground path, is not
// given the depth's share (the model's own z^2 stays as it is). 0 when fewer than 30 ticks
// qualify or the design is singular.
struct IncidenceFit {
  double exponent = 0.0;        // k
  double depth_exponent = 0.0;  // b / 2, for the report (the model keeps 2)
  std::size_t ticks = 0;
  double min_deg = 0, max_deg = 0;  // the incidence range seen
};
IncidenceFit fit_incidence_exponent(std::span<const TuningSample> samples);

// Position RMS of one configuration over a sequence (definition above).
TuningPoint evaluate_filter(const TrackFilterConfig& config, std::span<const TuningSample> samples);

// covariance_scale for `config` over a sequence (definition above); 1 when no tick has an
// estimate, truth and a positive definite P.
double consistent_covariance_scale(const TrackFilterConfig& config, std::span<const TuningSample> samples);

// The coasting study and the bounds chosen from it (definition above).
struct CoastStudy {
  double dt = 1.0 / 30.0;
  // Index d - 1 for d = 1 .. max_coast ticks since the last measurement: coasting ticks with
  // truth, those beyond three sigma, and the position sigma of each (m).
  std::vector<std::uint64_t> ticks, beyond;
  std::vector<std::vector<double>> sigmas;
};
struct CoastBounds {
  int max_coast_ticks = 0;   // D
  double max_coast_s = 0.0;  // (D + 1/2) dt, 0 when D = 0
  double max_sigma_m = 0.0;
  double sigma_p99 = 0.0;               // the percentile before the cap (m)
  std::uint64_t ticks = 0, beyond = 0;  // coasting ticks with d <= D, and of them beyond 3 sigma
};
CoastStudy study_coasting(const TrackFilterConfig& config, std::span<const TuningSample> samples, int period = 150,
                          int offsets = 15);
CoastBounds choose_coast_bounds(const CoastStudy& study, double max_exceed_rate = 0.01,
                                double required_sigma_m = std::numeric_limits<double>::infinity());

// Grid search; throws std::invalid_argument on an empty grid axis or an empty sequence.
TuningResult tune_filter(const TrackFilterConfig& base, std::span<const TuningSample> samples, const TuningGrid& grid);

}  // namespace rgbdflow::filters

// track_filter.hpp: one camera's track of the robot position, the framework-free core of the
// stages filters.robust_hinf, filters.kalman and filters.none, and of the tuning search
// (tuning.hpp). Camera frame, metres, seconds.
//
// Model (motion_model, motion_model.hpp), dt = 1 / fps:
//   kConstantVelocity (default): the paper's constant-velocity model (eqs. 16-21), state
//     [p v] (6), acceleration noise of spectral density accel_psd (m^2/s^3);
//   kConstantAcceleration: state [p v a] (9), jerk noise of spectral density jerk_psd (m^2/s^5).
// Whatever the model, the output is the position/velocity part: TrackOutput x = [p v] (6) and P
// its 6 x 6 block of the state covariance.
//
// Measurement noise R (3 x 3, camera frame), for a measured point p at depth z = p.z:
//   depth model (noise = kDepth):
//     sigma_axial   = max(floor, scale * 1.425e-3 z^2)        (Khoshelham & Elberink 2012, along
//                                                            the viewing ray u = p / |p|)
//     sigma_lateral = max(floor, scale * z * lateral_px / fx) (lateral shift of the pattern and of
//                                                            the blob centroids, across the ray)
//     R = sigma_lateral^2 I + (sigma_axial^2 - sigma_lateral^2) u u^T
//   fixed (noise = kFixed): R = max(floor, scale * measurement_sigma)^2 I.
// The algorithm filters take R at construction, so R is evaluated at (re)initialisation and the
// filter is rebuilt with its current state (KF: x, P; RF: x, P, Pt) when the depth-model
// sigma_axial at a new measurement differs from the one in use by more than the factor
// noise_update_ratio (rebuilds are rare: the depth must change by sqrt of that factor; they
// allocate, steady-state ticks do not).
//
// Track life:
//   - no track: a measurement initialises x = [p, 0], P = diag(sp^2 I3, sv^2 I3)
//     (init_position_sigma, init_velocity_sigma; the constant-acceleration model adds a = 0 and
//     sa^2 I3, init_acceleration_sigma); that tick's output is this state.
//   - with a track, measurement y at tick k: the prior x_{k|k-1}, P_{k|k-1} gives the innovation
//     nu = y - H x and S = H P H^T + R; sqrt(nu^T S^-1 nu) > gate (gate > 0) resets the track to
//     y (counted in resets()): the robot was re-acquired elsewhere. Otherwise the filter updates.
//   - without a measurement the filter predicts only; after more than max_coast consecutive
//     ticks without one the track is dropped (valid = false) until the next measurement.
// Outputs at tick k ("current", the default): the estimate of the state AT tick k.
//   KF: the filtered x_{k|k}, P_{k|k} (the prediction x_{k|k-1} while coasting).
//   RF: the library filter is a one-step predictor (after y_k its state is x_{k+1|k}), so the
//       current estimate is F^-1 x_{k+1|k}, with covariance F^-1 P F^-T (F^-1 = F(-dt): for the
//       CV model [[I, -dt I], [0, I]], for the CA model [[I, -dt I, dt^2/2 I], [0, I, -dt I],
//       [0, 0, I]]: the prediction stepped back by one tick).
//   output_predicted = true gives the one-step prediction instead: RF its raw state x_{k+1|k},
//   P; KF F x_{k|k}, F P F^T + Q.
//   none: x = [y, 0], P = blockdiag(R, sv^2 I3), valid only on ticks with a measurement.
//
// Measurement share (TrackOutput::measurement_share, docs/algorithms.md §8): the filter also
// carries two parts of its estimation error. Both filters are linear in the measurements,
// xhat+ = A xhat + B y, so the part of the error that the measurement noise v drives follows
// A e - B v exactly (its covariance Pm: the camera's own, since other cameras' noise is
// independent); the rest comes from the robot's motion (process noise w, the initial velocity),
// which every camera's filter follows alike. Pe is the whole error's covariance under the
// nominal model, e+ = (F - B H) e + w - B v. Per step:
//   KF predict: Pm = F Pm F^T,            Pe = F Pe F^T + Q
//   KF update:  Pm = A Pm A^T + K R K^T,  Pe = A Pe A^T + K R K^T,   A = I - K H
//   RF step:    Pm = A Pm A^T + G R G^T,  Pe = A Pe A^T + G R G^T + Q,  A = the step's own
//               transition (RobustHinfFilter::transition: F1 - G H1, the fallback's F - G H)
//   no measurement: Pm = A Pm A^T, Pe = A Pe A^T + Q (KF: A = F; RF: its transition)
//   (re)start: Pe = P0, Pm = P0 with the velocity (and acceleration) blocks zero
// and measurement_share = tr Pm / tr Pe over the position block, at the output's time (the same
// steps back or forward as x and P), in [0, 1]. The model's R and Q are used as they are
// (measurement_scale included): the share is the model's own split of its error. For the RF,
// Pe leaves out the bias its robustness terms add (F1 - F acting on the state), so its share is
// that of its noise-driven error.
#pragma once

#include <rgbdflow/filters/kalman_filter.hpp>
#include <rgbdflow/filters/motion_model.hpp>
#include <rgbdflow/filters/robust_hinf_filter.hpp>

#include <Eigen/Core>

#include <cstdint>
#include <memory>

namespace rgbdflow::filters {

using Vector6d = Eigen::Matrix<double, 6, 1>;
using Matrix6d = Eigen::Matrix<double, 6, 6>;

enum class FilterKind { kRobustHinf, kKalman, kNone };
enum class NoiseModel { kDepth, kFixed };

struct TrackFilterConfig {
  FilterKind kind = FilterKind::kRobustHinf;
  double dt = 1.0 / 30.0;  // s
  MotionModelKind motion_model = MotionModelKind::kConstantVelocity;
  double accel_psd = 0.5;  // m^2/s^3, constant-velocity model
  double jerk_psd = 1.0;   // m^2/s^5, constant-acceleration model
  NoiseModel noise = NoiseModel::kDepth;
  double measurement_sigma = 0.01;       // m, fixed model
  double measurement_scale = 1.0;        // multiplies both models' sigmas (tuned)
  double axial_coefficient = 1.425e-3;   // 1/m: sigma_axial = c z^2
  double lateral_px = 0.5;               // px
  double focal_px = 580.0;               // px (the camera's IR fx)
  double sigma_floor = 0.002;            // m
  double noise_update_ratio = 1.5;       // rebuild threshold on sigma_axial; 0 = never
  double init_position_sigma = 0.05;     // m
  double init_velocity_sigma = 0.5;      // m/s
  double init_acceleration_sigma = 0.5;  // m/s^2, constant-acceleration model
  int max_coast = 60;                    // ticks
  double gate = 8.0;                     // Mahalanobis distance; 0 = off
  bool output_predicted = false;
  // The reported covariance is covariance_scale x the filter's own P (the state and the gains do
  // not change). The tuning procedure chooses it so that the NEES is consistent (tuning.hpp).
  double covariance_scale = 1.0;
  RobustHinfTuning rf;  // theta, alpha, n, m1, ... (robust filter only)
};

struct TrackOutput {
  bool valid = false;
  bool measured = false;
  bool initialised = false;       // this tick (re)started the track
  Vector6d x = Vector6d::Zero();  // [p v], whatever the model
  Matrix6d P = Matrix6d::Identity();
  double measurement_share = 1.0;  // of P's position block, from the measurement noise (above)
};

class TrackFilter {
 public:
  // Throws std::invalid_argument for an invalid configuration (also what the filters reject).
  explicit TrackFilter(const TrackFilterConfig& config);
  ~TrackFilter();

  // One tick; measurement null = none this tick.
  const TrackOutput& step(const Eigen::Vector3d* measurement);

  // The measurement covariance the model gives for a point (see the header comment).
  Eigen::Matrix3d measurement_noise(const Eigen::Vector3d& p) const;

  const TrackOutput& output() const { return out_; }
  int state_size() const { return n_; }  // of the motion model: 6 or 9
  std::uint64_t ticks() const { return ticks_; }
  std::uint64_t gate_resets() const { return gate_resets_; }
  std::uint64_t coast_drops() const { return coast_drops_; }
  std::uint64_t rebuilds() const { return rebuilds_; }
  // Robust filter only: steps whose conditions failed, over all (re)built filters; the first
  // failed tick is 1-based over this track filter's ticks (0 = never).
  std::uint64_t rf_failed_steps() const { return rf_failed_steps_; }
  std::uint64_t rf_first_failed_tick() const { return rf_first_failed_tick_; }
  std::uint32_t rf_first_failed() const { return rf_first_failed_; }
  std::uint32_t rf_failed_any() const { return rf_failed_any_; }
  const TrackFilterConfig& config() const { return c_; }

 private:
  void start(const Eigen::Vector3d& p);
  void build(const Eigen::VectorXd& x, const Eigen::MatrixXd& P, const Eigen::MatrixXd* pt, const Eigen::Vector3d& p);
  void prior();  // xs_, Ps_ = the filter's state and covariance
  void note_rf_status();
  void emit_current();
  // out = M X M^T (W_ as workspace; out may be X).
  void conjugate(const Eigen::MatrixXd& M, const Eigen::MatrixXd& X, Eigen::MatrixXd& out);
  // Pm_, Pe_ through one step x+ = A x + B y (B null: no measurement); Q added to Pe_ when asked.
  void propagate_error_parts(const Eigen::MatrixXd& A, const Eigen::MatrixXd* B, bool add_q);
  // tr(Pm) / tr(Pe) over the position block, in [0, 1].
  static double position_share(const Eigen::MatrixXd& Pm, const Eigen::MatrixXd& Pe);

  TrackFilterConfig c_;
  MotionModel model_;
  int n_ = 6;
  Eigen::MatrixXd F_, Finv_, Q_;
  // Workspace of the state size, allocated at construction: the full state, its covariance and
  // a product.
  Eigen::VectorXd xs_, xt_;
  Eigen::MatrixXd Ps_, Pt_;
  // The error's measurement-driven part and the whole under the nominal model (see the header
  // comment), and their workspace.
  Eigen::MatrixXd Pm_, Pe_, A_, W_, BR_, H_;
  std::unique_ptr<KalmanFilter> kf_;
  std::unique_ptr<RobustHinfFilter> rf_;
  bool tracking_ = false;
  int coast_ = 0;
  double sigma_in_use_ = 0;
  Eigen::Matrix3d R_ = Eigen::Matrix3d::Identity();
  Eigen::VectorXd y_;
  TrackOutput out_;
  std::uint64_t ticks_ = 0, gate_resets_ = 0, coast_drops_ = 0, rebuilds_ = 0;
  std::uint64_t rf_failed_steps_ = 0, rf_first_failed_tick_ = 0;
  std::uint32_t rf_first_failed_ = 0, rf_failed_any_ = 0;
};

}  // namespace rgbdflow::filters

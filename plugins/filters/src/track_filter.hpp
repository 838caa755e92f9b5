// track_filter.hpp: one camera's track of the robot position, the framework-free core of the
// stages filters.robust_hinf, filters.kalman and filters.none, and of the tuning search
// (tuning.hpp). Camera frame, metres, seconds.
//
// Model (motion_model, motion_model.hpp), dt = 1 / fps:
//   kConstantVelocity (default): the paper's constant-velocity model (eqs. 16-21), state
//     [p v] (6), acceleration noise of spectral density accel_psd (m^2/s^3);
//   kConstantAcceleration: state [p v a] (9), jerk noise of spectral density jerk_psd (m^2/s^5);
//   kImm: an interacting multiple model of two constant-velocity modes (below).
// Whatever the model, the output is the position/velocity part: TrackOutput x = [p v] (6) and P
// its 6 x 6 block of the state covariance, times covariance_scale (the reported covariance; the
// state and the gains do not depend on it).
//
// Interacting multiple model (kImm; Blom & Bar-Shalom, IEEE TAC 33(8) 1988; Bar-Shalom, Li &
// Kirubarajan, Estimation with Applications to Tracking and Navigation, 2001, sec. 11.6): the
// chosen filter (KF or RF) runs twice side by side, mode 0 ("quiet") with accel_psd and mode 1
// ("manoeuvre") with manoeuvre_psd, and the robot switches between them per tick with
// probability s = switch_probability (the Markov chain Pi = [[1 - s, s], [s, 1 - s]]). Per tick,
// on the filters' states x_i, P_i (the KF's filtered state, the RF's one-step prediction) and
// the modes' probabilities mu_i:
//   mixing:      c_j = sum_i Pi_ij mu_i,  w_ij = Pi_ij mu_i / c_j,
//                x0_j = sum_i w_ij x_i,   P0_j = sum_i w_ij (P_i + d_ij d_ij^T), d_ij = x_i - x0_j,
//                and each mode's filter restarts its step from (x0_j, P0_j); the error parts
//                alike (below): Pe0_j with the spread d d^T, Pm0_j = sum_i w_ij Pm_i without it
//                (the modes' disagreement is about the motion, not the measurement noise);
//   likelihood:  with a measurement y, nu_j = y - H x_j- and S_j = H Pe_j- H^T + R (x_j-, Pe_j- the
//                mode's prior and its error covariance under its own model: for the RF the
//                nominal one, not its H-infinity bound P), L_j = N(nu_j; 0, S_j);
//   probability: mu_j = c_j L_j / sum_k c_k L_k (mu_j = c_j without a measurement);
//   output:      x = sum_j mu_j x_j, D = sum_j mu_j (x_j - x)(x_j - x)^T,
//                P = covariance_scale sum_j mu_j P_j + D (D, TrackOutput::P_spread, is an error
//                in metres, not a filter's bound, so it is not scaled),
//                share over Pm = sum_j mu_j Pm_j and Pe = sum_j mu_j Pe_j + D.
// A (re)start sets both modes to the start state and mu = (1/2, 1/2), the chain's stationary law.
//
// Measurement noise R (3 x 3, camera frame), for a measured point p at depth z = p.z:
//   depth model (noise = kDepth):
//     sigma_axial   = max(floor, scale * 1.425e-3 z^2 * |u . up|^-k)
//                                                           (Khoshelham & Elberink 2012, along
//                                                            the viewing ray u = p / |p|; the
//                                                            last factor, k = incidence_exponent,
//                                                            for the markers, discs lying flat
//                                                            on the robot, seen at an incidence
//                                                            angle i from their normal, the
//                                                            vertical `up` in the camera frame:
//                                                            cos i = |u . up|, floored at 0.1;
//                                                            k = 0 or up = 0: no factor),
//                     times the step's axial_factor: hole_noise_factor of the markers' share of
//                     pixels without depth (track stages), 1 without holes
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
//   none: x = [y, 0], P = covariance_scale blockdiag(R, sv^2 I3), valid only on ticks with a
//   measurement.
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

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <vector>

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
  double manoeuvre_psd = 10.0;       // m^2/s^3, IMM: the manoeuvre mode's accel_psd
  double switch_probability = 0.05;  // IMM: per tick, from either mode to the other, in (0, 1)
  NoiseModel noise = NoiseModel::kDepth;
  double measurement_sigma = 0.01;       // m, fixed model
  double measurement_scale = 1.0;        // multiplies both models' sigmas (tuned)
  double axial_coefficient = 1.425e-3;   // 1/m: sigma_axial = c z^2
  double lateral_px = 0.5;               // px
  double focal_px = 580.0;               // px (the camera's IR fx)
  double sigma_floor = 0.002;            // m
  // The world's vertical in the camera frame (the markers' normal; zero = unknown) and the
  // exponent of the axial sigma's incidence factor (0 = none; chosen by the tuning procedure).
  Eigen::Vector3d up = Eigen::Vector3d::Zero();
  double incidence_exponent = 0.0;
  double noise_update_ratio = 1.5;       // rebuild threshold on sigma_axial; 0 = never
  double init_position_sigma = 0.05;     // m
  double init_velocity_sigma = 0.5;      // m/s
  double init_acceleration_sigma = 0.5;  // m/s^2, constant-acceleration model
  int max_coast = 60;                    // ticks
  double gate = 8.0;                     // Mahalanobis distance; 0 = off
  bool output_predicted = false;
  // The reported covariance is covariance_scale x the filter's own P (the state and the gains do
  // not change; the IMM adds its spread D unscaled). The tuning procedure chooses it so that the
  // NEES is consistent (tuning.hpp).
  double covariance_scale = 1.0;
  RobustHinfTuning rf;  // theta, alpha, n, m1, ... (robust filter only)
};

struct TrackOutput {
  bool valid = false;
  bool measured = false;
  bool initialised = false;       // this tick (re)started the track
  Vector6d x = Vector6d::Zero();  // [p v], whatever the model
  Matrix6d P = Matrix6d::Identity();  // the reported covariance (covariance_scale applied)
  double measurement_share = 1.0;  // of P's position block, from the measurement noise (above)
  // IMM: D, the part of P from the modes' spread (zero for one model), and mode 1's probability.
  Matrix6d P_spread = Matrix6d::Zero();
  double manoeuvre_probability = 0.0;
};

// The axial sigma's factor for a measurement whose markers had a share h of their pixels without
// depth: their depths are medians over (1 - h) of the pixels, so the variance grows as 1 / (1 - h)
// and the sigma as (1 - h)^-1/2; h is capped at 0.75 (a factor of 2), which min_depth_pixels
// bounds in practice.
inline double hole_noise_factor(double h) { return 1.0 / std::sqrt(1.0 - std::clamp(h, 0.0, 0.75)); }

class TrackFilter {
 public:
  // Throws std::invalid_argument for an invalid configuration (also what the filters reject).
  explicit TrackFilter(const TrackFilterConfig& config);
  ~TrackFilter();

  // One tick; measurement null = none this tick. axial_factor multiplies the depth model's axial
  // sigma of this measurement (the markers' depth holes: hole_noise_factor), 1 = none.
  const TrackOutput& step(const Eigen::Vector3d* measurement, double axial_factor = 1.0);

  // The measurement covariance the model gives for a point (see the header comment).
  Eigen::Matrix3d measurement_noise(const Eigen::Vector3d& p) const;
  // The depth model's axial sigma at p before the floor: scale * c z^2 * the incidence factor.
  double axial_sigma(const Eigen::Vector3d& p) const;  // times the step's axial_factor
  // Replaces the configuration's `up` (the tuning procedure chains several cameras' sequences
  // through one filter and sets each sample's camera's vertical; the stages set it once).
  void set_up(const Eigen::Vector3d& up) { c_.up = up; }

  const TrackOutput& output() const { return out_; }
  int state_size() const { return n_; }  // of the motion model (of each IMM mode): 6 or 9
  int modes() const { return static_cast<int>(modes_.size()); }  // 2 for the IMM, else 1
  std::uint64_t ticks() const { return ticks_; }
  std::uint64_t gate_resets() const { return gate_resets_; }
  std::uint64_t coast_drops() const { return coast_drops_; }
  std::uint64_t rebuilds() const { return rebuilds_; }
  // Robust filter only: steps whose conditions failed, over all (re)built filters (an IMM tick
  // counts once, whichever of its modes failed); the first failed tick is 1-based over this track
  // filter's ticks (0 = never).
  std::uint64_t rf_failed_steps() const { return rf_failed_steps_; }
  std::uint64_t rf_first_failed_tick() const { return rf_first_failed_tick_; }
  std::uint32_t rf_first_failed() const { return rf_first_failed_; }
  std::uint32_t rf_failed_any() const { return rf_failed_any_; }
  // Ticks at which a robust mode ran with theta lowered inside its existence bound
  // (theta_fraction), and the least theta it used then (0: never lowered).
  std::uint64_t rf_theta_lowered_steps() const { return rf_theta_lowered_steps_; }
  double rf_theta_min() const { return rf_theta_min_; }
  const TrackFilterConfig& config() const { return c_; }

 private:
  // One motion model's filter and its error parts (one for CV and CA, two for the IMM).
  struct Mode {
    MotionModel model;  // F, Finv, H, Q; R per build()
    std::unique_ptr<KalmanFilter> kf;
    std::unique_ptr<RobustHinfFilter> rf;
    Eigen::MatrixXd Pm, Pe;         // the error's measurement-driven part and the whole (header comment)
    Eigen::VectorXd x;              // at the output's time (emit_current), and the mixed start (mix)
    Eigen::MatrixXd P, Pmo, Peo;    // likewise
    double log_likelihood = 0.0;    // of this tick's measurement (IMM)
  };

  void start(const Eigen::Vector3d& p);
  void build(Mode& m, const Eigen::VectorXd& x, const Eigen::MatrixXd& P, const Eigen::MatrixXd* pt,
             const Eigen::Vector3d& p);
  void build_all(const Eigen::Vector3d& p, bool keep_pt);  // every mode from its own state
  const Eigen::VectorXd& state(const Mode& m) const { return m.kf ? m.kf->state() : m.rf->state(); }
  const Eigen::MatrixXd& covariance(const Mode& m) const { return m.kf ? m.kf->covariance() : m.rf->covariance(); }
  void prior();  // xs_, Ps_ = the filters' state and covariance (IMM: combined with c_)
  void mix();    // IMM mixing (header comment)
  // The moments of a two-mode mixture, shared by the prior, the mixing and the output:
  // mean = w0 x0 + w1 x1, spread = sum_j w_j (x_j - mean)(x_j - mean)^T (d_ as workspace).
  void mixture(const Eigen::Vector2d& w, const Eigen::VectorXd& x0, const Eigen::VectorXd& x1,
               Eigen::VectorXd& mean, Eigen::MatrixXd& spread);
  void note_rf_status(std::uint32_t failed);
  void emit_mode(Mode& m);  // m.x, P, Pmo, Peo at the output's time
  void emit_current();
  // out = M X M^T (W_ as workspace; out may be X).
  void conjugate(const Eigen::MatrixXd& M, const Eigen::MatrixXd& X, Eigen::MatrixXd& out);
  // m.Pm, m.Pe through one step x+ = A x + B y (B null: no measurement); Q added to Pe when asked.
  void propagate_error_parts(Mode& m, const Eigen::MatrixXd& A, const Eigen::MatrixXd* B, bool add_q);
  // tr(Pm) / tr(Pe) over the position block, in [0, 1].
  static double position_share(const Eigen::MatrixXd& Pm, const Eigen::MatrixXd& Pe);

  TrackFilterConfig c_;
  int n_ = 6;
  std::vector<Mode> modes_;
  bool imm_ = false;
  Eigen::Matrix2d Pi_ = Eigen::Matrix2d::Identity();  // IMM: the mode transition probabilities
  Eigen::Vector2d mu_ = Eigen::Vector2d(1.0, 0.0), c_mix_ = Eigen::Vector2d(1.0, 0.0);
  // Workspace of the state size, allocated at construction: the full state, its covariance, a
  // product and the IMM's mixing and spread.
  Eigen::VectorXd xs_, xt_, d_;
  Eigen::MatrixXd Ps_, Pt_, A_, W_, BR_, H_, D_, Pm_sum_, Pe_sum_;
  bool tracking_ = false;
  int coast_ = 0;
  double sigma_in_use_ = 0;
  double axial_factor_ = 1.0;  // the current measurement's (step)
  Eigen::Matrix3d R_ = Eigen::Matrix3d::Identity();
  Eigen::VectorXd y_;
  TrackOutput out_;
  std::uint64_t ticks_ = 0, gate_resets_ = 0, coast_drops_ = 0, rebuilds_ = 0;
  std::uint64_t rf_failed_steps_ = 0, rf_first_failed_tick_ = 0;
  std::uint32_t rf_first_failed_ = 0, rf_failed_any_ = 0;
  std::uint64_t rf_theta_lowered_steps_ = 0;
  double rf_theta_min_ = 0.0;
};

}  // namespace rgbdflow::filters

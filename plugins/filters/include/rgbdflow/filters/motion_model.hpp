// rgbdflow/filters/motion_model.hpp: the motion models of the tracking filters, the paper's
// constant-velocity model (eqs. 16-21) and a constant-acceleration model for manoeuvres, and a
// default robust-filter parameterisation for either.
//
// Measurement t = [x y z] (m), time step dt (s), H = [I3 0] (eq. 19), R = sigma^2 I3 (sigma the
// position measurement noise, m). Both models are integrated white-noise models: the highest
// derivative of the position in the state is driven by continuous white noise of spectral density
// q per axis, and Q is its exact integral over one step (van Loan),
//   Q = int_0^dt Phi(s) G q G^T Phi(s)^T ds,   Phi(s) = exp(A s) (A the continuous system).
//
// Constant velocity (MotionModelKind::kConstantVelocity), state s = [x y z vx vy vz] (m, m/s):
//   F = [[I3, dt I3], [0, I3]]                                                (eq. 20)
// The acceleration is the unknown input (eq. 18, B u), white noise of density q = accel_psd
// (m^2/s^3):
//   Q = q [[dt^3/3 I3, dt^2/2 I3], [dt^2/2 I3, dt I3]]
// (positive definite for q, dt > 0, unlike the rank-3 discrete form q B B^T). A robot whose
// acceleration changes by about a_rms over a time tau has q ~ a_rms^2 tau.
//
// Constant acceleration (MotionModelKind::kConstantAcceleration), state
// s = [x y z vx vy vz ax ay az] (m, m/s, m/s^2), the jerk white noise of density q = jerk_psd
// (m^2/s^5):
//   F = [[I3, dt I3, dt^2/2 I3], [0, I3, dt I3], [0, 0, I3]]
//   Q = q [[dt^5/20 I3, dt^4/8 I3, dt^3/6 I3],
//          [dt^4/8  I3, dt^3/3 I3, dt^2/2 I3],
//          [dt^3/6  I3, dt^2/2 I3, dt     I3]]
// A robot whose acceleration changes by about a_rms within tau has q ~ a_rms^2 / tau. Unlike the
// constant-velocity model it follows a constant acceleration without lag (a turn at constant
// speed is, over a few ticks, a constant centripetal acceleration).
//
// Both transitions are invertible with F(dt)^-1 = F(-dt) (Finv).
#pragma once

#include <rgbdflow/filters/kalman_filter.hpp>
#include <rgbdflow/filters/robust_hinf_filter.hpp>

#include <Eigen/Core>

namespace rgbdflow::filters {

// kImm is not a model of its own: TrackFilter's interacting multiple model of two constant-velocity
// modes (a quiet one and a manoeuvre one, track_filter.hpp); make_motion_model rejects it.
enum class MotionModelKind { kConstantVelocity, kConstantAcceleration, kImm };

// The state size of a model: 6 (constant velocity, and each mode of kImm) or 9 (constant
// acceleration).
int motion_state_size(MotionModelKind kind);

struct MotionModel {
  MotionModelKind kind = MotionModelKind::kConstantVelocity;
  Eigen::MatrixXd F;     // n x n (n = motion_state_size(kind))
  Eigen::MatrixXd Finv;  // n x n, F^-1 = F(-dt)
  Eigen::MatrixXd H;     // 3 x n
  Eigen::MatrixXd Q;     // n x n
  Eigen::MatrixXd R;     // 3 x 3
  int state_size() const { return static_cast<int>(F.rows()); }
};
using ConstantVelocityModel = MotionModel;  // the name of the first (and default) model

// Throws std::invalid_argument unless dt > 0, accel_psd >= 0, measurement_sigma > 0.
MotionModel make_constant_velocity_model(double dt, double accel_psd, double measurement_sigma);

// Throws std::invalid_argument unless dt > 0, jerk_psd >= 0, measurement_sigma > 0.
MotionModel make_constant_acceleration_model(double dt, double jerk_psd, double measurement_sigma);

// The model of a kind: psd is accel_psd (constant velocity) or jerk_psd (constant acceleration).
// Throws std::invalid_argument for kImm (its modes are constant-velocity models).
MotionModel make_motion_model(MotionModelKind kind, double dt, double psd, double measurement_sigma);

// Robust filter tuning for a model of n states: M1 = m1 In, M2 = m2 H, N = n In, L = l H,
// S1 = s1 In, S2 = s2 In. L selects the position, the quantity tracked: with
// L = I the bound I/theta^2 > P (eq. 37) would also cap the velocity covariance, which the
// H-infinity term T = (P^-1 - theta^2 L^T L)^-1 inflates quickly when markers are occluded. The uncertainty dF = M1
// Gamma N is bounded by m1 n in every direction; alpha scales its contribution a M1 M1^T to the process noise R11 and
// limits Pt through eq. 38. The defaults give dF <= 5e-4 per step, an added process noise a m1^2 = 1e-5 m^2 (3 mm per
// step), the Pt bound 0.5 a / n^2 = 20 m^2 (the state, |x| up to about 4.5 m, in a room of 4 x 4 x 3 m seen from its
// walls), and the position bound I/theta^2 = 4 m^2 > P from S1 = I (1 m initial error) on. Where the position
// covariance outgrows I/theta^2 (a long occlusion), theta_fraction lowers theta for that step (robust_hinf_filter.hpp).
struct RobustHinfTuning {
  double m1 = 0.01;
  double m2 = 0.0;
  double n = 0.05;
  double l = 1.0;
  double theta = RobustHinfParams{}.theta;  // the filter's own defaults, not a second copy
  // theta per step inside the existence bound (robust_hinf_filter.hpp): a track's P grows while
  // it coasts, and a fixed theta then leaves eq. 37 and falls back to the Kalman step.
  double theta_fraction = 0.5;
  double alpha = RobustHinfParams{}.alpha;
  double eps = RobustHinfParams{}.eps;
  double s1 = 1.0;
  double s2 = 10.0;
  double pt_bound_fraction = RobustHinfParams{}.pt_bound_fraction;
};

// Parameters for RobustHinfFilter from a model, a tuning and an initial state (empty = zero).
RobustHinfParams make_robust_hinf_params(const MotionModel& model, const RobustHinfTuning& tuning = {},
                                         const Eigen::VectorXd& x0 = {});

// Parameters for KalmanFilter from a model, P0 = p0 In and an initial state (empty = zero).
KalmanParams make_kalman_params(const MotionModel& model, double p0 = 1.0, const Eigen::VectorXd& x0 = {});

}  // namespace rgbdflow::filters

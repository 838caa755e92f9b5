// rgbdflow/filters/robust_hinf_filter.hpp: robust mixed Kalman/H-infinity filter (paper sec. V.B,
// after Hung & Yang, Automatica 39(7) 2003, and Simon, Optimal State Estimation, ch. 12), in the
// consistent form of docs/algorithms.md §4.
//
// System: x_{k+1} = (F + dF) x_k + w_k, y_k = (H + dH) x_k + v_k, [dF; dH] = [M1; M2] Gamma N,
// Gamma^T Gamma <= I, cov(w) = Q, cov(v) = R. Sizes: x n, y m, M1 n x p, M2 m x p, N q x n,
// L l x n (L selects the estimated combination L x; L = I estimates the whole state).
//
// One step k (all quantities at k; "Pt" is the paper's P~):
//   R11 = Q + a M1 M1^T,  R12 = a M1 M2^T,  R22 = R + a M2 M2^T              (eq. 28)
//   Ra  = (Pt^-1 - N^T N / a)^-1,  R1 = Ra F^T,  R2 = R1^-1 Ra R1^-T           (eqs. 32-33)
//   F1  = F + R11 R1^-1,  H1 = H + R12^T R1^-1                                 (eqs. 34-35)
//   T   = (P^-1 - theta^2 L^T L)^-1                                            (eq. 36)
//   Rt  = H1 T H1^T + R12^T R2 R12 + R22                                       (eq. 40)
//   A   = F1 T H1^T + R11 R2 R12 + R12,  G = A Rt^-1          (eq. 39 with the + R12 term)
//   Fh  = F1 - G H1,  xhat+ = Fh xhat + G y                                    (eqs. 25, 41)
//   P+  = F1 T F1^T + R11 + R11 R2 R11^T - A Rt^-1 A^T + eps I    (eq. 30 with Rt^-1)
//   Pt+ = F Pt F^T + F Pt N^T (a I - N Pt N^T)^-1 N Pt F^T + R11 + eps I       (eq. 31)
// with P_0 = S1, Pt_0 = S2. R2 is evaluated as F^-T Ra^-1 F^-1, which equals R1^-1 Ra R1^-T
// exactly (R1^-1 = F^-T Ra^-1) and avoids the product Ra^-1 Ra. P+ and Pt+ are symmetrised.
// The filter is a one-step predictor: after step(y_k) the state is the estimate of x_{k+1}.
//
// Validity, checked at EVERY step by Cholesky (LLT) on the P and Pt the step starts from:
//   kPPositive   P > 0                       kThetaBound  I/theta^2 - L P L^T > 0  (eq. 37)
//   kPtPositive  Pt > 0                      kAlphaBound  a I - N Pt N^T > 0       (eq. 38)
//   kInnovation  Rt > 0                      kFinite      xhat+, G, P+, Pt+ all finite
//   kMeasurement the measurement y is finite
// (P^-1 - theta^2 L^T L > 0 and Pt^-1 - N^T N / a > 0 follow from the pairs above by Schur
// complements; a numerical failure of their Cholesky is reported as kThetaBound / kAlphaBound.)
//
// theta per step (theta_fraction f in (0, 1)): the step uses
//   theta_k = min(theta, f theta_max(P_k)),  theta_max(P) = 1 / sqrt(lambda_max(L P L^T)),
// the largest theta for which eq. 37 holds. Then I/theta_k^2 - L P L^T >= (1/f^2 - 1) lambda_max I,
// so eq. 37 holds with margin at every step, and the H-infinity term inflates P by at most
// 1/(1 - f^2) along L: T = (P^-1 - theta_k^2 L^T L)^-1 <= P / (1 - f^2) in the direction of
// lambda_max. Where theta is already inside (a converged track, small P) theta_k = theta: the
// step is the one of a fixed theta. Where P has grown (coasting, a reset) theta_k shrinks
// towards 0, the robust Kalman filter's limit, instead of the step falling back. f = 0: theta
// is fixed (the paper's), and eq. 37 may fail (then the fallback below runs).
//
// Fallback when any condition fails at step k (reported in status(), counted in report()):
//   - a non-finite or non-positive P is reset to S1 first;
//   - the step's output is the Kalman one-step predictor on the nominal model with the robust
//     filter's inflated noises R11, R22 (Joseph form):
//       S = H P H^T + R22, K = P H^T S^-1, Pf = (I - K H) P (I - K H)^T + K R22 K^T,
//       G = F K, xhat+ = F xhat + G (y - H xhat), P+ = F Pf F^T + R11 + eps I
//     (without a measurement, or with a non-finite one: G = 0, xhat+ = F xhat,
//      P+ = F P F^T + R11 + eps I);
//   - when a Pt condition failed (kPtPositive, kAlphaBound, or Pt not finite) Pt+ is reset to
//     S2 clamped to the Pt bound below (bound fraction 0.5 when the bound is switched off);
//     otherwise Pt+ follows eq. 31 as usual (it does not depend on P or y).
// The fallback needs only R22 > 0, checked at construction, so it is always finite for finite
// inputs: the filter never emits NaN.
//
// Pt divergence and the remedy (docs/algorithms.md §4, last paragraph). Eq. 31 is open loop (no
// measurement enters it): with the constant-velocity F, whose eigenvalues are all 1, Pt grows
// without bound and a I - N Pt N^T > 0 fails after a few hundred steps. Pt is the bound on the
// second moment of the state itself, E[x x^T] <= Pt (Hung & Yang), and a tracked robot lives in
// a bounded room with bounded speed, so the remedy is a bound on Pt: after every update (and on
// S2 at reset) the eigenvalues of Pt are clamped to
//     pt_max = pt_bound_fraction * a / sigma_max(N)^2,
// which guarantees N Pt N^T <= pt_bound_fraction * a I < a I, so eq. 38 holds with margin, Pt
// stays positive definite (its eigenvalues are >= those of R11 + eps I) and has a steady state.
// Clamping only lowers Pt; a smaller Pt makes the robust correction terms R11 R1^-1 larger, i.e.
// more conservative, never less. pt_bound_fraction in (0, 1); 0 switches the remedy off (pure
// recursion, as in the reference tests); with N = 0 there is nothing to bound (eq. 38 holds).
// Choose N so that pt_max is at least the squared size of the workspace (e.g. N = 0.05 I,
// a = 0.1, fraction 0.5 gives pt_max = 20 m^2, |x| up to about 4.5 m).
//
// Without a measurement (markers occluded) predict_only() runs the step in the limit R -> inf
// (no information from y): G = 0, xhat+ = F1 xhat, P+ = F1 T F1^T + R11 + R11 R2 R11^T + eps I
// (the covariance is inflated by R11 and the robustness terms), Pt+ as eq. 31.
//
// Buffers are allocated at construction; step() and predict_only() do not allocate.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Eigenvalues>

#include <cstdint>
#include <string>

namespace rgbdflow::filters {

struct RobustHinfParams {
  Eigen::MatrixXd F, H, Q, R;      // nominal model, noise covariances (Q n x n, R m x m, R > 0)
  Eigen::MatrixXd M1, M2, N;       // uncertainty structure (n x p, m x p, q x n); M2 empty = zero
  Eigen::MatrixXd L;               // l x n; empty = identity (whole state)
  double theta = 0.5;              // H-infinity bound, > 0 (the tracking default; RobustHinfTuning takes it)
  double theta_fraction = 0.0;     // theta_k = min(theta, f theta_max(P_k)), in [0, 1); 0 = theta fixed (the
                                   // paper's recursion; tracking uses RobustHinfTuning's 0.5)
  double alpha = 0.1;              // the paper's alpha_k (constant), > 0
  double eps = 1e-8;               // >= 0
  Eigen::MatrixXd S1, S2;          // initial P and Pt (n x n, symmetric)
  Eigen::VectorXd x0;              // initial estimate (n); empty = zero
  double pt_bound_fraction = 0.5;  // Pt remedy, in [0, 1); 0 = off
};

// Bits of RobustHinfStatus::failed.
enum RobustHinfCondition : std::uint32_t {
  kPPositive = 1u << 0,
  kThetaBound = 1u << 1,
  kPtPositive = 1u << 2,
  kAlphaBound = 1u << 3,
  kInnovation = 1u << 4,
  kFinite = 1u << 5,
  kMeasurement = 1u << 6,
};

// "P > 0, a I - N Pt N^T > 0" style text for a bit mask; "ok" for 0.
std::string describe_conditions(std::uint32_t failed);

// What happened at one step.
struct RobustHinfStatus {
  std::uint64_t step = 0;    // 1-based index of the step described; 0 before the first
  std::uint32_t failed = 0;  // RobustHinfCondition bits that failed at this step
  bool fallback = false;     // the output of this step came from the fallback
  bool pt_bounded = false;   // the Pt bound clamped Pt+ at this step
  bool measurement = false;  // a (finite) measurement was used
  double theta = 0.0;        // the theta the step used (theta_k)
  bool theta_lowered = false;  // theta_k < theta: theta_fraction kept eq. 37 inside its bound
  bool ok() const { return failed == 0; }
};

// Totals since construction or reset().
struct RobustHinfReport {
  std::uint64_t steps = 0;
  std::uint64_t failed_steps = 0;
  std::uint64_t first_failed_step = 0;  // 0 = never
  std::uint32_t first_failed = 0;       // condition bits of the first failed step
  std::uint64_t last_failed_step = 0;
  std::uint32_t failed_any = 0;  // union of all failed bits
  std::uint64_t pt_bounded_steps = 0;
  std::uint64_t theta_lowered_steps = 0;  // steps whose theta_k was below theta
  double theta_min = 0.0;                 // the smallest theta_k used (0 before the first step)
};

class RobustHinfFilter {
 public:
  // Throws std::invalid_argument on inconsistent sizes, theta/alpha <= 0, eps < 0, a bound
  // fraction or theta_fraction outside [0, 1), a singular F or R22 not positive definite.
  explicit RobustHinfFilter(RobustHinfParams params);

  // One step with measurement y (size m): the state becomes the estimate of x_{k+1}.
  const RobustHinfStatus& step(const Eigen::VectorXd& y);
  // One step without measurement (see the header comment).
  const RobustHinfStatus& predict_only();
  // Back to x0, S1, S2 and an empty report.
  void reset();
  // Replaces the estimate and P (an interacting multiple model's mixing); Pt and the report are
  // kept. Sizes must match (checked); P is taken as it is (the next step checks P > 0).
  void set_state(const Eigen::VectorXd& x, const Eigen::MatrixXd& P);

  const Eigen::VectorXd& state() const { return x_; }
  const Eigen::MatrixXd& gain() const { return G_; }  // G of the last step (n x m)
  // The last step's transition A: xhat+ = A xhat + G y (Fh; F1 without a measurement; the
  // fallback's F (I - K H), or F) (n x n).
  const Eigen::MatrixXd& transition() const { return transition_; }
  const Eigen::MatrixXd& covariance() const { return P_; }  // P for the next step
  const Eigen::MatrixXd& pt() const { return Pt_; }         // Pt for the next step
  const RobustHinfStatus& status() const { return status_; }
  const RobustHinfReport& report() const { return report_; }
  const RobustHinfParams& params() const { return p_; }
  double pt_max() const { return pt_max_; }  // +inf when unbounded
  int state_size() const { return n_; }
  int measurement_size() const { return m_; }

 private:
  const RobustHinfStatus& run(const Eigen::VectorXd* y);
  std::uint32_t robust_step(const Eigen::VectorXd* y);
  void fallback_step(const Eigen::VectorXd* y, std::uint32_t failed);
  void propagate_pt(bool pt_valid);
  void clamp_pt(Eigen::MatrixXd& pt, bool& clamped);
  void finish(std::uint32_t failed, bool fallback, bool measured);

  RobustHinfParams p_;
  int n_ = 0, m_ = 0, q_ = 0, l_ = 0;
  double pt_max_ = 0, pt_reset_max_ = 0;

  // Constant after construction.
  Eigen::MatrixXd Finv_, FinvT_, R11_, R12_, R12T_, R22_, NtN_over_a_, LtL_, I_n_;

  // State.
  Eigen::VectorXd x_;
  Eigen::MatrixXd P_, Pt_, G_;
  RobustHinfStatus status_;
  RobustHinfReport report_;
  bool pt_clamped_ = false;

  // Workspace.
  Eigen::MatrixXd Ptinv_, Rainv_, Ra_, R1inv_, R2_, F1_, H1_, Pinv_, T_, Rt_, A_, Gt_, Fh_, transition_;
  Eigen::MatrixXd V_, P_next_, Pt_next_, nn1_, nn2_, qn1_, qn2_, qn3_, qq_, ln_, ll_, ll2_, mn_, mm_, nm_;
  Eigen::VectorXd x_next_, innov_, lambda_;
  Eigen::LLT<Eigen::MatrixXd> llt_pt_, llt_q_, llt_ra_, llt_p_, llt_l_, llt_t_, llt_rt_, llt_b_;
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig_l_;  // lambda_max(L P L^T), sized at construction
};

}  // namespace rgbdflow::filters

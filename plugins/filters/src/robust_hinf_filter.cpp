// Robust mixed Kalman/H-infinity filter; equations and fallback in robust_hinf_filter.hpp.
#include <rgbdflow/filters/robust_hinf_filter.hpp>

#include <Eigen/Eigenvalues>
#include <Eigen/Jacobi>
#include <Eigen/LU>

#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <utility>

namespace rgbdflow::filters {
namespace {

[[noreturn]] void bad(const std::string& what) { throw std::invalid_argument("RobustHinfFilter: " + what); }

std::string dims(const Eigen::MatrixXd& m) { return std::to_string(m.rows()) + "x" + std::to_string(m.cols()); }

void expect(const Eigen::MatrixXd& m, Eigen::Index rows, Eigen::Index cols, const char* name) {
  if (m.rows() != rows || m.cols() != cols) {
    bad(std::string(name) + " must be " + std::to_string(rows) + "x" + std::to_string(cols) + ", got " + dims(m));
  }
}

// A = (A + A^T) / 2 through a scratch matrix of the same size (no aliasing, no allocation).
void symmetrise(Eigen::MatrixXd& a, Eigen::MatrixXd& scratch) {
  scratch = a.transpose();
  a += scratch;
  a *= 0.5;
}

}  // namespace

std::string describe_conditions(std::uint32_t failed) {
  if (failed == 0) return "ok";
  static constexpr std::pair<std::uint32_t, const char*> kNames[] = {
      {kPPositive, "P > 0"},
      {kThetaBound, "I/theta^2 - L P L^T > 0"},
      {kPtPositive, "Pt > 0"},
      {kAlphaBound, "a I - N Pt N^T > 0"},
      {kInnovation, "Rt > 0"},
      {kFinite, "finite output"},
      {kMeasurement, "finite measurement"},
  };
  std::string out;
  for (const auto& [bit, name] : kNames) {
    if (failed & bit) {
      if (!out.empty()) out += ", ";
      out += name;
    }
  }
  return out;
}

RobustHinfFilter::RobustHinfFilter(RobustHinfParams params) : p_(std::move(params)) {
  n_ = static_cast<int>(p_.F.rows());
  if (n_ < 1 || p_.F.cols() != n_) bad("F must be square and non-empty, got " + dims(p_.F));
  m_ = static_cast<int>(p_.H.rows());
  if (m_ < 1) bad("H must have at least one row");
  expect(p_.H, m_, n_, "H");
  expect(p_.Q, n_, n_, "Q");
  expect(p_.R, m_, m_, "R");
  if (p_.M1.size() == 0) bad("M1 must be given (n x p)");
  if (p_.M1.rows() != n_) bad("M1 must have " + std::to_string(n_) + " rows, got " + dims(p_.M1));
  const auto p = p_.M1.cols();
  if (p_.M2.size() == 0) p_.M2 = Eigen::MatrixXd::Zero(m_, p);
  expect(p_.M2, m_, p, "M2");
  if (p_.N.size() == 0 || p_.N.cols() != n_) {
    bad("N must have " + std::to_string(n_) + " columns, got " + dims(p_.N));
  }
  q_ = static_cast<int>(p_.N.rows());
  if (p_.L.size() == 0) p_.L = Eigen::MatrixXd::Identity(n_, n_);
  if (p_.L.cols() != n_) bad("L must have " + std::to_string(n_) + " columns, got " + dims(p_.L));
  l_ = static_cast<int>(p_.L.rows());
  expect(p_.S1, n_, n_, "S1");
  expect(p_.S2, n_, n_, "S2");
  if (p_.x0.size() == 0) p_.x0 = Eigen::VectorXd::Zero(n_);
  if (p_.x0.size() != n_) {
    bad("x0 must have " + std::to_string(n_) + " entries, got " + std::to_string(p_.x0.size()));
  }
  if (!(p_.theta > 0) || !std::isfinite(p_.theta)) bad("theta must be > 0");
  if (!(p_.alpha > 0) || !std::isfinite(p_.alpha)) bad("alpha must be > 0");
  if (!(p_.eps >= 0) || !std::isfinite(p_.eps)) bad("eps must be >= 0");
  if (!(p_.pt_bound_fraction >= 0 && p_.pt_bound_fraction < 1)) {
    bad("pt_bound_fraction must be in [0, 1)");
  }
  if (!(p_.theta_fraction >= 0 && p_.theta_fraction < 1)) bad("theta_fraction must be in [0, 1)");

  Eigen::PartialPivLU<Eigen::MatrixXd> lu(p_.F);
  if (!(std::abs(lu.determinant()) > 0) || !std::isfinite(lu.determinant())) {
    bad("F must be non-singular (Hung & Yang's recursion needs F^-1)");
  }
  Finv_ = lu.inverse();
  FinvT_ = Finv_.transpose();
  const double a = p_.alpha;
  R11_ = p_.Q + a * p_.M1 * p_.M1.transpose();
  R12_ = a * p_.M1 * p_.M2.transpose();
  R12T_ = R12_.transpose();
  R22_ = p_.R + a * p_.M2 * p_.M2.transpose();
  if (Eigen::LLT<Eigen::MatrixXd>(R22_).info() != Eigen::Success) {
    bad("R + alpha M2 M2^T must be positive definite");
  }
  NtN_over_a_ = p_.N.transpose() * p_.N / a;
  LtL_ = p_.L.transpose() * p_.L;
  I_n_ = Eigen::MatrixXd::Identity(n_, n_);

  // pt_max = fraction * a / sigma_max(N)^2, sigma_max(N)^2 = lambda_max(N^T N).
  const double s2 = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(p_.N.transpose() * p_.N, Eigen::EigenvaluesOnly)
                        .eigenvalues()
                        .maxCoeff();
  const double inf = std::numeric_limits<double>::infinity();
  pt_max_ = (p_.pt_bound_fraction > 0 && s2 > 0) ? p_.pt_bound_fraction * a / s2 : inf;
  pt_reset_max_ = s2 > 0 ? (p_.pt_bound_fraction > 0 ? p_.pt_bound_fraction : 0.5) * a / s2 : inf;

  const auto sq = [](Eigen::MatrixXd& m, int r, int c) { m.setZero(r, c); };
  for (auto* m : {&Ptinv_, &Rainv_, &Ra_, &R1inv_, &R2_, &F1_, &Pinv_, &T_, &Fh_, &P_next_, &Pt_next_, &nn1_, &nn2_,
                  &transition_}) {
    sq(*m, n_, n_);
  }
  sq(H1_, m_, n_);
  sq(Rt_, m_, m_);
  sq(A_, n_, m_);
  sq(G_, n_, m_);
  sq(Gt_, m_, n_);
  sq(qn1_, q_, n_);
  sq(qn2_, q_, n_);
  sq(qn3_, q_, n_);
  sq(qq_, q_, q_);
  sq(ln_, l_, n_);
  sq(ll_, l_, l_);
  sq(ll2_, l_, l_);
  sq(mn_, m_, n_);
  sq(mm_, m_, m_);
  sq(nm_, n_, m_);
  x_next_.setZero(n_);
  innov_.setZero(m_);
  lambda_.setZero(n_);
  // Storage for the factorisations, allocated here: compute() on an identity of the size (a
  // size-constructed LLT leaves its info unset, and moving it reads that: UBSan flags it).
  llt_pt_.compute(Eigen::MatrixXd::Identity(n_, n_));
  llt_ra_.compute(Eigen::MatrixXd::Identity(n_, n_));
  llt_p_.compute(Eigen::MatrixXd::Identity(n_, n_));
  llt_t_.compute(Eigen::MatrixXd::Identity(n_, n_));
  llt_b_.compute(Eigen::MatrixXd::Identity(n_, n_));
  llt_q_.compute(Eigen::MatrixXd::Identity(q_, q_));
  llt_l_.compute(Eigen::MatrixXd::Identity(l_, l_));
  llt_rt_.compute(Eigen::MatrixXd::Identity(m_, m_));
  eig_l_ = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(l_);
  V_.setZero(n_, n_);
  reset();
}

void RobustHinfFilter::reset() {
  x_ = p_.x0;
  P_ = p_.S1;
  Pt_ = p_.S2;
  bool clamped = false;
  clamp_pt(Pt_, clamped);
  G_.setZero();
  status_ = RobustHinfStatus{};
  report_ = RobustHinfReport{};
}

void RobustHinfFilter::set_state(const Eigen::VectorXd& x, const Eigen::MatrixXd& P) {
  if (x.size() != n_ || P.rows() != n_ || P.cols() != n_) {
    bad("set_state needs a state of " + std::to_string(n_) + " and P " + std::to_string(n_) + " x " +
        std::to_string(n_));
  }
  x_ = x;
  P_ = P;
}

const RobustHinfStatus& RobustHinfFilter::step(const Eigen::VectorXd& y) {
  if (y.size() != m_) {
    bad("measurement must have " + std::to_string(m_) + " entries, got " + std::to_string(y.size()));
  }
  return run(&y);
}

const RobustHinfStatus& RobustHinfFilter::predict_only() { return run(nullptr); }

const RobustHinfStatus& RobustHinfFilter::run(const Eigen::VectorXd* y) {
  pt_clamped_ = false;
  std::uint32_t failed = 0;
  if (y != nullptr && !y->allFinite()) {
    failed |= kMeasurement;
    y = nullptr;
  }
  const std::uint32_t robust_failed = robust_step(y);
  failed |= robust_failed;
  if (robust_failed != 0) {
    fallback_step(y, robust_failed);
  } else {
    x_.swap(x_next_);
    P_.swap(P_next_);
    Pt_.swap(Pt_next_);
  }
  finish(failed, robust_failed != 0, y != nullptr);
  return status_;
}

// Computes x_next_, P_next_, Pt_next_, G_ by the robust recursion; returns the failed bits
// (0 = the results are valid and may be committed).
std::uint32_t RobustHinfFilter::robust_step(const Eigen::VectorXd* y) {
  std::uint32_t failed = 0;
  const double a = p_.alpha;
  const auto& F = p_.F;
  const auto& N = p_.N;
  const auto& L = p_.L;

  if (!x_.allFinite()) failed |= kFinite;
  const bool p_finite = P_.allFinite();
  const bool pt_finite = Pt_.allFinite();
  if (!p_finite) failed |= kPPositive;
  if (!pt_finite) failed |= kPtPositive;

  // Pt side: Pt > 0, a I - N Pt N^T > 0 (eq. 38), Ra, R1^-1, R2, F1, H1.
  if (pt_finite) {
    llt_pt_.compute(Pt_);
    if (llt_pt_.info() != Eigen::Success) failed |= kPtPositive;
    qn1_.noalias() = N * Pt_;               // N Pt
    qq_.noalias() = -qn1_ * N.transpose();  // -N Pt N^T
    qq_.diagonal().array() += a;            // a I - N Pt N^T
    llt_q_.compute(qq_);
    if (llt_q_.info() != Eigen::Success) failed |= kAlphaBound;
  }
  if ((failed & (kPtPositive | kAlphaBound)) == 0) {
    Ptinv_ = I_n_;
    llt_pt_.solveInPlace(Ptinv_);
    Rainv_ = Ptinv_ - NtN_over_a_;  // Ra^-1 = Pt^-1 - N^T N / a
    llt_ra_.compute(Rainv_);
    if (llt_ra_.info() != Eigen::Success) {
      failed |= kAlphaBound;
    } else {
      Ra_ = I_n_;
      llt_ra_.solveInPlace(Ra_);           // Ra
      R1inv_.noalias() = FinvT_ * Rainv_;  // R1^-1 = F^-T Ra^-1      (eq. 32)
      R2_.noalias() = R1inv_ * Finv_;      // R2 = F^-T Ra^-1 F^-1    (eq. 33)
      F1_ = F;
      F1_.noalias() += R11_ * R1inv_;  // F1 = F + R11 R1^-1      (eq. 34)
      H1_ = p_.H;
      H1_.noalias() += R12T_ * R1inv_;  // H1 = H + R12^T R1^-1    (eq. 35)
    }
  }

  // P side: P > 0, theta_k (theta_fraction), I/theta_k^2 - L P L^T > 0 (eq. 37), T (eq. 36).
  double theta = p_.theta;
  status_.theta_lowered = false;
  if (p_finite) {
    llt_p_.compute(P_);
    if (llt_p_.info() != Eigen::Success) failed |= kPPositive;
    ln_.noalias() = L * P_;
    ll_.noalias() = -ln_ * L.transpose();  // -L P L^T
    const double f = p_.theta_fraction;
    if (f > 0.0 && !(failed & kPPositive)) {
      // theta < f theta_max iff f^2/theta^2 I - L P L^T > 0; else theta_k = f / sqrt(lambda_max).
      ll2_ = ll_;
      ll2_.diagonal().array() += f * f / (theta * theta);
      llt_l_.compute(ll2_);
      if (llt_l_.info() != Eigen::Success) {
        eig_l_.compute(-ll_, Eigen::EigenvaluesOnly);
        const double lambda_max = eig_l_.eigenvalues().maxCoeff();
        if (eig_l_.info() == Eigen::Success && lambda_max > 0.0 && std::isfinite(lambda_max)) {
          theta = std::min(theta, f / std::sqrt(lambda_max));
          status_.theta_lowered = theta < p_.theta;
        }
      }
    }
    ll_.diagonal().array() += 1.0 / (theta * theta);
    llt_l_.compute(ll_);
    if (llt_l_.info() != Eigen::Success) failed |= kThetaBound;
  }
  status_.theta = theta;
  if ((failed & (kPPositive | kThetaBound)) == 0) {
    Pinv_ = I_n_;
    llt_p_.solveInPlace(Pinv_);
    nn1_ = Pinv_ - theta * theta * LtL_;  // T^-1 = P^-1 - theta_k^2 L^T L
    llt_t_.compute(nn1_);
    if (llt_t_.info() != Eigen::Success) {
      failed |= kThetaBound;
    } else {
      T_ = I_n_;
      llt_t_.solveInPlace(T_);
    }
  }
  if (failed != 0) return failed;

  nn1_.noalias() = F1_ * T_;                   // F1 T
  nn2_.noalias() = R11_ * R2_;                 // R11 R2
  P_next_.noalias() = nn1_ * F1_.transpose();  // F1 T F1^T
  P_next_ += R11_;
  P_next_.noalias() += nn2_ * R11_.transpose();  // + R11 R2 R11^T
  if (y != nullptr) {
    mn_.noalias() = H1_ * T_;
    Rt_.noalias() = mn_ * H1_.transpose();  // H1 T H1^T
    mn_.noalias() = R12T_ * R2_;
    Rt_.noalias() += mn_ * R12_;  // + R12^T R2 R12
    Rt_ += R22_;                  // + R22               (eq. 40)
    llt_rt_.compute(Rt_);
    if (llt_rt_.info() != Eigen::Success) return failed | kInnovation;
    A_.noalias() = nn1_ * H1_.transpose();  // F1 T H1^T
    A_.noalias() += nn2_ * R12_;            // + R11 R2 R12
    A_ += R12_;                             // + R12
    Gt_ = A_.transpose();
    llt_rt_.solveInPlace(Gt_);  // G^T = Rt^-1 A^T
    G_ = Gt_.transpose();       // G = A Rt^-1         (eq. 39)
    Fh_ = F1_;
    Fh_.noalias() -= G_ * H1_;  // Fh = F1 - G H1      (eq. 41)
    transition_ = Fh_;
    x_next_.noalias() = Fh_ * x_;
    x_next_.noalias() += G_ * (*y);            // xhat+ = Fh xhat + G y
    P_next_.noalias() -= G_ * A_.transpose();  // - A Rt^-1 A^T       (eq. 30)
  } else {
    G_.setZero();
    transition_ = F1_;
    x_next_.noalias() = F1_ * x_;  // limit R -> inf: G = 0
  }
  P_next_.diagonal().array() += p_.eps;
  symmetrise(P_next_, nn2_);

  propagate_pt(true);
  if (!x_next_.allFinite() || !P_next_.allFinite() || !Pt_next_.allFinite() || !G_.allFinite()) {
    failed |= kFinite;
  }
  return failed;
}

// Pt_next_ from eq. 31 (pt_valid: llt_q_ holds a I - N Pt N^T and qn1_ holds N Pt), or the
// reset value; then the bound.
void RobustHinfFilter::propagate_pt(bool pt_valid) {
  if (pt_valid) {
    nn1_.noalias() = p_.F * Pt_;                   // F Pt
    Pt_next_.noalias() = nn1_ * p_.F.transpose();  // F Pt F^T
    qn2_.noalias() = qn1_ * p_.F.transpose();      // N Pt F^T
    qn3_ = qn2_;
    llt_q_.solveInPlace(qn3_);  // (a I - N Pt N^T)^-1 N Pt F^T
    Pt_next_.noalias() += qn2_.transpose() * qn3_;
    Pt_next_ += R11_;
    Pt_next_.diagonal().array() += p_.eps;
    symmetrise(Pt_next_, nn1_);
    clamp_pt(Pt_next_, pt_clamped_);
  } else {
    Pt_next_ = p_.S2;
    const double keep = pt_max_;
    pt_max_ = pt_reset_max_;
    clamp_pt(Pt_next_, pt_clamped_);
    pt_max_ = keep;
  }
}

// Eigenvalues of pt clamped to pt_max_ (no-op when they are already below, tested by LLT).
void RobustHinfFilter::clamp_pt(Eigen::MatrixXd& pt, bool& clamped) {
  if (!std::isfinite(pt_max_) || !pt.allFinite()) return;
  nn2_ = -pt;
  nn2_.diagonal().array() += pt_max_;
  llt_b_.compute(nn2_);
  if (llt_b_.info() == Eigen::Success) return;
  // Cyclic Jacobi eigen-decomposition pt = V diag(lambda) V^T in place (Eigen's
  // SelfAdjointEigenSolver allocates a workspace per call).
  nn2_ = pt;
  V_.setIdentity();
  const double scale = nn2_.diagonal().cwiseAbs().maxCoeff();
  for (int sweep = 0; sweep < 60; ++sweep) {
    const double off = nn2_.squaredNorm() - nn2_.diagonal().squaredNorm();
    if (!(off > 1e-30 * scale * scale)) break;
    for (Eigen::Index i = 0; i < n_; ++i) {
      for (Eigen::Index j = i + 1; j < n_; ++j) {
        if (nn2_(i, j) == 0.0) continue;
        Eigen::JacobiRotation<double> J;
        J.makeJacobi(nn2_, i, j);
        nn2_.applyOnTheLeft(i, j, J.adjoint());
        nn2_.applyOnTheRight(i, j, J);
        V_.applyOnTheRight(i, j, J);
      }
    }
  }
  lambda_ = nn2_.diagonal().cwiseMin(pt_max_);
  nn2_.noalias() = V_ * lambda_.asDiagonal();
  pt.noalias() = nn2_ * V_.transpose();
  symmetrise(pt, nn2_);
  clamped = true;
}

void RobustHinfFilter::fallback_step(const Eigen::VectorXd* y, std::uint32_t failed) {
  const auto& F = p_.F;
  const auto& H = p_.H;
  if (!P_.allFinite() || (failed & kPPositive)) P_ = p_.S1;
  if (!x_.allFinite()) x_ = p_.x0;
  bool measured = false;
  if (y != nullptr) {
    // Kalman one-step predictor with R11, R22, Joseph form.
    nm_.noalias() = P_ * H.transpose();  // P H^T
    mm_.noalias() = H * nm_;
    mm_ += R22_;  // S = H P H^T + R22
    llt_rt_.compute(mm_);
    if (llt_rt_.info() == Eigen::Success) {
      Gt_ = nm_.transpose();
      llt_rt_.solveInPlace(Gt_);  // K^T = S^-1 H P
      A_ = Gt_.transpose();       // K (n x m)
      innov_ = *y;
      innov_.noalias() -= H * x_;  // y - H xhat
      x_next_ = x_;
      x_next_.noalias() += A_ * innov_;  // filtered state
      Fh_ = I_n_;
      Fh_.noalias() -= A_ * H;  // I - K H
      nn1_.noalias() = Fh_ * P_;
      P_next_.noalias() = nn1_ * Fh_.transpose();
      mn_.noalias() = R22_ * A_.transpose();
      P_next_.noalias() += A_ * mn_;    // Pf (Joseph form)
      G_.noalias() = F * A_;            // predictor gain F K
      transition_.noalias() = F * Fh_;  // xhat+ = F (I - K H) xhat + F K y
      x_.noalias() = F * x_next_;       // xhat+ = F xf
      nn1_.noalias() = F * P_next_;
      P_next_.noalias() = nn1_ * F.transpose();
      measured = true;
    }
  }
  if (!measured) {
    G_.setZero();
    transition_ = F;
    x_next_.noalias() = F * x_;
    x_.swap(x_next_);
    nn1_.noalias() = F * P_;
    P_next_.noalias() = nn1_ * F.transpose();
  }
  P_next_ += R11_;
  P_next_.diagonal().array() += p_.eps;
  symmetrise(P_next_, nn2_);
  P_.swap(P_next_);

  const bool pt_failed = (failed & (kPtPositive | kAlphaBound)) != 0 || !Pt_.allFinite();
  if (!pt_failed) {
    // qn1_ = N Pt and llt_q_ are current: robust_step computed them before failing.
    propagate_pt(true);
    if (!Pt_next_.allFinite()) propagate_pt(false);
  } else {
    propagate_pt(false);
  }
  Pt_.swap(Pt_next_);
}

void RobustHinfFilter::finish(std::uint32_t failed, bool fallback, bool measured) {
  ++report_.steps;
  status_.step = report_.steps;
  status_.failed = failed;
  status_.fallback = fallback;
  status_.pt_bounded = pt_clamped_;
  status_.measurement = measured;
  if (pt_clamped_) ++report_.pt_bounded_steps;
  if (status_.theta_lowered) ++report_.theta_lowered_steps;
  if (report_.steps == 1 || status_.theta < report_.theta_min) report_.theta_min = status_.theta;
  if (failed != 0) {
    ++report_.failed_steps;
    if (report_.first_failed_step == 0) {
      report_.first_failed_step = report_.steps;
      report_.first_failed = failed;
    }
    report_.last_failed_step = report_.steps;
    report_.failed_any |= failed;
  }
}

}  // namespace rgbdflow::filters

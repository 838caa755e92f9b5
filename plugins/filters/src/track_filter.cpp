// One camera's track; contracts in track_filter.hpp.
#include "track_filter.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>

namespace rgbdflow::filters {
namespace {

constexpr double kPi = std::numbers::pi;
// The incidence factor's cosine floor (84 degrees): a disc seen edge-on has no blob anyway.
constexpr double kMinIncidenceCos = 0.1;

[[noreturn]] void bad(const std::string& what) { throw std::invalid_argument("track filter: " + what); }

}  // namespace

TrackFilter::TrackFilter(const TrackFilterConfig& config) : c_(config), y_(3) {
  if (!(c_.dt > 0)) bad("dt must be > 0");
  if (!(c_.measurement_sigma > 0)) bad("measurement_sigma must be > 0");
  if (!(c_.measurement_scale > 0)) bad("measurement_scale must be > 0");
  if (!(c_.covariance_scale > 0) || !std::isfinite(c_.covariance_scale)) bad("covariance_scale must be > 0");
  if (!(c_.sigma_floor >= 0)) bad("sigma_floor must be >= 0");
  if (!(c_.focal_px > 0)) bad("focal_px must be > 0");
  if (!(c_.init_position_sigma > 0) || !(c_.init_velocity_sigma > 0)) {
    bad("init_position_sigma and init_velocity_sigma must be > 0");
  }
  if (c_.max_coast < 0) bad("max_coast must be >= 0");
  if (!(c_.gate >= 0)) bad("gate must be >= 0");
  if (!(c_.noise_update_ratio == 0 || c_.noise_update_ratio > 1)) bad("noise_update_ratio must be 0 or > 1");
  if (!(c_.init_acceleration_sigma > 0)) bad("init_acceleration_sigma must be > 0");
  if (!(c_.incidence_exponent >= 0) || !std::isfinite(c_.incidence_exponent)) bad("incidence_exponent must be >= 0");
  if (!c_.up.allFinite()) bad("up must be finite");
  imm_ = c_.motion_model == MotionModelKind::kImm && c_.kind != FilterKind::kNone;
  if (imm_) {
    if (!(c_.manoeuvre_psd >= 0)) bad("manoeuvre_psd must be >= 0");
    if (!(c_.switch_probability > 0 && c_.switch_probability < 1)) bad("switch_probability must be in (0, 1)");
    const double s = c_.switch_probability;
    Pi_ << 1 - s, s, s, 1 - s;
    modes_.resize(2);
    modes_[0].model = make_constant_velocity_model(c_.dt, c_.accel_psd, 1.0);  // R is set per build()
    modes_[1].model = make_constant_velocity_model(c_.dt, c_.manoeuvre_psd, 1.0);
  } else {
    const MotionModelKind kind =
        c_.motion_model == MotionModelKind::kImm ? MotionModelKind::kConstantVelocity : c_.motion_model;
    const double psd = kind == MotionModelKind::kConstantAcceleration ? c_.jerk_psd : c_.accel_psd;
    modes_.resize(1);
    modes_[0].model = make_motion_model(kind, c_.dt, psd, 1.0);  // R is set per build()
  }
  n_ = modes_[0].model.state_size();
  for (Mode& m : modes_) {
    m.Pm = Eigen::MatrixXd::Zero(n_, n_);
    m.Pe = Eigen::MatrixXd::Identity(n_, n_);
    m.x = Eigen::VectorXd::Zero(n_);
    m.P = m.Pmo = m.Peo = Eigen::MatrixXd::Zero(n_, n_);
  }
  xs_ = Eigen::VectorXd::Zero(n_);
  xt_ = Eigen::VectorXd::Zero(n_);
  d_ = Eigen::VectorXd::Zero(n_);
  Ps_ = Eigen::MatrixXd::Identity(n_, n_);
  Pt_ = Eigen::MatrixXd::Identity(n_, n_);
  A_ = Eigen::MatrixXd::Zero(n_, n_);
  W_ = Eigen::MatrixXd::Zero(n_, n_);
  D_ = Pm_sum_ = Pe_sum_ = Eigen::MatrixXd::Zero(n_, n_);
  BR_ = Eigen::MatrixXd::Zero(n_, 3);
  H_ = Eigen::MatrixXd::Identity(3, n_);
  // Build once so that a configuration the filters reject fails here, not at the first tick.
  if (c_.kind != FilterKind::kNone) {
    xs_(2) = 2.0;
    for (Mode& m : modes_) {
      build(m, xs_, Ps_, nullptr, xs_.head<3>());
      m.kf.reset();
      m.rf.reset();
    }
  }
}

TrackFilter::~TrackFilter() = default;

double TrackFilter::axial_sigma(const Eigen::Vector3d& p) const {
  const double z = std::abs(p.z());
  double s = c_.measurement_scale * c_.axial_coefficient * z * z * axial_factor_;
  if (c_.incidence_exponent > 0 && c_.up.squaredNorm() > 0) {
    const double norm = p.norm();
    const double cos_i = norm > 0 ? std::abs(p.dot(c_.up)) / (norm * c_.up.norm()) : 1.0;
    s *= std::pow(std::max(cos_i, kMinIncidenceCos), -c_.incidence_exponent);
  }
  return s;
}

Eigen::Matrix3d TrackFilter::measurement_noise(const Eigen::Vector3d& p) const {
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  if (c_.noise == NoiseModel::kFixed) {
    const double s = std::max(c_.sigma_floor, c_.measurement_scale * c_.measurement_sigma);
    return s * s * I;
  }
  const double z = std::max(std::abs(p.z()), 1e-3);
  const double sa = std::max(c_.sigma_floor, axial_sigma(Eigen::Vector3d(p.x(), p.y(), z)));
  const double sl = std::max(c_.sigma_floor, c_.measurement_scale * z * c_.lateral_px / c_.focal_px);
  const double norm = p.norm();
  const Eigen::Vector3d u = norm > 0 ? Eigen::Vector3d(p / norm) : Eigen::Vector3d::UnitZ();
  return sl * sl * I + (sa * sa - sl * sl) * u * u.transpose();
}

void TrackFilter::build(Mode& m, const Eigen::VectorXd& x, const Eigen::MatrixXd& P, const Eigen::MatrixXd* pt,
                        const Eigen::Vector3d& p) {
  R_ = measurement_noise(p);
  // The axial sigma in use decides when the depth model asks for a rebuild.
  sigma_in_use_ = axial_sigma(p);
  m.model.R = R_;
  if (c_.kind == FilterKind::kKalman) {
    KalmanParams kp = make_kalman_params(m.model, 1.0, x);
    kp.P0 = P;
    m.kf = std::make_unique<KalmanFilter>(std::move(kp));
  } else if (c_.kind == FilterKind::kRobustHinf) {
    RobustHinfParams rp = make_robust_hinf_params(m.model, c_.rf, x);
    rp.S1 = P;
    if (pt != nullptr) rp.S2 = *pt;
    m.rf = std::make_unique<RobustHinfFilter>(std::move(rp));
  }
}

void TrackFilter::build_all(const Eigen::Vector3d& p, bool keep_pt) {
  for (Mode& m : modes_) {
    xt_ = state(m);
    Pt_ = covariance(m);
    if (keep_pt && m.rf) {
      const Eigen::MatrixXd pt = m.rf->pt();
      build(m, xt_, Pt_, &pt, p);
    } else {
      build(m, xt_, Pt_, nullptr, p);
    }
  }
}

void TrackFilter::start(const Eigen::Vector3d& p) {
  xs_.setZero();
  xs_.head<3>() = p;
  Ps_.setZero();
  Ps_.topLeftCorner<3, 3>().diagonal().setConstant(c_.init_position_sigma * c_.init_position_sigma);
  Ps_.block<3, 3>(3, 3).diagonal().setConstant(c_.init_velocity_sigma * c_.init_velocity_sigma);
  if (n_ == 9) Ps_.block<3, 3>(6, 6).diagonal().setConstant(c_.init_acceleration_sigma * c_.init_acceleration_sigma);
  for (Mode& m : modes_) {
    build(m, xs_, Ps_, nullptr, p);
    m.Pe = Ps_;
    m.Pm.setZero();
    m.Pm.topLeftCorner<3, 3>() = Ps_.topLeftCorner<3, 3>();  // the position is the measurement's
  }
  mu_ = imm_ ? Eigen::Vector2d(0.5, 0.5) : Eigen::Vector2d(1.0, 0.0);
  tracking_ = true;
  coast_ = 0;
  out_.valid = true;
  out_.measured = true;
  out_.initialised = true;
  out_.x = xs_.head<6>();
  out_.P = c_.covariance_scale * Ps_.topLeftCorner<6, 6>();
  out_.measurement_share = 1.0;
  out_.P_spread.setZero();  // both modes start alike
  out_.manoeuvre_probability = imm_ ? mu_(1) : 0.0;
}

void TrackFilter::conjugate(const Eigen::MatrixXd& M, const Eigen::MatrixXd& X, Eigen::MatrixXd& out) {
  W_.noalias() = M * X;
  out.noalias() = W_ * M.transpose();
}

void TrackFilter::propagate_error_parts(Mode& m, const Eigen::MatrixXd& A, const Eigen::MatrixXd* B, bool add_q) {
  conjugate(A, m.Pm, m.Pm);
  conjugate(A, m.Pe, m.Pe);
  if (B != nullptr) {
    BR_.noalias() = *B * R_;
    W_.noalias() = BR_ * B->transpose();
    m.Pm += W_;
    m.Pe += W_;
  }
  if (add_q) m.Pe += m.model.Q;
}

double TrackFilter::position_share(const Eigen::MatrixXd& Pm, const Eigen::MatrixXd& Pe) {
  const double e = Pe.topLeftCorner<3, 3>().trace();
  if (!(e > 0)) return 1.0;
  return std::clamp(Pm.topLeftCorner<3, 3>().trace() / e, 0.0, 1.0);
}

void TrackFilter::mixture(const Eigen::Vector2d& w, const Eigen::VectorXd& x0, const Eigen::VectorXd& x1,
                          Eigen::VectorXd& mean, Eigen::MatrixXd& spread) {
  mean.noalias() = w(0) * x0;
  mean.noalias() += w(1) * x1;
  d_ = x0 - mean;
  spread.noalias() = (w(0) * d_) * d_.transpose();
  d_ = x1 - mean;
  spread.noalias() += (w(1) * d_) * d_.transpose();
}

void TrackFilter::prior() {
  if (!imm_) {
    xs_ = state(modes_[0]);
    Ps_ = covariance(modes_[0]);
    return;
  }
  // The predicted mixture: sum_j c_j (x_j, P_j + spread), with c_ of this tick's mixing.
  mixture(c_mix_, state(modes_[0]), state(modes_[1]), xs_, Ps_);
  Ps_.noalias() += c_mix_(0) * covariance(modes_[0]);
  Ps_.noalias() += c_mix_(1) * covariance(modes_[1]);
}

void TrackFilter::mix() {
  c_mix_ = Pi_.transpose() * mu_;  // c_j = sum_i Pi_ij mu_i
  // Mode j's start (into its workspace first: every mode mixes the others' old states).
  const Mode& m0 = modes_[0];
  const Mode& m1 = modes_[1];
  for (int j = 0; j < 2; ++j) {
    Mode& mj = modes_[static_cast<std::size_t>(j)];
    const Eigen::Vector2d w(Pi_(0, j) * mu_(0) / c_mix_(j), Pi_(1, j) * mu_(1) / c_mix_(j));  // w_ij
    mixture(w, state(m0), state(m1), mj.x, W_);
    mj.P.noalias() = w(0) * covariance(m0);
    mj.P.noalias() += w(1) * covariance(m1);
    mj.P += W_;
    mj.Peo.noalias() = w(0) * m0.Pe;
    mj.Peo.noalias() += w(1) * m1.Pe;
    mj.Peo += W_;
    mj.Pmo.noalias() = w(0) * m0.Pm;
    mj.Pmo.noalias() += w(1) * m1.Pm;
  }
  for (Mode& m : modes_) {
    if (m.kf) {
      m.kf->set_state(m.x, m.P);
    } else {
      m.rf->set_state(m.x, m.P);
    }
    m.Pe = m.Peo;
    m.Pm = m.Pmo;
  }
}

void TrackFilter::note_rf_status(std::uint32_t failed) {
  bool lowered = false;
  for (const Mode& m : modes_) {
    if (m.kf) continue;
    const RobustHinfStatus& s = m.rf->status();
    lowered = lowered || s.theta_lowered;
    if (s.theta_lowered && (rf_theta_min_ == 0.0 || s.theta < rf_theta_min_)) rf_theta_min_ = s.theta;
  }
  if (lowered) ++rf_theta_lowered_steps_;
  if (failed == 0) return;
  if (rf_failed_steps_ == 0) {
    rf_first_failed_tick_ = ticks_;
    rf_first_failed_ = failed;
  }
  ++rf_failed_steps_;
  rf_failed_any_ |= failed;
}

void TrackFilter::emit_mode(Mode& m) {
  // KF: x_{k|k}, P_{k|k}; RF: x_{k+1|k}, P; then x, P and the error parts at the output's time.
  m.x = state(m);
  m.P = covariance(m);
  if (m.kf && c_.output_predicted) {
    xt_.noalias() = m.model.F * m.x;  // x_{k+1|k} = F x_{k|k}
    m.x = xt_;
    conjugate(m.model.F, m.P, m.P);  // P_{k+1|k} = F P F^T + Q
    m.P += m.model.Q;
    conjugate(m.model.F, m.Pm, m.Pmo);
    conjugate(m.model.F, m.Pe, m.Peo);
    m.Peo += m.model.Q;
  } else if (m.rf && !c_.output_predicted) {
    xt_.noalias() = m.model.Finv * m.x;  // x_{k|k} = F^-1 x_{k+1|k}
    m.x = xt_;
    conjugate(m.model.Finv, m.P, m.P);  // F^-1 P F^-T
    // e_k = F^-1 (e_{k+1|k} - w_k): Pm conjugated, Pe less Q first.
    conjugate(m.model.Finv, m.Pm, m.Pmo);
    m.Peo = m.Pe - m.model.Q;
    conjugate(m.model.Finv, m.Peo, m.Peo);
  } else {
    m.Pmo = m.Pm;
    m.Peo = m.Pe;
  }
}

void TrackFilter::emit_current() {
  out_.valid = true;
  for (Mode& m : modes_) emit_mode(m);
  if (!imm_) {
    const Mode& m = modes_[0];
    out_.x = m.x.head<6>();
    out_.P = c_.covariance_scale * m.P.topLeftCorner<6, 6>();
    out_.measurement_share = position_share(m.Pmo, m.Peo);
    return;
  }
  const Mode& m0 = modes_[0];
  const Mode& m1 = modes_[1];
  mixture(mu_, m0.x, m1.x, xs_, D_);
  Ps_.noalias() = mu_(0) * m0.P;
  Ps_.noalias() += mu_(1) * m1.P;
  Pm_sum_.noalias() = mu_(0) * m0.Pmo;
  Pm_sum_.noalias() += mu_(1) * m1.Pmo;
  Pe_sum_.noalias() = mu_(0) * m0.Peo;
  Pe_sum_.noalias() += mu_(1) * m1.Peo;
  Pe_sum_ += D_;
  out_.x = xs_.head<6>();
  out_.P_spread = D_.topLeftCorner<6, 6>();
  out_.P = c_.covariance_scale * Ps_.topLeftCorner<6, 6>() + out_.P_spread;
  out_.measurement_share = position_share(Pm_sum_, Pe_sum_);
  out_.manoeuvre_probability = mu_(1);
}

const TrackOutput& TrackFilter::step(const Eigen::Vector3d* measurement, double axial_factor) {
  ++ticks_;
  if (measurement != nullptr) axial_factor_ = std::isfinite(axial_factor) && axial_factor > 0 ? axial_factor : 1.0;
  out_.measured = false;
  out_.initialised = false;
  if (c_.kind == FilterKind::kNone) {
    out_.valid = measurement != nullptr;
    if (measurement != nullptr) {
      out_.measured = true;
      out_.x.head<3>() = *measurement;
      out_.x.tail<3>().setZero();
      Matrix6d P = Matrix6d::Zero();
      P.topLeftCorner<3, 3>() = measurement_noise(*measurement);
      P.bottomRightCorner<3, 3>().diagonal().setConstant(c_.init_velocity_sigma * c_.init_velocity_sigma);
      out_.P = c_.covariance_scale * P;
    }
    return out_;
  }
  if (!tracking_) {
    if (measurement != nullptr) {
      start(*measurement);
    } else {
      out_.valid = false;
    }
    return out_;
  }
  if (measurement == nullptr && coast_ + 1 > c_.max_coast) {
    ++coast_;
    tracking_ = false;
    ++coast_drops_;
    out_.valid = false;
    return out_;
  }
  if (imm_) mix();
  std::uint32_t failed = 0;
  if (measurement != nullptr) {
    const Eigen::Vector3d& p = *measurement;
    for (Mode& m : modes_)
      if (m.kf) m.kf->predict();  // x_{k|k-1}; the RF state already is
    prior();
    if (c_.gate > 0) {
      const Eigen::Vector3d nu = p - xs_.head<3>();
      const Eigen::Matrix3d S = Ps_.topLeftCorner<3, 3>() + measurement_noise(p);
      const double d2 = nu.dot(S.ldlt().solve(nu));
      if (!(d2 <= c_.gate * c_.gate)) {
        ++gate_resets_;
        start(p);
        return out_;
      }
    }
    if (c_.noise == NoiseModel::kDepth && c_.noise_update_ratio > 0) {
      const double s = axial_sigma(p);
      const double s0 = std::max(sigma_in_use_, 1e-12), s1 = std::max(s, 1e-12);
      const double r = s1 > s0 ? s1 / s0 : s0 / s1;
      if (r > c_.noise_update_ratio) {
        ++rebuilds_;
        build_all(p, true);
      }
    }
    y_ = p;
    for (Mode& m : modes_) {
      if (m.kf) propagate_error_parts(m, m.model.F, nullptr, true);  // the predict above
      if (imm_) {
        // The likelihood of y under this mode's prior (header comment).
        const Eigen::Vector3d nu = p - state(m).head<3>();
        const Eigen::LLT<Eigen::Matrix3d> llt(Eigen::Matrix3d(m.Pe.topLeftCorner<3, 3>() + R_));
        if (llt.info() == Eigen::Success) {
          const Eigen::Matrix3d L = llt.matrixL();
          const double log_det = 2.0 * (std::log(L(0, 0)) + std::log(L(1, 1)) + std::log(L(2, 2)));
          m.log_likelihood = -0.5 * (nu.dot(llt.solve(nu)) + log_det + 3.0 * std::log(2.0 * kPi));
        } else {
          m.log_likelihood = -std::numeric_limits<double>::infinity();
        }
      }
      if (m.kf) {
        m.kf->update(y_);
        A_.setIdentity();
        A_.noalias() -= m.kf->gain() * H_;  // I - K H
        propagate_error_parts(m, A_, &m.kf->gain(), false);
      } else {
        failed |= m.rf->step(y_).failed;
        propagate_error_parts(m, m.rf->transition(), &m.rf->gain(), true);  // xhat+ = A xhat + G y
      }
    }
    if (imm_) {
      // mu_j = c_j L_j / sum, in logarithms (the likelihoods of millimetre noise are large).
      const Eigen::Vector2d lw(std::log(c_mix_(0)) + modes_[0].log_likelihood,
                               std::log(c_mix_(1)) + modes_[1].log_likelihood);
      const double top = lw.maxCoeff();
      if (std::isfinite(top)) {
        mu_ = (lw.array() - top).exp().matrix();
        mu_ /= mu_.sum();
      } else {
        mu_ = c_mix_;
      }
    }
    coast_ = 0;
    out_.measured = true;
  } else {
    ++coast_;
    for (Mode& m : modes_) {
      if (m.kf) {
        m.kf->predict();
      } else {
        failed |= m.rf->predict_only().failed;
      }
      propagate_error_parts(m, m.kf ? m.model.F : m.rf->transition(), nullptr, true);
    }
    if (imm_) mu_ = c_mix_;
  }
  if (c_.kind == FilterKind::kRobustHinf) note_rf_status(failed);
  emit_current();
  return out_;
}

}  // namespace rgbdflow::filters

// One camera's track; contracts in track_filter.hpp.
#include "track_filter.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace rgbdflow::filters {
namespace {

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
  const double psd = c_.motion_model == MotionModelKind::kConstantAcceleration ? c_.jerk_psd : c_.accel_psd;
  model_ = make_motion_model(c_.motion_model, c_.dt, psd, 1.0);  // R is set per build()
  n_ = model_.state_size();
  F_ = model_.F;
  Q_ = model_.Q;
  Finv_ = model_.Finv;
  xs_ = Eigen::VectorXd::Zero(n_);
  xt_ = Eigen::VectorXd::Zero(n_);
  Ps_ = Eigen::MatrixXd::Identity(n_, n_);
  Pt_ = Eigen::MatrixXd::Identity(n_, n_);
  Pm_ = Eigen::MatrixXd::Zero(n_, n_);
  Pe_ = Eigen::MatrixXd::Identity(n_, n_);
  A_ = Eigen::MatrixXd::Zero(n_, n_);
  W_ = Eigen::MatrixXd::Zero(n_, n_);
  BR_ = Eigen::MatrixXd::Zero(n_, 3);
  H_ = Eigen::MatrixXd::Identity(3, n_);
  // Build once so that a configuration the filters reject fails here, not at the first tick.
  if (c_.kind != FilterKind::kNone) {
    xs_(2) = 2.0;
    build(xs_, Ps_, nullptr, xs_.head<3>());
    kf_.reset();
    rf_.reset();
  }
}

TrackFilter::~TrackFilter() = default;

Eigen::Matrix3d TrackFilter::measurement_noise(const Eigen::Vector3d& p) const {
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  if (c_.noise == NoiseModel::kFixed) {
    const double s = std::max(c_.sigma_floor, c_.measurement_scale * c_.measurement_sigma);
    return s * s * I;
  }
  const double z = std::max(std::abs(p.z()), 1e-3);
  const double sa = std::max(c_.sigma_floor, c_.measurement_scale * c_.axial_coefficient * z * z);
  const double sl = std::max(c_.sigma_floor, c_.measurement_scale * z * c_.lateral_px / c_.focal_px);
  const double norm = p.norm();
  const Eigen::Vector3d u = norm > 0 ? Eigen::Vector3d(p / norm) : Eigen::Vector3d::UnitZ();
  return sl * sl * I + (sa * sa - sl * sl) * u * u.transpose();
}

void TrackFilter::build(const Eigen::VectorXd& x, const Eigen::MatrixXd& P, const Eigen::MatrixXd* pt,
                        const Eigen::Vector3d& p) {
  R_ = measurement_noise(p);
  // The axial sigma in use decides when the depth model asks for a rebuild.
  const double z = std::abs(p.z());
  sigma_in_use_ = c_.measurement_scale * c_.axial_coefficient * z * z;
  model_.R = R_;
  if (c_.kind == FilterKind::kKalman) {
    KalmanParams kp = make_kalman_params(model_, 1.0, x);
    kp.P0 = P;
    kf_ = std::make_unique<KalmanFilter>(std::move(kp));
  } else if (c_.kind == FilterKind::kRobustHinf) {
    RobustHinfParams rp = make_robust_hinf_params(model_, c_.rf, x);
    rp.S1 = P;
    if (pt != nullptr) rp.S2 = *pt;
    rf_ = std::make_unique<RobustHinfFilter>(std::move(rp));
  }
}

void TrackFilter::start(const Eigen::Vector3d& p) {
  xs_.setZero();
  xs_.head<3>() = p;
  Ps_.setZero();
  Ps_.topLeftCorner<3, 3>().diagonal().setConstant(c_.init_position_sigma * c_.init_position_sigma);
  Ps_.block<3, 3>(3, 3).diagonal().setConstant(c_.init_velocity_sigma * c_.init_velocity_sigma);
  if (n_ == 9) Ps_.block<3, 3>(6, 6).diagonal().setConstant(c_.init_acceleration_sigma * c_.init_acceleration_sigma);
  build(xs_, Ps_, nullptr, p);
  Pe_ = Ps_;
  Pm_.setZero();
  Pm_.topLeftCorner<3, 3>() = Ps_.topLeftCorner<3, 3>();  // the position is the measurement's
  tracking_ = true;
  coast_ = 0;
  out_.valid = true;
  out_.measured = true;
  out_.initialised = true;
  out_.x = xs_.head<6>();
  out_.P = Ps_.topLeftCorner<6, 6>();
  out_.measurement_share = 1.0;
}

void TrackFilter::conjugate(const Eigen::MatrixXd& M, const Eigen::MatrixXd& X, Eigen::MatrixXd& out) {
  W_.noalias() = M * X;
  out.noalias() = W_ * M.transpose();
}

void TrackFilter::propagate_error_parts(const Eigen::MatrixXd& A, const Eigen::MatrixXd* B, bool add_q) {
  conjugate(A, Pm_, Pm_);
  conjugate(A, Pe_, Pe_);
  if (B != nullptr) {
    BR_.noalias() = *B * R_;
    W_.noalias() = BR_ * B->transpose();
    Pm_ += W_;
    Pe_ += W_;
  }
  if (add_q) Pe_ += Q_;
}

double TrackFilter::position_share(const Eigen::MatrixXd& Pm, const Eigen::MatrixXd& Pe) {
  const double e = Pe.topLeftCorner<3, 3>().trace();
  if (!(e > 0)) return 1.0;
  return std::clamp(Pm.topLeftCorner<3, 3>().trace() / e, 0.0, 1.0);
}

void TrackFilter::prior() {
  if (kf_) {
    xs_ = kf_->state();
    Ps_ = kf_->covariance();
  } else {
    xs_ = rf_->state();
    Ps_ = rf_->covariance();
  }
}

void TrackFilter::note_rf_status() {
  const RobustHinfStatus& s = rf_->status();
  if (s.failed == 0) return;
  if (rf_failed_steps_ == 0) {
    rf_first_failed_tick_ = ticks_;
    rf_first_failed_ = s.failed;
  }
  ++rf_failed_steps_;
  rf_failed_any_ |= s.failed;
}

void TrackFilter::emit_current() {
  out_.valid = true;
  prior();  // KF: x_{k|k}, P_{k|k}; RF: x_{k+1|k}, P
  // x, P and the error parts (Pm_ into A_, Pe_ into Pt_) at the output's time.
  const Eigen::MatrixXd* pm = &Pm_;
  const Eigen::MatrixXd* pe = &Pe_;
  if (kf_ && c_.output_predicted) {
    xt_.noalias() = F_ * xs_;  // x_{k+1|k} = F x_{k|k}
    xs_ = xt_;
    conjugate(F_, Ps_, Ps_);  // P_{k+1|k} = F P F^T + Q
    Ps_ += Q_;
    conjugate(F_, Pm_, A_);
    conjugate(F_, Pe_, Pt_);
    Pt_ += Q_;
    pm = &A_;
    pe = &Pt_;
  } else if (rf_ && !c_.output_predicted) {
    xt_.noalias() = Finv_ * xs_;  // x_{k|k} = F^-1 x_{k+1|k}
    xs_ = xt_;
    conjugate(Finv_, Ps_, Ps_);  // F^-1 P F^-T
    // e_k = F^-1 (e_{k+1|k} - w_k): Pm conjugated, Pe less Q first.
    conjugate(Finv_, Pm_, A_);
    Pt_ = Pe_ - Q_;
    conjugate(Finv_, Pt_, Pt_);
    pm = &A_;
    pe = &Pt_;
  }
  out_.x = xs_.head<6>();
  out_.P = Ps_.topLeftCorner<6, 6>();
  out_.measurement_share = position_share(*pm, *pe);
}

const TrackOutput& TrackFilter::step(const Eigen::Vector3d* measurement) {
  ++ticks_;
  out_.measured = false;
  out_.initialised = false;
  if (c_.kind == FilterKind::kNone) {
    out_.valid = measurement != nullptr;
    if (measurement != nullptr) {
      out_.measured = true;
      out_.x.head<3>() = *measurement;
      out_.x.tail<3>().setZero();
      out_.P.setZero();
      out_.P.topLeftCorner<3, 3>() = measurement_noise(*measurement);
      out_.P.bottomRightCorner<3, 3>().diagonal().setConstant(c_.init_velocity_sigma * c_.init_velocity_sigma);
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
  if (measurement != nullptr) {
    const Eigen::Vector3d& p = *measurement;
    if (kf_) kf_->predict();  // x_{k|k-1}; the RF state already is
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
      const double z = std::abs(p.z());
      const double s = c_.measurement_scale * c_.axial_coefficient * z * z;
      const double s0 = std::max(sigma_in_use_, 1e-12), s1 = std::max(s, 1e-12);
      const double r = s1 > s0 ? s1 / s0 : s0 / s1;
      if (r > c_.noise_update_ratio) {
        ++rebuilds_;
        if (rf_) {
          const Eigen::MatrixXd pt = rf_->pt();
          build(xs_, Ps_, &pt, p);
        } else {
          build(xs_, Ps_, nullptr, p);
        }
      }
    }
    y_ = p;
    if (kf_) {
      propagate_error_parts(F_, nullptr, true);  // the predict above
      kf_->update(y_);
      A_.setIdentity();
      A_.noalias() -= kf_->gain() * H_;  // I - K H
      propagate_error_parts(A_, &kf_->gain(), false);
    } else {
      rf_->step(y_);
      note_rf_status();
      propagate_error_parts(rf_->transition(), &rf_->gain(), true);  // xhat+ = A xhat + G y
    }
    coast_ = 0;
    out_.measured = true;
  } else {
    if (++coast_ > c_.max_coast) {
      tracking_ = false;
      ++coast_drops_;
      out_.valid = false;
      return out_;
    }
    if (kf_) {
      kf_->predict();
    } else {
      rf_->predict_only();
      note_rf_status();
    }
    propagate_error_parts(kf_ ? F_ : rf_->transition(), nullptr, true);
  }
  emit_current();
  return out_;
}

}  // namespace rgbdflow::filters

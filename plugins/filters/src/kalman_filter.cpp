// Linear Kalman filter with Joseph-form update; equations in kalman_filter.hpp.
#include <rgbdflow/filters/kalman_filter.hpp>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <stdexcept>
#include <string>
#include <utility>

namespace rgbdflow::filters {
namespace {

void expect(const Eigen::MatrixXd& m, Eigen::Index rows, Eigen::Index cols, const char* name) {
  if (m.rows() != rows || m.cols() != cols) {
    throw std::invalid_argument("KalmanFilter: " + std::string(name) + " must be " + std::to_string(rows) + "x" +
                                std::to_string(cols) + ", got " + std::to_string(m.rows()) + "x" +
                                std::to_string(m.cols()));
  }
}

// A covariance: finite, symmetric, positive definite (or semidefinite when `semi`).
void expect_covariance(const Eigen::MatrixXd& m, const char* name, bool semi) {
  const std::string what = std::string("KalmanFilter: ") + name;
  if (!m.allFinite()) throw std::invalid_argument(what + " must be finite");
  const double scale = std::max(1.0, m.cwiseAbs().maxCoeff());
  if ((m - m.transpose()).cwiseAbs().maxCoeff() > 1e-9 * scale)
    throw std::invalid_argument(what + " must be symmetric (a covariance)");
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(m, Eigen::EigenvaluesOnly);
  const double lo = eig.eigenvalues().minCoeff();
  if (semi ? lo < -1e-12 * scale : !(lo > 0))
    throw std::invalid_argument(what + " must be positive " + (semi ? "semidefinite" : "definite") +
                                " (a covariance); its smallest eigenvalue is " + std::to_string(lo));
}

}  // namespace

KalmanFilter::KalmanFilter(KalmanParams params) : p_(std::move(params)) {
  n_ = static_cast<int>(p_.F.rows());
  m_ = static_cast<int>(p_.H.rows());
  if (n_ < 1) throw std::invalid_argument("KalmanFilter: F must be non-empty");
  if (m_ < 1) throw std::invalid_argument("KalmanFilter: H must have at least one row");
  expect(p_.F, n_, n_, "F");
  expect(p_.H, m_, n_, "H");
  expect(p_.Q, n_, n_, "Q");
  expect(p_.R, m_, m_, "R");
  expect(p_.P0, n_, n_, "P0");
  if (!p_.F.allFinite() || !p_.H.allFinite()) throw std::invalid_argument("KalmanFilter: F and H must be finite");
  // A negative or zero R would make S = H P H^T + R indefinite: the update would be refused at
  // every step and every measurement silently dropped.
  expect_covariance(p_.R, "R", false);
  expect_covariance(p_.Q, "Q", true);
  expect_covariance(p_.P0, "P0", true);
  if (p_.x0.size() == 0) p_.x0 = Eigen::VectorXd::Zero(n_);
  if (p_.x0.size() != n_) {
    throw std::invalid_argument("KalmanFilter: x0 must have " + std::to_string(n_) + " entries, got " +
                                std::to_string(p_.x0.size()));
  }
  innov_.setZero(m_);
  K_.setZero(n_, m_);
  S_.setZero(m_, m_);
  PHt_.setZero(n_, m_);
  Kt_.setZero(m_, n_);
  IKH_.setZero(n_, n_);
  nn_.setZero(n_, n_);
  mn_.setZero(m_, n_);
  // Storage for the factorisations, allocated here: compute() on an identity of the size (a
  // size-constructed LLT leaves its info unset, and moving it reads that: UBSan flags it).
  llt_.compute(Eigen::MatrixXd::Identity(m_, m_));
  reset();
}

void KalmanFilter::reset() {
  x_ = p_.x0;
  P_ = p_.P0;
}

void KalmanFilter::set_state(const Eigen::VectorXd& x, const Eigen::MatrixXd& P) {
  if (x.size() != n_ || P.rows() != n_ || P.cols() != n_) {
    throw std::invalid_argument("KalmanFilter: set_state needs a state of " + std::to_string(n_) + " and P " +
                                std::to_string(n_) + " x " + std::to_string(n_));
  }
  x_ = x;
  P_ = P;
}

void KalmanFilter::predict() {
  nn_.noalias() = p_.F * P_;
  P_.noalias() = nn_ * p_.F.transpose();  // F P F^T
  P_ += p_.Q;                             // + Q
  // x = F x through a scratch column of nn_ (no aliasing, no allocation).
  nn_.col(0).noalias() = p_.F * x_;
  x_ = nn_.col(0);
}

bool KalmanFilter::update(const Eigen::VectorXd& y) {
  if (y.size() != m_) {
    throw std::invalid_argument("KalmanFilter: measurement must have " + std::to_string(m_) + " entries, got " +
                                std::to_string(y.size()));
  }
  if (!y.allFinite()) return false;
  PHt_.noalias() = P_ * p_.H.transpose();  // P H^T
  S_.noalias() = p_.H * PHt_;
  S_ += p_.R;  // S = H P H^T + R
  llt_.compute(S_);
  if (llt_.info() != Eigen::Success) return false;
  Kt_ = PHt_.transpose();
  llt_.solveInPlace(Kt_);  // K^T = S^-1 H P
  K_ = Kt_.transpose();    // K = P H^T S^-1
  innov_ = y;
  innov_.noalias() -= p_.H * x_;  // y - H x
  x_.noalias() += K_ * innov_;
  IKH_.setIdentity();
  IKH_.noalias() -= K_ * p_.H;  // I - K H
  nn_.noalias() = IKH_ * P_;
  P_.noalias() = nn_ * IKH_.transpose();  // (I - K H) P (I - K H)^T
  mn_.noalias() = p_.R * Kt_;
  P_.noalias() += K_ * mn_;  // + K R K^T
  nn_ = P_.transpose();
  P_ += nn_;
  P_ *= 0.5;
  return true;
}

}  // namespace rgbdflow::filters

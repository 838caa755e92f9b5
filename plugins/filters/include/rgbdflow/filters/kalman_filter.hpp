// rgbdflow/filters/kalman_filter.hpp: linear Kalman filter (docs/algorithms.md §5), the baseline of the
// paper's KF rows (Tables 3-9).
//
//   predict():  x = F x,  P = F P F^T + Q
//   update(y):  S = H P H^T + R,  K = P H^T S^-1,  x = x + K (y - H x),
//               P = (I - K H) P (I - K H)^T + K R K^T          (Joseph form, stays symmetric
//                                                              positive semi-definite for any K)
// state() after update() is the filtered estimate x_{k|k}. Buffers are allocated at
// construction; predict() and update() do not allocate.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>

namespace rgbdflow::filters {

struct KalmanParams {
  Eigen::MatrixXd F, H, Q, R;  // n x n, m x n, n x n, m x m
  Eigen::VectorXd x0;          // n; empty = zero
  Eigen::MatrixXd P0;          // n x n
};

class KalmanFilter {
 public:
  // Throws std::invalid_argument on inconsistent sizes.
  explicit KalmanFilter(KalmanParams params);

  void predict();
  // Returns false (and leaves x, P unchanged) when y is not finite or S is not positive
  // definite. Throws std::invalid_argument when y has the wrong size.
  bool update(const Eigen::VectorXd& y);
  void reset();
  // Replaces x and P (an interacting multiple model's mixing); sizes must match (checked).
  void set_state(const Eigen::VectorXd& x, const Eigen::MatrixXd& P);

  const Eigen::VectorXd& state() const { return x_; }
  const Eigen::MatrixXd& covariance() const { return P_; }
  const Eigen::MatrixXd& gain() const { return K_; }                   // K of the last update
  const Eigen::MatrixXd& innovation_covariance() const { return S_; }  // S of the last update
  const KalmanParams& params() const { return p_; }
  int state_size() const { return n_; }
  int measurement_size() const { return m_; }

 private:
  KalmanParams p_;
  int n_ = 0, m_ = 0;
  Eigen::VectorXd x_, innov_;
  Eigen::MatrixXd P_, K_, S_, PHt_, Kt_, IKH_, nn_, mn_;
  Eigen::LLT<Eigen::MatrixXd> llt_;
};

}  // namespace rgbdflow::filters

// Tests of the motion models (constant velocity, paper eqs. 16-21; constant acceleration) and of
// their default tunings.
#include <rgbdflow/filters/kalman_filter.hpp>
#include <rgbdflow/filters/motion_model.hpp>
#include <rgbdflow/filters/robust_hinf_filter.hpp>

#include <Eigen/Cholesky>

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace rgbdflow::filters {
namespace {

TEST(ConstantVelocityModel, TransitionMovesPositionByVelocityTimesDt) {
  const auto m = make_constant_velocity_model(0.04, 1.0, 0.01);
  Eigen::VectorXd s(6);
  s << 1, 2, 3, 0.5, -1, 2;
  const Eigen::VectorXd n = m.F * s;
  EXPECT_DOUBLE_EQ(n(0), 1.02);
  EXPECT_DOUBLE_EQ(n(1), 1.96);
  EXPECT_DOUBLE_EQ(n(2), 3.08);
  EXPECT_EQ(n.tail<3>(), s.tail<3>());
  EXPECT_EQ(m.H * s, s.head<3>());
  EXPECT_DOUBLE_EQ(m.R(1, 1), 1e-4);
}

TEST(ConstantVelocityModel, ProcessNoiseIsTheIntegralOfWhiteAcceleration) {
  // Q = int_0^dt Phi(s) G q G^T Phi(s)^T ds, Phi(s) = [[1, s], [0, 1]], G = [0, 1]^T,
  // evaluated with Simpson's rule (exact for this quadratic integrand).
  const double dt = 0.1, q = 2.0;
  const auto m = make_constant_velocity_model(dt, q, 0.01);
  Eigen::Matrix2d integral = Eigen::Matrix2d::Zero();
  const int steps = 10;
  for (int i = 0; i <= steps; ++i) {
    const double s = dt * i / steps;
    const Eigen::Vector2d v(s, 1.0);  // Phi(s) G
    const double w = (i == 0 || i == steps) ? 1 : (i % 2 ? 4 : 2);
    integral += w * q * v * v.transpose();
  }
  integral *= dt / steps / 3.0;
  for (int axis = 0; axis < 3; ++axis) {
    EXPECT_NEAR(m.Q(axis, axis), integral(0, 0), 1e-15);
    EXPECT_NEAR(m.Q(axis, axis + 3), integral(0, 1), 1e-15);
    EXPECT_NEAR(m.Q(axis + 3, axis), integral(1, 0), 1e-15);
    EXPECT_NEAR(m.Q(axis + 3, axis + 3), integral(1, 1), 1e-15);
  }
  EXPECT_EQ(m.Q(0, 1), 0.0);
  EXPECT_EQ(m.Q(0, 4), 0.0);
}

TEST(ConstantVelocityModel, RejectsBadArguments) {
  EXPECT_THROW(make_constant_velocity_model(0.0, 1.0, 0.01), std::invalid_argument);
  EXPECT_THROW(make_constant_velocity_model(0.1, -1.0, 0.01), std::invalid_argument);
  EXPECT_THROW(make_constant_velocity_model(0.1, 1.0, 0.0), std::invalid_argument);
}

TEST(ConstantVelocityModel, DefaultTuningParameters) {
  const auto m = make_constant_velocity_model(0.1, 1.0, 0.01);
  const RobustHinfParams p = make_robust_hinf_params(m);
  EXPECT_EQ(p.M1, 0.01 * Eigen::MatrixXd::Identity(6, 6));
  EXPECT_EQ(p.M2, Eigen::MatrixXd::Zero(3, 6));
  EXPECT_EQ(p.N, 0.05 * Eigen::MatrixXd::Identity(6, 6));
  EXPECT_EQ(p.L, m.H);
  EXPECT_DOUBLE_EQ(p.theta, 0.5);
  EXPECT_DOUBLE_EQ(p.alpha, 0.1);
  RobustHinfFilter f(p);
  EXPECT_NEAR(f.pt_max(), 20.0, 1e-12);  // 0.5 * 0.1 / 0.05^2
}

TEST(ConstantVelocityModel, DefaultFiltersTrackAConstantVelocityTarget) {
  // Straight line at (0.3, -0.2, 0.05) m/s, 30 Hz, 1 cm noise per axis. Both filters must beat
  // the raw measurements and recover the velocity.
  const double dt = 1.0 / 30.0, sigma = 0.01;
  const auto m = make_constant_velocity_model(dt, 1e-4, sigma);
  RobustHinfFilter rf(make_robust_hinf_params(m));
  KalmanFilter kf(make_kalman_params(m));
  const Eigen::Vector3d p0(1.0, 2.0, 0.3), v(0.3, -0.2, 0.05);
  std::mt19937 rng(11);
  std::normal_distribution<double> g(0.0, sigma);
  double rf_sq = 0, kf_sq = 0, raw_sq = 0;
  int count = 0;
  for (int k = 0; k < 3000; ++k) {
    const Eigen::Vector3d truth = p0 + v * (k * dt);
    const Eigen::VectorXd y = truth + Eigen::Vector3d(g(rng), g(rng), g(rng));
    rf.step(y);
    if (k > 0) kf.predict();
    kf.update(y);
    ASSERT_TRUE(rf.status().ok()) << describe_conditions(rf.status().failed);
    if (k >= 300) {
      rf_sq += (rf.state().head<3>() - (truth + v * dt)).squaredNorm();  // rf predicts x_{k+1}
      kf_sq += (kf.state().head<3>() - truth).squaredNorm();
      raw_sq += (y - truth).squaredNorm();
      ++count;
    }
  }
  EXPECT_LT(std::sqrt(rf_sq / count), 0.5 * std::sqrt(raw_sq / count));
  EXPECT_LT(std::sqrt(kf_sq / count), 0.5 * std::sqrt(raw_sq / count));
  EXPECT_LT((rf.state().tail<3>() - v).norm(), 0.04);
  EXPECT_LT((kf.state().tail<3>() - v).norm(), 0.04);
}

// exp(M) by scaling and squaring of a Taylor series (a second, independent formulation of the
// discretisation).
Eigen::MatrixXd expm(const Eigen::MatrixXd& M) {
  int squarings = 0;
  double norm = M.cwiseAbs().rowwise().sum().maxCoeff();
  while (norm > 0.1) {
    norm /= 2;
    ++squarings;
  }
  const Eigen::MatrixXd A = M / std::pow(2.0, squarings);
  Eigen::MatrixXd term = Eigen::MatrixXd::Identity(M.rows(), M.cols()), sum = term;
  for (int k = 1; k <= 20; ++k) {
    term = term * A / k;
    sum += term;
  }
  for (int i = 0; i < squarings; ++i) sum = sum * sum;
  return sum;
}

TEST(ConstantAccelerationModel, HandDerivedTransitionAndProcessNoise) {
  // dt = 0.1 s, q = 2 m^2/s^5: F = [[1, 0.1, 0.005], [0, 1, 0.1], [0, 0, 1]] per axis;
  // Q = q [[dt^5/20, dt^4/8, dt^3/6], [dt^4/8, dt^3/3, dt^2/2], [dt^3/6, dt^2/2, dt]]
  //   = [[1e-6, 2.5e-5, 3.333...e-4], [2.5e-5, 6.666...e-4, 1e-2], [3.333...e-4, 1e-2, 0.2]].
  const auto m = make_constant_acceleration_model(0.1, 2.0, 0.01);
  ASSERT_EQ(m.F.rows(), 9);
  ASSERT_EQ(m.Q.rows(), 9);
  ASSERT_EQ(m.H.cols(), 9);
  EXPECT_EQ(m.kind, MotionModelKind::kConstantAcceleration);
  EXPECT_EQ(m.state_size(), 9);
  const double F1[3][3] = {{1, 0.1, 0.005}, {0, 1, 0.1}, {0, 0, 1}};
  const double Q1[3][3] = {{1e-6, 2.5e-5, 2.0 / 6000}, {2.5e-5, 2.0 / 3000, 1e-2}, {2.0 / 6000, 1e-2, 0.2}};
  for (int axis = 0; axis < 3; ++axis) {
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) {
        EXPECT_NEAR(m.F(3 * i + axis, 3 * j + axis), F1[i][j], 1e-15);
        EXPECT_NEAR(m.Q(3 * i + axis, 3 * j + axis), Q1[i][j], 1e-15);
      }
    }
  }
  // No coupling between axes.
  EXPECT_EQ(m.F(0, 4), 0.0);
  EXPECT_EQ(m.Q(0, 1), 0.0);
  EXPECT_EQ(m.Q(0, 7), 0.0);
  Eigen::VectorXd s(9);
  s << 1, 2, 3, 0.5, -1, 2, 0.2, 0.4, -2;
  EXPECT_EQ(m.H * s, s.head<3>());
  EXPECT_DOUBLE_EQ(m.R(2, 2), 1e-4);
}

TEST(ConstantAccelerationModel, MatchesVanLoanByNumericMatrixExponential) {
  // Per axis: continuous system d[p v a]/dt = A [p v a] + G w, A = [[0,1,0],[0,0,1],[0,0,0]],
  // G = [0 0 1]^T, E[w w^T] = q delta. Van Loan: C = dt [[-A, G q G^T], [0, A^T]],
  // E = exp(C) = [[., E12], [0, E22]]: F = E22^T, Q = F E12.
  const double dt = 1.0 / 30.0, q = 3.7;
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  A(0, 1) = A(1, 2) = 1;
  const Eigen::Vector3d G(0, 0, 1);
  Eigen::MatrixXd C = Eigen::MatrixXd::Zero(6, 6);
  C.topLeftCorner(3, 3) = -A * dt;
  C.topRightCorner(3, 3) = G * q * G.transpose() * dt;
  C.bottomRightCorner(3, 3) = A.transpose() * dt;
  const Eigen::MatrixXd E = expm(C);
  const Eigen::Matrix3d F = E.bottomRightCorner(3, 3).transpose();
  const Eigen::Matrix3d Q = F * E.topRightCorner(3, 3);
  const auto m = make_constant_acceleration_model(dt, q, 0.01);
  for (int axis = 0; axis < 3; ++axis) {
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) {
        EXPECT_NEAR(m.F(3 * i + axis, 3 * j + axis), F(i, j), 1e-14);
        EXPECT_NEAR(m.Q(3 * i + axis, 3 * j + axis), Q(i, j), 1e-12 * std::abs(Q(i, j)) + 1e-20);
      }
    }
  }
  // Q is positive definite; Finv is the inverse of F.
  EXPECT_EQ(Eigen::LLT<Eigen::MatrixXd>(m.Q).info(), Eigen::Success);
  EXPECT_TRUE((m.Finv * m.F).isApprox(Eigen::MatrixXd::Identity(9, 9), 1e-15));
}

TEST(ConstantVelocityModel, MatchesVanLoanByNumericMatrixExponentialAndInverts) {
  // The same second formulation for the CV model (A = [[0,1],[0,0]], G = [0 1]^T).
  const double dt = 1.0 / 30.0, q = 0.7;
  Eigen::Matrix2d A = Eigen::Matrix2d::Zero();
  A(0, 1) = 1;
  const Eigen::Vector2d G(0, 1);
  Eigen::MatrixXd C = Eigen::MatrixXd::Zero(4, 4);
  C.topLeftCorner(2, 2) = -A * dt;
  C.topRightCorner(2, 2) = G * q * G.transpose() * dt;
  C.bottomRightCorner(2, 2) = A.transpose() * dt;
  const Eigen::MatrixXd E = expm(C);
  const Eigen::Matrix2d F = E.bottomRightCorner(2, 2).transpose();
  const Eigen::Matrix2d Q = F * E.topRightCorner(2, 2);
  const auto m = make_constant_velocity_model(dt, q, 0.01);
  EXPECT_EQ(m.kind, MotionModelKind::kConstantVelocity);
  for (int i = 0; i < 2; ++i) {
    for (int j = 0; j < 2; ++j) {
      EXPECT_NEAR(m.F(3 * i, 3 * j), F(i, j), 1e-14);
      EXPECT_NEAR(m.Q(3 * i + 1, 3 * j + 1), Q(i, j), 1e-12 * std::abs(Q(i, j)));
    }
  }
  EXPECT_TRUE((m.Finv * m.F).isApprox(Eigen::MatrixXd::Identity(6, 6), 1e-15));
}

TEST(ConstantAccelerationModel, RejectsBadArgumentsAndDispatchesByKind) {
  EXPECT_THROW(make_constant_acceleration_model(0.0, 1.0, 0.01), std::invalid_argument);
  EXPECT_THROW(make_constant_acceleration_model(0.1, -1.0, 0.01), std::invalid_argument);
  EXPECT_THROW(make_constant_acceleration_model(0.1, 1.0, 0.0), std::invalid_argument);
  EXPECT_EQ(motion_state_size(MotionModelKind::kConstantVelocity), 6);
  EXPECT_EQ(motion_state_size(MotionModelKind::kConstantAcceleration), 9);
  EXPECT_EQ(make_motion_model(MotionModelKind::kConstantAcceleration, 0.1, 2.0, 0.01).Q,
            make_constant_acceleration_model(0.1, 2.0, 0.01).Q);
  EXPECT_EQ(make_motion_model(MotionModelKind::kConstantVelocity, 0.1, 2.0, 0.01).Q,
            make_constant_velocity_model(0.1, 2.0, 0.01).Q);
}

TEST(ConstantAccelerationModel, DefaultTuningParametersHaveTheStateSize) {
  const auto m = make_constant_acceleration_model(0.1, 1.0, 0.01);
  const RobustHinfParams p = make_robust_hinf_params(m);
  EXPECT_EQ(p.M1, 0.01 * Eigen::MatrixXd::Identity(9, 9));
  EXPECT_EQ(p.N, 0.05 * Eigen::MatrixXd::Identity(9, 9));
  EXPECT_EQ(p.L, m.H);
  EXPECT_EQ(p.S1.rows(), 9);
  EXPECT_EQ(p.x0.size(), 9);
  const KalmanParams k = make_kalman_params(m, 2.0);
  EXPECT_EQ(k.P0, 2.0 * Eigen::MatrixXd::Identity(9, 9));
  EXPECT_EQ(k.x0.size(), 9);
  RobustHinfFilter rf(p);  // both filters accept the 9-state model
  KalmanFilter kf(k);
  EXPECT_EQ(rf.state_size(), 9);
  EXPECT_EQ(kf.state_size(), 9);
}

TEST(ConstantAccelerationModel, FiltersTrackAConstantAccelerationTargetWithoutLag) {
  // A parabola, a = (0.04, -0.03, 0.01) m/s^2, 30 Hz, 1 cm noise per axis, 100 s. A constant
  // acceleration is in the CA model's null space of the process noise: the mean error of both
  // filters tends to 0, while the CV filters lag (see track_filter_motion_test.cpp for the
  // analytic CV lag). Both CA filters must beat the raw measurements and recover a on average.
  const double dt = 1.0 / 30.0, sigma = 0.01;
  const auto m = make_constant_acceleration_model(dt, 1e-3, sigma);
  RobustHinfFilter rf(make_robust_hinf_params(m));
  KalmanFilter kf(make_kalman_params(m));
  const Eigen::Vector3d p0(1.0, 2.0, 0.3), v0(0.3, -0.2, 0.05), a(0.04, -0.03, 0.01);
  auto truth = [&](double t) -> Eigen::Vector3d { return p0 + v0 * t + 0.5 * a * t * t; };
  std::mt19937 rng(12);
  std::normal_distribution<double> g(0.0, sigma);
  double rf_sq = 0, kf_sq = 0, raw_sq = 0;
  Eigen::Vector3d kf_mean = Eigen::Vector3d::Zero(), kf_a = Eigen::Vector3d::Zero(), rf_a = Eigen::Vector3d::Zero();
  int count = 0;
  for (int k = 0; k < 3000; ++k) {
    const double t = k * dt;
    const Eigen::VectorXd y = truth(t) + Eigen::Vector3d(g(rng), g(rng), g(rng));
    rf.step(y);
    if (k > 0) kf.predict();
    kf.update(y);
    ASSERT_TRUE(rf.status().ok()) << k << ": " << describe_conditions(rf.status().failed);
    if (k >= 600) {
      rf_sq += (rf.state().head<3>() - truth(t + dt)).squaredNorm();  // rf predicts x_{k+1}
      kf_sq += (kf.state().head<3>() - truth(t)).squaredNorm();
      kf_mean += kf.state().head<3>() - truth(t);
      kf_a += kf.state().segment<3>(6);
      rf_a += rf.state().segment<3>(6);
      raw_sq += (y - truth(t)).squaredNorm();
      ++count;
    }
  }
  EXPECT_LT(std::sqrt(rf_sq / count), 0.5 * std::sqrt(raw_sq / count));
  EXPECT_LT(std::sqrt(kf_sq / count), 0.5 * std::sqrt(raw_sq / count));
  EXPECT_LT((kf_mean / count).norm(), 1e-3);
  // The acceleration estimate is noisy (q is small, so are its gains) but unbiased.
  EXPECT_LT((kf_a / count - a).norm(), 0.005);
  EXPECT_LT((rf_a / count - a).norm(), 0.005);
}

}  // namespace
}  // namespace rgbdflow::filters

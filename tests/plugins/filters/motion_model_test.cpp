// Tests of the constant-velocity model (paper eqs. 16-21) and of its default tunings.
#include <rgbdflow/filters/kalman_filter.hpp>
#include <rgbdflow/filters/motion_model.hpp>
#include <rgbdflow/filters/robust_hinf_filter.hpp>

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

}  // namespace
}  // namespace rgbdflow::filters

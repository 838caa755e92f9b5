// Tests of KalmanFilter against hand-derived values and the standard-form update.
#include <rgbdflow/filters/kalman_filter.hpp>

#include "alloc_counter.hpp"

#include <gtest/gtest.h>

#include <limits>

#include <Eigen/Dense>

#include <cmath>
#include <random>

namespace rgbdflow::filters {
namespace {

KalmanParams scalar(double q, double r, double p0, double x0) {
  KalmanParams p;
  p.F = Eigen::MatrixXd::Ones(1, 1);
  p.H = Eigen::MatrixXd::Ones(1, 1);
  p.Q = q * Eigen::MatrixXd::Ones(1, 1);
  p.R = r * Eigen::MatrixXd::Ones(1, 1);
  p.P0 = p0 * Eigen::MatrixXd::Ones(1, 1);
  p.x0 = x0 * Eigen::VectorXd::Ones(1);
  return p;
}

TEST(KalmanFilter, FirstUpdateByHand) {
  // P0 = 4, R = 1: K = 4/5, x = 0 + 0.8 * 2 = 1.6, P = (1 - 0.8)^2 4 + 0.8^2 = 0.8.
  KalmanFilter f(scalar(0.1, 1.0, 4.0, 0.0));
  ASSERT_TRUE(f.update(Eigen::VectorXd::Constant(1, 2.0)));
  EXPECT_NEAR(f.gain()(0, 0), 0.8, 1e-15);
  EXPECT_NEAR(f.state()(0), 1.6, 1e-15);
  EXPECT_NEAR(f.covariance()(0, 0), 0.8, 1e-15);
  f.predict();  // P = 0.9
  EXPECT_NEAR(f.covariance()(0, 0), 0.9, 1e-15);
  EXPECT_NEAR(f.state()(0), 1.6, 1e-15);
}

TEST(KalmanFilter, RandomWalkReachesAnalyticSteadyStateGain) {
  // Random walk x+ = x + w, y = x + v: the steady prior variance solves Pp^2 - q Pp - q r = 0,
  // Pp = (q + sqrt(q^2 + 4 q r)) / 2, K = Pp / (Pp + r), filtered P = K r.
  const double q = 0.01, r = 0.25;
  const double Pp = 0.5 * (q + std::sqrt(q * q + 4 * q * r));
  const double K = Pp / (Pp + r);
  KalmanFilter f(scalar(q, r, 100.0, 0.0));
  std::mt19937 rng(1);
  std::normal_distribution<double> g(0.0, 1.0);
  f.update(Eigen::VectorXd::Constant(1, g(rng)));
  for (int k = 0; k < 2000; ++k) {
    f.predict();
    f.update(Eigen::VectorXd::Constant(1, g(rng)));
  }
  EXPECT_NEAR(f.gain()(0, 0), K, 1e-12);
  EXPECT_NEAR(f.covariance()(0, 0), K * r, 1e-12);
}

TEST(KalmanFilter, JosephFormAgreesWithStandardForm) {
  std::mt19937 rng(5);
  std::normal_distribution<double> g(0.0, 1.0);
  const auto rnd = [&](int r, int c) {
    Eigen::MatrixXd m(r, c);
    for (int i = 0; i < r; ++i)
      for (int j = 0; j < c; ++j) m(i, j) = g(rng);
    return m;
  };
  KalmanParams p;
  p.F = Eigen::MatrixXd::Identity(4, 4) + 0.1 * rnd(4, 4);
  p.H = rnd(2, 4);
  const Eigen::MatrixXd A = 0.2 * rnd(4, 4);
  p.Q = A * A.transpose() + 1e-3 * Eigen::MatrixXd::Identity(4, 4);
  const Eigen::MatrixXd B = rnd(2, 2);
  p.R = B * B.transpose() + 0.1 * Eigen::MatrixXd::Identity(2, 2);
  p.P0 = 2.0 * Eigen::MatrixXd::Identity(4, 4);
  p.x0 = rnd(4, 1);
  KalmanFilter f(p);
  Eigen::MatrixXd P = p.P0;
  Eigen::VectorXd x = p.x0;
  for (int k = 0; k < 50; ++k) {
    if (k > 0) {
      f.predict();
      x = p.F * x;
      P = p.F * P * p.F.transpose() + p.Q;
    }
    const Eigen::VectorXd y = rnd(2, 1);
    ASSERT_TRUE(f.update(y));
    const Eigen::MatrixXd K = P * p.H.transpose() * (p.H * P * p.H.transpose() + p.R).inverse();
    x = x + K * (y - p.H * x);
    P = (Eigen::MatrixXd::Identity(4, 4) - K * p.H) * P;  // standard form
    EXPECT_LT((f.gain() - K).norm(), 1e-10 * K.norm()) << k;
    EXPECT_LT((f.state() - x).norm(), 1e-10 * (1 + x.norm())) << k;
    EXPECT_LT((f.covariance() - P).norm(), 1e-10 * P.norm()) << k;
  }
}

TEST(KalmanFilter, RejectsCovariancesThatAreNotCovariances) {
  // A negative R would make S indefinite: every update refused, every measurement dropped.
  const auto message = [](const KalmanParams& p) {
    try {
      KalmanFilter f(p);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_EQ(message(scalar(0.1, -1.0, 4.0, 0.0)),
            "KalmanFilter: R must be positive definite (a covariance); its smallest eigenvalue is -1.000000");
  EXPECT_EQ(message(scalar(0.1, 0.0, 4.0, 0.0)).rfind("KalmanFilter: R must be positive definite", 0), 0u);
  EXPECT_EQ(message(scalar(-0.1, 1.0, 4.0, 0.0)).rfind("KalmanFilter: Q must be positive semidefinite", 0), 0u);
  EXPECT_EQ(message(scalar(0.1, 1.0, -4.0, 0.0)).rfind("KalmanFilter: P0 must be positive semidefinite", 0), 0u);
  EXPECT_EQ(message(scalar(0.1, std::numeric_limits<double>::infinity(), 4.0, 0.0)), "KalmanFilter: R must be finite");
  KalmanParams p = scalar(0.1, 1.0, 4.0, 0.0);
  p.R = (Eigen::MatrixXd(2, 2) << 1, 0.5, 0, 1).finished();
  p.H = Eigen::MatrixXd::Ones(2, 1);
  EXPECT_EQ(message(p), "KalmanFilter: R must be symmetric (a covariance)");
  // Q = 0 (no process noise) is a covariance.
  EXPECT_EQ(message(scalar(0.0, 1.0, 0.0, 0.0)), "accepted");
}

TEST(KalmanFilter, RejectsBadMeasurements) {
  KalmanFilter f(scalar(0.1, 1.0, 4.0, 0.0));
  EXPECT_FALSE(f.update(Eigen::VectorXd::Constant(1, std::nan(""))));
  EXPECT_EQ(f.state()(0), 0.0);
  EXPECT_THROW(f.update(Eigen::VectorXd::Zero(2)), std::invalid_argument);
  KalmanParams p = scalar(0.1, 1.0, 4.0, 0.0);
  p.P0 = Eigen::MatrixXd::Ones(2, 2);
  try {
    KalmanFilter bad(p);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "KalmanFilter: P0 must be 1x1, got 2x2");
  }
}

TEST(KalmanFilter, PredictAndUpdateDoNotAllocate) {
  KalmanParams p;
  p.F = Eigen::MatrixXd::Identity(6, 6);
  p.F.block(0, 3, 3, 3) = 0.1 * Eigen::MatrixXd::Identity(3, 3);
  p.H = Eigen::MatrixXd::Identity(3, 6);
  p.Q = 1e-3 * Eigen::MatrixXd::Identity(6, 6);
  p.R = 1e-2 * Eigen::MatrixXd::Identity(3, 3);
  p.P0 = Eigen::MatrixXd::Identity(6, 6);
  KalmanFilter f(p);
  Eigen::VectorXd y = Eigen::VectorXd::Ones(3);
  f.update(y);
  if (!test::allocation_counting()) GTEST_SKIP() << "allocations are not counted under AddressSanitizer";
  const std::size_t before = test::allocation_count();
  for (int k = 0; k < 200; ++k) {
    f.predict();
    f.update(y);
  }
  EXPECT_EQ(test::allocation_count() - before, 0u);
}

}  // namespace
}  // namespace rgbdflow::filters

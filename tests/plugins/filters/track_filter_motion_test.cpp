// The motion models inside the track filter (track_filter.hpp): the constant-velocity model lags a
// constant acceleration by the analytic steady-state lag of its alpha-beta filter, the
// constant-acceleration model does not; the output conventions (current = F^-1 x_{k+1|k} for the
// robust filter, [p v] part of the state) hold for the 9-state model.
#include "track_filter.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace rgbdflow::filters {
namespace {

constexpr double kDt = 1.0 / 30.0;

TrackFilterConfig config(FilterKind kind, MotionModelKind model) {
  TrackFilterConfig c;
  c.kind = kind;
  c.motion_model = model;
  c.noise = NoiseModel::kFixed;
  c.measurement_sigma = 0.01;
  c.sigma_floor = 0;
  c.gate = 0;
  c.dt = kDt;
  return c;
}

// Steady-state gains (alpha, beta = K_v dt) of the per-axis CV Kalman filter with
// Q = q [[dt^3/3, dt^2/2], [dt^2/2, dt]], R = sigma^2, by iterating the 2 x 2 Riccati recursion
// written out in scalars (independent of the library).
void cv_steady_gains(double q, double sigma, double& alpha, double& beta) {
  const double T = kDt;
  double p11 = 1, p12 = 0, p22 = 1;
  double k1 = 0, k2 = 0;
  for (int i = 0; i < 20000; ++i) {
    // predict: F P F^T + Q, F = [[1, T], [0, 1]]
    const double a11 = p11 + 2 * T * p12 + T * T * p22 + q * T * T * T / 3;
    const double a12 = p12 + T * p22 + q * T * T / 2;
    const double a22 = p22 + q * T;
    const double s = a11 + sigma * sigma;
    k1 = a11 / s;
    k2 = a12 / s;
    p11 = (1 - k1) * a11;
    p12 = (1 - k1) * a12;
    p22 = a22 - k2 * a12;
  }
  alpha = k1;
  beta = k2 * T;
}

// A parabola (constant acceleration a along x), measured without noise.
Eigen::Vector3d parabola(double t, double a) { return Eigen::Vector3d(-1.0 - 0.5 * t + 0.5 * a * t * t, 0.2, 2.5); }
Eigen::Vector3d parabola_velocity(double t, double a) { return Eigen::Vector3d(-0.5 + a * t, 0, 0); }

TEST(TrackFilterMotion, KalmanCvLagsAConstantAccelerationByTheAlphaBetaLagAndCaDoesNot) {
  // The alpha-beta filter's steady-state errors for a constant acceleration a (truth - estimate):
  //   position (filtered) a T^2 (1 - alpha) / beta,   velocity a T (alpha / beta - 1/2).
  const double q = 0.1, a = 0.1;
  double alpha = 0, beta = 0;
  cv_steady_gains(q, 0.01, alpha, beta);
  const double lag_p = a * kDt * kDt * (1 - alpha) / beta;
  const double lag_v = a * kDt * (alpha / beta - 0.5);
  ASSERT_GT(lag_p, 1e-4);  // the lag is not negligible: about 0.4 mm here
  TrackFilterConfig cv = config(FilterKind::kKalman, MotionModelKind::kConstantVelocity);
  cv.accel_psd = q;
  TrackFilterConfig ca = config(FilterKind::kKalman, MotionModelKind::kConstantAcceleration);
  ca.jerk_psd = 1.0;
  TrackFilter fcv(cv), fca(ca);
  EXPECT_EQ(fcv.state_size(), 6);
  EXPECT_EQ(fca.state_size(), 9);
  for (int k = 0; k <= 360; ++k) {
    const double t = k * kDt;
    const Eigen::Vector3d y = parabola(t, a);
    const TrackOutput& ocv = fcv.step(&y);
    const TrackOutput& oca = fca.step(&y);
    if (k < 360) continue;
    EXPECT_NEAR(y.x() - ocv.x(0), lag_p, 1e-9);
    EXPECT_NEAR(parabola_velocity(t, a).x() - ocv.x(3), lag_v, 1e-8);
    EXPECT_NEAR(y.x() - oca.x(0), 0.0, 1e-7);
    EXPECT_NEAR(parabola_velocity(t, a).x() - oca.x(3), 0.0, 1e-6);
    EXPECT_NEAR(oca.x(1), 0.2, 1e-12);
  }
}

TEST(TrackFilterMotion, RobustFilterOnCaHasASmallFractionOfTheCvLag) {
  // Default robust tuning; the robust terms change the gains, so the CV lag is compared with the
  // CA one rather than with the alpha-beta formula.
  const double a = 0.1;
  TrackFilterConfig cv = config(FilterKind::kRobustHinf, MotionModelKind::kConstantVelocity);
  cv.accel_psd = 0.1;
  TrackFilterConfig ca = config(FilterKind::kRobustHinf, MotionModelKind::kConstantAcceleration);
  ca.jerk_psd = 1.0;
  TrackFilter fcv(cv), fca(ca);
  double lag_cv = 0, lag_ca = 0;
  int n = 0;
  for (int k = 0; k <= 360; ++k) {
    const double t = k * kDt;
    const Eigen::Vector3d y = parabola(t, a);
    const TrackOutput& ocv = fcv.step(&y);
    const TrackOutput& oca = fca.step(&y);
    ASSERT_TRUE(ocv.valid && oca.valid);
    if (k < 300) continue;
    lag_cv += y.x() - ocv.x(0);
    lag_ca += y.x() - oca.x(0);
    ++n;
  }
  lag_cv /= n;
  lag_ca /= n;
  EXPECT_GT(lag_cv, 1e-4);
  EXPECT_LT(std::abs(lag_ca), 0.1 * lag_cv);
  EXPECT_EQ(fca.rf_failed_steps(), 0u);
}

TEST(TrackFilterMotion, CaCurrentAndPredictedOutputsAreOneTickApart) {
  // For either filter the predicted output is F x of the current one, so from the [p v] parts alone
  // (a = (v_pred - v_cur) / dt):  p_pred - p_cur = dt v_cur + dt^2/2 a = dt (v_pred + v_cur) / 2.
  // On a noise-free parabola both also estimate the right tick.
  const double a = 0.1;
  for (FilterKind kind : {FilterKind::kRobustHinf, FilterKind::kKalman}) {
    TrackFilterConfig c = config(kind, MotionModelKind::kConstantAcceleration);
    c.jerk_psd = 1.0;
    TrackFilterConfig p = c;
    p.output_predicted = true;
    TrackFilter cur(c), pred(p);
    std::mt19937 rng(4);
    std::normal_distribution<double> n01;
    for (int k = 0; k <= 360; ++k) {
      const double t = k * kDt;
      const Eigen::Vector3d truth = parabola(t, a);
      const Eigen::Vector3d y = k < 300 ? Eigen::Vector3d(truth + 0.002 * Eigen::Vector3d(n01(rng), n01(rng), n01(rng)))
                                        : truth;  // noisy, then noise-free for the truth checks
      const bool gap = k % 50 >= 45;
      const TrackOutput oc = cur.step(gap ? nullptr : &y);
      const TrackOutput& op = pred.step(gap ? nullptr : &y);
      ASSERT_TRUE(oc.valid && op.valid);
      if (k == 0) continue;
      const Eigen::Vector3d dp = op.x.head<3>() - oc.x.head<3>();
      const Eigen::Vector3d vv = 0.5 * kDt * (op.x.tail<3>() + oc.x.tail<3>());
      ASSERT_LT((dp - vv).cwiseAbs().maxCoeff(), 1e-12) << "tick " << k;
      if (k >= 340) {
        EXPECT_LT((oc.x.head<3>() - truth).norm(), 2e-4) << "tick " << k;
        EXPECT_LT((op.x.head<3>() - parabola(t + kDt, a)).norm(), 2e-4) << "tick " << k;
        EXPECT_LT((oc.x.tail<3>() - parabola_velocity(t, a)).norm(), 5e-3) << "tick " << k;
      }
      // The output covariance is the [p v] block: symmetric and positive definite.
      ASSERT_LT((oc.P - oc.P.transpose()).cwiseAbs().maxCoeff(), 1e-12);
      ASSERT_EQ(Eigen::LLT<Matrix6d>(oc.P).info(), Eigen::Success);
    }
  }
}

TEST(TrackFilterMotion, CaTrackStartsAtTheMeasurementWithTheInitialCovariance) {
  TrackFilterConfig c = config(FilterKind::kKalman, MotionModelKind::kConstantAcceleration);
  c.init_position_sigma = 0.03;
  c.init_velocity_sigma = 0.4;
  c.init_acceleration_sigma = 2.0;
  TrackFilter f(c);
  const Eigen::Vector3d y(0.1, 0.2, 2.0);
  const TrackOutput& o = f.step(&y);
  ASSERT_TRUE(o.valid && o.initialised);
  EXPECT_EQ(o.x.head<3>(), y);
  EXPECT_TRUE(o.x.tail<3>().isZero());
  Matrix6d P0 = Matrix6d::Zero();
  P0.diagonal() << 9e-4, 9e-4, 9e-4, 0.16, 0.16, 0.16;
  EXPECT_TRUE(o.P.isApprox(P0, 1e-15));
  // The second tick (KF): prior P = F P0 F^T + Q, with the acceleration variance 4 entering the
  // velocity variance as dt^2 4 and the position variance as (dt^2/2)^2 4.
  const TrackOutput& o2 = f.step(nullptr);
  const double T = kDt, q = c.jerk_psd;
  const double pvv = 0.16 + T * T * 4.0 + q * T * T * T / 3;
  const double ppp = 9e-4 + T * T * 0.16 + T * T * T * T / 4 * 4.0 + q * std::pow(T, 5) / 20;
  EXPECT_NEAR(o2.P(3, 3), pvv, 1e-15);
  EXPECT_NEAR(o2.P(0, 0), ppp, 1e-15);
  c.init_acceleration_sigma = 0;
  EXPECT_THROW(TrackFilter{c}, std::invalid_argument);
  c.init_acceleration_sigma = 1;
  c.jerk_psd = -1;
  EXPECT_THROW(TrackFilter{c}, std::invalid_argument);
}

TEST(TrackFilterMotion, CaCoastsAlongTheParabolaWhereCvDrifts) {
  // 1 s without measurements after 10 s on a parabola (a = 0.4 m/s^2): the CA prediction stays on
  // the parabola; CV continues on the tangent, a t^2 / 2 = 0.2 m off after 1 s (less its lag).
  const double a = 0.4;
  TrackFilterConfig cv = config(FilterKind::kKalman, MotionModelKind::kConstantVelocity);
  TrackFilterConfig ca = config(FilterKind::kKalman, MotionModelKind::kConstantAcceleration);
  TrackFilter fcv(cv), fca(ca);
  for (int k = 0; k <= 330; ++k) {
    const double t = k * kDt;
    const Eigen::Vector3d y = parabola(t, a);
    const bool gap = k > 300;
    const TrackOutput& ocv = fcv.step(gap ? nullptr : &y);
    const TrackOutput& oca = fca.step(gap ? nullptr : &y);
    if (k == 330) {
      EXPECT_LT(std::abs(oca.x(0) - y.x()), 1e-3);
      EXPECT_GT(std::abs(ocv.x(0) - y.x()), 0.15);
    }
  }
}

}  // namespace
}  // namespace rgbdflow::filters

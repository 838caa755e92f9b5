// Tests of RobustHinfFilter against docs/algorithms.md §4 (DC-motor reference), a second formulation
// written here directly from the equations, and the Pt-divergence remedy.
#include <rgbdflow/filters/motion_model.hpp>
#include <rgbdflow/filters/robust_hinf_filter.hpp>

#include "alloc_counter.hpp"

#include <gtest/gtest.h>

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>

namespace rgbdflow::filters {
namespace {

void expect_rel(double actual, double expected, double rel) {
  EXPECT_NEAR(actual, expected, rel * std::abs(expected)) << "expected " << expected;
}

RobustHinfParams dc_motor() {
  RobustHinfParams p;
  p.F.resize(2, 2);
  p.F << 1, 0.0998002664002132, 0, 0.9960079893439915;
  p.H.resize(1, 2);
  p.H << 1, 0;
  p.Q.resize(2, 2);
  p.Q << 1.931605029083765e-07, 3.6223608655939544e-06, 3.6223608655939544e-06, 6.793054502871438e-05;
  p.R = Eigen::MatrixXd::Ones(1, 1);
  p.M1 = Eigen::MatrixXd::Identity(2, 2);
  p.M2 = Eigen::MatrixXd::Zero(1, 2);
  p.N = 1e-5 * Eigen::MatrixXd::Identity(2, 2);
  p.L = 1e-3 * Eigen::MatrixXd::Identity(2, 2);
  p.theta = 0.6;
  p.alpha = 0.1;
  p.eps = 1e-8;
  p.S1 = 1e4 * Eigen::MatrixXd::Identity(2, 2);
  p.S2 = 1e4 * Eigen::MatrixXd::Identity(2, 2);
  p.x0 = Eigen::VectorXd::Zero(2);
  p.pt_bound_fraction = 0;  // the pure recursion
  return p;
}

TEST(RobustHinfFilter, DcMotorReferenceOfAlgorithmsMd) {
  RobustHinfFilter f(dc_motor());
  const Eigen::VectorXd y = Eigen::VectorXd::Zero(1);
  f.step(y);
  expect_rel(f.gain()(0, 0), 0.9999103688, 1e-9);
  expect_rel(f.gain()(1, 0), -1.002211216e-06, 1e-9);
  expect_rel(f.covariance()(0, 0), 101.0607129, 1e-9);
  expect_rel(f.covariance()(1, 1), 9956.462256, 1e-9);
  for (int k = 2; k <= 10; ++k) f.step(y);
  expect_rel(f.gain()(0, 0), 0.4771965485, 1e-9);
  expect_rel(f.gain()(1, 0), 0.6028531379, 1e-9);
  for (int k = 11; k <= 101; ++k) f.step(y);
  expect_rel(f.gain()(0, 0), 0.3546673919, 1e-9);
  expect_rel(f.gain()(1, 0), 0.2494437682, 1e-9);
  expect_rel(f.covariance()(0, 0), 0.4919829562, 1e-9);
  expect_rel(f.covariance()(1, 1), 1.339691903, 1e-9);
  EXPECT_EQ(f.report().failed_steps, 0u);
  EXPECT_EQ(f.report().steps, 101u);
}

TEST(RobustHinfFilter, DefaultPtBoundLeavesDcMotorReferenceUnchanged) {
  RobustHinfParams p = dc_motor();
  p.pt_bound_fraction = 0.5;  // pt_max = 0.5 * 0.1 / 1e-10 = 5e8, never reached in 101 steps
  RobustHinfFilter f(p);
  for (int k = 1; k <= 101; ++k) f.step(Eigen::VectorXd::Zero(1));
  EXPECT_DOUBLE_EQ(f.pt_max(), 5e8);
  EXPECT_EQ(f.report().pt_bounded_steps, 0u);
  expect_rel(f.gain()(0, 0), 0.3546673919, 1e-9);
  expect_rel(f.covariance()(1, 1), 1.339691903, 1e-9);
}

// Second formulation: the recursion of docs/algorithms.md §4 written literally with fixed-size
// matrices and explicit inverses (R2 = R1^-1 Ra R1^-T as defined, no simplification).
template <int n, int m, int p, int q>
struct Reference {
  using Mnn = Eigen::Matrix<double, n, n>;
  Mnn F, Q, P, Pt, S1, S2;
  Eigen::Matrix<double, m, n> H;
  Eigen::Matrix<double, m, m> R;
  Eigen::Matrix<double, n, p> M1;
  Eigen::Matrix<double, m, p> M2;
  Eigen::Matrix<double, q, n> N;
  Mnn L;
  double theta, a, eps;
  Eigen::Matrix<double, n, 1> x;
  Eigen::Matrix<double, n, m> G;

  // The filter's parameters, its initial P, Pt and a zero state.
  static Reference from(const RobustHinfParams& r) {
    Reference ref;
    ref.F = r.F;
    ref.Q = r.Q;
    ref.H = r.H;
    ref.R = r.R;
    ref.M1 = r.M1;
    ref.M2 = r.M2;
    ref.N = r.N;
    ref.L = r.L;
    ref.theta = r.theta;
    ref.a = r.alpha;
    ref.eps = r.eps;
    ref.P = r.S1;
    ref.Pt = r.S2;
    ref.x.setZero();
    return ref;
  }

  void step(const Eigen::Matrix<double, m, 1>* y) {
    const Mnn I = Mnn::Identity();
    const Mnn R11 = Q + a * M1 * M1.transpose();
    const Eigen::Matrix<double, n, m> R12 = a * M1 * M2.transpose();
    const Eigen::Matrix<double, m, m> R22 = R + a * M2 * M2.transpose();
    const Mnn Ra = (Pt.inverse() - N.transpose() * N / a).inverse();
    const Mnn R1 = Ra * F.transpose();
    const Mnn R2 = R1.inverse() * Ra * R1.inverse().transpose();
    const Mnn F1 = F + R11 * R1.inverse();
    const Eigen::Matrix<double, m, n> H1 = H + R12.transpose() * R1.inverse();
    const Mnn T = (P.inverse() - theta * theta * L.transpose() * L).inverse();
    const Eigen::Matrix<double, m, m> Rt = H1 * T * H1.transpose() + R12.transpose() * R2 * R12 + R22;
    const Eigen::Matrix<double, n, m> A = F1 * T * H1.transpose() + R11 * R2 * R12 + R12;
    Mnn Pn = F1 * T * F1.transpose() + R11 + R11 * R2 * R11.transpose() + eps * I;
    if (y) {
      G = A * Rt.inverse();
      const Mnn Fh = F1 - G * H1;
      x = Fh * x + G * (*y);
      Pn -= A * Rt.inverse() * A.transpose();
    } else {
      G.setZero();
      x = F1 * x;
    }
    const Eigen::Matrix<double, q, q> W = a * Eigen::Matrix<double, q, q>::Identity() - N * Pt * N.transpose();
    const Mnn Ptn =
        F * Pt * F.transpose() + F * Pt * N.transpose() * W.inverse() * N * Pt * F.transpose() + R11 + eps * I;
    P = Pn;
    Pt = Ptn;
  }
};

double rel_diff(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return (a - b).norm() / std::max(b.norm(), 1e-300);
}

TEST(RobustHinfFilter, MatchesSecondFormulationOnDcMotor) {
  const RobustHinfParams p = dc_motor();
  auto ref = Reference<2, 1, 2, 2>::from(p);
  RobustHinfFilter f(p);
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, 1.0);
  for (int k = 1; k <= 200; ++k) {
    Eigen::Matrix<double, 1, 1> y;
    y << std::sin(0.05 * k) + noise(rng);
    f.step(Eigen::VectorXd(y));
    ref.step(&y);
    ASSERT_LT(rel_diff(f.gain(), ref.G), 1e-9) << "step " << k;
    ASSERT_LT(rel_diff(f.covariance(), ref.P), 1e-9) << "step " << k;
    ASSERT_LT(rel_diff(f.pt(), ref.Pt), 1e-9) << "step " << k;
    ASSERT_LT(rel_diff(f.state(), ref.x), 1e-9) << "step " << k;
  }
  EXPECT_EQ(f.report().failed_steps, 0u);
}

TEST(RobustHinfFilter, MatchesSecondFormulationOnRandom3State2Measurement) {
  std::mt19937 rng(42);
  std::normal_distribution<double> g(0.0, 1.0);
  const auto rnd = [&](int r, int c) {
    Eigen::MatrixXd m(r, c);
    for (int i = 0; i < r; ++i)
      for (int j = 0; j < c; ++j) m(i, j) = g(rng);
    return m;
  };
  RobustHinfParams p;
  // A stable F: 0.97 times a random rotation.
  const Eigen::MatrixXd Fq = Eigen::HouseholderQR<Eigen::MatrixXd>(rnd(3, 3)).householderQ();
  p.F = 0.97 * Fq;
  p.H = rnd(2, 3);
  const Eigen::MatrixXd Bq = 0.1 * rnd(3, 3);
  p.Q = Bq * Bq.transpose() + 0.01 * Eigen::MatrixXd::Identity(3, 3);
  const Eigen::MatrixXd Br = 0.3 * rnd(2, 2);
  p.R = Br * Br.transpose() + 0.05 * Eigen::MatrixXd::Identity(2, 2);
  p.M1 = 0.1 * rnd(3, 2);
  p.M2 = 0.1 * rnd(2, 2);
  p.N = 0.05 * rnd(2, 3);
  p.L = 0.1 * rnd(3, 3);
  p.theta = 0.5;
  p.alpha = 0.5;
  p.eps = 1e-8;
  p.S1 = Eigen::MatrixXd::Identity(3, 3);
  p.S2 = 5 * Eigen::MatrixXd::Identity(3, 3);
  p.x0 = Eigen::VectorXd::Zero(3);
  p.pt_bound_fraction = 0;

  auto ref = Reference<3, 2, 2, 2>::from(p);
  RobustHinfFilter f(p);
  Eigen::Vector3d truth(1, -1, 0.5);
  double worst = 0;
  for (int k = 1; k <= 200; ++k) {
    truth = p.F * truth + 0.1 * Eigen::Vector3d(g(rng), g(rng), g(rng));
    Eigen::Vector2d y = p.H * truth + 0.2 * Eigen::Vector2d(g(rng), g(rng));
    if (k % 7 == 0) {
      f.predict_only();
      ref.step(nullptr);
    } else {
      f.step(Eigen::VectorXd(y));
      ref.step(&y);
    }
    ASSERT_TRUE(f.status().ok()) << describe_conditions(f.status().failed) << " at " << k;
    if (k % 7 != 0) {
      ASSERT_LT(rel_diff(f.gain(), ref.G), 1e-9) << "step " << k;
    }
    ASSERT_LT(rel_diff(f.covariance(), ref.P), 1e-9) << "step " << k;
    ASSERT_LT(rel_diff(f.pt(), ref.Pt), 1e-9) << "step " << k;
    ASSERT_LT(rel_diff(f.state(), ref.x), 1e-9) << "step " << k;
    if (k % 7 == 0) {
      EXPECT_EQ(f.gain().norm(), 0.0);
    }
    worst = std::max({worst, rel_diff(f.covariance(), ref.P), rel_diff(f.pt(), ref.Pt), rel_diff(f.state(), ref.x)});
  }
  std::printf("worst relative difference over 200 steps: %.3g\n", worst);
}

// Simulated robot on a sub-circular path at 30 Hz, measured with 1 cm noise, markers
// occluded for 1 s every 100 s.
struct Track {
  double dt = 1.0 / 30.0;
  Eigen::Vector3d position(int k) const {
    const double t = k * dt;
    const double r = 1.5 + 0.2 * std::sin(0.05 * t);
    return {r * std::cos(0.3 * t), r * std::sin(0.3 * t), 0.2 + 0.05 * std::sin(0.1 * t)};
  }
  bool occluded(int k) const { return (k % 3000) >= 2970; }
};

TEST(RobustHinfFilter, ConstantVelocityModelStaysValidFor100000Steps) {
  const Track track;
  const auto model = make_constant_velocity_model(track.dt, 0.5, 0.01);
  Eigen::VectorXd x0 = Eigen::VectorXd::Zero(6);
  x0.head<3>() = track.position(0);
  RobustHinfFilter f(make_robust_hinf_params(model, {}, x0));
  const Eigen::MatrixXd Nm = f.params().N;
  const double a = f.params().alpha;
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0.0, 0.01);
  double sq = 0;
  int counted = 0;
  Eigen::VectorXd y(3);
  for (int k = 0; k < 100000; ++k) {
    if (track.occluded(k)) {
      f.predict_only();
    } else {
      y = track.position(k) + Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
      f.step(y);
    }
    ASSERT_TRUE(f.status().ok()) << describe_conditions(f.status().failed) << " at step " << f.status().step;
    ASSERT_TRUE(f.state().allFinite() && f.covariance().allFinite() && f.pt().allFinite() && f.gain().allFinite())
        << "step " << k;
    if (k > 1000 && !track.occluded(k)) {
      sq += (f.state().head<3>() - track.position(k + 1)).squaredNorm();
      ++counted;
    }
  }
  EXPECT_EQ(f.report().failed_steps, 0u);
  EXPECT_GT(f.report().pt_bounded_steps, 0u);  // the remedy was needed and active
  // Eq. 38 at the end, with the margin the bound guarantees.
  const Eigen::MatrixXd W = 0.5 * a * Eigen::MatrixXd::Identity(6, 6) - Nm * f.pt() * Nm.transpose();
  EXPECT_GT(Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(W).eigenvalues().minCoeff(), -1e-12);
  // Still tracking after 100,000 steps: 3-D prediction RMS below the 1.7 cm noise RMS.
  EXPECT_LT(std::sqrt(sq / counted), 0.0173);
}

TEST(RobustHinfFilter, WithoutRemedyConstantVelocityPtDivergesAndIsReported) {
  const Track track;
  const auto model = make_constant_velocity_model(track.dt, 0.5, 0.01);
  RobustHinfTuning tuning;
  tuning.pt_bound_fraction = 0;
  RobustHinfFilter f(make_robust_hinf_params(model, tuning));
  Eigen::VectorXd y(3);
  for (int k = 0; k < 20000; ++k) {
    y = track.position(k);
    f.step(y);
    ASSERT_TRUE(f.state().allFinite() && f.covariance().allFinite() && f.pt().allFinite()) << "step " << k;
  }
  EXPECT_GT(f.report().first_failed_step, 1u);
  EXPECT_TRUE(f.report().first_failed & kAlphaBound) << describe_conditions(f.report().first_failed);
}

TEST(RobustHinfFilter, AlphaBoundFailureIsReportedAndFallbackIsTheKalmanPredictor) {
  const auto model = make_constant_velocity_model(0.1, 0.5, 0.01);
  RobustHinfTuning tuning;
  tuning.pt_bound_fraction = 0;
  tuning.s2 = 1e4;  // N S2 N^T = 0.0025 * 1e4 = 25 > a = 0.1: eq. 38 fails at step 1
  const RobustHinfParams p = make_robust_hinf_params(model, tuning);
  RobustHinfFilter f(p);
  Eigen::VectorXd y(3);
  y << 1.0, 2.0, -0.5;
  const RobustHinfStatus& s = f.step(y);
  EXPECT_EQ(s.step, 1u);
  EXPECT_EQ(s.failed, static_cast<std::uint32_t>(kAlphaBound));
  EXPECT_TRUE(s.fallback);
  EXPECT_EQ(describe_conditions(s.failed), "a I - N Pt N^T > 0");
  EXPECT_EQ(f.report().first_failed_step, 1u);

  // Kalman one-step predictor from P = S1 with R11 = Q + a M1 M1^T, R22 = R (M2 = 0).
  const Eigen::MatrixXd P = p.S1;
  const Eigen::MatrixXd R11 = p.Q + p.alpha * p.M1 * p.M1.transpose();
  const Eigen::MatrixXd K = P * p.H.transpose() * (p.H * P * p.H.transpose() + p.R).inverse();
  const Eigen::VectorXd xf = p.x0 + K * (y - p.H * p.x0);
  const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(6, 6);
  const Eigen::MatrixXd Pf = (I - K * p.H) * P;
  EXPECT_LT((f.state() - p.F * xf).norm(), 1e-12);
  EXPECT_LT((f.gain() - p.F * K).norm(), 1e-12);
  EXPECT_LT((f.covariance() - (p.F * Pf * p.F.transpose() + R11 + p.eps * I)).norm(), 1e-10);
  // Pt reset to S2 clamped to 0.5 a / n^2 = 20.
  EXPECT_LT((f.pt() - 20.0 * I).norm(), 1e-9);
  // The next step is valid again.
  EXPECT_TRUE(f.step(y).ok());
  EXPECT_FALSE(f.status().fallback);
  EXPECT_TRUE(f.state().allFinite());
}

TEST(RobustHinfFilter, ThetaPerStepStaysInsideTheExistenceBound) {
  // The DC motor with L = 0.1 I: eq. 37 needs theta < 1 / sqrt(lambda_max(L P L^T)), and
  // P = S1 = 1e4 I at the first step gives theta_max = 1 / (0.1 * 100) = 0.1, below theta = 0.6:
  // the fixed theta falls back. With theta_fraction 0.5 the first step runs at
  // theta_k = 0.5 * 0.1 = 0.05; once lambda_max(P) < (0.5 / (0.1 * 0.6))^2 = 69 the user's 0.6.
  // 40 steps: without the Pt bound (the pure recursion) Pt grows, and the reference's inverses
  // of it lose digits after that.
  RobustHinfParams p = dc_motor();
  p.L = 0.1 * Eigen::MatrixXd::Identity(2, 2);
  p.theta_fraction = 0.5;
  auto ref = Reference<2, 1, 2, 2>::from(p);
  RobustHinfFilter f(p);
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0.0, 1.0);
  int lowered = 0;
  for (int k = 1; k <= 40; ++k) {
    // The rule, evaluated here on the reference's own P: theta_k = min(theta, f / sqrt(lambda_max)).
    const double lambda_max =
        Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(ref.L * ref.P * ref.L.transpose()).eigenvalues().maxCoeff();
    ref.theta = std::min(p.theta, 0.5 / std::sqrt(lambda_max));
    Eigen::Matrix<double, 1, 1> y;
    y << std::sin(0.05 * k) + noise(rng);
    const RobustHinfStatus& s = f.step(Eigen::VectorXd(y));
    ref.step(&y);
    ASSERT_TRUE(s.ok()) << "step " << k << ": " << describe_conditions(s.failed);
    ASSERT_FALSE(s.fallback) << "step " << k;
    ASSERT_NEAR(s.theta, ref.theta, 1e-9 * ref.theta) << "step " << k;
    EXPECT_EQ(s.theta_lowered, ref.theta < p.theta) << "step " << k;
    lowered += s.theta_lowered ? 1 : 0;
    if (k == 1) {
      EXPECT_NEAR(s.theta, 0.05, 1e-15);
    }
    ASSERT_LT(rel_diff(f.gain(), ref.G), 1e-9) << "step " << k;
    ASSERT_LT(rel_diff(f.covariance(), ref.P), 1e-9) << "step " << k;
    ASSERT_LT(rel_diff(f.state(), ref.x), 1e-9) << "step " << k;
  }
  // Lowered while P was large, the user's theta once the track had converged.
  EXPECT_GT(lowered, 0);
  EXPECT_LT(lowered, 40);
  EXPECT_EQ(f.report().theta_lowered_steps, static_cast<std::uint64_t>(lowered));
  EXPECT_LE(f.report().theta_min, 0.05);
  EXPECT_EQ(f.report().failed_steps, 0u);
  EXPECT_EQ(f.status().theta, p.theta);
}

TEST(RobustHinfFilter, ThetaBoundFailureFallsBackAndIsReported) {
  RobustHinfParams p = dc_motor();
  p.L = Eigen::MatrixXd::Identity(2, 2);  // I/theta^2 = 2.78 I < S1 = 1e4 I
  p.theta_fraction = 0;                   // theta fixed (the paper's recursion, the default)
  RobustHinfFilter f(p);
  const auto& s = f.step(Eigen::VectorXd::Zero(1));
  EXPECT_TRUE(s.failed & kThetaBound);
  EXPECT_FALSE(s.failed & kAlphaBound);
  EXPECT_TRUE(s.fallback);
  EXPECT_TRUE(f.state().allFinite());
  EXPECT_TRUE(f.covariance().allFinite());
}

TEST(RobustHinfFilter, NonFiniteMeasurementIsReportedAndPredicted) {
  RobustHinfFilter f(dc_motor());
  Eigen::VectorXd y(1);
  y << std::nan("");
  const auto& s = f.step(y);
  EXPECT_TRUE(s.failed & kMeasurement);
  EXPECT_FALSE(s.measurement);
  EXPECT_TRUE(f.state().allFinite());
  EXPECT_EQ(f.gain().norm(), 0.0);
}

TEST(RobustHinfFilter, StepDoesNotAllocate) {
  const auto model = make_constant_velocity_model(1.0 / 30.0, 0.5, 0.01);
  RobustHinfTuning tuning;
  tuning.s2 = 19.0;  // the Pt bound (20) engages within a few steps: exercises the clamp
  RobustHinfFilter f(make_robust_hinf_params(model, tuning));
  Eigen::VectorXd y = Eigen::VectorXd::Ones(3);
  f.step(y);
  f.predict_only();
  if (!test::allocation_counting()) GTEST_SKIP() << "allocations are not counted under AddressSanitizer";
  const std::size_t before = test::allocation_count();
  for (int k = 0; k < 500; ++k) {
    y(0) = 0.01 * k;
    if (k % 10 == 0) {
      f.predict_only();
    } else {
      f.step(y);
    }
  }
  EXPECT_EQ(test::allocation_count() - before, 0u);
  EXPECT_GT(f.report().pt_bounded_steps, 0u);
  EXPECT_EQ(f.report().failed_steps, 0u);
}

TEST(RobustHinfFilter, ConstructorRejectsInconsistentSizes) {
  RobustHinfParams p = dc_motor();
  p.M2 = Eigen::MatrixXd::Zero(2, 2);
  try {
    RobustHinfFilter f(p);
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "RobustHinfFilter: M2 must be 1x2, got 2x2");
  }
  p = dc_motor();
  p.F(1, 0) = 0.0;
  p.F.row(1) = p.F.row(0);
  EXPECT_THROW(RobustHinfFilter{p}, std::invalid_argument);  // singular F
}

}  // namespace
}  // namespace rgbdflow::filters

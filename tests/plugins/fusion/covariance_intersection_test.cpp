// Tests of covariance intersection and its weight rules against hand-derived values, the
// docs/algorithms.md §6 reference and a brute-force search.
#include <rgbdflow/fusion/covariance_intersection.hpp>

#include "alloc_counter.hpp"

#include <gtest/gtest.h>

#include <Eigen/Dense>

#include <cmath>
#include <limits>
#include <random>
#include <vector>

namespace rgbdflow::fusion {
namespace {

CameraEstimate est(const Eigen::Vector3d& x, const Eigen::Vector3d& diag, double z = 1.0, double k_trace = 0.0) {
  CameraEstimate e;
  e.valid = true;
  e.mean = x;
  e.covariance = diag.asDiagonal();
  e.K = (k_trace / 3.0) * Eigen::Matrix3d::Identity();
  e.distance = z;
  return e;
}

FusionOutput fuse(WeightRule rule, const std::vector<CameraEstimate>& in) {
  CovarianceIntersection ci(rule);
  FusionOutput out;
  ci.fuse(in, out);
  return out;
}

TEST(CovarianceIntersection, ImprovedFastReferenceOfAlgorithmsMd) {
  const auto out = fuse(WeightRule::kImprovedFast, {est({1, 2, 3}, {4, 5, 6}), est({4, 5, 6}, {7, 8, 9})});
  ASSERT_TRUE(out.has_estimate);
  EXPECT_EQ(out.used, 2);
  EXPECT_NEAR(out.weights[0], 0.5895104895104895, 1e-15);
  EXPECT_NEAR(out.weights[1], 1 - 0.5895104895104895, 1e-15);
  const Eigen::Vector3d x(1.85392169, 2.90970142, 3.95112071);
  const Eigen::Vector3d p(4.85392169, 5.90970142, 6.95112071);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(out.mean(i), x(i), 1e-8);
    EXPECT_NEAR(out.covariance(i, i), p(i), 1e-8);
  }
  EXPECT_NEAR((out.covariance - Eigen::Matrix3d(p.asDiagonal())).norm(), 0.0, 1e-8);
}

TEST(CovarianceIntersection, TraceInformationByHand) {
  // tr(I1) = 1 + 1/2 + 1/4 = 7/4, tr(I2) = 3/2: w1 = 7/13, w2 = 6/13;
  // P_ii = 1 / (w1 / a_i + w2 / b_i), x_i = P_ii (w1 x1_i / a_i + w2 x2_i / b_i).
  const Eigen::Vector3d a(1, 2, 4), b(2, 2, 2), x1(1, 0, -1), x2(3, 2, 1);
  const auto out = fuse(WeightRule::kTraceInformation, {est(x1, a), est(x2, b)});
  const double w1 = 7.0 / 13.0, w2 = 6.0 / 13.0;
  EXPECT_NEAR(out.weights[0], w1, 1e-15);
  EXPECT_NEAR(out.weights[1], w2, 1e-15);
  for (int i = 0; i < 3; ++i) {
    const double pii = 1.0 / (w1 / a(i) + w2 / b(i));
    EXPECT_NEAR(out.covariance(i, i), pii, 1e-14);
    EXPECT_NEAR(out.mean(i), pii * (w1 * x1(i) / a(i) + w2 * x2(i) / b(i)), 1e-14);
  }
}

TEST(CovarianceIntersection, PaperWeightsForThreeCamerasByHand) {
  // tr P = 3, 6, 9; tr K = 0.3, 0.6, 0; Z = 1, 2, 3.
  const std::vector<CameraEstimate> in{est({0, 0, 0}, {1, 1, 1}, 1.0, 0.3), est({1, 1, 1}, {2, 2, 2}, 2.0, 0.6),
                                       est({2, 2, 2}, {3, 3, 3}, 3.0, 0.0)};
  const auto p = fuse(WeightRule::kP, in);  // s = 3, 6, 9; S = 18: (S - s) / (2 S)
  EXPECT_NEAR(p.weights[0], 15.0 / 36.0, 1e-15);
  EXPECT_NEAR(p.weights[1], 12.0 / 36.0, 1e-15);
  EXPECT_NEAR(p.weights[2], 9.0 / 36.0, 1e-15);
  const auto pk = fuse(WeightRule::kPK, in);  // s = 3.3, 6.6, 9; S = 18.9
  EXPECT_NEAR(pk.weights[0], 15.6 / 37.8, 1e-15);
  EXPECT_NEAR(pk.weights[1], 12.3 / 37.8, 1e-15);
  EXPECT_NEAR(pk.weights[2], 9.9 / 37.8, 1e-15);
  const auto pkz = fuse(WeightRule::kPKZ, in);  // s = 4.3, 8.6, 12; S = 24.9
  EXPECT_NEAR(pkz.weights[0], 20.6 / 49.8, 1e-15);
  EXPECT_NEAR(pkz.weights[1], 16.3 / 49.8, 1e-15);
  EXPECT_NEAR(pkz.weights[2], 12.9 / 49.8, 1e-15);
  // Fused covariance with the p weights: P_ii = 1 / sum w_n / p_n.
  EXPECT_NEAR(p.covariance(0, 0), 1.0 / (15.0 / 36 + 12.0 / 36 / 2 + 9.0 / 36 / 3), 1e-14);
}

TEST(CovarianceIntersection, IndependentCovarianceByHandAndBySampling) {
  // Trace information, P_1 = I, P_2 = 4 I: w = (0.8, 0.2), P = I / 0.85; the gains are
  // G_1 = 0.8 / 0.85 and G_2 = 0.05 / 0.85, so cov = (0.64 + 4 * 0.0025) / 0.7225 = 0.65 / 0.7225.
  const auto two = fuse(WeightRule::kTraceInformation, {est({0, 0, 0}, {1, 1, 1}), est({1, 1, 1}, {4, 4, 4})});
  EXPECT_TRUE(two.covariance.isApprox(Eigen::Matrix3d::Identity() / 0.85, 1e-12));
  EXPECT_TRUE(two.covariance_independent.isApprox(Eigen::Matrix3d::Identity() * (0.65 / 0.7225), 1e-12));
  // Naive fusion is the independent one already; nearest_camera reports the camera's own.
  const auto naive = fuse(WeightRule::kNaive, {est({0, 0, 0}, {1, 2, 3}), est({1, 1, 1}, {4, 4, 4})});
  EXPECT_TRUE(naive.covariance_independent.isApprox(naive.covariance, 1e-12));
  const auto nearest = fuse(WeightRule::kNearestCamera, {est({0, 0, 0}, {1, 2, 3}, 2.0), est({1, 1, 1}, {4, 4, 4})});
  EXPECT_TRUE(nearest.covariance_independent.isApprox(nearest.covariance, 1e-12));

  // Three correlated-axis inputs with independent errors drawn from their covariances: the sample
  // covariance of the fused mean matches covariance_independent (the weights depend only on P).
  std::vector<CameraEstimate> in;
  std::vector<Eigen::Matrix3d> L;
  std::mt19937 rng(7);
  for (int i = 0; i < 3; ++i) {
    Eigen::Matrix3d A = Eigen::Matrix3d::Random();
    CameraEstimate e = est(Eigen::Vector3d::Zero(), {1, 1, 1}, 1.0 + i, 0.1 * i);
    e.covariance = A * A.transpose() + (0.2 + i) * Eigen::Matrix3d::Identity();
    L.push_back(Eigen::LLT<Eigen::Matrix3d>(Eigen::Matrix3d(e.covariance)).matrixL());
    in.push_back(e);
  }
  CovarianceIntersection ci(WeightRule::kPKZ);
  FusionOutput out;
  ci.fuse(in, out);
  const Eigen::Matrix3d expected = out.covariance_independent;
  EXPECT_LT(expected.trace(), out.covariance.trace());  // CI's bound is looser
  std::normal_distribution<double> g;
  Eigen::Matrix3d sample = Eigen::Matrix3d::Zero();
  const int n = 40000;
  for (int k = 0; k < n; ++k) {
    for (int i = 0; i < 3; ++i) in[i].mean = L[i] * Eigen::Vector3d(g(rng), g(rng), g(rng));
    ci.fuse(in, out);
    const Eigen::Vector3d x = out.mean;
    sample += x * x.transpose() / n;
  }
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c)
      EXPECT_NEAR(sample(r, c), expected(r, c), 0.03 * std::sqrt(expected(r, r) * expected(c, c))) << r << "," << c;
}

TEST(CovarianceIntersection, SplitCovarianceByHandAndItsTwoLimits) {
  // As above, w = (0.8, 0.2), P = I / 0.85, G = (0.8, 0.05) / 0.85. Shared parts S_1 = 0.5 P_1,
  // S_2 = 0.25 P_2 = I: cov = sum G_n^2 (S_n / w_n + P_n - S_n)
  //   = (0.64 (0.625 + 0.5) + 0.0025 (5 + 3)) / 0.7225 = 0.74 / 0.7225 per axis.
  std::vector<CameraEstimate> in{est({0, 0, 0}, {1, 1, 1}), est({1, 1, 1}, {4, 4, 4})};
  in[0].shared = 0.5 * Eigen::Matrix3d::Identity();
  in[1].shared = Eigen::Matrix3d::Identity();
  const auto split = fuse(WeightRule::kTraceInformation, in);
  EXPECT_TRUE(split.covariance_split.isApprox(Eigen::Matrix3d::Identity() * (0.74 / 0.7225), 1e-12));
  // All of each input shared: CI's own P (0.64 / 0.8 + 0.0025 * 20 = 0.85); none: independent.
  in[0].shared = in[0].covariance;
  in[1].shared = in[1].covariance;
  const auto all = fuse(WeightRule::kTraceInformation, in);
  EXPECT_TRUE(all.covariance_split.isApprox(all.covariance, 1e-12));
  in[0].shared.resize(0, 0);
  in[1].shared = Eigen::Matrix3d::Zero();
  const auto none = fuse(WeightRule::kTraceInformation, in);
  EXPECT_TRUE(none.covariance_split.isApprox(none.covariance_independent, 1e-12));
  // Naive weights (1 each, not a convex combination): with omega = w / sum w, equal inputs 2 I
  // all shared give 2 I, the covariance of either (the two errors may be the same).
  std::vector<CameraEstimate> eq{est({0, 0, 0}, {2, 2, 2}), est({2, 2, 2}, {2, 2, 2})};
  for (auto& e : eq) e.shared = e.covariance;
  EXPECT_TRUE(fuse(WeightRule::kNaive, eq).covariance_split.isApprox(2 * Eigen::Matrix3d::Identity(), 1e-12));
  EXPECT_TRUE(fuse(WeightRule::kNearestCamera, in).covariance_split.isApprox(in[0].covariance, 1e-15));
  // A shared part of the wrong size is refused, naming the input.
  in[1].shared = Eigen::Matrix2d::Identity();
  EXPECT_THROW(fuse(WeightRule::kTraceInformation, in), std::invalid_argument);
}

TEST(CovarianceIntersection, SplitCovarianceBoundsSampledErrorsWithFullyCorrelatedSharedParts) {
  // Three inputs whose shared parts are one draw scaled per input (fully correlated, the case
  // an independent covariance misses most) and whose own parts are independent: the sample
  // covariance of the fused mean stays within covariance_split, and exceeds the independent one.
  std::vector<CameraEstimate> in;
  std::vector<Eigen::Matrix3d> Ls, Lo;
  for (int i = 0; i < 3; ++i) {
    CameraEstimate e = est(Eigen::Vector3d::Zero(), {1.0 + i, 1.5, 2.0 - 0.5 * i}, 1.0 + i, 0.1 * i);
    const Eigen::Matrix3d P = e.covariance;
    e.shared = (0.3 + 0.2 * i) * P;
    Ls.push_back(Eigen::LLT<Eigen::Matrix3d>(Eigen::Matrix3d(e.shared)).matrixL());
    Lo.push_back(Eigen::LLT<Eigen::Matrix3d>(Eigen::Matrix3d(P - e.shared)).matrixL());
    in.push_back(e);
  }
  CovarianceIntersection ci(WeightRule::kPKZ);
  FusionOutput out;
  ci.fuse(in, out);
  const Eigen::Matrix3d bound = out.covariance_split, independent = out.covariance_independent;
  std::mt19937 rng(11);
  std::normal_distribution<double> g;
  Eigen::Matrix3d sample = Eigen::Matrix3d::Zero();
  const int n = 40000;
  for (int k = 0; k < n; ++k) {
    const Eigen::Vector3d common(g(rng), g(rng), g(rng));
    for (int i = 0; i < 3; ++i) in[i].mean = Ls[i] * common + Lo[i] * Eigen::Vector3d(g(rng), g(rng), g(rng));
    ci.fuse(in, out);
    sample += out.mean * out.mean.transpose() / n;
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> margin(bound - sample);
  EXPECT_GT(margin.eigenvalues().minCoeff(), -0.02 * bound.trace() / 3);
  EXPECT_GT((sample - independent).trace(), 0.1 * independent.trace());
}

TEST(CovarianceIntersection, NaiveOnDiagonalCases) {
  // Equal 2 I, means 0 and 2: P = I, x = 1.
  auto out = fuse(WeightRule::kNaive, {est({0, 0, 0}, {2, 2, 2}), est({2, 2, 2}, {2, 2, 2})});
  EXPECT_NEAR((out.covariance - Eigen::Matrix3d::Identity()).norm(), 0.0, 1e-15);
  EXPECT_NEAR((out.mean - Eigen::Vector3d(1, 1, 1)).norm(), 0.0, 1e-15);
  EXPECT_EQ(out.weights, (std::vector<double>{1.0, 1.0}));
  // diag(1, 4, 9) and I, means (1, 1, 1) and (0, 0, 0): P = diag(1/2, 4/5, 9/10),
  // x = P (1, 1/4, 1/9) = (1/2, 1/5, 1/10).
  out = fuse(WeightRule::kNaive, {est({1, 1, 1}, {1, 4, 9}), est({0, 0, 0}, {1, 1, 1})});
  EXPECT_NEAR(out.covariance(0, 0), 0.5, 1e-15);
  EXPECT_NEAR(out.covariance(1, 1), 0.8, 1e-15);
  EXPECT_NEAR(out.covariance(2, 2), 0.9, 1e-15);
  EXPECT_NEAR((out.mean - Eigen::Vector3d(0.5, 0.2, 0.1)).norm(), 0.0, 1e-15);
}

TEST(CovarianceIntersection, NearestCameraPicksTheSmallestValidDistance) {
  std::vector<CameraEstimate> in{est({1, 1, 1}, {1, 1, 1}, 3.0), est({2, 2, 2}, {5, 5, 5}, 1.5),
                                 est({3, 3, 3}, {1, 1, 1}, 0.5)};
  in[2].valid = false;  // nearer, but invalid
  const auto out = fuse(WeightRule::kNearestCamera, in);
  EXPECT_EQ(out.weights, (std::vector<double>{0.0, 1.0, 0.0}));
  EXPECT_EQ(out.mean, in[1].mean);
  EXPECT_EQ(out.covariance, in[1].covariance);
  EXPECT_EQ(out.used, 2);
}

Eigen::Matrix3d random_spd(std::mt19937& rng) {
  std::normal_distribution<double> g(0.0, 1.0);
  Eigen::Matrix3d a;
  for (int i = 0; i < 9; ++i) a(i / 3, i % 3) = g(rng);
  return a * a.transpose() + 0.05 * Eigen::Matrix3d::Identity();
}

double trace_for(const std::vector<CameraEstimate>& in, const std::vector<double>& w) {
  Eigen::Matrix3d s = Eigen::Matrix3d::Zero();
  for (std::size_t i = 0; i < in.size(); ++i) s += w[i] * in[i].covariance.inverse();
  return s.inverse().trace();
}

TEST(CovarianceIntersection, OptimalMatchesBruteForceAndBeatsEveryFixedRule) {
  std::mt19937 rng(9);
  for (int trial = 0; trial < 5; ++trial) {
    for (const int n : {2, 3}) {
      std::vector<CameraEstimate> in;
      for (int i = 0; i < n; ++i) {
        CameraEstimate e = est(Eigen::Vector3d::Random(), {1, 1, 1}, 1.0 + i, 0.1 * i);
        e.covariance = random_spd(rng);
        in.push_back(e);
      }
      const auto opt = fuse(WeightRule::kOptimal, in);
      const double t_opt = opt.covariance.trace();
      EXPECT_NEAR(t_opt, trace_for(in, opt.weights), 1e-9 * t_opt);
      double sum = 0;
      for (double w : opt.weights) sum += w;
      EXPECT_NEAR(sum, 1.0, 1e-12);
      for (const WeightRule r : {WeightRule::kTraceInformation, WeightRule::kImprovedFast, WeightRule::kP,
                                 WeightRule::kPK, WeightRule::kPKZ}) {
        EXPECT_LE(t_opt, fuse(r, in).covariance.trace() * (1 + 1e-12)) << to_string(r);
      }
      // Brute force over the simplex.
      const int steps = n == 2 ? 100000 : 400;
      double best = std::numeric_limits<double>::infinity();
      std::vector<double> best_w(static_cast<std::size_t>(n));
      std::vector<double> w(static_cast<std::size_t>(n));
      for (int i = 0; i <= steps; ++i) {
        for (int j = 0; j <= (n == 3 ? steps - i : 0); ++j) {
          w[0] = double(i) / steps;
          if (n == 2) {
            w[1] = 1.0 - w[0];
          } else {
            w[1] = double(j) / steps;
            w[2] = 1.0 - w[0] - w[1];
          }
          const double t = trace_for(in, w);
          if (t < best) {
            best = t;
            best_w = w;
          }
        }
      }
      EXPECT_LE(t_opt, best * (1 + 1e-12));
      EXPECT_GE(t_opt, best * (1 - 1e-4));
      for (int i = 0; i < n; ++i) {
        EXPECT_NEAR(opt.weights[static_cast<std::size_t>(i)], best_w[static_cast<std::size_t>(i)], n == 2 ? 1e-3 : 2e-2)
            << "trial " << trial << " n " << n;
      }
    }
  }
}

TEST(CovarianceIntersection, InvalidInputsAreExcludedAndWeightsSumToOne) {
  std::mt19937 rng(4);
  std::vector<CameraEstimate> in;
  for (int i = 0; i < 5; ++i) {
    CameraEstimate e = est(Eigen::Vector3d::Random(), {1, 1, 1}, 1.0 + i, 0.01 * i);
    e.covariance = random_spd(rng);
    in.push_back(e);
  }
  CameraEstimate bad;  // invalid, with garbage that must not be read
  bad.valid = false;
  bad.mean = Eigen::Vector3d::Constant(std::nan(""));
  bad.covariance = Eigen::Matrix3d::Constant(std::nan(""));
  std::vector<CameraEstimate> with_bad = in;
  with_bad.insert(with_bad.begin() + 2, bad);
  for (const WeightRule r : {WeightRule::kTraceInformation, WeightRule::kImprovedFast, WeightRule::kOptimal,
                             WeightRule::kP, WeightRule::kPK, WeightRule::kPKZ}) {
    const auto a = fuse(r, in);
    const auto b = fuse(r, with_bad);
    EXPECT_EQ(b.used, 5);
    EXPECT_EQ(b.weights[2], 0.0);
    double sum = 0;
    for (double w : b.weights) sum += w;
    EXPECT_NEAR(sum, 1.0, 1e-12) << to_string(r);
    EXPECT_NEAR((a.mean - b.mean).norm(), 0.0, 1e-12) << to_string(r);
    EXPECT_NEAR((a.covariance - b.covariance).norm(), 0.0, 1e-12) << to_string(r);
    for (double w : b.weights) EXPECT_GE(w, 0.0);
  }
}

TEST(CovarianceIntersection, NoValidInputMeansNoEstimateAndOneInputWeightOne) {
  std::vector<CameraEstimate> in{est({1, 2, 3}, {1, 2, 3}), est({1, 2, 3}, {1, 2, 3})};
  in[0].valid = in[1].valid = false;
  CovarianceIntersection ci;
  FusionOutput out;
  ci.fuse(in, out);
  EXPECT_FALSE(out.has_estimate);
  EXPECT_EQ(out.used, 0);
  EXPECT_EQ(out.weights, (std::vector<double>{0.0, 0.0}));
  in[1].valid = true;
  for (int r = 0; r <= static_cast<int>(WeightRule::kNearestCamera); ++r) {
    ci.set_rule(static_cast<WeightRule>(r));
    ci.fuse(in, out);
    EXPECT_EQ(out.weights, (std::vector<double>{0.0, 1.0})) << to_string(ci.rule());
    EXPECT_NEAR((out.mean - in[1].mean).norm(), 0.0, 1e-15);
  }
}

TEST(CovarianceIntersection, RuleNames) {
  for (int r = 0; r <= static_cast<int>(WeightRule::kNearestCamera); ++r) {
    const auto rule = static_cast<WeightRule>(r);
    EXPECT_EQ(weight_rule_from_string(to_string(rule)), rule);
  }
  EXPECT_EQ(to_string(WeightRule::kPKZ), "pkz");
  try {
    weight_rule_from_string("fast");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(),
                 "unknown weight rule 'fast'; expected one of: trace_information, "
                 "improved_fast, optimal, p, pk, pkz, naive, nearest_camera");
  }
}

TEST(CovarianceIntersection, TransformToWorld) {
  // 90 degrees about z: x -> y, y -> -x.
  RigidTransform tf;
  tf.R << 0, -1, 0, 1, 0, 0, 0, 0, 1;
  tf.T << 10, 20, 30;
  Eigen::VectorXd m3(3);
  m3 << 1, 0, 0;
  Eigen::MatrixXd c3 = Eigen::Vector3d(1, 2, 3).asDiagonal();
  transform_to_world(tf, m3, c3);
  EXPECT_EQ(m3, Eigen::Vector3d(10, 21, 30));
  EXPECT_NEAR((c3 - Eigen::MatrixXd(Eigen::Vector3d(2, 1, 3).asDiagonal())).norm(), 0.0, 1e-15);

  // 6-state: velocity rotated without T, covariance B P B^T with B = blockdiag(R, R).
  std::mt19937 rng(2);
  std::normal_distribution<double> g(0.0, 1.0);
  tf.R = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  Eigen::MatrixXd A(6, 6);
  for (int i = 0; i < 36; ++i) A(i / 6, i % 6) = g(rng);
  const Eigen::MatrixXd P = A * A.transpose();
  Eigen::VectorXd m6(6);
  m6 << 1, 2, 3, 4, 5, 6;
  Eigen::MatrixXd B = Eigen::MatrixXd::Zero(6, 6);
  B.block(0, 0, 3, 3) = tf.R;
  B.block(3, 3, 3, 3) = tf.R;
  Eigen::VectorXd expected = B * m6;
  expected.head<3>() += tf.T;
  const Eigen::MatrixXd expected_p = B * P * B.transpose();
  Eigen::MatrixXd c6 = P;
  transform_to_world(tf, m6, c6);
  EXPECT_NEAR((m6 - expected).norm(), 0.0, 1e-13);
  EXPECT_NEAR((c6 - expected_p).norm(), 0.0, 1e-12);
  Eigen::VectorXd m4(4);
  Eigen::MatrixXd c4(4, 4);
  EXPECT_THROW(transform_to_world(tf, m4, c4), std::invalid_argument);
}

TEST(CovarianceIntersection, RepeatedFuseDoesNotAllocate) {
  if (!test::allocation_counting()) GTEST_SKIP() << "allocations are not counted under AddressSanitizer";
  std::mt19937 rng(8);
  std::vector<CameraEstimate> in;
  for (int i = 0; i < 5; ++i) {
    CameraEstimate e = est(Eigen::Vector3d::Random(), {1, 1, 1}, 1.0 + i, 0.01);
    e.covariance = random_spd(rng);
    in.push_back(e);
  }
  for (int r = 0; r <= static_cast<int>(WeightRule::kNearestCamera); ++r) {
    CovarianceIntersection ci(static_cast<WeightRule>(r));
    FusionOutput out;
    ci.fuse(in, out);
    const std::size_t before = test::allocation_count();
    for (int k = 0; k < 20; ++k) ci.fuse(in, out);
    EXPECT_EQ(test::allocation_count() - before, 0u) << to_string(ci.rule());
  }
}

}  // namespace
}  // namespace rgbdflow::fusion

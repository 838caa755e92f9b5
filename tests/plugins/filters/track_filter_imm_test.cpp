// The interacting multiple model inside the track filter (track_filter.hpp, motion_model kImm):
//   - against an independent two-mode IMM written here in dense matrices (its own F, Q, update
//     and likelihood);
//   - with two identical modes it is the one-model filter (KF and RF);
//   - on a manoeuvre it moves to the manoeuvre mode and its covariance stays consistent where
//     the quiet model alone is not;
//   - the tuning's covariance scale with the IMM's unscaled spread.
#include "track_filter.hpp"
#include "tuning.hpp"

#include <rgbdflow/chi_square.hpp>

#include <gtest/gtest.h>
#include <Eigen/LU>

#include <cmath>
#include <numbers>
#include <random>
#include <vector>

namespace rgbdflow::filters {
namespace {

constexpr double kDt = 1.0 / 30.0;

TrackFilterConfig imm_config(FilterKind kind, double q0, double q1, double s, double sigma) {
  TrackFilterConfig c;
  c.kind = kind;
  c.motion_model = MotionModelKind::kImm;
  c.accel_psd = q0;
  c.manoeuvre_psd = q1;
  c.switch_probability = s;
  c.noise = NoiseModel::kFixed;
  c.measurement_sigma = sigma;
  c.sigma_floor = 0;
  c.gate = 0;
  c.dt = kDt;
  return c;
}

// A two-mode IMM of constant-velocity Kalman filters, the textbook recursion written out here in
// dense 6 x 6 matrices (independent of the library: its own F, Q, the standard covariance update
// P - K H P, the likelihood from S's determinant and inverse). Modes differ in q only.
class ReferenceImm {
 public:
  using V6 = Eigen::Matrix<double, 6, 1>;
  using M6 = Eigen::Matrix<double, 6, 6>;

  ReferenceImm(double q0, double q1, double s, double sigma, const Eigen::Vector3d& y0, double sp, double sv)
      : s_(s), r_(sigma * sigma) {
    const double T = kDt;
    F_.setIdentity();
    F_.block<3, 3>(0, 3) = T * Eigen::Matrix3d::Identity();
    for (int j = 0; j < 2; ++j) {
      const double q = j == 0 ? q0 : q1;
      Q_[j].setZero();
      Q_[j].block<3, 3>(0, 0) = q * T * T * T / 3 * Eigen::Matrix3d::Identity();
      Q_[j].block<3, 3>(0, 3) = q * T * T / 2 * Eigen::Matrix3d::Identity();
      Q_[j].block<3, 3>(3, 0) = q * T * T / 2 * Eigen::Matrix3d::Identity();
      Q_[j].block<3, 3>(3, 3) = q * T * Eigen::Matrix3d::Identity();
      x_[j].setZero();
      x_[j].head<3>() = y0;
      P_[j].setZero();
      P_[j].diagonal() << sp * sp, sp * sp, sp * sp, sv * sv, sv * sv, sv * sv;
    }
  }

  void step(const Eigen::Vector3d* y) {
    const double pi[2][2] = {{1 - s_, s_}, {s_, 1 - s_}};
    double c[2];
    for (int j = 0; j < 2; ++j) c[j] = pi[0][j] * mu_[0] + pi[1][j] * mu_[1];
    V6 x0[2];
    M6 P0[2];
    for (int j = 0; j < 2; ++j) {
      const double w0 = pi[0][j] * mu_[0] / c[j], w1 = pi[1][j] * mu_[1] / c[j];
      x0[j] = w0 * x_[0] + w1 * x_[1];
      const V6 d0 = x_[0] - x0[j], d1 = x_[1] - x0[j];
      P0[j] = w0 * (P_[0] + d0 * d0.transpose()) + w1 * (P_[1] + d1 * d1.transpose());
    }
    double lik[2] = {1, 1};
    for (int j = 0; j < 2; ++j) {
      V6 x = F_ * x0[j];
      M6 P = F_ * P0[j] * F_.transpose() + Q_[j];
      if (y != nullptr) {
        const Eigen::Vector3d nu = *y - x.head<3>();
        const Eigen::Matrix3d S = P.topLeftCorner<3, 3>() + r_ * Eigen::Matrix3d::Identity();
        const Eigen::Matrix3d Si = S.inverse();
        lik[j] = std::exp(-0.5 * nu.dot(Si * nu)) / std::sqrt(std::pow(2 * std::numbers::pi, 3) * S.determinant());
        const Eigen::Matrix<double, 6, 3> K = P.leftCols<3>() * Si;  // P H^T S^-1
        x += K * nu;
        P -= K * P.topRows<3>();  // P - K H P
      }
      x_[j] = x;
      P_[j] = P;
    }
    const double m0 = c[0] * lik[0], m1 = c[1] * lik[1];
    mu_[0] = m0 / (m0 + m1);
    mu_[1] = m1 / (m0 + m1);
  }

  V6 state() const { return mu_[0] * x_[0] + mu_[1] * x_[1]; }
  M6 spread() const {
    const V6 x = state();
    M6 D = M6::Zero();
    for (int j = 0; j < 2; ++j) D += mu_[j] * (x_[j] - x) * (x_[j] - x).transpose();
    return D;
  }
  M6 modes_covariance() const { return mu_[0] * P_[0] + mu_[1] * P_[1]; }
  double manoeuvre_probability() const { return mu_[1]; }

 private:
  double s_, r_;
  M6 F_, Q_[2], P_[2];
  V6 x_[2];
  double mu_[2] = {0.5, 0.5};
};

// A path with a quiet stretch, a hard turn (2 m/s^2 for 1 s) and a quiet stretch again.
Eigen::Vector3d manoeuvre_acceleration(int k) {
  if (k >= 90 && k < 120) return Eigen::Vector3d(0, 2.0, 0);
  if (k >= 150 && k < 165) return Eigen::Vector3d(-1.5, 0, 1.0);
  return Eigen::Vector3d::Zero();
}

TEST(TrackFilterImm, KalmanImmEqualsAnIndependentDenseImm) {
  const double q0 = 0.05, q1 = 5.0, s = 0.05, sigma = 0.004;
  TrackFilterConfig c = imm_config(FilterKind::kKalman, q0, q1, s, sigma);
  c.covariance_scale = 0.5;  // scales the modes' part, not the spread
  TrackFilter f(c);
  ASSERT_EQ(f.modes(), 2);
  std::mt19937 rng(5);
  std::normal_distribution<double> noise(0.0, sigma);
  Eigen::Vector3d p(0.3, -0.2, 2.4), v(0.4, 0.1, 0.0);
  std::vector<Eigen::Vector3d> ys;
  for (int k = 0; k < 200; ++k) {
    ys.push_back(p + Eigen::Vector3d(noise(rng), noise(rng), noise(rng)));
    v += kDt * manoeuvre_acceleration(k);
    p += kDt * v;
  }
  ReferenceImm ref(q0, q1, s, sigma, ys[0], c.init_position_sigma, c.init_velocity_sigma);
  f.step(&ys[0]);
  double max_dx = 0, max_dp = 0, max_dmu = 0;
  for (int k = 1; k < 200; ++k) {
    const bool gap = k % 37 == 0 || (k >= 130 && k < 134);
    const Eigen::Vector3d* y = gap ? nullptr : &ys[static_cast<std::size_t>(k)];
    const TrackOutput& o = f.step(y);
    ref.step(y);
    ASSERT_TRUE(o.valid);
    EXPECT_EQ(o.measured, !gap);
    const Matrix6d D = ref.spread();
    const Matrix6d want = 0.5 * ref.modes_covariance() + D;  // the scale on the modes' part only
    max_dx = std::max(max_dx, (o.x - ref.state()).cwiseAbs().maxCoeff());
    max_dp = std::max(max_dp, (o.P - want).cwiseAbs().maxCoeff() / want.cwiseAbs().maxCoeff());
    EXPECT_LT((o.P_spread - D).cwiseAbs().maxCoeff(), 1e-15 + 1e-6 * D.cwiseAbs().maxCoeff()) << k;
    max_dmu = std::max(max_dmu, std::abs(o.manoeuvre_probability - ref.manoeuvre_probability()));
  }
  EXPECT_LT(max_dx, 1e-9);
  EXPECT_LT(max_dp, 1e-9);
  EXPECT_LT(max_dmu, 1e-9);
}

TEST(TrackFilterImm, TwoIdenticalModesAreTheOneModelFilter) {
  for (FilterKind kind : {FilterKind::kKalman, FilterKind::kRobustHinf}) {
    TrackFilterConfig ci = imm_config(kind, 0.3, 0.3, 0.1, 0.005);
    ci.covariance_scale = 0.2;
    TrackFilterConfig cv = ci;
    cv.motion_model = MotionModelKind::kConstantVelocity;
    TrackFilter imm(ci), one(cv);
    EXPECT_EQ(one.modes(), 1);
    std::mt19937 rng(9);
    std::normal_distribution<double> noise(0.0, 0.005);
    Eigen::Vector3d p(-0.4, 0.6, 2.1), v(0.2, -0.3, 0.05);
    for (int k = 0; k < 150; ++k) {
      const Eigen::Vector3d y = p + Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
      const bool gap = k % 23 == 22;
      const TrackOutput& a = imm.step(gap ? nullptr : &y);
      const TrackOutput& b = one.step(gap ? nullptr : &y);
      ASSERT_EQ(a.valid, b.valid);
      EXPECT_LT((a.x - b.x).cwiseAbs().maxCoeff(), 1e-12) << k;
      EXPECT_LT((a.P - b.P).cwiseAbs().maxCoeff(), 1e-12 * b.P.cwiseAbs().maxCoeff()) << k;
      EXPECT_LT(a.P_spread.cwiseAbs().maxCoeff(), 1e-20);
      EXPECT_NEAR(a.manoeuvre_probability, 0.5, 1e-12);  // equal likelihoods keep the stationary law
      EXPECT_NEAR(a.measurement_share, b.measurement_share, 1e-9);
      v += kDt * manoeuvre_acceleration(k);
      p += kDt * v;
    }
  }
}

// Monte Carlo over the manoeuvre path: the IMM's manoeuvre probability rises during the turn; on
// the turn's ticks most of its NEES stay within the 95% bound (the modes' spread covers the lag)
// while the quiet constant-velocity filter alone is far too sure of itself there, and on the
// quiet stretch the IMM is consistent.
TEST(TrackFilterImm, FollowsAManoeuvreWithAConsistentCovariance) {
  const double q0 = 0.01, q1 = 10.0, sigma = 0.003;
  TrackFilterConfig ci = imm_config(FilterKind::kKalman, q0, q1, 0.03, sigma);
  TrackFilterConfig cv = ci;
  cv.motion_model = MotionModelKind::kConstantVelocity;
  std::uint64_t turn_ticks = 0, imm_within = 0, cv_within = 0, quiet_ticks = 0, quiet_imm_within = 0;
  double mu_turn = 0, mu_quiet = 0;
  for (int run = 0; run < 40; ++run) {
    TrackFilter imm(ci), one(cv);
    std::mt19937 rng(100 + run);
    std::normal_distribution<double> noise(0.0, sigma);
    Eigen::Vector3d p(0.0, 0.0, 2.5), v(0.5, 0.0, 0.0);
    for (int k = 0; k < 240; ++k) {
      const Eigen::Vector3d y = p + Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
      const TrackOutput& a = imm.step(&y);
      const TrackOutput& b = one.step(&y);
      const bool turn = k >= 95 && k < 120;  // the turn's ticks after its first few
      const bool quiet = k >= 40 && k < 85;
      const auto within = [&](const TrackOutput& o) {
        const Eigen::Vector3d e = o.x.head<3>() - p;
        return e.dot(o.P.topLeftCorner<3, 3>().llt().solve(e)) <= kChi2Dof3P95;
      };
      if (turn) {
        ++turn_ticks;
        imm_within += within(a);
        cv_within += within(b);
        mu_turn += a.manoeuvre_probability;
      }
      if (quiet) {
        ++quiet_ticks;
        quiet_imm_within += within(a);
        mu_quiet += a.manoeuvre_probability;
      }
      v += kDt * manoeuvre_acceleration(k);
      p += kDt * v;
    }
  }
  const double n_turn = static_cast<double>(turn_ticks), n_quiet = static_cast<double>(quiet_ticks);
  // Measured: manoeuvre probability 0.19 on the turn, 0.007 on the quiet stretch; within the
  // bound on the turn 0.85 (IMM) against 0.09 (quiet CV alone); 0.97 on the quiet stretch.
  EXPECT_GT(mu_turn / n_turn, 0.1);
  EXPECT_GT(mu_turn / n_turn, 10 * mu_quiet / n_quiet);
  EXPECT_GT(imm_within / n_turn, 0.8);
  EXPECT_LT(cv_within / n_turn, 0.3);
  EXPECT_GT(quiet_imm_within / n_quiet, 0.9);
}

TEST(TrackFilterImm, RejectsASwitchProbabilityOutsideTheOpenUnitInterval) {
  for (double s : {0.0, 1.0, -0.1}) {
    EXPECT_THROW(TrackFilter(imm_config(FilterKind::kKalman, 0.1, 1.0, s, 0.01)), std::invalid_argument) << s;
  }
  EXPECT_THROW(make_motion_model(MotionModelKind::kImm, kDt, 0.1, 0.01), std::invalid_argument);
}

// The scale of the modes' part with the spread unscaled: the smallest s with ceil(0.95 n) ticks
// within the bound, checked by recomputing every tick's NEES at s and just below it.
TEST(TrackFilterImm, CovarianceScaleWithTheSpreadPutsNinetyFivePercentWithinTheBound) {
  TrackFilterConfig c = imm_config(FilterKind::kKalman, 0.01, 10.0, 0.03, 0.003);
  c.measurement_scale = 3.0;  // a covariance too large, so the scale is well below 1
  std::vector<TuningSample> seq;
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0.0, 0.003);
  Eigen::Vector3d p(0.0, 0.0, 2.5), v(0.5, 0.0, 0.0);
  for (int k = 0; k < 600; ++k) {
    TuningSample s;
    s.measured = k % 50 < 45;
    s.measurement = p + Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
    s.has_truth = true;
    s.truth = p;
    seq.push_back(s);
    v += kDt * manoeuvre_acceleration(k % 240);
    p += kDt * v;
  }
  const double scale = consistent_covariance_scale(c, seq);
  EXPECT_GT(scale, 1e-3);
  EXPECT_LT(scale, 1.0);
  const auto within_at = [&](double s) {
    TrackFilterConfig cs = c;
    cs.covariance_scale = s;
    TrackFilter f(cs);
    std::size_t n = 0, within = 0;
    for (const TuningSample& t : seq) {
      const TrackOutput& o = f.step(t.measured ? &t.measurement : nullptr);
      if (!o.valid) continue;
      ++n;
      const Eigen::Vector3d e = o.x.head<3>() - t.truth;
      within += e.dot(o.P.topLeftCorner<3, 3>().llt().solve(e)) <= kChi2Dof3P95;
    }
    return std::pair<std::size_t, std::size_t>(within, n);
  };
  const auto [at, n] = within_at(scale);
  const auto below = within_at(scale * (1 - 1e-6)).first;
  const auto need = static_cast<std::size_t>(std::ceil(0.95 * static_cast<double>(n)));
  EXPECT_GE(at, need);
  EXPECT_LT(below, need);
}

}  // namespace
}  // namespace rgbdflow::filters

// TrackOutput::measurement_share (track_filter.hpp): the share of the position error that the
// measurement noise drives, against two independent values:
//   - by hand: a restarted track (all of the position from the measurement) and one tick of
//     coasting after it (F P0 F^T + Q, worked out per axis);
//   - by Monte Carlo, a second formulation: the filters are linear in the measurements with gains
//     that do not depend on them (fixed noise model, no gate), so the error that the noise drives
//     is exactly the difference between a filter fed truth + noise and the same filter fed the
//     truth alone. With the truth moving as the model says (white acceleration of the model's
//     spectral density), that difference's mean square over the whole error's is the share.
#include "track_filter.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace rgbdflow::filters {
namespace {

constexpr double kDt = 1.0 / 30.0;

TrackFilterConfig fixed_noise(FilterKind kind, double accel_psd, double sigma) {
  TrackFilterConfig c;
  c.kind = kind;
  c.noise = NoiseModel::kFixed;
  c.measurement_sigma = sigma;
  c.measurement_scale = 1.0;
  c.sigma_floor = 0;
  c.gate = 0;
  c.accel_psd = accel_psd;
  c.dt = kDt;
  c.max_coast = 1000;
  return c;
}

TEST(TrackFilterShare, ARestartIsAllMeasurementAndOneCoastingTickAddsTheMotionsPart) {
  TrackFilterConfig c = fixed_noise(FilterKind::kKalman, 0.5, 0.01);
  TrackFilter f(c);
  const Eigen::Vector3d p(0.3, -0.2, 2.5);
  EXPECT_EQ(f.step(&p).measurement_share, 1.0);  // the track starts at the measurement
  // Per axis after one prediction: Pm = sp^2 (the velocity part of Pm is 0), Pe = sp^2 + T^2 sv^2
  // + q T^3 / 3 (F P0 F^T + Q of the constant-velocity model).
  const double sp2 = c.init_position_sigma * c.init_position_sigma;
  const double sv2 = c.init_velocity_sigma * c.init_velocity_sigma;
  const double pe = sp2 + kDt * kDt * sv2 + c.accel_psd * kDt * kDt * kDt / 3.0;
  const TrackOutput& o = f.step(nullptr);
  ASSERT_TRUE(o.valid);
  EXPECT_FALSE(o.measured);
  EXPECT_NEAR(o.measurement_share, sp2 / pe, 1e-12);
  // Coasting on, the motion's part grows and the share falls.
  double last = o.measurement_share;
  for (int k = 0; k < 10; ++k) {
    const double s = f.step(nullptr).measurement_share;
    EXPECT_LT(s, last);
    last = s;
  }
}

// Monte Carlo share of the position error that the measurement noise drives, over many short
// runs (the truth starts in the room each time, so the state stays of the room's size), each
// after a warm-up; and the mean of the filter's own share over the same ticks.
void monte_carlo_share(FilterKind kind, double accel_psd, double sigma, double* mc, double* reported) {
  const TrackFilterConfig c = fixed_noise(kind, accel_psd, sigma);
  std::mt19937_64 rng(20261217);
  std::normal_distribution<double> n01(0.0, 1.0);
  // Exact discretisation of white acceleration of density q per axis: the increments of
  // position and velocity over dt have covariance q [[T^3/3, T^2/2], [T^2/2, T]].
  const double T = kDt, q = accel_psd;
  const double l11 = std::sqrt(q * T * T * T / 3.0);
  const double l21 = (q * T * T / 2.0) / l11;
  const double l22 = std::sqrt(q * T - l21 * l21);
  double noise_sq = 0, total_sq = 0, share_sum = 0;
  long n = 0;
  const int runs = 300, warm = 120, ticks = 300;
  for (int run = 0; run < runs; ++run) {
    TrackFilter noisy(c), clean(c);
    Eigen::Vector3d pos(0.4, -0.3, 2.6), vel(0.1, 0.0, -0.05);
    for (int k = 0; k < ticks; ++k) {
      if (k > 0) {
        for (int a = 0; a < 3; ++a) {
          const double u = n01(rng), v = n01(rng);
          pos(a) += vel(a) * T + l11 * u;
          vel(a) += l21 * u + l22 * v;
        }
      }
      Eigen::Vector3d y = pos;
      for (int a = 0; a < 3; ++a) y(a) += sigma * n01(rng);
      const TrackOutput& out = noisy.step(&y);
      const Eigen::Vector3d xa = out.x.head<3>();
      const double share = out.measurement_share;
      const Eigen::Vector3d xb = clean.step(&pos).x.head<3>();
      if (k < warm) continue;
      noise_sq += (xa - xb).squaredNorm();
      total_sq += (xa - pos).squaredNorm();
      share_sum += share;
      ++n;
    }
  }
  *mc = noise_sq / total_sq;
  *reported = share_sum / static_cast<double>(n);
}

// The filter's share lies strictly inside (0, 1) and within 3% of the Monte Carlo split.
void expect_share_matches_monte_carlo(FilterKind kind, double q, double sigma) {
  double mc = 0, reported = 0;
  monte_carlo_share(kind, q, sigma, &mc, &reported);
  EXPECT_GT(reported, 0.05);
  EXPECT_LT(reported, 0.98);
  EXPECT_NEAR(reported, mc, 0.03 * mc + 0.01) << "q " << q << " sigma " << sigma;
}

TEST(TrackFilterShare, KalmanShareEqualsTheMonteCarloSplitOfItsError) {
  // Two balances of process and measurement noise.
  expect_share_matches_monte_carlo(FilterKind::kKalman, 0.05, 0.01);
  expect_share_matches_monte_carlo(FilterKind::kKalman, 5.0, 0.002);
}

TEST(TrackFilterShare, RobustFilterShareEqualsTheMonteCarloSplitOfItsError) {
  // The robust filter's gain is not the Kalman gain; its share is taken with its own transition
  // (RobustHinfFilter::transition), which the noise-driven error follows exactly.
  expect_share_matches_monte_carlo(FilterKind::kRobustHinf, 0.05, 0.01);
  expect_share_matches_monte_carlo(FilterKind::kRobustHinf, 0.01, 0.05);
}

TEST(TrackFilterShare, TheRawMeasurementIsAllMeasurement) {
  TrackFilter f(fixed_noise(FilterKind::kNone, 0.5, 0.01));
  const Eigen::Vector3d p(0.3, -0.2, 2.5);
  for (int k = 0; k < 3; ++k) EXPECT_EQ(f.step(&p).measurement_share, 1.0);
}

}  // namespace
}  // namespace rgbdflow::filters

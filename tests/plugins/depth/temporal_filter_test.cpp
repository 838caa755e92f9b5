// The per-pixel temporal filter on a synthetic static plane with Kinect noise made here:
// sigma_z = 1.425e-3 z^2 (Gaussian in depth), then quantised through the raw levels
// kd = round(1090 - 348 / z), z = 348 / (1090 - kd) (docs/algorithms.md §1, §2).
#include <rgbdflow/depth/depth_lut.hpp>
#include <rgbdflow/depth/temporal_filter.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

namespace rgbdflow::depth {
namespace {

cv::Mat noisy_raw_plane(double z_true, int w, int h, std::mt19937& rng) {
  std::normal_distribution<double> noise(0.0, 1.425e-3 * z_true * z_true);
  cv::Mat raw(h, w, CV_16UC1);
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u)
      raw.at<std::uint16_t>(v, u) = static_cast<std::uint16_t>(std::lround(1090.0 - 348.0 / (z_true + noise(rng))));
  return raw;
}

TEST(TemporalDepthFilter, SmoothsAStaticPlaneAndFollowsAStep) {
  constexpr int kW = 64, kH = 64, kFrames = 80, kWarm = 20;
  std::mt19937 rng(7);
  const DepthLut lut = DepthLut::kinect({}, {}, {});
  TemporalFilterOptions o;
  o.model = PixelMotionModel::kRandomWalk;  // the paper's model (the constant velocity: below)
  TemporalDepthFilter filter(kW, kH, o);
  // Per-pixel sums over frames kWarm..kFrames-1 of raw and filtered depth.
  cv::Mat s_raw(kH, kW, CV_64FC1, 0.0), s2_raw = s_raw.clone(), s_f = s_raw.clone(), s2_f = s_raw.clone();
  cv::Mat depth, out;
  for (int k = 0; k < kFrames; ++k) {
    lut.apply(noisy_raw_plane(3.0, kW, kH, rng), depth);
    filter.update(depth, out);
    if (k < kWarm) continue;
    cv::Mat d64, o64;
    depth.convertTo(d64, CV_64F);
    out.convertTo(o64, CV_64F);
    s_raw += d64;
    s2_raw += d64.mul(d64);
    s_f += o64;
    s2_f += o64.mul(o64);
  }
  const double n = kFrames - kWarm;
  double var_raw = 0, var_f = 0;
  for (int v = 0; v < kH; ++v)
    for (int u = 0; u < kW; ++u) {
      const double mr = s_raw.at<double>(v, u) / n, mf = s_f.at<double>(v, u) / n;
      var_raw += s2_raw.at<double>(v, u) / n - mr * mr;
      var_f += s2_f.at<double>(v, u) / n - mf * mf;
    }
  const double std_raw = std::sqrt(var_raw / (kW * kH)), std_f = std::sqrt(var_f / (kW * kH));
  // The raw noise is the model's 12.8 mm combined with the 25.9 mm quantisation step.
  EXPECT_NEAR(std_raw, std::hypot(0.012825, 0.02586 / std::sqrt(12.0)), 0.002);
  EXPECT_LE(std_f, std_raw / 3.0) << "raw " << std_raw << " filtered " << std_f;

  // A 0.5 m step (3.0 -> 3.5 m, about 30 sigma) must be followed within 2 ticks.
  for (int k = 0; k < 2; ++k) {
    lut.apply(noisy_raw_plane(3.5, kW, kH, rng), depth);
    filter.update(depth, out);
  }
  int near = 0;
  for (int v = 0; v < kH; ++v)
    for (int u = 0; u < kW; ++u) near += std::abs(out.at<float>(v, u) - 3.5) < 3 * 0.0175 * 1.2;
  EXPECT_GE(near, 0.99 * kW * kH);
}

TEST(TemporalDepthFilter, InvalidPixelsResetAndRestartAtTheMeasurement) {
  TemporalFilterOptions o;
  o.model = PixelMotionModel::kRandomWalk;
  TemporalDepthFilter filter(2, 1, o);
  cv::Mat in(1, 2, CV_32FC1), out;
  in.at<float>(0, 0) = 2.0f;
  in.at<float>(0, 1) = 2.0f;
  filter.update(in, out);
  EXPECT_EQ(out.at<float>(0, 0), 2.0f);  // first frame: state = measurement
  const float r = filter.coefficients().r_coeff * 16.0f;
  EXPECT_FLOAT_EQ(filter.variance().at<float>(0, 0), r);
  in.at<float>(0, 0) = 0.0f;   // invalid
  in.at<float>(0, 1) = 2.01f;  // within the gate
  filter.update(in, out);
  EXPECT_EQ(out.at<float>(0, 0), 0.0f);
  EXPECT_EQ(filter.variance().at<float>(0, 0), 0.0f);
  // Hand: P- = r + q_rel r', K = P- / (P- + r'), z = 2 + K 0.01, with r' = c 2.01^4.
  const double rp = filter.coefficients().r_coeff * std::pow(2.01, 4);
  const double pp = r + 0.02 * rp;
  EXPECT_NEAR(out.at<float>(0, 1), 2.0 + pp / (pp + rp) * 0.01, 1e-6);
  in.at<float>(0, 0) = 2.5f;
  filter.update(in, out);
  EXPECT_EQ(out.at<float>(0, 0), 2.5f);  // restarts at the measurement
}

// The mean signed error (filtered - true) over frames 30..59 of a plane moving along the rays at
// `rate` m per frame from 2.5 m, and the temporal std of the filtered depth about the truth.
struct RampResult {
  double mean_error = 0, std_error = 0, raw_std = 0;
};
RampResult filter_ramp(const TemporalFilterOptions& o, double rate) {
  constexpr int kW = 32, kH = 32, kFrames = 60, kWarm = 30;
  std::mt19937 rng(5);
  const DepthLut lut = DepthLut::kinect({}, {}, {});
  TemporalDepthFilter filter(kW, kH, o);
  cv::Mat depth, out;
  double sum = 0, sum2 = 0, raw_sum = 0, raw_sum2 = 0;
  long n = 0;
  for (int k = 0; k < kFrames; ++k) {
    const double z = 2.5 + rate * k;
    lut.apply(noisy_raw_plane(z, kW, kH, rng), depth);
    filter.update(depth, out);
    if (k < kWarm) continue;
    for (int v = 0; v < kH; ++v)
      for (int u = 0; u < kW; ++u) {
        const double e = out.at<float>(v, u) - z, er = depth.at<float>(v, u) - z;
        sum += e;
        sum2 += e * e;
        raw_sum += er;
        raw_sum2 += er * er;
        ++n;
      }
  }
  RampResult r;
  r.mean_error = sum / n;
  r.std_error = std::sqrt(sum2 / n - r.mean_error * r.mean_error);
  r.raw_std = std::sqrt(raw_sum2 / n - (raw_sum / n) * (raw_sum / n));
  return r;
}

TEST(TemporalDepthFilter, ConstantVelocityFollowsADepthRampThatTheRandomWalkTrails) {
  // 0.3 m/s at 30 Hz along the rays (the flying path's vertical speed at its fastest), about one
  // sigma of the 2.5-3.1 m depth noise per frame.
  TemporalFilterOptions rw, cv;
  rw.model = PixelMotionModel::kRandomWalk;
  cv.model = PixelMotionModel::kConstantVelocity;
  const RampResult a = filter_ramp(rw, 0.01), b = filter_ramp(cv, 0.01);
  // The random walk trails the surface by several millimetres (the gate caps it); the constant-
  // velocity model follows it to within the quantisation of the depth levels.
  EXPECT_LT(a.mean_error, -0.005) << "random walk";
  EXPECT_LT(std::abs(b.mean_error), 0.0015) << "constant velocity";
  // ... and still smooths the 12-16 mm noise (the model and the 18-26 mm level steps there).
  EXPECT_LT(b.std_error, b.raw_std / 1.6) << "raw " << b.raw_std;
  // A static plane at 2.5 m: both smooth, the random walk more (its gain settles lower). The
  // alpha-beta steady state of the constant-velocity model for lambda = accel_sigma / sigma_z
  // = 5e-4 / 0.0103 (Kalata 1984) lowers the std 2.1x, the random walk's q_rel = 0.02 3.8x (on
  // Gaussian noise; 2.0x and 2.95x measured here with the 18 mm level steps).
  const RampResult sa = filter_ramp(rw, 0.0), sb = filter_ramp(cv, 0.0);
  EXPECT_LT(std::abs(sb.mean_error), 0.0015);
  EXPECT_LT(sa.std_error, sb.std_error);
  EXPECT_LT(sb.std_error, sb.raw_std / 1.8) << "raw " << sb.raw_std;
  EXPECT_LT(sa.std_error, sa.raw_std / 2.5) << "raw " << sa.raw_std;  // 2.95x here (level steps)
}

TEST(TemporalDepthFilter, ConstantVelocityUpdateByHand) {
  TemporalFilterOptions o;
  o.model = PixelMotionModel::kConstantVelocity;
  o.accel_sigma = 1e-3;
  o.velocity_sigma = 0.02;
  TemporalDepthFilter filter(2, 1, o);
  cv::Mat in(1, 2, CV_32FC1), out;
  in.at<float>(0, 0) = 2.0f;
  in.at<float>(0, 1) = 2.0f;
  filter.update(in, out);
  const double c = filter.coefficients().r_coeff;
  const double r = c * 16.0, pw0 = 0.02 * 0.02, qa = 1e-6;
  EXPECT_EQ(out.at<float>(0, 0), 2.0f);  // first frame: z = m, w = 0, P = diag(r, pw0)
  EXPECT_FLOAT_EQ(filter.variance().at<float>(0, 0), static_cast<float>(r));
  EXPECT_EQ(filter.rate().at<float>(0, 0), 0.0f);
  EXPECT_FLOAT_EQ(filter.rate_variance().at<float>(0, 0), static_cast<float>(pw0));
  in.at<float>(0, 0) = 0.0f;   // invalid: no depth, no state
  in.at<float>(0, 1) = 2.03f;  // within the gate (sqrt(s) = 0.02)
  filter.update(in, out);
  EXPECT_EQ(out.at<float>(0, 0), 0.0f);
  EXPECT_EQ(filter.variance().at<float>(0, 0), 0.0f);
  EXPECT_EQ(filter.rate_variance().at<float>(0, 0), 0.0f);
  // By hand: P- = [r + pw0 + qa/4, pw0 + qa/2; ., pw0 + qa], s = P-11 + r', K = P-(:,1) / s.
  const double rp = c * std::pow(2.03, 4);
  const double a11 = r + pw0 + qa / 4, a12 = pw0 + qa / 2, a22 = pw0 + qa, s = a11 + rp;
  const double k1 = a11 / s, k2 = a12 / s, nu = 0.03;
  EXPECT_NEAR(out.at<float>(0, 1), 2.0 + k1 * nu, 1e-6);
  EXPECT_NEAR(filter.rate().at<float>(0, 1), k2 * nu, 1e-7);
  EXPECT_NEAR(filter.variance().at<float>(0, 1), (1 - k1) * a11, 1e-9);
  EXPECT_NEAR(filter.covariance12().at<float>(0, 1), (1 - k1) * a12, 1e-9);
  EXPECT_NEAR(filter.rate_variance().at<float>(0, 1), a22 - k2 * a12, 1e-9);
  // Outside the gate (0.5 m away): a reset to the measurement with no rate.
  in.at<float>(0, 1) = 2.6f;
  filter.update(in, out);
  EXPECT_EQ(out.at<float>(0, 1), 2.6f);
  EXPECT_EQ(filter.rate().at<float>(0, 1), 0.0f);
  filter.reset();
  EXPECT_EQ(cv::countNonZero(filter.rate_variance()), 0);
  EXPECT_EQ(cv::countNonZero(filter.state()), 0);
}

TEST(TemporalDepthFilter, NoiseModelCoefficients) {
  TemporalFilterOptions o;
  o.noise = DepthNoiseModel::kAxial;
  EXPECT_FLOAT_EQ(KalmanCoefficients::from(o).r_coeff, 1.425e-3f * 1.425e-3f);
  o.noise = DepthNoiseModel::kQuantisationAware;  // + 1 / (12 * 348^2)
  EXPECT_FLOAT_EQ(KalmanCoefficients::from(o).r_coeff, 1.425e-3f * 1.425e-3f + 1.0f / (12.0f * 348.0f * 348.0f));
  o.gate_sigma = 0;
  EXPECT_THROW(KalmanCoefficients::from(o), std::invalid_argument);
  o.gate_sigma = 3;
  o.accel_sigma = 0;
  EXPECT_THROW(KalmanCoefficients::from(o), std::invalid_argument);
  o.accel_sigma = std::numeric_limits<double>::infinity();
  EXPECT_THROW(KalmanCoefficients::from(o), std::invalid_argument);
}

}  // namespace
}  // namespace rgbdflow::depth

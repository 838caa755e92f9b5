// The baseline stages against hand-derived values and against the fast stages they stand in for
// (depth.pipeline, markers.detect): depth from the disparity formula evaluated by hand in double,
// the correction by the Chebyshev series by hand, the temporal filter's second update by hand and
// its output over noisy frames against depth.pipeline's filter, registration of a uniform colour and of a colour
// image that names its own pixels (the nearest pixel of the projection by hand, and
// depth.pipeline's colour but for its hole fill), and the robot pose of a hand-made frame with
// three markers.
#include "plugin_registry.hpp"

#include <rgbdflow/messages.hpp>
#include <rgbdflow/testing/stage_runner.hpp>

#include <opencv2/imgproc.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <vector>

namespace rgbdflow::testing {
namespace {

// The vision plugins and the baseline's.
Registry& registry() {
  return plugin_registry({"librgbdflow-depth.so", "librgbdflow-markers.so", "librgbdflow-baseline.so"});
}

CameraSpec kinect() {
  CameraSpec c;
  c.id = "k0";
  c.ir = {640, 480, 594.21, 591.04, 339.31, 242.74};
  c.rgb = {640, 480, 529.22, 525.56, 328.94, 267.48};
  c.ir_to_rgb.T = {0.025, 0.0, 0.0};
  return c;
}

std::shared_ptr<RgbdFrame> raw_frame(const cv::Mat& raw, const cv::Mat& bgr) {
  auto f = std::make_shared<RgbdFrame>();
  f->delivered = true;
  f->depth = raw;
  f->bgr = bgr;
  return f;
}

TEST(BaselineDepth, DepthIsTheDisparityFormulaAndXyzMatchesThePipeline) {
  cv::Mat raw(480, 640, CV_16UC1);
  cv::randu(raw, 300, 1100);  // 0.4 m .. beyond doff: some levels invalid on each side
  raw.at<std::uint16_t>(0, 0) = KinectDisparityModel::kNoDisparity;
  const cv::Mat bgr(480, 640, CV_8UC3, cv::Scalar(10, 20, 30));
  const auto rig = make_rig({kinect()});
  StageRunner base(registry(), "baseline.depth", {{"temporal_filter", false}}, rig, 0);
  StageRunner fast(registry(), "depth.pipeline", {{"temporal_filter", false}}, rig, 0);
  const auto b = base.run<DepthFrame>(0, {raw_frame(raw, bgr)});
  const auto f = fast.run<DepthFrame>(0, {raw_frame(raw, bgr)});
  ASSERT_TRUE(b->valid);
  const KinectDisparityModel m;
  int valid = 0, disagree = 0;
  for (int v = 0; v < 480; ++v)
    for (int u = 0; u < 640; ++u) {
      const int kd = raw.at<std::uint16_t>(v, u);
      const double d = (m.doff - kd) / 8.0;
      const double z = (kd < 2047 && d > 0) ? m.baseline * m.focal / d : 0.0;
      const bool in_range = z >= 0.8 && z <= 4.5;
      const float zb = b->depth.at<float>(v, u);
      if (!in_range) {
        if (std::abs(z - 0.8) > 1e-5 && std::abs(z - 4.5) > 1e-5) {
          ASSERT_EQ(zb, 0.0f) << v << "," << u;
        }
        continue;
      }
      ++valid;
      ASSERT_NEAR(zb, z, 1e-7 * z) << v << "," << u;  // the double value rounded to float
      const float zf = f->depth.at<float>(v, u);
      if (zf != zb) ++disagree;
      const cv::Vec3f pb = b->xyz.at<cv::Vec3f>(v, u), pf = f->xyz.at<cv::Vec3f>(v, u);
      for (int i = 0; i < 3; ++i) ASSERT_NEAR(pb[i], pf[i], 1e-5) << v << "," << u;
    }
  EXPECT_GT(valid, 100000);
  EXPECT_EQ(disagree, 0);  // both tables are built in double from the same formula
  EXPECT_EQ(b->xyz.at<cv::Vec3f>(0, 0), cv::Vec3f(0, 0, 0));
}

TEST(BaselineDepth, CorrectionIsTheChebyshevSeriesByHandAndMatchesThePipeline) {
  CameraSpec cam = kinect();
  cam.correction.coefficients = {0.04, 0.05, 0.01, -0.003, 0.001, 0, 0, 0, 0.0005};  // bench/depth's
  cv::Mat raw(480, 640, CV_16UC1);
  cv::randu(raw, 600, 1020);  // about 0.9-4.4 m
  const auto rig = make_rig({cam});
  StageRunner base(registry(), "baseline.depth", {{"temporal_filter", false}, {"registration", false}}, rig, 0);
  StageRunner fast(registry(), "depth.pipeline", {{"temporal_filter", false}, {"registration", false}}, rig, 0);
  const auto b = base.run<DepthFrame>(0, {raw_frame(raw, cv::Mat())});
  const auto f = fast.run<DepthFrame>(0, {raw_frame(raw, cv::Mat())});
  ASSERT_TRUE(b->valid);
  const KinectDisparityModel m;
  const std::vector<double>& c = cam.correction.coefficients;
  int checked = 0;
  for (int v = 0; v < 480; ++v)
    for (int u = 0; u < 640; ++u) {
      const int kd = raw.at<std::uint16_t>(v, u);
      const double z = m.baseline * m.focal / ((m.doff - kd) / 8.0);
      if (z < 0.8 + 1e-4 || z > 4.5 - 1e-4) continue;
      // f(z) = sum c_i T_i(t), T_i(t) = cos(i acos t), t = (2 z - 5.3) / 3.7.
      const double t = (2 * z - 5.3) / 3.7;
      double fz = 0;
      for (std::size_t i = 0; i < c.size(); ++i) fz += c[i] * std::cos(static_cast<double>(i) * std::acos(t));
      ASSERT_NEAR(b->depth.at<float>(v, u), z - fz, 1e-7 * z) << v << "," << u;  // double, rounded once
      ASSERT_EQ(b->depth.at<float>(v, u), f->depth.at<float>(v, u)) << v << "," << u;
      ++checked;
    }
  EXPECT_GT(checked, 250000);
}

TEST(BaselineDepth, SecondFilterUpdateIsTheHandComputedKalmanStep) {
  const auto rig = make_rig({kinect()});
  StageRunner base(registry(), "baseline.depth", {{"registration", false}, {"pixel_model", "random_walk"}}, rig, 0);
  const cv::Mat bgr;
  const int l1 = 900, l2 = 901;  // adjacent levels: inside the gate
  base.run<DepthFrame>(0, {raw_frame(cv::Mat(480, 640, CV_16UC1, cv::Scalar(l1)), bgr)});
  const auto out = base.run<DepthFrame>(1, {raw_frame(cv::Mat(480, 640, CV_16UC1, cv::Scalar(l2)), bgr)});
  const KinectDisparityModel m;
  const double m1 = m.depth(l1), m2 = m.depth(l2);
  const double bf8 = 8 * m.baseline * m.focal;
  const double c = 1.425e-3 * 1.425e-3 + 1.0 / (12 * bf8 * bf8);  // quantisation-aware r = c z^4
  const double r1 = c * std::pow(m1, 4), r2 = c * std::pow(m2, 4);
  const double pp = r1 + 0.02 * r2;                 // P- = P + q_rel r
  const double k = pp / (pp + r2);                  // eq. 4
  const double z = m1 + k * (m2 - m1);              // eq. 5
  ASSERT_LE((m2 - m1) * (m2 - m1), 9 * (pp + r2));  // inside the 3-sigma gate
  EXPECT_NEAR(out->depth.at<float>(100, 100), z, 2e-7 * z);
  EXPECT_NEAR(out->depth.at<float>(479, 639), z, 2e-7 * z);
}

TEST(BaselineDepth, SecondConstantVelocityUpdateIsTheHandComputedStep) {
  const auto rig = make_rig({kinect()});
  StageRunner base(registry(), "baseline.depth",
                   {{"registration", false}, {"pixel_model", "constant_velocity"}, {"accel_sigma", 1e-3},
                    {"velocity_sigma", 0.02}},
                   rig, 0);
  const cv::Mat bgr;
  const int l1 = 900, l2 = 901;
  base.run<DepthFrame>(0, {raw_frame(cv::Mat(480, 640, CV_16UC1, cv::Scalar(l1)), bgr)});
  const auto out = base.run<DepthFrame>(1, {raw_frame(cv::Mat(480, 640, CV_16UC1, cv::Scalar(l2)), bgr)});
  const KinectDisparityModel m;
  const double m1 = m.depth(l1), m2 = m.depth(l2);
  const double bf8 = 8 * m.baseline * m.focal;
  const double c = 1.425e-3 * 1.425e-3 + 1.0 / (12 * bf8 * bf8);
  const double r1 = c * std::pow(m1, 4), r2 = c * std::pow(m2, 4);
  // After the first frame: z = m1, w = 0, P = diag(r1, 0.02^2); prediction adds qa [1/4 1/2; 1/2 1].
  const double qa = 1e-6, a11 = r1 + 0.02 * 0.02 + qa / 4;
  const double z = m1 + a11 / (a11 + r2) * (m2 - m1);
  EXPECT_NEAR(out->depth.at<float>(100, 100), z, 2e-7 * z);
  EXPECT_NEAR(out->depth.at<float>(479, 639), z, 2e-7 * z);
}

class BaselineFilter : public ::testing::TestWithParam<const char*> {};  // the pixel model

TEST_P(BaselineFilter, OverNoisyFramesMatchesDepthPipelinesFilter) {
  // Five frames of a surface 1-4 m with +-1 level noise (inside the gate), 5 % holes that move,
  // and a block that jumps 40 levels on frame 3 (outside the gate: reset).
  const auto rig = make_rig({kinect()});
  StageRunner base(registry(), "baseline.depth", {{"registration", false}, {"pixel_model", GetParam()}}, rig, 0);
  StageRunner fast(registry(), "depth.pipeline", {{"registration", false}, {"pixel_model", GetParam()}}, rig, 0);
  cv::RNG rng(7);
  for (int k = 0; k < 5; ++k) {
    cv::Mat raw(480, 640, CV_16UC1);
    for (int v = 0; v < 480; ++v)
      for (int u = 0; u < 640; ++u) {
        int level = 700 + (u + v) * 300 / 1120 + rng.uniform(-1, 2);
        if (k == 3 && u < 100 && v < 100) level -= 40;
        raw.at<std::uint16_t>(v, u) =
            rng.uniform(0, 20) == 0 ? KinectDisparityModel::kNoDisparity : static_cast<std::uint16_t>(level);
      }
    const auto b = base.run<DepthFrame>(k, {raw_frame(raw, cv::Mat())});
    const auto f = fast.run<DepthFrame>(k, {raw_frame(raw, cv::Mat())});
    ASSERT_TRUE(b->valid);
    int smoothed = 0;
    for (int v = 0; v < 480; ++v)
      for (int u = 0; u < 640; ++u) {
        const float zb = b->depth.at<float>(v, u), zf = f->depth.at<float>(v, u);
        ASSERT_NEAR(zb, zf, 3e-7 * zf) << k << ": " << v << "," << u;
        ASSERT_EQ(zb == 0.0f, zf == 0.0f) << k << ": " << v << "," << u;
        if (zb != 0.0f && zb != KinectDisparityModel().depth(raw.at<std::uint16_t>(v, u))) ++smoothed;
      }
    if (k > 0) EXPECT_GT(smoothed, 200000) << k;  // most pixels are filtered, not reset
  }
}

INSTANTIATE_TEST_SUITE_P(PixelModel, BaselineFilter, ::testing::Values("random_walk", "constant_velocity"));

TEST(BaselineDepth, UniformColourRegistersAsItselfAndNoDepthIsBlack) {
  cv::Mat raw(480, 640, CV_16UC1, cv::Scalar(900));  // about 2.8 m everywhere
  raw(cv::Rect(300, 200, 20, 20)).setTo(KinectDisparityModel::kNoDisparity);
  const cv::Mat bgr(480, 640, CV_8UC3, cv::Scalar(40, 90, 200));
  const auto rig = make_rig({kinect()});
  StageRunner base(registry(), "baseline.depth", {{"temporal_filter", false}}, rig, 0);
  const auto out = base.run<DepthFrame>(0, {raw_frame(raw, bgr)});
  EXPECT_EQ(out->bgr.at<cv::Vec3b>(240, 200), cv::Vec3b(40, 90, 200));
  EXPECT_EQ(out->bgr.at<cv::Vec3b>(100, 500), cv::Vec3b(40, 90, 200));
  EXPECT_EQ(out->bgr.at<cv::Vec3b>(210, 310), cv::Vec3b(0, 0, 0));
}

// Colour (b, g, r) = (u mod 256, v mod 256, 16 + u / 256 + 4 (v / 256)) names its pixel (u, v).
cv::Vec3b pixel_colour(int u, int v) {
  return cv::Vec3b(static_cast<std::uint8_t>(u & 255), static_cast<std::uint8_t>(v & 255),
                   static_cast<std::uint8_t>(16 + (u >> 8) + 4 * (v >> 8)));
}

TEST(BaselineDepth, ColourIsTheNearestPixelOfTheProjectionAndDepthPipelinesButForTheHoleFill) {
  CameraSpec cam = kinect();
  cam.ir_to_rgb.R = Eigen::AngleAxisd(0.01, Eigen::Vector3d::UnitY()).toRotationMatrix();
  cam.ir_to_rgb.T = {0.025, -0.002, 0.004};
  // A slanted surface about 0.9-3 m; one-pixel holes every 11th pixel of every 5th row (filled by
  // depth.pipeline's colour_hole_fill of 3 px) and a 20 x 20 hole (its centre too far to fill).
  cv::Mat raw(480, 640, CV_16UC1);
  for (int v = 0; v < 480; ++v)
    for (int u = 0; u < 640; ++u) {
      const bool hole = (v % 5 == 0 && u % 11 == 0) || (u >= 300 && u < 320 && v >= 200 && v < 220);
      raw.at<std::uint16_t>(v, u) = hole ? KinectDisparityModel::kNoDisparity
                                         : static_cast<std::uint16_t>(700 + u * 230 / 640 + (v % 7));
    }
  cv::Mat bgr(480, 640, CV_8UC3);
  for (int v = 0; v < 480; ++v)
    for (int u = 0; u < 640; ++u) bgr.at<cv::Vec3b>(v, u) = pixel_colour(u, v);
  const auto rig = make_rig({cam});
  StageRunner base(registry(), "baseline.depth", {{"temporal_filter", false}}, rig, 0);
  StageRunner fast(registry(), "depth.pipeline", {{"temporal_filter", false}}, rig, 0);
  const auto b = base.run<DepthFrame>(0, {raw_frame(raw, bgr)});
  const auto f = fast.run<DepthFrame>(0, {raw_frame(raw, bgr)});
  ASSERT_TRUE(b->valid);
  ASSERT_FALSE(f->bgr.empty());
  const KinectDisparityModel m;
  const Eigen::Matrix3d& R = cam.ir_to_rgb.R;
  const Eigen::Vector3d& T = cam.ir_to_rgb.T;
  int checked = 0, inside = 0, filled = 0;
  for (int v = 0; v < 480; ++v)
    for (int u = 0; u < 640; ++u) {
      const cv::Vec3b cb = b->bgr.at<cv::Vec3b>(v, u), cf = f->bgr.at<cv::Vec3b>(v, u);
      const int kd = raw.at<std::uint16_t>(v, u);
      if (kd == KinectDisparityModel::kNoDisparity) {
        ASSERT_EQ(cb, cv::Vec3b(0, 0, 0)) << v << "," << u;  // no depth: black, no hole fill
        if (cf != cv::Vec3b(0, 0, 0)) ++filled;
        continue;
      }
      // The projection by hand in double: p' = R z (x/z, y/z, 1) + T, nearest RGB pixel.
      const double z = m.baseline * m.focal / ((m.doff - kd) / 8.0);
      ASSERT_GT(z, 0.8);
      ASSERT_LT(z, 4.5);
      const Eigen::Vector3d p =
          R * Eigen::Vector3d((u - cam.ir.cx) / cam.ir.fx * z, (v - cam.ir.cy) / cam.ir.fy * z, z) + T;
      const double x = cam.rgb.fx * p.x() / p.z() + cam.rgb.cx, y = cam.rgb.fy * p.y() / p.z() + cam.rgb.cy;
      // Within float rounding of a boundary between two pixels: either may be taken.
      const auto near_tie = [](double c) { return std::abs(c + 0.5 - std::round(c + 0.5)) < 2e-3; };
      if (near_tie(x) || near_tie(y)) continue;
      ++checked;
      const int xi = static_cast<int>(std::floor(x + 0.5)), yi = static_cast<int>(std::floor(y + 0.5));
      const bool in = xi >= 0 && xi < 640 && yi >= 0 && yi < 480;
      inside += in;
      ASSERT_EQ(cb, in ? pixel_colour(xi, yi) : cv::Vec3b(0, 0, 0)) << v << "," << u;
      ASSERT_EQ(cb, cf) << v << "," << u;  // depth.pipeline's colour where there is depth
    }
  EXPECT_GT(checked, 290000);
  EXPECT_GT(inside, 250000);
  EXPECT_GT(filled, 5000);  // depth.pipeline fills the one-pixel holes (about 5,600)
}

TEST(BaselineMarkers, PoseOfThreeMarkersIsTheTriangleCentreAndMatchesMarkersDetect) {
  // A plane at z = 2.5 m seen through f = 525 px; the robot's markers 6 px in radius (as in
  // bench/markers): front (320, 240), back (263, 215) and (263, 265), and two distractors.
  cv::Mat colour(480, 640, CV_8UC3, cv::Scalar(90, 80, 70));
  const cv::Scalar yellow(0, 230, 240);
  for (const cv::Point p :
       {cv::Point(320, 240), cv::Point(263, 215), cv::Point(263, 265), cv::Point(500, 100), cv::Point(100, 400)})
    cv::circle(colour, p, 6, yellow, cv::FILLED);
  cv::Mat xyz(480, 640, CV_32FC3);
  for (int v = 0; v < 480; ++v)
    for (int u = 0; u < 640; ++u)
      xyz.at<cv::Vec3f>(v, u) = cv::Vec3f((u - 319.5f) * 2.5f / 525, (v - 239.5f) * 2.5f / 525, 2.5f);
  auto in = std::make_shared<DepthFrame>();
  in->valid = true;
  in->bgr = colour;
  in->xyz = xyz;
  in->depth = cv::Mat(480, 640, CV_32FC1, cv::Scalar(2.5));
  const auto rig = make_rig({kinect()});
  StageRunner base(registry(), "baseline.markers", {}, rig, 0);
  StageRunner fast(registry(), "markers.detect", {}, rig, 0);
  const auto b = base.run<PoseMeasurement>(0, {in});
  const auto f = fast.run<PoseMeasurement>(0, {in});
  ASSERT_TRUE(b->valid);
  ASSERT_TRUE(f->valid);
  // Centre of the triangle by hand: mean pixel (282, 240) on the plane.
  EXPECT_NEAR(b->position.x(), (282 - 319.5) * 2.5 / 525, 2e-3);
  EXPECT_NEAR(b->position.y(), (240 - 239.5) * 2.5 / 525, 2e-3);
  EXPECT_NEAR(b->position.z(), 2.5, 1e-6);
  EXPECT_NEAR((b->position - f->position).norm(), 0.0, 1e-9);
  ASSERT_EQ(b->markers.size(), 3u);
  EXPECT_NEAR(b->markers[0].centroid.x(), 320, 0.5);  // front marker first
  // Nothing yellow: no measurement, and the port is still emitted.
  auto empty = std::make_shared<DepthFrame>(*in);
  empty->bgr = cv::Mat(480, 640, CV_8UC3, cv::Scalar(90, 80, 70));
  EXPECT_FALSE(base.run<PoseMeasurement>(1, {empty})->valid);
}

}  // namespace
}  // namespace rgbdflow::testing

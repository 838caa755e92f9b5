// The fused pipeline against the separate steps, for Kinect raw input and for TUM-style
// registered 16-bit depth.
#include "test_camera.hpp"

#include <rgbdflow/depth/depth_pipeline.hpp>

#include <gtest/gtest.h>

#include <random>
#include <string>
#include <tuple>

namespace rgbdflow::depth {
namespace {

using rgbdflow::depth::test::kinect_camera;

cv::Mat random_raw(std::mt19937& rng, int lo, int hi) {
  std::uniform_int_distribution<int> level(lo, hi), hole(0, 9);
  cv::Mat raw(480, 640, CV_16UC1);
  for (int v = 0; v < 480; ++v)
    for (int u = 0; u < 640; ++u)
      raw.at<std::uint16_t>(v, u) = hole(rng) == 0 ? 2047 : static_cast<std::uint16_t>(level(rng));
  return raw;
}

cv::Mat random_colour(std::mt19937& rng) {
  cv::Mat c(480, 640, CV_8UC3);
  cv::randu(c, 0, 256);
  (void)rng;
  return c;
}

double max_abs_diff(const cv::Mat& a, const cv::Mat& b) { return cv::norm(a, b, cv::NORM_INF); }

// The colour hole fill (px) and the per-pixel model.
class FusedKinect : public ::testing::TestWithParam<std::tuple<int, PixelMotionModel>> {};

TEST_P(FusedKinect, EqualsSeparateSteps) {
  const CameraSpec cam = kinect_camera();
  DepthPipelineOptions options;
  options.colour_hole_fill = std::get<0>(GetParam());
  options.filter.model = std::get<1>(GetParam());
  options.filter.disparity = cam.disparity;
  DepthPipeline fused(cam, options);
  const DepthLut lut = DepthLut::kinect(cam.disparity, cam.correction, {});
  TemporalDepthFilter filter(640, 480, options.filter);
  const ColourRegistration reg(cam.ir, cam.rgb, cam.ir_to_rgb, false, std::get<0>(GetParam()),
                               static_cast<float>(options.colour_fallback_depth));
  std::mt19937 rng(11);
  const cv::Mat base = random_raw(rng, 600, 1030);  // includes levels outside 0.8-4.5 m
  for (int k = 0; k < 4; ++k) {
    cv::Mat raw = base.clone();
    if (k == 3) raw = random_raw(rng, 600, 1030);  // every pixel moves: resets
    const cv::Mat colour = random_colour(rng);
    fused.process(raw, colour);
    cv::Mat depth, filtered, xyz, registered;
    lut.apply(raw, depth);
    filter.update(depth, filtered);
    back_project(filtered, cam.ir, xyz);
    reg.apply(filtered, colour, registered);
    EXPECT_LE(max_abs_diff(fused.depth(), filtered), 1e-6) << "frame " << k;
    EXPECT_LE(max_abs_diff(fused.xyz(), xyz), 1e-6) << "frame " << k;
    EXPECT_EQ(max_abs_diff(fused.colour(), registered), 0.0) << "frame " << k;
  }
  // Non-trivial content: some valid depth, some registered colour.
  EXPECT_GT(cv::countNonZero(fused.depth()), 100000);
  EXPECT_GT(cv::countNonZero(fused.colour().reshape(1)), 100000);
}

INSTANTIATE_TEST_SUITE_P(HoleFillAndModel, FusedKinect,
                         ::testing::Combine(::testing::Values(0, 3),
                                            ::testing::Values(PixelMotionModel::kRandomWalk,
                                                              PixelMotionModel::kConstantVelocity)),
                         [](const auto& info) {
                           return "fill" + std::to_string(std::get<0>(info.param)) +
                                  (std::get<1>(info.param) == PixelMotionModel::kRandomWalk ? "_random_walk"
                                                                                           : "_constant_velocity");
                         });

TEST(DepthPipeline, StepsSwitchOffAndOutputsAreSelectable) {
  const CameraSpec cam = kinect_camera();
  DepthPipelineOptions o;
  o.lut.validity = false;
  o.lut.correction = false;
  o.temporal_filter = false;
  o.outputs = kOutputXyz;
  DepthPipeline fused(cam, o);
  std::mt19937 rng(5);
  const cv::Mat raw = random_raw(rng, 0, 1089);
  fused.process(raw, cv::Mat());
  EXPECT_TRUE(fused.depth().empty());
  EXPECT_TRUE(fused.colour().empty());
  // Raw levels straight to metres: z = 348 / (1090 - kd), then x = (u - cx) z / fx.
  for (int v = 0; v < 480; v += 37)
    for (int u = 0; u < 640; u += 41) {
      const int kd = raw.at<std::uint16_t>(v, u);
      const double z = kd == 2047 ? 0.0 : 348.0 / (1090.0 - kd);
      const cv::Vec3f p = fused.xyz().at<cv::Vec3f>(v, u);
      ASSERT_NEAR(p[2], z, 1e-5 * std::max(1.0, z));
      ASSERT_NEAR(p[0], (u - 339.31) * z / 594.21, 1e-5 * std::max(1.0, z));
    }
}

// TUM's registered 16-bit depth on the colour grid (TUM's default intrinsics).
CameraSpec tum_camera() {
  CameraSpec cam;
  cam.rgb = {640, 480, 525.0, 525.0, 319.5, 239.5};
  cam.depth_registered = true;
  cam.depth_scale = 5000.0;
  return cam;
}

TEST(DepthPipeline, TumRegisteredDepthEqualsSeparateSteps) {
  const CameraSpec cam = tum_camera();
  DepthPipelineOptions options;
  options.colour_hole_fill = 0;  // the plain registration (the fill: the tests below)
  options.colour_fallback_depth = 0;
  DepthPipeline fused(cam, options);
  const DepthLut lut = DepthLut::scaled(5000.0, {}, {});
  TemporalDepthFilter filter(640, 480);
  const ColourRegistration reg(cam.rgb, cam.rgb, {}, true);
  std::mt19937 rng(2);
  const cv::Mat raw = random_raw(rng, 0, 30000);  // 2047 here is 0.41 m: invalid by range
  const cv::Mat colour = random_colour(rng);
  fused.process(raw, colour);
  cv::Mat depth, xyz, registered;
  lut.apply(raw, depth);
  filter.update(depth, depth);
  back_project(depth, cam.rgb, xyz);
  reg.apply(depth, colour, registered);
  EXPECT_LE(max_abs_diff(fused.depth(), depth), 1e-6);
  EXPECT_LE(max_abs_diff(fused.xyz(), xyz), 1e-6);
  EXPECT_EQ(max_abs_diff(fused.colour(), registered), 0.0);
  // Identity registration: colour of the same pixel where depth is valid.
  for (int v = 0; v < 480; v += 13)
    for (int u = 0; u < 640; u += 17) {
      const int d = raw.at<std::uint16_t>(v, u);
      const bool valid = d >= 4000 && d <= 22500;  // 0.8-4.5 m at 5000 per metre
      ASSERT_EQ(fused.colour().at<cv::Vec3b>(v, u), valid ? colour.at<cv::Vec3b>(v, u) : cv::Vec3b(0, 0, 0));
    }
}

TEST(DepthPipeline, TumHoleFillColoursPixelsNearValidDepthOfTheirRow) {
  const CameraSpec cam = tum_camera();
  DepthPipelineOptions options;
  options.colour_hole_fill = 2;
  options.colour_fallback_depth = 0;
  options.temporal_filter = false;
  DepthPipeline fused(cam, options);
  std::mt19937 rng(4);
  const cv::Mat raw = random_raw(rng, 0, 30000);
  const cv::Mat colour = random_colour(rng);
  fused.process(raw, colour);
  auto valid = [&](int v, int u) {
    if (u < 0 || u >= 640) return false;
    const int d = raw.at<std::uint16_t>(v, u);
    return d >= 4000 && d <= 22500;
  };
  int filled = 0;
  for (int v = 0; v < 480; v += 7)
    for (int u = 0; u < 640; ++u) {
      // Identity registration: a pixel's own colour where it, or a pixel of its row at most 2 px
      // away, has valid depth; the depth itself keeps the hole.
      const bool near = valid(v, u) || valid(v, u - 1) || valid(v, u + 1) || valid(v, u - 2) || valid(v, u + 2);
      ASSERT_EQ(fused.colour().at<cv::Vec3b>(v, u), near ? colour.at<cv::Vec3b>(v, u) : cv::Vec3b(0, 0, 0))
          << "v " << v << " u " << u;
      if (!valid(v, u)) {
        ASSERT_EQ(fused.depth().at<float>(v, u), 0.0f);
        if (near) ++filled;
      }
    }
  EXPECT_GT(filled, 1000);
}

TEST(DepthPipeline, TumFallbackDepthGivesEveryPixelItsColour) {
  // Registered data needs no depth for its colour: with the fallback, every pixel has its own
  // colour, holes, out-of-range depths and all; the depth keeps its holes.
  const CameraSpec cam = tum_camera();
  DepthPipelineOptions options;  // the defaults: hole fill 3 px, fallback 2.5 m
  options.temporal_filter = false;
  DepthPipeline fused(cam, options);
  std::mt19937 rng(5);
  const cv::Mat raw = random_raw(rng, 0, 30000);
  const cv::Mat colour = random_colour(rng);
  fused.process(raw, colour);
  EXPECT_EQ(max_abs_diff(fused.colour(), colour), 0.0);
  EXPECT_GT(cv::countNonZero(fused.depth() == 0), 1000);
}

TEST(DepthPipeline, KinectHolesBeyondTheFillAreRegisteredAtTheFallbackDepth) {
  // A second formulation: the depth with every hole filled by hand (the nearest valid pixel of
  // its row within 2 px, left on a tie, else 2.5 m), registered without any fill, gives the colour
  // the pipeline gives with hole fill 2 and fallback 2.5 m.
  const CameraSpec cam = kinect_camera();
  DepthPipelineOptions options;
  options.colour_hole_fill = 2;
  options.colour_fallback_depth = 2.5;
  options.temporal_filter = false;
  DepthPipeline fused(cam, options);
  std::mt19937 rng(6);
  cv::Mat raw = random_raw(rng, 600, 1000);
  for (int v = 0; v < 480; ++v)  // holes: a band, runs of 1-5 pixels, a wide gap
    for (int u = 0; u < 640; ++u)
      if (u < 8 || (u % 37) < (v % 5) + 1 || (u > 300 && u < 340)) raw.at<std::uint16_t>(v, u) = 2047;
  const cv::Mat colour = random_colour(rng);
  fused.process(raw, colour);
  cv::Mat filled = fused.depth().clone();
  for (int v = 0; v < 480; ++v) {
    const float* z = fused.depth().ptr<float>(v);
    for (int u = 0; u < 640; ++u) {
      if (z[u] > 0) continue;
      float f = 2.5f;
      for (int k = 1; k <= 2; ++k) {
        if (u - k >= 0 && z[u - k] > 0) {
          f = z[u - k];
          break;
        }
        if (u + k < 640 && z[u + k] > 0) {
          f = z[u + k];
          break;
        }
      }
      filled.at<float>(v, u) = f;
    }
  }
  const ColourRegistration plain(cam.ir, cam.rgb, cam.ir_to_rgb, false, 0, 0.0f);
  cv::Mat expected;
  plain.apply(filled, colour, expected);
  EXPECT_EQ(max_abs_diff(fused.colour(), expected), 0.0);
  EXPECT_THROW(ColourRegistration(cam.ir, cam.rgb, cam.ir_to_rgb, false, 0, -1.0f), std::invalid_argument);
}

TEST(DepthPipeline, RejectsWrongInput) {
  DepthPipeline p(kinect_camera());
  EXPECT_THROW(p.process(cv::Mat(480, 640, CV_32FC1), cv::Mat(480, 640, CV_8UC3)), std::invalid_argument);
  EXPECT_THROW(p.process(cv::Mat(480, 640, CV_16UC1), cv::Mat(240, 320, CV_8UC3)), std::invalid_argument);
}

}  // namespace
}  // namespace rgbdflow::depth

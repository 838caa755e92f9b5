// Back-projection and colour registration against hand-computed pixels, pinning the
// convention p_rgb = R p_ir + T of ir_to_rgb (docs/algorithms.md §2).
#include <rgbdflow/depth/projection.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <string>
#include <utility>
#include <vector>

namespace rgbdflow::depth {
namespace {

const Intrinsics kIr{640, 480, 500.0, 500.0, 320.0, 240.0};
const Intrinsics kRgb{640, 480, 520.0, 510.0, 330.0, 250.0};

// Registered colour at depth pixel (u, v) = 400, 300, depth 2 m: the IR point is
// p = (80 * 2 / 500, 60 * 2 / 500, 2) = (0.32, 0.24, 2).
struct Case {
  RigidTransform ir_to_rgb;
  int u_rgb, v_rgb;  // by hand, below
};

cv::Vec3b registered_at_400_300(const RigidTransform& t, int u_rgb, int v_rgb) {
  cv::Mat depth(480, 640, CV_32FC1, cv::Scalar(0));
  depth.at<float>(300, 400) = 2.0f;
  cv::Mat colour(480, 640, CV_8UC3, cv::Scalar(10, 20, 30));
  colour.at<cv::Vec3b>(v_rgb, u_rgb) = cv::Vec3b(200, 100, 50);
  const ColourRegistration reg(kIr, kRgb, t);
  cv::Mat out;
  reg.apply(depth, colour, out);
  EXPECT_EQ(out.at<cv::Vec3b>(0, 0), cv::Vec3b(0, 0, 0));  // no depth: black
  return out.at<cv::Vec3b>(300, 400);
}

TEST(ColourRegistration, TranslationWithBothSignsLandsOnTheHandComputedPixel) {
  // R = I, T = (0.025, -0.01, 0.05): p' = (0.345, 0.23, 2.05);
  // u' = 520 * 0.345 / 2.05 + 330 = 417.51 -> 418, v' = 510 * 0.23 / 2.05 + 250 = 307.22 -> 307.
  RigidTransform t;
  t.T = {0.025, -0.01, 0.05};
  EXPECT_EQ(registered_at_400_300(t, 418, 307), cv::Vec3b(200, 100, 50));
  // T = (-0.03, 0.02, -0.04): p' = (0.29, 0.26, 1.96);
  // u' = 520 * 0.29 / 1.96 + 330 = 406.94 -> 407, v' = 510 * 0.26 / 1.96 + 250 = 317.65 -> 318.
  t.T = {-0.03, 0.02, -0.04};
  EXPECT_EQ(registered_at_400_300(t, 407, 318), cv::Vec3b(200, 100, 50));
  // The inverse convention p = R^T (p' - T) would land elsewhere (u' = 520 * 0.35 / 2.04 + 330
  // = 419.2): that pixel must not be the one sampled.
  EXPECT_NE(registered_at_400_300(t, 419, 302), cv::Vec3b(200, 100, 50));
}

TEST(ColourRegistration, NonIdentityRotation) {
  // R about z by a = 0.1 rad: x' = c 0.32 - s 0.24 + 0.025, y' = s 0.32 + c 0.24 - 0.01, z' = 2.05
  // with c = 0.99500417, s = 0.09983342: x' = 0.31944, y' = 0.26075;
  // u' = 520 * 0.31944 / 2.05 + 330 = 411.03 -> 411, v' = 510 * 0.26075 / 2.05 + 250 = 314.87 -> 315.
  const double a = 0.1, c = std::cos(a), s = std::sin(a);
  RigidTransform t;
  t.R << c, -s, 0, s, c, 0, 0, 0, 1;
  t.T = {0.025, -0.01, 0.05};
  EXPECT_EQ(registered_at_400_300(t, 411, 315), cv::Vec3b(200, 100, 50));
  // R^T instead of R: x' = 0.36137, u' = 421.7: not sampled.
  EXPECT_NE(registered_at_400_300(t, 422, 309), cv::Vec3b(200, 100, 50));
}

TEST(ColourRegistration, OutsideAndBehindAreBlack) {
  RigidTransform t;
  t.T = {2.0, 0.0, 0.0};  // shifts every point far to the right
  cv::Mat depth(480, 640, CV_32FC1, cv::Scalar(1.0));
  cv::Mat colour(480, 640, CV_8UC3, cv::Scalar(1, 2, 3));
  cv::Mat out;
  ColourRegistration(kIr, kRgb, t).apply(depth, colour, out);
  EXPECT_EQ(cv::countNonZero(out.reshape(1)), 0);
  t.T = {0.0, 0.0, -5.0};  // behind the RGB camera
  ColourRegistration(kIr, kRgb, t).apply(depth, colour, out);
  EXPECT_EQ(cv::countNonZero(out.reshape(1)), 0);
}

// Row 300 has depth 2 m up to u = 397 and 3 m from u = 403; u = 398..402 has none. With
// R = I, T = (0.025, -0.01, 0.05):
//   u = 400 with 2 m (the left neighbour wins the tie at distance 3): the case above, (418, 307);
//   u = 401 with 3 m (right neighbour at distance 2): p = (81 * 3 / 500, 60 * 3 / 500, 3)
//   = (0.486, 0.36, 3), p' = (0.511, 0.35, 3.05), u' = 520 * 0.511 / 3.05 + 330 = 417.12 -> 417,
//   v' = 510 * 0.35 / 3.05 + 250 = 308.52 -> 309.
TEST(ColourRegistration, HoleFillRegistersHolesWithTheNearestValidDepthOfTheRow) {
  cv::Mat depth(480, 640, CV_32FC1, cv::Scalar(0));
  for (int u = 300; u <= 397; ++u) depth.at<float>(300, u) = 2.0f;
  for (int u = 403; u <= 500; ++u) depth.at<float>(300, u) = 3.0f;
  cv::Mat colour(480, 640, CV_8UC3, cv::Scalar(10, 20, 30));
  colour.at<cv::Vec3b>(307, 418) = cv::Vec3b(200, 100, 50);
  colour.at<cv::Vec3b>(309, 417) = cv::Vec3b(201, 101, 51);
  RigidTransform t;
  t.T = {0.025, -0.01, 0.05};
  const cv::Mat depth_before = depth.clone();
  cv::Mat out;
  ColourRegistration(kIr, kRgb, t, false, 3).apply(depth, colour, out);
  EXPECT_EQ(out.at<cv::Vec3b>(300, 400), cv::Vec3b(200, 100, 50));
  EXPECT_EQ(out.at<cv::Vec3b>(300, 401), cv::Vec3b(201, 101, 51));
  for (int u = 398; u <= 402; ++u) EXPECT_NE(out.at<cv::Vec3b>(300, u), cv::Vec3b(0, 0, 0)) << "u = " << u;
  EXPECT_EQ(out.at<cv::Vec3b>(300, 297), cv::Vec3b(10, 20, 30));  // 3 px from valid depth
  EXPECT_EQ(out.at<cv::Vec3b>(300, 503), cv::Vec3b(10, 20, 30));
  EXPECT_EQ(out.at<cv::Vec3b>(300, 296), cv::Vec3b(0, 0, 0));  // 4 px: black
  EXPECT_EQ(out.at<cv::Vec3b>(300, 504), cv::Vec3b(0, 0, 0));
  EXPECT_EQ(out.at<cv::Vec3b>(301, 400), cv::Vec3b(0, 0, 0));   // other rows are not used
  EXPECT_EQ(cv::norm(depth, depth_before, cv::NORM_INF), 0.0);  // the depth keeps its holes
  // Radius 2: u = 400 is 3 px from both sides and stays black; 399 and 401 are filled.
  ColourRegistration(kIr, kRgb, t, false, 2).apply(depth, colour, out);
  EXPECT_EQ(out.at<cv::Vec3b>(300, 400), cv::Vec3b(0, 0, 0));
  EXPECT_EQ(out.at<cv::Vec3b>(300, 401), cv::Vec3b(201, 101, 51));
  EXPECT_NE(out.at<cv::Vec3b>(300, 399), cv::Vec3b(0, 0, 0));
  // No fill: the paper's registration, every hole black.
  ColourRegistration(kIr, kRgb, t).apply(depth, colour, out);
  for (int u = 398; u <= 402; ++u) EXPECT_EQ(out.at<cv::Vec3b>(300, u), cv::Vec3b(0, 0, 0)) << "u = " << u;
  EXPECT_THROW(ColourRegistration(kIr, kRgb, t, false, -1), std::invalid_argument);
}

// The nearest valid pixel, not the left one when both are in reach: row 200 has 2 m up to
// u = 397 and 3 m from u = 402; u = 400 is 3 px from the left and 2 px from the right, so with
// r = 3 it takes 3 m: p = (80 * 3 / 500, -40 * 3 / 500, 3) = (0.48, -0.24, 3),
// p' = (0.505, -0.25, 3.05), u' = 520 * 0.505 / 3.05 + 330 = 416.10 -> 416,
// v' = 510 * -0.25 / 3.05 + 250 = 208.20 -> 208. With 2 m it would sample (418, 208):
// p' = (0.345, -0.17, 2.05), u' = 417.51 -> 418, v' = 207.71 -> 208.
TEST(ColourRegistration, HoleFillTakesTheNearerSide) {
  cv::Mat depth(480, 640, CV_32FC1, cv::Scalar(0));
  for (int u = 300; u <= 397; ++u) depth.at<float>(200, u) = 2.0f;
  for (int u = 402; u <= 500; ++u) depth.at<float>(200, u) = 3.0f;
  cv::Mat colour(480, 640, CV_8UC3, cv::Scalar(10, 20, 30));
  colour.at<cv::Vec3b>(208, 416) = cv::Vec3b(7, 8, 9);
  colour.at<cv::Vec3b>(208, 418) = cv::Vec3b(70, 80, 90);
  RigidTransform t;
  t.T = {0.025, -0.01, 0.05};
  cv::Mat out;
  ColourRegistration(kIr, kRgb, t, false, 3).apply(depth, colour, out);
  EXPECT_EQ(out.at<cv::Vec3b>(200, 400), cv::Vec3b(7, 8, 9));
  // A radius far beyond the row: every pixel of a row with some depth is filled (u = 0 with 2 m
  // lands on u' = 11.6, u = 560 with 3 m on 579.8), an empty row stays black.
  ColourRegistration(kIr, kRgb, t, false, 100000).apply(depth, colour, out);
  EXPECT_EQ(out.at<cv::Vec3b>(200, 0), cv::Vec3b(10, 20, 30));
  EXPECT_EQ(out.at<cv::Vec3b>(200, 560), cv::Vec3b(10, 20, 30));
  EXPECT_EQ(out.at<cv::Vec3b>(199, 320), cv::Vec3b(0, 0, 0));
}

TEST(BackProject, RoundTripThroughProjection) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> z(0.5f, 5.0f);
  cv::Mat depth(480, 640, CV_32FC1);
  for (int v = 0; v < 480; ++v)
    for (int u = 0; u < 640; ++u) depth.at<float>(v, u) = z(rng);
  depth.at<float>(5, 5) = 0.0f;
  cv::Mat xyz;
  back_project(depth, kIr, xyz);
  ASSERT_EQ(xyz.type(), CV_32FC3);
  EXPECT_EQ(xyz.at<cv::Vec3f>(5, 5), cv::Vec3f(0, 0, 0));
  // Hand: pixel (400, 300) at z: x = 80 z / 500, y = 60 z / 500.
  const float z0 = depth.at<float>(300, 400);
  EXPECT_NEAR(xyz.at<cv::Vec3f>(300, 400)[0], 0.16 * z0, 1e-6);
  EXPECT_NEAR(xyz.at<cv::Vec3f>(300, 400)[1], 0.12 * z0, 1e-6);
  double worst = 0;
  for (int v = 0; v < 480; v += 7)
    for (int u = 0; u < 640; u += 5) {
      if (u == 5 && v == 5) continue;
      const cv::Vec3f p = xyz.at<cv::Vec3f>(v, u);
      const Eigen::Vector2d px = kIr.project({p[0], p[1], p[2]});
      worst = std::max({worst, std::abs(px.x() - u), std::abs(px.y() - v)});
    }
  EXPECT_LT(worst, 1e-3);
}

// Region and subsampled registration against the full-row registration on the same depth: the
// indices (hence the colours) must be the same integers at every pixel, bit for bit, for every
// kind of projection (pinhole, through a lens, identity) and with and without the hole fill.
struct RegionCase {
  const char* name;
  bool lens, identity;
  int hole_fill;
};

class RegionRegistration : public ::testing::TestWithParam<RegionCase> {};

TEST_P(RegionRegistration, SegmentsAndSubsampledRowsEqualTheFullRow) {
  const RegionCase c = GetParam();
  Intrinsics ir = kIr, rgb = c.identity ? kIr : kRgb;
  if (c.lens) rgb.distortion = {0.08, -0.15, 0.001, -0.0005, 0.02};
  RigidTransform t;
  t.R = Eigen::AngleAxisd(0.02, Eigen::Vector3d(0.3, 1, 0.2).normalized()).toRotationMatrix();
  t.T = {0.025, -0.004, 0.006};
  const ColourRegistration reg(ir, rgb, t, c.identity, c.hole_fill);
  std::mt19937 rng(17);
  std::uniform_real_distribution<float> z(0.6f, 5.0f);
  std::uniform_int_distribution<int> hole(0, 5);
  std::vector<float> row(640), scratch(4 * 640);
  std::vector<int> full(640), part(641);  // one more: nothing is written past a segment
  int valid = 0;
  for (int v : {0, 1, 137, 240, 479}) {
    for (int u = 0; u < 640; ++u) row[u] = hole(rng) == 0 ? 0.0f : z(rng);
    reg.row_indices(v, row.data(), scratch.data(), full.data());
    for (auto [u0, u1] : {std::pair{0, 640}, {0, 1}, {1, 2}, {2, 9}, {300, 377}, {633, 640}, {639, 640}, {5, 5}}) {
      std::fill(part.begin(), part.end(), -7);
      reg.segment_indices(v, row.data(), u0, u1, scratch.data(), part.data());
      for (int i = 0; i < u1 - u0; ++i) ASSERT_EQ(part[i], full[u0 + i]) << c.name << " row " << v << " u " << u0 + i;
      EXPECT_EQ(part[u1 - u0], -7);  // nothing written past the segment
    }
    for (int step : {1, 2, 3, 5}) {
      reg.subsampled_indices(v, row.data(), step, scratch.data(), part.data());
      for (int i = 0; i * step < 640; ++i) ASSERT_EQ(part[i], full[i * step]) << c.name << " step " << step;
    }
    for (int i : full) valid += i >= 0 ? 1 : 0;
  }
  EXPECT_GT(valid, 1000);  // most pixels land in the colour image
}

INSTANTIATE_TEST_SUITE_P(Projections, RegionRegistration,
                         ::testing::Values(RegionCase{"pinhole", false, false, 0},
                                           RegionCase{"pinhole_fill", false, false, 3},
                                           RegionCase{"lens_fill", true, false, 3},
                                           RegionCase{"identity_fill", false, true, 3}),
                         [](const auto& info) { return std::string(info.param.name); });

TEST(BackProject, RegionEqualsTheWholeFrameAndWritesNothingElse) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> z(0.5f, 5.0f);
  cv::Mat depth(480, 640, CV_32FC1);
  for (int v = 0; v < 480; ++v)
    for (int u = 0; u < 640; ++u) depth.at<float>(v, u) = u % 11 == 0 ? 0.0f : z(rng);
  Intrinsics lens = kIr;
  lens.distortion = {0.05, -0.1, 0.0, 0.0, 0.0};
  for (const Intrinsics& k : {kIr, lens}) {
    cv::Mat whole;
    back_project(depth, k, whole);
    const RayTable rays(k);
    cv::Mat part(480, 640, CV_32FC3, cv::Scalar(-1, -1, -1));
    const cv::Rect roi(13, 200, 101, 57);
    back_project_region(depth, rays, roi, part);
    back_project_region(depth, rays, cv::Rect(600, 470, 100, 100), part);  // clipped at the corner
    for (int v = 0; v < 480; ++v)
      for (int u = 0; u < 640; ++u) {
        const bool in = roi.contains({u, v}) || (u >= 600 && v >= 470);
        const cv::Vec3f want = in ? whole.at<cv::Vec3f>(v, u) : cv::Vec3f(-1, -1, -1);
        ASSERT_EQ(std::memcmp(&part.at<cv::Vec3f>(v, u), &want, sizeof want), 0) << u << ", " << v;
      }
  }
}

}  // namespace
}  // namespace rgbdflow::depth

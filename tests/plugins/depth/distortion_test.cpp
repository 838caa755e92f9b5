// Lens distortion (camera_model.hpp, OpenCV's k1, k2, p1, p2, k3 model) against independent
// formulations: hand-derived numbers, OpenCV's cv::projectPoints (forward) and
// cv::undistortPoints (inverse, iterated to convergence); then the per-pixel ray tables of
// back-projection and the colour registration through a distorted colour camera.
#include <rgbdflow/depth/depth_pipeline.hpp>
#include <rgbdflow/depth/projection.hpp>

#include <opencv2/calib3d.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

namespace rgbdflow::depth {
namespace {

// TUM's published freiburg1 RGB calibration (d0..d4 = k1, k2, p1, p2, k3).
Intrinsics fr1() {
  Intrinsics k{640, 480, 517.306408, 516.469215, 318.643040, 255.313989};
  k.distortion = {0.262383, -0.953104, -0.005358, 0.002628, 1.163314};
  return k;
}

// A barrel lens with strong tangential terms (wide-angle webcam-like).
Intrinsics barrel() {
  Intrinsics k{640, 480, 560.0, 555.0, 331.0, 236.0};
  k.distortion = {-0.28, 0.09, 0.004, -0.003, -0.012};
  return k;
}

cv::Matx33d camera_matrix(const Intrinsics& k) { return {k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1}; }
std::vector<double> coefficients(const Distortion& d) { return {d.k1, d.k2, d.p1, d.p2, d.k3}; }

// OpenCV's inverse, iterated until converged (its default of 5 iterations is not enough for
// fr1 near the corners): normalised undistorted coordinates of pixels.
std::vector<cv::Point2d> cv_undistort(const Intrinsics& k, const std::vector<cv::Point2d>& px) {
  std::vector<cv::Point2d> out;
  cv::undistortPoints(px, out, camera_matrix(k), coefficients(k.distortion), cv::noArray(), cv::noArray(),
                      cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 1000, 1e-15));
  return out;
}

TEST(Distortion, ZeroByDefaultAndTheOldPinholeFormulas) {
  const Intrinsics k{640, 480, 500.0, 490.0, 320.5, 240.25};
  EXPECT_TRUE(k.distortion.none());
  EXPECT_FALSE(k.distorted());
  const Eigen::Vector3d p(0.31, -0.17, 2.3);
  // Bit for bit the pinhole expressions (the lab rigs' outputs must not change).
  EXPECT_EQ(k.project(p).x(), 500.0 * 0.31 / 2.3 + 320.5);
  EXPECT_EQ(k.project(p).y(), 490.0 * -0.17 / 2.3 + 240.25);
  EXPECT_EQ(k.back_project(400.0, 100.0, 2.0).x(), (400.0 - 320.5) * 2.0 / 500.0);
  EXPECT_EQ(k.back_project(400.0, 100.0, 2.0).y(), (100.0 - 240.25) * 2.0 / 490.0);
}

TEST(Distortion, ForwardModelMatchesHandDerivedNumbers) {
  // x = 0.2, y = 0.1: r^2 = 0.05; radial = 1 + 0.1 * 0.05 + 0.01 * 0.0025 + 0.001 * 0.000125
  // = 1.005025125; x_d = 0.2 radial + 2 * 0.002 * 0.02 + 0.003 * (0.05 + 0.08)
  //   = 0.201005025 + 0.00008 + 0.00039 = 0.201475025;
  // y_d = 0.1 radial + 0.002 * (0.05 + 0.02) + 2 * 0.003 * 0.02 = 0.1005025125 + 0.00014 + 0.00012
  //   = 0.1007625125.
  const Distortion d{0.1, 0.01, 0.002, 0.003, 0.001};
  const Eigen::Vector2d nd = d.distort({0.2, 0.1});
  EXPECT_NEAR(nd.x(), 0.201475025, 1e-15);
  EXPECT_NEAR(nd.y(), 0.1007625125, 1e-15);
  // The pixel: fx x_d + cx.
  Intrinsics k{640, 480, 500.0, 400.0, 320.0, 240.0};
  k.distortion = d;
  const Eigen::Vector2d px = k.project({0.4, 0.2, 2.0});
  EXPECT_NEAR(px.x(), 500.0 * 0.201475025 + 320.0, 1e-12);
  EXPECT_NEAR(px.y(), 400.0 * 0.1007625125 + 240.0, 1e-12);
}

TEST(Distortion, ProjectAgreesWithOpenCvProjectPoints) {
  std::mt19937 rng(7);
  for (const Intrinsics& k : {fr1(), barrel()}) {
    std::uniform_real_distribution<double> ux(-0.6, 0.6), uy(-0.48, 0.48), uz(0.5, 5.0);
    std::vector<cv::Point3d> pts;
    for (int i = 0; i < 2000; ++i) {
      const double z = uz(rng);
      pts.emplace_back(ux(rng) * z, uy(rng) * z, z);
    }
    std::vector<cv::Point2d> ref;
    cv::projectPoints(pts, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), camera_matrix(k), coefficients(k.distortion), ref);
    double worst = 0;
    for (std::size_t i = 0; i < pts.size(); ++i) {
      const Eigen::Vector2d px = k.project({pts[i].x, pts[i].y, pts[i].z});
      worst = std::max(worst, std::hypot(px.x() - ref[i].x, px.y() - ref[i].y));
    }
    EXPECT_LT(worst, 1e-9) << "fx " << k.fx;
  }
}

TEST(Distortion, UndistortInvertsDistortAndAgreesWithOpenCvUndistortPoints) {
  for (const Intrinsics& k : {fr1(), barrel()}) {
    std::vector<cv::Point2d> px;
    for (int v = 0; v < k.height; v += 7)
      for (int u = 0; u < k.width; u += 7) px.emplace_back(u, v);
    for (int u : {0, k.width - 1})
      for (int v : {0, k.height - 1}) px.emplace_back(u, v);  // the corners
    const std::vector<cv::Point2d> ref = cv_undistort(k, px);
    double worst_round_trip = 0, worst_cv = 0, largest_shift = 0;
    for (std::size_t i = 0; i < px.size(); ++i) {
      bool converged = false;
      const Eigen::Vector2d r = k.ray(px[i].x, px[i].y, &converged);
      ASSERT_TRUE(converged) << px[i];
      // Round trip: the ray projects back onto its pixel.
      const Eigen::Vector2d back = k.project({r.x(), r.y(), 1.0});
      worst_round_trip = std::max(worst_round_trip, std::hypot(back.x() - px[i].x, back.y() - px[i].y));
      // OpenCV's inverse, compared in pixels (f times the normalised difference).
      worst_cv = std::max(worst_cv, std::hypot(k.fx * (r.x() - ref[i].x), k.fy * (r.y() - ref[i].y)));
      largest_shift = std::max(largest_shift, std::hypot(k.fx * r.x() + k.cx - px[i].x, k.fy * r.y() + k.cy - px[i].y));
      // back_project at depth z is z times the ray.
      const Eigen::Vector3d p = k.back_project(px[i].x, px[i].y, 2.5);
      EXPECT_NEAR(p.x(), 2.5 * r.x(), 1e-12);
      EXPECT_NEAR(p.y(), 2.5 * r.y(), 1e-12);
    }
    EXPECT_LT(worst_round_trip, 1e-9);
    EXPECT_LT(worst_cv, 1e-6);
    // The lenses do move pixels (so the comparisons above test something).
    EXPECT_GT(largest_shift, 5.0);
  }
}

TEST(Distortion, FoldsAreDetected) {
  // k1 = -1 alone: r (1 - r^2) peaks at r = 1 / sqrt(3) = 0.577 (0.385). A distorted radius of
  // 0.5 has its only preimage beyond the fold, on the other side of the axis (r (1 - r^2) =
  // -0.5 at r = 1.19): Newton converges there, and unfolded_to says it is past the fold.
  const Distortion d{-1.0, 0.0, 0.0, 0.0, 0.0};
  bool converged = false;
  const Eigen::Vector2d far = d.undistort({0.5, 0.0}, &converged);
  EXPECT_TRUE(converged);
  EXPECT_NEAR(far.x(), -1.1915, 1e-3);
  EXPECT_FALSE(d.unfolded_to(far));
  const Eigen::Vector2d near = d.undistort({0.2, 0.1}, &converged);
  EXPECT_TRUE(converged);
  EXPECT_TRUE(d.unfolded_to(near));
  // An image whose corners are beyond r_d = 0.385 cannot be undistorted; one inside can.
  Intrinsics k{640, 480, 500.0, 500.0, 320.0, 240.0, d};  // corner r_d = 0.8
  int u = -1, v = -1;
  EXPECT_FALSE(k.lens_invertible(&u, &v));
  EXPECT_EQ(v == 0 || v == 479 || u == 0 || u == 639, true);
  k.fx = k.fy = 2500.0;  // corner r_d = 0.16
  EXPECT_TRUE(k.lens_invertible());
  EXPECT_TRUE(fr1().lens_invertible());
  EXPECT_TRUE(barrel().lens_invertible());
}

TEST(RayTable, PinholeGridKeepsTheSeparableTables) {
  const Intrinsics k{640, 480, 500.0, 500.0, 320.0, 240.0};
  const RayTable r(k);
  EXPECT_FALSE(r.per_pixel());
  ASSERT_EQ(r.ax.size(), 640u);
  ASSERT_EQ(r.by.size(), 480u);
  EXPECT_EQ(r.ax[420], 0.2f);
  // On request, per-pixel tables with the same floats.
  const RayTable p(k, true);
  ASSERT_TRUE(p.per_pixel());
  EXPECT_EQ(p.rx_row(17)[420], r.ax[420]);
  EXPECT_EQ(p.ry_row(17)[420], r.by[17]);
}

TEST(RayTable, PerPixelRaysMatchOpenCvUndistortPoints) {
  const Intrinsics k = fr1();
  const RayTable r(k);
  ASSERT_TRUE(r.per_pixel());
  EXPECT_TRUE(r.ax.empty());
  std::vector<cv::Point2d> px;
  for (int v = 0; v < k.height; ++v)
    for (int u = 0; u < k.width; ++u) px.emplace_back(u, v);
  const std::vector<cv::Point2d> ref = cv_undistort(k, px);
  double worst = 0;
  for (int v = 0; v < k.height; ++v)
    for (int u = 0; u < k.width; ++u) {
      const cv::Point2d& q = ref[static_cast<std::size_t>(v) * k.width + u];
      worst = std::max(worst, std::abs(r.rx_row(v)[u] - q.x));
      worst = std::max(worst, std::abs(r.ry_row(v)[u] - q.y));
    }
  EXPECT_LT(worst, 1e-7);  // float tables: 6e-8 relative rounding at |x| < 0.7

  // back_project() uses the table: xyz = z (x, y, 1).
  cv::Mat depth(k.height, k.width, CV_32FC1, cv::Scalar(0));
  depth.at<float>(10, 20) = 2.0f;
  depth.at<float>(470, 630) = 3.5f;
  depth.at<float>(255, 318) = 1.25f;
  cv::Mat xyz;
  back_project(depth, k, xyz);
  for (const cv::Point p : {cv::Point(20, 10), cv::Point(630, 470), cv::Point(318, 255)}) {
    const float z = depth.at<float>(p);
    const cv::Point2d& q = ref[static_cast<std::size_t>(p.y) * k.width + p.x];
    const cv::Vec3f& x = xyz.at<cv::Vec3f>(p);
    EXPECT_NEAR(x[0], z * q.x, 1e-6);
    EXPECT_NEAR(x[1], z * q.y, 1e-6);
    EXPECT_EQ(x[2], z);
  }
  // A corner pixel's ray differs from the pinhole one by many pixels: the table is used.
  EXPECT_GT(std::abs(xyz.at<cv::Vec3f>(10, 20)[0] / 2.0 - (20 - k.cx) / k.fx) * k.fx, 5.0);
}

// The colour pixel sampled for one depth pixel, found by painting a single colour pixel.
bool samples(const ColourRegistration& reg, cv::Point depth_px, float z, cv::Point colour_px) {
  cv::Mat depth(480, 640, CV_32FC1, cv::Scalar(0));
  depth.at<float>(depth_px) = z;
  cv::Mat colour(480, 640, CV_8UC3, cv::Scalar(10, 20, 30));
  colour.at<cv::Vec3b>(colour_px) = cv::Vec3b(200, 100, 50);
  cv::Mat out;
  reg.apply(depth, colour, out);
  return out.at<cv::Vec3b>(depth_px) == cv::Vec3b(200, 100, 50);
}

TEST(ColourRegistration, ProjectsThroughBothLensesAsOpenCvDoes) {
  const Intrinsics ir = barrel();
  const Intrinsics rgb = fr1();
  RigidTransform t;
  t.R = Eigen::AngleAxisd(0.02, Eigen::Vector3d(0.2, 1.0, -0.1).normalized()).toRotationMatrix();
  t.T = {0.025, -0.002, 0.004};
  const ColourRegistration reg(ir, rgb, t);
  EXPECT_TRUE(reg.lens());
  const std::vector<cv::Point> depth_px = {{40, 30}, {560, 420}, {320, 240}, {100, 400}, {580, 60}};
  // The IR ray by OpenCV's inverse, the RGB pixel by cv::projectPoints with rvec/tvec of t.
  std::vector<cv::Point2d> px;
  for (const cv::Point& p : depth_px) px.emplace_back(p.x, p.y);
  const std::vector<cv::Point2d> rays = cv_undistort(ir, px);
  const float z = 2.0f;
  std::vector<cv::Point3d> pts;
  for (const cv::Point2d& r : rays) pts.emplace_back(z * r.x, z * r.y, z);
  cv::Mat rvec;
  cv::Mat R(3, 3, CV_64F);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) R.at<double>(i, j) = t.R(i, j);
  cv::Rodrigues(R, rvec);
  std::vector<cv::Point2d> ref;
  cv::projectPoints(pts, rvec, cv::Vec3d(t.T.x(), t.T.y(), t.T.z()), camera_matrix(rgb), coefficients(rgb.distortion),
                    ref);
  int checked = 0;
  for (std::size_t i = 0; i < depth_px.size(); ++i) {
    // Nearest pixel; skip references within 0.01 px of a rounding boundary (float arithmetic).
    const double fu = ref[i].x + 0.5 - std::floor(ref[i].x + 0.5), fv = ref[i].y + 0.5 - std::floor(ref[i].y + 0.5);
    if (fu < 0.01 || fu > 0.99 || fv < 0.01 || fv > 0.99) continue;
    ASSERT_TRUE(ref[i].x > 0 && ref[i].y > 0 && ref[i].x < 639 && ref[i].y < 479) << ref[i];
    const cv::Point expected(static_cast<int>(std::floor(ref[i].x + 0.5)),
                             static_cast<int>(std::floor(ref[i].y + 0.5)));
    EXPECT_TRUE(samples(reg, depth_px[i], z, expected)) << depth_px[i] << " -> " << ref[i];
    ++checked;
  }
  EXPECT_GE(checked, 4);
  // Without the lenses the corner pixel samples a colour pixel several pixels away.
  const ColourRegistration pinhole(Intrinsics{640, 480, ir.fx, ir.fy, ir.cx, ir.cy},
                                   Intrinsics{640, 480, rgb.fx, rgb.fy, rgb.cx, rgb.cy}, t);
  EXPECT_FALSE(pinhole.lens());
  const cv::Point corner_expected(static_cast<int>(std::floor(ref[0].x + 0.5)),
                                  static_cast<int>(std::floor(ref[0].y + 0.5)));
  EXPECT_FALSE(samples(pinhole, depth_px[0], z, corner_expected));
}

TEST(ColourRegistration, PointsBeyondTheLensRadiusAreOutside) {
  // A colour camera whose lens folds back beyond its image: with k1 = -0.5, r (1 - 0.5 r^2)
  // peaks at r = 0.816; the image corner (x_d, y_d) = (0.4, 0.3) at f = 800 undistorts to
  // r = 0.62, so r^2 beyond 1.21 * 0.62^2 = 0.465 is outside. A point at x / z = -1.2 would
  // fold back to x_d = -1.2 (1 - 0.72) = -0.336, u = 320 - 800 * 0.336 = 51.2, inside the
  // image, but it is far outside the camera's view: it must not be sampled.
  Intrinsics rgb{640, 480, 800.0, 800.0, 320.0, 240.0};
  rgb.distortion = {-0.5, 0.0, 0.0, 0.0, 0.0};
  const Intrinsics ir{640, 480, 500.0, 500.0, 320.0, 240.0};
  // The colour camera turned about y by -atan(1.2): the IR pixel (320, 240) (ray (0, 0, 1), at
  // z = 2) is at x / z = tan(-atan(1.2)) = -1.2 in the colour camera.
  RigidTransform t;
  t.R = Eigen::AngleAxisd(-std::atan(1.2), Eigen::Vector3d::UnitY()).toRotationMatrix();
  const ColourRegistration reg(ir, rgb, t);
  ASSERT_TRUE(reg.lens());
  EXPECT_NEAR(reg.rgb_r2_max(), 0.465, 0.01);
  EXPECT_FALSE(samples(reg, {320, 240}, 2.0f, {51, 240}));
  cv::Mat depth(480, 640, CV_32FC1, cv::Scalar(0));
  depth.at<float>(240, 320) = 2.0f;
  cv::Mat colour(480, 640, CV_8UC3, cv::Scalar(10, 20, 30)), out;
  reg.apply(depth, colour, out);
  EXPECT_EQ(out.at<cv::Vec3b>(240, 320), cv::Vec3b(0, 0, 0));  // black: outside
  // The same turn by -atan(0.5) stays within the radius: x_d = -0.5 (1 - 0.125) = -0.4375,
  // u = 320 - 350 = -30: outside the image; by -atan(0.3): x_d = -0.3 (1 - 0.045) = -0.2865,
  // u = 320 - 229.2 = 90.8 -> 91, sampled.
  t.R = Eigen::AngleAxisd(-std::atan(0.3), Eigen::Vector3d::UnitY()).toRotationMatrix();
  EXPECT_TRUE(samples(ColourRegistration(ir, rgb, t), {320, 240}, 2.0f, {91, 240}));
}

TEST(DepthPipeline, WithLensesEqualsTheSeparateSteps) {
  CameraSpec cam;
  cam.ir = barrel();
  cam.rgb = fr1();
  cam.ir_to_rgb.T = {0.025, 0.0, 0.0};
  DepthPipelineOptions o;
  o.temporal_filter = false;
  o.colour_hole_fill = 0;
  o.colour_fallback_depth = 0;
  DepthPipeline pipe(cam, o);
  cv::Mat raw(480, 640, CV_16UC1), colour(480, 640, CV_8UC3);
  cv::RNG rng(3);
  rng.fill(raw, cv::RNG::UNIFORM, 600, 1000);
  rng.fill(colour, cv::RNG::UNIFORM, 0, 256);
  raw.at<std::uint16_t>(0, 0) = 800;  // z = 0.075 * 580 / 36.25 = 1.2 m
  pipe.process(raw, colour);
  cv::Mat xyz, reg;
  back_project(pipe.depth(), cam.ir, xyz);
  ColourRegistration(cam.ir, cam.rgb, cam.ir_to_rgb).apply(pipe.depth(), colour, reg);
  EXPECT_EQ(cv::norm(pipe.xyz(), xyz, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(pipe.colour(), reg, cv::NORM_INF), 0.0);
  // And the xyz are the lens rays: corner pixel (0, 0).
  const std::vector<cv::Point2d> ref = cv_undistort(cam.ir, {cv::Point2d(0, 0)});
  const float z = pipe.depth().at<float>(0, 0);
  ASSERT_GT(z, 0.0f);
  EXPECT_NEAR(pipe.xyz().at<cv::Vec3f>(0, 0)[0], z * ref[0].x, 1e-5);
  EXPECT_NEAR(pipe.xyz().at<cv::Vec3f>(0, 0)[1], z * ref[0].y, 1e-5);
}

}  // namespace
}  // namespace rgbdflow::depth

#include <rgbdflow/capture/sim/lab_layout.hpp>
#include <rgbdflow/capture/sim/simulator.hpp>

#include "sim_test_util.hpp"

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <cstring>

namespace rgbdflow::capture::sim {
namespace {

using test::make_camera;

double normal_cdf(double x) { return 0.5 * std::erfc(-x / std::sqrt(2.0)); }

// Distribution of the raw level for a true continuous level L and disparity noise sigma (px):
// kd = round(L + 8 n), n ~ N(0, sigma) (docs/algorithms.md §2), written directly from the model.
std::vector<double> raw_level_pmf(double L, double sigma, int* k0) {
  *k0 = static_cast<int>(std::floor(L - 80 * sigma)) - 1;
  std::vector<double> p;
  for (int k = *k0; k <= L + 80 * sigma + 1; ++k)
    p.push_back(normal_cdf((k + 0.5 - L) / (8 * sigma)) - normal_cdf((k - 0.5 - L) / (8 * sigma)));
  return p;
}

SimConfig static_config() {
  SimConfig cfg;
  cfg.scene.obstacles.clear();
  cfg.render_robot = false;
  return cfg;
}

// A camera 2 m in front of the south wall (y = 0), facing it: every pixel sees z = 2.
CameraSpec wall_camera() {
  CameraSpec c = make_camera({2.0, 2.0, 1.5}, {2.0, 0.0, 1.5});
  c.sim.depth_bias = {0.01};
  c.sim.disparity_noise_px = 0.25;
  c.sim.lateral_noise_px = 0.5;
  return c;
}

TEST(Simulator, FlatWallRawLevelsMatchTheDisparityModel) {
  MultiKinectSimulator sim(static_config(), {wall_camera()});
  const KinectDisparityModel m;
  // True level: doff - 8 b f / (z + b(z)) = 1090 - 348 / 2.01.
  const double L = 1090.0 - 8 * 0.075 * 580 / 2.01;
  int k0 = 0;
  const auto pmf = raw_level_pmf(L, 0.25, &k0);
  double mean_raw = 0, mean_z = 0, mean_z2 = 0;
  for (std::size_t i = 0; i < pmf.size(); ++i) {
    mean_raw += pmf[i] * (k0 + int(i));
    mean_z += pmf[i] * m.depth(k0 + int(i));
    mean_z2 += pmf[i] * m.depth(k0 + int(i)) * m.depth(k0 + int(i));
  }
  const double std_z = std::sqrt(mean_z2 - mean_z * mean_z);
  ASSERT_GT(std_z, 0.01);  // about z^2 sigma / (b f) = 0.023 m

  std::vector<SimFrame> out;
  const int ticks = 100;
  const cv::Rect roi(300, 200, 40, 40);
  std::vector<double> s(roi.area()), s2(roi.area());
  double sum_raw = 0;
  int n = 0;
  for (int t = 0; t < ticks; ++t) {
    sim.render(t, out);
    ASSERT_TRUE(out[0].delivered);
    for (int v = roi.y, i = 0; v < roi.y + roi.height; ++v)
      for (int u = roi.x; u < roi.x + roi.width; ++u, ++i) {
        const int raw = out[0].raw_disparity.at<std::uint16_t>(v, u);
        ASSERT_LT(raw, 2047);
        const double z = out[0].depth_m.at<float>(v, u);
        // Depth comes from an integer raw level: 8 d = doff - kd is an integer (1/8 px steps).
        const double eighths = 8.0 * (0.075 * 580 / z);
        EXPECT_NEAR(eighths, std::round(eighths), 2e-3);
        EXPECT_NEAR(z, m.depth(raw), 1e-5);
        sum_raw += raw;
        ++n;
        s[i] += z;
        s2[i] += z * z;
      }
  }
  EXPECT_NEAR(sum_raw / n, mean_raw, 0.1);
  // Temporal std of each static pixel over 100 ticks, averaged over the patch.
  double mean_std = 0;
  for (std::size_t i = 0; i < s.size(); ++i) {
    const double mu = s[i] / ticks;
    mean_std += std::sqrt(std::max(0.0, s2[i] / ticks - mu * mu) * ticks / (ticks - 1));
  }
  mean_std /= s.size();
  EXPECT_NEAR(mean_std, std_z, 0.06 * std_z);
}

TEST(Simulator, ProjectorShadowBesideANearObject) {
  // Camera at (2, 2, 1.5) facing the south wall (z_wall = 2 m); a pillar x in [1.9, 2.1],
  // y in [0.9, 1.1] (front face at z_box = 0.9 m). Camera right = world -x, projector at
  // camera x = +0.075, i.e. world x = 1.925. By hand, the wall strip the camera sees but the
  // projector does not is world x in (2 + 0.1 * 2 / 0.9, 1.925 + 0.175 * 2 / 0.9] =
  // (2.222, 2.314], i.e. u in [246.0, 273.3) (u = cx - fx (x - 2) / 2): b fx (1/0.9 - 1/2) =
  // 27.2 px wide, on the image left of the pillar; nothing on its right.
  SimConfig cfg = static_config();
  cfg.scene.obstacles = {Obstacle{{1.9, 0.9, 1.0}, {2.1, 1.1, 2.0}}};
  CameraSpec cam = make_camera({2.0, 2.0, 1.5}, {2.0, 0.0, 1.5});
  cam.sim.lateral_noise_px = 0.0;
  MultiKinectSimulator sim(cfg, {cam});
  std::vector<SimFrame> out;
  sim.render(0, out);
  const cv::Mat& raw = out[0].raw_disparity;
  for (int v = 235; v < 250; ++v) {
    for (int u = 248; u <= 271; ++u) EXPECT_EQ(raw.at<std::uint16_t>(v, u), 2047) << u;
    for (int u = 230; u <= 243; ++u) EXPECT_LT(raw.at<std::uint16_t>(v, u), 2047) << u;
    for (int u = 280; u <= 400; ++u) EXPECT_LT(raw.at<std::uint16_t>(v, u), 2047) << u;  // pillar, then wall
    for (int u = 410; u <= 430; ++u) EXPECT_LT(raw.at<std::uint16_t>(v, u), 2047) << u;
  }
  EXPECT_NEAR(out[0].depth_m.at<float>(242, 339), 0.9, 0.01);
}

TEST(Simulator, NoDisparityOutsideRange) {
  // Centre ray from (0.3, 0.3) to the far corner: 3.7 sqrt(2) = 5.23 m > 5 m.
  CameraSpec far = make_camera({0.3, 0.3, 1.5}, {4.0, 4.0, 1.5});
  // 0.3 m in front of the south wall: < 0.5 m.
  CameraSpec near = make_camera({2.0, 0.3, 1.5}, {2.0, 0.0, 1.5});
  MultiKinectSimulator sim(static_config(), {far, near});
  std::vector<SimFrame> out;
  sim.render(0, out);
  for (int v = 230; v < 250; ++v)
    for (int u = 330; u < 350; ++u) {
      EXPECT_EQ(out[0].raw_disparity.at<std::uint16_t>(v, u), 2047);
      EXPECT_EQ(out[0].depth_m.at<float>(v, u), 0.0f);
    }
  EXPECT_EQ(cv::countNonZero(out[1].raw_disparity != 2047), 0);
}

// A tick where camera c sees all three markers.
std::uint64_t tick_seeing_all(const MultiKinectSimulator& sim, int c, std::uint64_t from = 0) {
  for (std::uint64_t t = from; t < from + 3000; ++t) {
    const GroundTruth g = sim.truth(t);
    if (sim.marker_visible(g, c, 0) && sim.marker_visible(g, c, 1) && sim.marker_visible(g, c, 2)) return t;
  }
  ADD_FAILURE() << "camera " << c << " never sees the markers";
  return 0;
}

cv::Vec3b hsv_at(const cv::Mat& bgr, const Eigen::Vector2d& px) {
  cv::Mat patch = bgr(cv::Rect(int(std::lround(px.x())) - 1, int(std::lround(px.y())) - 1, 3, 3)).clone();
  cv::Scalar mean = cv::mean(patch);
  cv::Mat one(1, 1, CV_8UC3, mean), hsv;
  cv::cvtColor(one, hsv, cv::COLOR_BGR2HSV);
  return hsv.at<cv::Vec3b>(0, 0);
}

TEST(Simulator, MarkerCentresLandOnYellowAndTheirDepth) {
  SimConfig cfg;
  cfg.lighting.off_intervals.clear();
  auto cams = default_lab_cameras();
  // A large IR->RGB offset (10 cm, 2 deg) so a wrong convention of ir_to_rgb misses the 4 cm discs.
  cams[0].ir_to_rgb.T = Eigen::Vector3d(0.10, 0.0, 0.0);
  cams[0].ir_to_rgb.R = Eigen::AngleAxisd(2.0 * M_PI / 180, Eigen::Vector3d::UnitY()).toRotationMatrix();
  MultiKinectSimulator sim(cfg, cams);
  std::vector<SimFrame> out;
  // Whether every marker's 5 x 5 depth patch and 3 x 3 colour patch lie inside the images.
  auto patches_inside = [&](const GroundTruth& g, const CameraSpec& cam) {
    for (int m = 0; m < 3; ++m) {
      const Eigen::Vector3d p_ir = cam.sim.true_camera_to_world.inverse().apply(g.markers[m]);
      const Eigen::Vector2d ir = cam.ir.project(p_ir), rgb = cam.rgb.project(cam.ir_to_rgb.apply(p_ir));
      if (ir.x() < 3 || ir.y() < 3 || ir.x() > cam.ir.width - 4 || ir.y() > cam.ir.height - 4) return false;
      if (rgb.x() < 2 || rgb.y() < 2 || rgb.x() > cam.rgb.width - 3 || rgb.y() > cam.rgb.height - 3) return false;
    }
    return true;
  };
  for (int c = 0; c < 5; ++c) {
    const CameraSpec& cam = cams[c];
    std::uint64_t t = tick_seeing_all(sim, c);
    for (int tries = 0; tries < 3000 && !patches_inside(sim.truth(t), cam); ++tries) t = tick_seeing_all(sim, c, t + 1);
    ASSERT_TRUE(patches_inside(sim.truth(t), cam)) << "camera " << c << " never sees the markers away from the border";
    sim.render(t, out);
    const GroundTruth g = sim.truth(t);
    for (int m = 0; m < 3; ++m) {
      const Eigen::Vector3d p_ir = cam.sim.true_camera_to_world.inverse().apply(g.markers[m]);
      const Eigen::Vector2d uv = cam.ir.project(p_ir);
      // Depth: median of the valid pixels of a 5 x 5 patch vs the true depth plus the bias.
      std::vector<float> zs;
      for (int dv = -2; dv <= 2; ++dv)
        for (int du = -2; du <= 2; ++du) {
          const float z = out[c].depth_m.at<float>(int(std::lround(uv.y())) + dv, int(std::lround(uv.x())) + du);
          if (z > 0) zs.push_back(z);
        }
      ASSERT_GE(zs.size(), 5u) << "camera " << c << " marker " << m;
      std::nth_element(zs.begin(), zs.begin() + zs.size() / 2, zs.end());
      const double z_expected = p_ir.z() + cam.sim.bias_at(p_ir.z());
      const double tol = 4 * p_ir.z() * p_ir.z() * 0.06 / 43.5 + cam.disparity.quantisation_step(p_ir.z()) + 0.005;
      EXPECT_NEAR(zs[zs.size() / 2], z_expected, tol) << "camera " << c << " marker " << m;
      // Colour: the same point through ir_to_rgb (p' = R p + T) and the RGB intrinsics.
      const Eigen::Vector2d uv_rgb = cam.rgb.project(cam.ir_to_rgb.apply(p_ir));
      const cv::Vec3b hsv = hsv_at(out[c].bgr, uv_rgb);
      EXPECT_NEAR(hsv[0], 26, 4) << "camera " << c << " marker " << m;
      EXPECT_GT(hsv[1], 150);
      EXPECT_GT(hsv[2], 120);
    }
  }
}

TEST(Simulator, ObstacleBetweenCameraAndRobotHidesIt) {
  SimConfig cfg = static_config();
  cfg.render_robot = true;
  cfg.lighting.off_intervals.clear();
  const Trajectory traj(cfg.motion, cfg.robot, cfg.seed);
  const GroundTruth g = traj.at(0.0);
  const Eigen::Vector3d eye(2.0, 2.0, 2.5);
  const CameraSpec cam = make_camera(eye, g.position);
  MultiKinectSimulator clear(cfg, {cam});
  const Eigen::Vector3d mid = 0.5 * (eye + g.position);
  cfg.scene.obstacles.push_back(Obstacle{mid - Eigen::Vector3d::Constant(0.15), mid + Eigen::Vector3d::Constant(0.15)});
  MultiKinectSimulator blocked(cfg, {cam});
  const Eigen::Vector3d p = cam.sim.true_camera_to_world.inverse().apply(g.markers[0]);
  const Eigen::Vector2d uv = cam.ir.project(p);
  std::vector<SimFrame> a, b;
  clear.render(0, a);
  blocked.render(0, b);
  EXPECT_TRUE(clear.marker_visible(g, 0, 0));
  EXPECT_FALSE(blocked.marker_visible(g, 0, 0));
  const int u = int(std::lround(uv.x())), v = int(std::lround(uv.y()));
  EXPECT_NEAR(a[0].depth_m.at<float>(v, u), p.z(), 0.05);
  EXPECT_LT(b[0].depth_m.at<float>(v, u), p.z() - 0.9);  // the box face nearest the camera
  EXPECT_NEAR(hsv_at(a[0].bgr, cam.rgb.project(p))[0], 26, 4);
  EXPECT_GT(std::abs(int(hsv_at(b[0].bgr, cam.rgb.project(p))[0]) - 26), 4);
}

// A thin obstacle on the colour camera's line of sight to a marker, 2 cm beside the IR
// camera's: the IR camera sees the marker, the colour camera does not, and the colour image
// shows the obstacle there.
TEST(Simulator, MarkerVisibilityFromEachOfTheTwoCameras) {
  SimConfig cfg = static_config();
  cfg.render_robot = true;
  cfg.lighting.off_intervals.clear();
  const Trajectory traj(cfg.motion, cfg.robot, cfg.seed);
  const GroundTruth g = traj.at(0.0);
  const Eigen::Vector3d eye(2.0, 2.0, 2.5);
  CameraSpec cam = make_camera(eye, g.position);
  cam.ir_to_rgb.T = Eigen::Vector3d(-0.025, 0.0, 0.0);  // RGB camera 2.5 cm along the IR x axis
  const RigidTransform rgb_to_world = cam.sim.true_camera_to_world * cam.ir_to_rgb.inverse();
  const Eigen::Vector3d rgb_eye = rgb_to_world.T;
  ASSERT_NEAR((rgb_eye - eye).norm(), 0.025, 1e-9);
  MultiKinectSimulator clear(cfg, {cam});
  EXPECT_TRUE(clear.marker_visible(g, 0, 0, MultiKinectSimulator::View::kIr));
  EXPECT_TRUE(clear.marker_visible(g, 0, 0, MultiKinectSimulator::View::kRgb));
  // 30% of the way from the colour camera: the two lines of sight are 0.7 x 2.5 = 17.5 mm apart
  // there, the box is 8 mm wide.
  const Eigen::Vector3d on_rgb_ray = rgb_eye + 0.3 * (g.markers[0] - rgb_eye);
  cfg.scene.obstacles.push_back(
      Obstacle{on_rgb_ray - Eigen::Vector3d::Constant(0.004), on_rgb_ray + Eigen::Vector3d::Constant(0.004)});
  MultiKinectSimulator cut(cfg, {cam});
  EXPECT_TRUE(cut.marker_visible(g, 0, 0));  // the IR camera by default
  EXPECT_TRUE(cut.marker_visible(g, 0, 0, MultiKinectSimulator::View::kIr));
  EXPECT_FALSE(cut.marker_visible(g, 0, 0, MultiKinectSimulator::View::kRgb));
  std::vector<SimFrame> a, b;
  clear.render(0, a);
  cut.render(0, b);
  const Eigen::Vector2d uv_rgb = cam.rgb.project(rgb_to_world.inverse().apply(g.markers[0]));
  EXPECT_NEAR(hsv_at(a[0].bgr, uv_rgb)[0], 26, 4);
  EXPECT_GT(std::abs(int(hsv_at(b[0].bgr, uv_rgb)[0]) - 26), 4);
}

TEST(Simulator, SameSeedIdenticalFramesDifferentSeedDifferentNoise) {
  auto cams = default_lab_cameras();
  SimConfig cfg;
  MultiKinectSimulator a(cfg, cams), b(cfg, cams);
  cfg.seed = 2;
  MultiKinectSimulator c(cfg, cams);
  SimConfig serial;
  serial.parallel = false;
  MultiKinectSimulator d(serial, cams);
  std::vector<SimFrame> fa, fb, fc, fd;
  b.render(300, fb);  // a different tick order must not matter
  for (std::uint64_t t : {5u, 17u, 300u}) {
    a.render(t, fa);
    b.render(t, fb);
    c.render(t, fc);
    d.render(t, fd);
    for (int k = 0; k < 5; ++k) {
      for (auto* other : {&fb, &fd}) {
        EXPECT_EQ(cv::norm((*other)[k].raw_disparity, fa[k].raw_disparity, cv::NORM_INF), 0.0);
        EXPECT_EQ(std::memcmp((*other)[k].depth_m.data, fa[k].depth_m.data, 640 * 480 * 4), 0);
        EXPECT_EQ(cv::norm((*other)[k].bgr, fa[k].bgr, cv::NORM_INF), 0.0);
      }
      EXPECT_GT(cv::countNonZero(fc[k].raw_disparity != fa[k].raw_disparity), 640 * 480 / 20);
      cv::Mat diff;
      cv::absdiff(fc[k].bgr, fa[k].bgr, diff);
      EXPECT_GT(cv::countNonZero(diff.reshape(1) > 0), 640 * 480);
    }
  }
}

TEST(Simulator, LightOffDarkensValueButKeepsMarkerHue) {
  SimConfig cfg;  // light off in [13.5, 16.5) s
  auto cams = default_lab_cameras();
  MultiKinectSimulator sim(cfg, cams);
  EXPECT_TRUE(cfg.lighting.light_on(13.4));
  EXPECT_FALSE(cfg.lighting.light_on(15.0));
  const int c = 0;
  std::vector<SimFrame> out;
  // The same robot pose rendered at a lit and an unlit tick: compare the marker pixels.
  auto sample = [&](std::uint64_t t, std::vector<cv::Vec3b>* hsv) {
    sim.render(t, out);
    const GroundTruth g = sim.truth(t);
    const RigidTransform rgb_to_world = cams[c].sim.true_camera_to_world * cams[c].ir_to_rgb.inverse();
    for (int m = 0; m < 3; ++m)
      hsv->push_back(hsv_at(out[c].bgr, cams[c].rgb.project(rgb_to_world.inverse().apply(g.markers[m]))));
  };
  const std::uint64_t t_off = tick_seeing_all(sim, c, 405);  // 13.5 s
  ASSERT_LT(t_off, 495u);
  std::vector<cv::Vec3b> lit, dark;
  sample(t_off, &dark);
  cfg.lighting.off_intervals.clear();
  sim = MultiKinectSimulator(cfg, cams);
  sample(t_off, &lit);
  for (int m = 0; m < 3; ++m) {
    EXPECT_NEAR(dark[m][0], lit[m][0], 3) << "marker " << m;
    EXPECT_NEAR(lit[m][0], 26, 4);
    const double ratio = double(dark[m][2]) / lit[m][2];
    EXPECT_GT(ratio, 0.2);
    EXPECT_LT(ratio, 0.4);
  }
}

TEST(Simulator, InterferenceDropsTheConfiguredFractionInClusters) {
  // Two cameras facing the south wall side by side; only their common view interferes.
  CameraSpec a = make_camera({1.6, 2.0, 1.5}, {1.6, 0.0, 1.5});
  CameraSpec b = make_camera({3.2, 2.0, 1.5}, {3.2, 0.0, 1.5});
  a.sim.interference_rate = 0.1;
  a.sim.lateral_noise_px = 0.0;
  MultiKinectSimulator sim(static_config(), {a, b});
  const cv::Mat mask = sim.interference_mask(0);
  const int overlap = cv::countNonZero(mask);
  ASSERT_GT(overlap, 640 * 480 / 10);
  ASSERT_LT(overlap, 640 * 480 * 9 / 10);
  std::vector<SimFrame> out;
  double dropped_in = 0, dropped_out = 0, pairs = 0, both = 0;
  const int ticks = 10;
  for (int t = 0; t < ticks; ++t) {
    sim.render(t, out);
    const cv::Mat& raw = out[0].raw_disparity;
    for (int v = 0; v < 480; ++v)
      for (int u = 0; u < 639; ++u) {
        const bool hole = raw.at<std::uint16_t>(v, u) == 2047;
        (mask.at<std::uint8_t>(v, u) ? dropped_in : dropped_out) += hole;
        if (hole && mask.at<std::uint8_t>(v, u + 1)) {
          ++pairs;
          both += raw.at<std::uint16_t>(v, u + 1) == 2047;
        }
      }
  }
  EXPECT_NEAR(dropped_in / (double(overlap) * ticks), 0.1, 0.015);
  EXPECT_LT(dropped_out / ((640.0 * 480 - overlap) * ticks), 0.002);
  EXPECT_GT(both / pairs, 0.4);  // holes come in clusters, not as isolated pixels
}

TEST(Simulator, DropoutTicksDeliverNoFrame) {
  SimConfig cfg;
  cfg.dropouts = {Dropout{1, 10, 20}};
  MultiKinectSimulator sim(cfg, default_lab_cameras());
  std::vector<SimFrame> out;
  for (std::uint64_t t : {9u, 10u, 15u, 20u, 21u}) {
    sim.render(t, out);
    const bool dropped = t >= 10 && t <= 20;
    EXPECT_EQ(out[1].delivered, !dropped) << t;
    EXPECT_TRUE(out[0].delivered);
    EXPECT_EQ(out[1].tick, t);
    EXPECT_DOUBLE_EQ(out[1].stamp, t / 30.0);
  }
}

TEST(Simulator, RejectsBadInput) {
  EXPECT_THROW(MultiKinectSimulator(SimConfig{}, {}), std::invalid_argument);
  CameraSpec c = wall_camera();
  c.sim.depth_bias = {0, 0, 0, 0, 1};
  EXPECT_THROW(MultiKinectSimulator(SimConfig{}, {c}), std::invalid_argument);
}

}  // namespace
}  // namespace rgbdflow::capture::sim

// Depth stages on simulated Kinect frames, against the simulator's ground truth: temporal
// smoothing of a static wall at 3 m, a 0.5 m step followed at once, the drifty sensor's
// correction fitted from calibration pairs, and the separate chain equal to depth.pipeline.
#include "plugin_registry.hpp"
#include "sim_frames.hpp"

#include <rgbdflow/messages.hpp>
#include <rgbdflow/testing/stage_runner.hpp>

#include <rgbdflow/capture/sim/calibration.hpp>
#include <rgbdflow/capture/sim/lab_layout.hpp>
#include <rgbdflow/capture/sim/simulator.hpp>
#include <rgbdflow/depth/depth_calibration.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <string>

namespace rgbdflow::testing {
namespace {

namespace sim = capture::sim;

// A camera at (2, 4 - distance, 1.5) looking along +y at the room's north wall (y = 4), so
// every pixel sees the wall at depth `distance` along the optical axis. No interference.
CameraSpec wall_camera(double distance) {
  CameraSpec c = sim::default_lab_cameras()[0];
  c.id = "wall";
  c.sim.true_camera_to_world = sim::look_at({2.0, 4.0 - distance, 1.5}, {2.0, 4.0, 1.5});
  c.camera_to_world = c.sim.true_camera_to_world;
  c.sim.depth_bias = {0.0};
  c.sim.interference_rate = 0.0;
  return c;
}

sim::SimConfig empty_room() {
  sim::SimConfig s;
  s.scene.obstacles.clear();
  s.render_robot = false;
  s.lighting.off_intervals.clear();
  s.parallel = false;
  return s;
}

// Central 320 x 240 region (away from the image borders).
const cv::Rect kCentre(160, 120, 320, 240);

// The per-pixel model and the least std reduction on a static wall at 3 m: 3x for the random
// walk (q_rel 0.02: 3.8x in steady state); 2x for the constant-velocity model, whose alpha-beta
// steady state for lambda = accel_sigma / sigma_z = 5e-4 / 0.0148 gives 2.4x (Kalata 1984).
struct Smoothing {
  const char* model;
  double min_ratio;
};
class DepthSimSmoothing : public ::testing::TestWithParam<Smoothing> {};

TEST_P(DepthSimSmoothing, TemporalFilterSmoothsAStaticWallAt3m) {
  const CameraSpec cam = wall_camera(3.0);
  sim::MultiKinectSimulator simulator(empty_room(), {cam});
  const auto rig = make_rig({cam});
  StageRunner raw(vision_registry(), "depth.pipeline", {{"temporal_filter", false}}, rig, 0);
  StageRunner filtered(vision_registry(), "depth.pipeline",
                       {{"temporal_filter", true}, {"pixel_model", GetParam().model}}, rig, 0);
  std::vector<sim::SimFrame> frames;
  cv::Mat sum[2], sum2[2], count[2];
  for (int k = 0; k < 2; ++k) {
    sum[k] = cv::Mat::zeros(kCentre.size(), CV_64F);
    sum2[k] = cv::Mat::zeros(kCentre.size(), CV_64F);
  }
  const int warmup = 20, n = 60;
  cv::Mat always_valid(kCentre.size(), CV_8U, cv::Scalar(1));
  for (int t = 0; t < warmup + n; ++t) {
    simulator.render(t, frames);
    const auto f = frame_message(frames[0]);
    const auto a = raw.run<DepthFrame>(t, {f});
    const auto b = filtered.run<DepthFrame>(t, {f});
    if (t < warmup) continue;
    int k = 0;
    for (const auto& d : {a, b}) {
      cv::Mat z;
      d->depth(kCentre).convertTo(z, CV_64F);
      always_valid &= (z > 0) / 255;
      sum[k] += z;
      sum2[k] += z.mul(z);
      ++k;
    }
  }
  double var[2];
  for (int k = 0; k < 2; ++k) {
    const cv::Mat mean = sum[k] / n;
    const cv::Mat v = sum2[k] / n - mean.mul(mean);
    var[k] = cv::mean(v, always_valid)[0];
    const double mean_z = cv::mean(mean, always_valid)[0];
    EXPECT_NEAR(mean_z, 3.0, 0.02) << "no bias on this sensor";
  }
  const double ratio = std::sqrt(var[0] / var[1]);
  std::cout << "temporal std at 3 m: raw " << std::sqrt(var[0]) * 1e3 << " mm, filtered " << std::sqrt(var[1]) * 1e3
            << " mm, ratio " << ratio << " over " << cv::countNonZero(always_valid) << " pixels\n";
  EXPECT_GT(cv::countNonZero(always_valid), 0.95 * kCentre.area());
  EXPECT_GE(ratio, GetParam().min_ratio);
}

INSTANTIATE_TEST_SUITE_P(PixelModel, DepthSimSmoothing,
                         ::testing::Values(Smoothing{"random_walk", 3.0}, Smoothing{"constant_velocity", 2.0}),
                         [](const auto& info) { return std::string(info.param.model); });

TEST(DepthSim, ASurfaceStepOf05mIsFollowedWithin2Ticks) {
  const CameraSpec cam = wall_camera(3.0);
  sim::MultiKinectSimulator wall(empty_room(), {cam});
  sim::SimConfig with_board = empty_room();
  // A board filling the view 0.5 m in front of the wall: depth 2.5 m.
  with_board.scene.obstacles.push_back({{0.1, 3.5, 0.02}, {3.9, 3.55, 2.98}, {120, 120, 120}});
  sim::MultiKinectSimulator board(with_board, {cam});
  const auto rig = make_rig({cam});
  StageRunner filtered(vision_registry(), "depth.pipeline", {}, rig, 0);
  std::vector<sim::SimFrame> frames;
  const int step = 30;
  for (int t = 0; t < step + 2; ++t) {
    (t < step ? wall : board).render(t, frames);
    const auto d = filtered.run<DepthFrame>(t, {frame_message(frames[0])});
    if (t < step - 1) continue;
    const double truth = t < step ? 3.0 : 2.5;
    const cv::Mat z = d->depth(kCentre);
    const cv::Mat valid = z > 0;
    cv::Mat err;
    cv::absdiff(z, truth, err);
    const int near = cv::countNonZero((err < 0.05) & valid);
    const double fraction = static_cast<double>(near) / cv::countNonZero(valid);
    std::cout << "tick " << t << ": " << fraction * 100 << " % of pixels within 5 cm of " << truth << " m\n";
    EXPECT_GE(fraction, 0.99) << "tick " << t;
  }
}

std::vector<depth::DepthPair> pairs_of(const std::vector<sim::CalibrationSample>& s) {
  std::vector<depth::DepthPair> out;
  for (const auto& x : s) out.push_back({"", x.z_measured, x.z_true, x.raw});
  return out;
}

TEST(DepthSim, CorrectionOfTheDriftySensorCutsTheRmsErrorBelow03x) {
  const CameraSpec drifty = sim::default_lab_cameras()[4];
  ASSERT_GT(sim::bias_rms(drifty.sim), 0.15);
  const auto fit = depth::fit_depth_correction(pairs_of(sim::calibration_samples(drifty)), {});
  double se[2] = {0, 0};
  long n[2] = {0, 0};
  for (const double distance : {1.2, 1.8, 2.4, 3.0, 3.6}) {
    CameraSpec cam = wall_camera(distance);
    cam.sim = drifty.sim;
    cam.sim.true_camera_to_world = wall_camera(distance).sim.true_camera_to_world;
    cam.sim.interference_rate = 0.0;
    cam.correction = fit.correction;
    sim::MultiKinectSimulator simulator(empty_room(), {cam});
    const auto rig = make_rig({cam});
    StageRunner before(vision_registry(), "depth.pipeline", {{"temporal_filter", false}, {"correction", false}}, rig,
                       0);
    StageRunner after(vision_registry(), "depth.pipeline", {{"temporal_filter", false}, {"correction", true}}, rig, 0);
    std::vector<sim::SimFrame> frames;
    for (int t = 0; t < 3; ++t) {
      simulator.render(t, frames);
      const auto f = frame_message(frames[0]);
      int k = 0;
      for (auto* r : {&before, &after}) {
        const cv::Mat z = r->run<DepthFrame>(t, {f})->depth(kCentre);
        for (int v = 0; v < z.rows; ++v)
          for (int u = 0; u < z.cols; ++u)
            if (z.at<float>(v, u) > 0) {
              const double e = z.at<float>(v, u) - distance;
              se[k] += e * e;
              ++n[k];
            }
        ++k;
      }
    }
  }
  const double rms_before = std::sqrt(se[0] / n[0]), rms_after = std::sqrt(se[1] / n[1]);
  std::cout << "drifty sensor on flat targets 1.2-3.6 m: RMS before " << rms_before << " m, after " << rms_after
            << " m (fit: " << fit.rms_before << " -> " << fit.rms_after << ")\n";
  EXPECT_LE(rms_after, 0.3 * rms_before);
}

TEST(DepthSim, SeparateStagesGiveTheFusedPipelinesFrames) {
  std::vector<CameraSpec> cams = sim::default_lab_cameras();
  cams[4].correction = depth::fit_depth_correction(pairs_of(sim::calibration_samples(cams[4])), {}).correction;
  sim::SimConfig cfg;
  cfg.parallel = false;
  sim::MultiKinectSimulator simulator(cfg, cams);
  const auto rig = make_rig(cams);
  for (const int c : {0, 4}) {
    StageRunner fused(vision_registry(), "depth.pipeline", {}, rig, c);
    StageRunner from_raw(vision_registry(), "depth.from_raw", {}, rig, c),
        validity(vision_registry(), "depth.validity", {}, rig, c),
        correction(vision_registry(), "depth.correction", {}, rig, c),
        filter(vision_registry(), "depth.temporal_filter", {}, rig, c),
        project(vision_registry(), "depth.project", {}, rig, c);
    std::vector<sim::SimFrame> frames;
    for (int t = 0; t < 8; ++t) {
      simulator.render(static_cast<std::uint64_t>(t) * 15, frames);  // the robot moves between frames
      const auto f = frame_message(frames[c]);
      const auto a = fused.run<DepthFrame>(t, {f});
      auto d = from_raw.run<DepthFrame>(t, {f});
      d = validity.run<DepthFrame>(t, {d});
      d = correction.run<DepthFrame>(t, {d});
      d = filter.run<DepthFrame>(t, {d});
      d = project.run<DepthFrame>(t, {d, f});
      ASSERT_TRUE(a->valid && d->valid);
      EXPECT_LE(cv::norm(a->depth, d->depth, cv::NORM_INF), 1e-6) << "camera " << c << " tick " << t;
      EXPECT_LE(cv::norm(a->xyz, d->xyz, cv::NORM_INF), 1e-6) << "camera " << c << " tick " << t;
      EXPECT_EQ(cv::norm(a->bgr, d->bgr, cv::NORM_INF), 0.0) << "camera " << c << " tick " << t;
      EXPECT_GT(cv::countNonZero(a->depth), 0.5 * 640 * 480);
    }
  }
}

}  // namespace
}  // namespace rgbdflow::testing

// markers.detect on the simulated five-camera lab (default_lab_cameras, the default trajectory
// and light schedule: the room light is off from 13.5 s to 16.5 s, ticks 405-494), against the
// ground truth: the true marker centres projected through each camera's TRUE pose into its IR
// image (the depth grid the detector works on).
#include "plugin_registry.hpp"
#include "sim_frames.hpp"

#include <rgbdflow/messages.hpp>
#include <rgbdflow/testing/stage_runner.hpp>

#include <rgbdflow/capture/sim/lab_layout.hpp>
#include <rgbdflow/capture/sim/simulator.hpp>

#include <gtest/gtest.h>

#include <cmath>

namespace rgbdflow::testing {
namespace {

namespace sim = capture::sim;

// depth.pipeline's output read by region readers only (markers.detect): on-demand colour and xyz.
const std::vector<OutputUse> kOnDemand = {{true, true}};

struct Projected {
  Eigen::Vector2d pixel;
  double minor_px = 0;  // apparent minor axis of the marker disc, px
};

// Marker m's whole disc (its major half-axis around the centre) at least `margin` px inside the
// image of camera c: markers.detect rejects blobs within border_margin (2 px) of the edge.
bool inside_image(const sim::MultiKinectSimulator& s, const sim::GroundTruth& gt, int c, int m, double radius,
                  const Projected& px, double margin) {
  const Intrinsics& k = s.cameras()[c].ir;
  const double r_px = radius * k.fx / s.cameras()[c].sim.true_camera_to_world.inverse().apply(gt.markers[m]).z();
  return px.pixel.x() - r_px >= margin && px.pixel.y() - r_px >= margin &&
         px.pixel.x() + r_px <= k.width - 1 - margin && px.pixel.y() + r_px <= k.height - 1 - margin;
}

// Marker m fully visible to camera c: its centre and 16 rim points unoccluded for both the IR
// and the colour camera (the markers are found in colour; an obstacle's edge can cut a disc for
// one camera only) and in range, and the whole disc inside the image.
bool fully_visible(const sim::MultiKinectSimulator& s, const sim::GroundTruth& gt, int c, int m, double radius,
                   const Projected& px) {
  if (!inside_image(s, gt, c, m, radius, px, 0.0)) return false;
  using View = sim::MultiKinectSimulator::View;
  auto seen = [&](const sim::GroundTruth& g) {
    return s.marker_visible(g, c, m, View::kIr) && s.marker_visible(g, c, m, View::kRgb);
  };
  if (!seen(gt)) return false;
  for (int i = 0; i < 16; ++i) {
    sim::GroundTruth rim = gt;
    const double a = i * M_PI / 8;
    rim.markers[m] = gt.markers[m] + 0.95 * radius * Eigen::Vector3d(std::cos(a), std::sin(a), 0);
    if (!seen(rim)) return false;
  }
  return true;
}

Projected project(const CameraSpec& cam, const Eigen::Vector3d& world, double radius) {
  const RigidTransform w2c = cam.sim.true_camera_to_world.inverse();
  const Eigen::Vector3d p = w2c.apply(world);
  const Eigen::Vector3d up = w2c.R * Eigen::Vector3d::UnitZ();  // disc normal, camera frame
  const double cos_view = std::abs(up.dot(p.normalized()));
  return {cam.ir.project(p), 2.0 * radius * cam.ir.fx / p.z() * cos_view};
}

// The ideal sensor, and with a real lab's failure modes (RealismConfig::lab(): depth holes on the
// markers too, distractors, highlights and white balance, motion blur), as in the main job.
class MarkersSim : public ::testing::TestWithParam<bool> {};

TEST_P(MarkersSim, FiveCameraLab600Ticks) {
  const std::vector<CameraSpec> cams = sim::default_lab_cameras();
  sim::SimConfig cfg;
  if (GetParam()) cfg.realism = sim::RealismConfig::lab();
  sim::MultiKinectSimulator simulator(cfg, cams);
  const auto rig = make_rig(cams);
  std::vector<std::unique_ptr<StageRunner>> depth, detect;
  for (int c = 0; c < 5; ++c) {
    // As in graphs/five_kinect.json, where markers.detect is depth.pipeline's only consumer: the
    // colour and xyz are computed on demand, per search window (docs/architecture.md).
    depth.push_back(std::make_unique<StageRunner>(vision_registry(), "depth.pipeline", nlohmann::json::object(), rig, c,
                                                  std::filesystem::path(), kOnDemand));
    detect.push_back(
        std::make_unique<StageRunner>(vision_registry(), "markers.detect", nlohmann::json::object(), rig, c));
  }
  const double radius = cfg.robot.markers.radius;
  int eligible[2] = {0, 0}, detected[2] = {0, 0};       // [light on, light off], all fully visible
  int seen_all[2] = {0, 0}, detected_seen[2] = {0, 0};  // all three centres visible
  int centroid_checked = 0, within_1px = 0, front_wrong = 0, none_visible = 0, false_reports = 0;
  double worst_px = 0, sum_px = 0;
  std::vector<sim::SimFrame> frames;
  for (std::uint64_t t = 0; t < 600; ++t) {
    simulator.render(t, frames);
    const sim::GroundTruth gt = simulator.truth(t);
    const bool light = cfg.lighting.light_on(simulator.stamp(t));
    for (int c = 0; c < 5; ++c) {
      const auto pose = detect[c]->run<PoseMeasurement>(t, {depth[c]->run<DepthFrame>(t, {frame_message(frames[c])})});
      int visible = 0;
      double smallest = 1e9;
      std::array<Projected, 3> truth_px;
      for (int m = 0; m < 3; ++m) {
        truth_px[m] = project(cams[c], gt.markers[m], radius);
        if (simulator.marker_visible(gt, c, m)) ++visible;
        smallest = std::min(smallest, truth_px[m].minor_px);
      }
      if (visible == 0) {
        ++none_visible;
        if (pose->valid) ++false_reports;
        continue;
      }
      bool inside = true;
      for (int m = 0; m < 3; ++m) inside = inside && inside_image(simulator, gt, c, m, radius, truth_px[m], 3.0);
      if (visible < 3 || smallest < 10.0 || !inside) continue;
      // The detection criterion: all three centres visible at 10 px or more, no disc cut by the
      // image's edge (within 3 px of it: a disc cut there is rejected by design, and its
      // rasterised rim may reach a pixel further).
      ++seen_all[light ? 0 : 1];
      if (pose->valid) ++detected_seen[light ? 0 : 1];
      bool full = true;
      for (int m = 0; m < 3; ++m) full = full && fully_visible(simulator, gt, c, m, radius, truth_px[m]);
      if (!full) continue;
      ++eligible[light ? 0 : 1];
      if (!pose->valid) continue;
      ++detected[light ? 0 : 1];
      ASSERT_EQ(pose->markers.size(), 3u);
      for (int m = 0; m < 3; ++m) {
        // Nearest true centre; the front marker must be the true front one.
        int best = 0;
        for (int k = 1; k < 3; ++k)
          if ((pose->markers[m].centroid - truth_px[k].pixel).norm() <
              (pose->markers[m].centroid - truth_px[best].pixel).norm())
            best = k;
        if (m == 0 && best != 0) ++front_wrong;
        const double e = (pose->markers[m].centroid - truth_px[best].pixel).norm();
        worst_px = std::max(worst_px, e);
        if (e <= 1.0) ++within_1px;
        sum_px += e;
        EXPECT_LE(e, 1.0) << "camera " << c << " tick " << t << " marker " << m;
        ++centroid_checked;
      }
    }
  }
  const double rate_on = static_cast<double>(detected_seen[0]) / seen_all[0];
  const double rate_off = static_cast<double>(detected_seen[1]) / seen_all[1];
  std::cout << "camera-frames with all three centres visible, minor axis >= 10 px: light on " << seen_all[0]
            << ", detected " << rate_on * 100 << " %; light off " << seen_all[1] << ", detected " << rate_off * 100
            << " %\n"
            << "of them with all three fully visible: light on " << eligible[0] << ", detected "
            << 100.0 * detected[0] / eligible[0] << " %; light off " << eligible[1] << ", detected "
            << 100.0 * detected[1] / eligible[1] << " %\n"
            << "centroids checked " << centroid_checked << ", within 1 px " << 100.0 * within_1px / centroid_checked
            << " %, mean " << sum_px / centroid_checked << " px, worst " << worst_px << " px; front wrong "
            << front_wrong << "; camera-frames with no marker visible " << none_visible << ", poses reported there "
            << false_reports << "\n";
  ASSERT_GT(seen_all[0], 500);
  ASSERT_GT(seen_all[1], 100);
  ASSERT_GT(eligible[0], 500);
  ASSERT_GT(eligible[1], 100);
  // Detected on at least 99% of the camera-frames where all three are visible at 10 px or more,
  // at least 95% with the room light off.
  EXPECT_GE(rate_on, 0.99);
  EXPECT_GE(rate_off, 0.95);
  // Every fully visible marker within 1 px (asserted per marker above), also where IR
  // interference holes bite into its rim: depth.pipeline registers colour into them.
  EXPECT_EQ(within_1px, centroid_checked);
  EXPECT_EQ(front_wrong, 0);
  EXPECT_EQ(false_reports, 0);
}

INSTANTIATE_TEST_SUITE_P(Realism, MarkersSim, ::testing::Values(false, true),
                         [](const auto& info) { return info.param ? "LabFailureModes" : "IdealSensor"; });

TEST(MarkersSimScene, NoMarkerReportedWithoutTheRobot) {
  const std::vector<CameraSpec> cams = sim::default_lab_cameras();
  sim::SimConfig cfg;
  cfg.render_robot = false;
  sim::MultiKinectSimulator simulator(cfg, cams);
  const auto rig = make_rig(cams);
  std::vector<sim::SimFrame> frames;
  for (int c = 0; c < 5; ++c) {
    StageRunner depth(vision_registry(), "depth.pipeline", nlohmann::json::object(), rig, c, {}, kOnDemand);
    StageRunner detect(vision_registry(), "markers.detect", nlohmann::json::object(), rig, c);
    StageRunner blob(vision_registry(), "markers.detect", {{"single_blob", true}}, rig, c);
    for (std::uint64_t t = 0; t < 500; t += 25) {  // light on and off
      simulator.render(t, frames);
      const auto d = depth.run<DepthFrame>(t, {frame_message(frames[c])});
      EXPECT_FALSE(detect.run<PoseMeasurement>(t, {d})->valid) << "camera " << c << " tick " << t;
      EXPECT_FALSE(blob.run<PoseMeasurement>(t, {d})->valid) << "camera " << c << " tick " << t;
    }
  }
}

}  // namespace
}  // namespace rgbdflow::testing

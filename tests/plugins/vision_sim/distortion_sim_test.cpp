// Lens distortion end to end: the five-camera lab rendered through TUM fr1's lens (k1 0.262383,
// k2 -0.953104, p1 -0.005358, p2 0.002628, k3 1.163314, on both the IR and the colour camera
// of every Kinect) and run through depth.pipeline -> markers.detect twice, on the same frames:
//   - "given": the rig tells the pipeline the lens (ir / rgb distortion);
//   - "not given": the rig is pinhole and only simulation.ir_distortion / rgb_distortion render
//     the lens.
// Truth as in markers_sim_test.cpp: the true marker centres through each camera's TRUE pose,
// projected with the camera model of the rig the pipeline is given (the test's "projected
// truth"), and also through the true lens. With the lens given, every fully visible marker's
// centroid is within 1 px of the projected truth, as without distortion; without it, the
// projected truth misses the markers away from the image centre by the lens's shift, and the
// measured 3D points (rays of the pinhole model) are off by as much: the test can fail.
#include "plugin_registry.hpp"
#include "sim_frames.hpp"

#include <rgbdflow/messages.hpp>
#include <rgbdflow/testing/stage_runner.hpp>

#include <rgbdflow/capture/sim/lab_layout.hpp>
#include <rgbdflow/capture/sim/simulator.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <iostream>

namespace rgbdflow::testing {
namespace {

namespace sim = capture::sim;

const Distortion kFr1{0.262383, -0.953104, -0.005358, 0.002628, 1.163314};

// The lab with fr1's lens on every camera: in the rig (given) or only rendered.
std::vector<CameraSpec> lens_lab(bool given) {
  std::vector<CameraSpec> cams = sim::default_lab_cameras();
  for (CameraSpec& c : cams) {
    if (given) {
      c.ir.distortion = kFr1;
      c.rgb.distortion = kFr1;
    } else {
      c.sim.ir_distortion = kFr1;
      c.sim.rgb_distortion = kFr1;
    }
  }
  return cams;
}

// Marker m fully visible to camera c (markers_sim_test.cpp): its centre and 16 rim points seen
// by the IR and the colour camera, in range, and the disc inside the image (px through the true
// lens; the lens magnifies by less than 1.7 here, hence the margin).
bool fully_visible(const sim::MultiKinectSimulator& s, const sim::GroundTruth& gt, int c, int m, double radius,
                   const Eigen::Vector2d& px) {
  const Intrinsics& k = s.cameras()[c].ir;
  const double r_px = 1.7 * radius * k.fx / s.cameras()[c].sim.true_camera_to_world.inverse().apply(gt.markers[m]).z();
  if (px.x() - r_px < 0 || px.y() - r_px < 0 || px.x() + r_px > k.width - 1 || px.y() + r_px > k.height - 1)
    return false;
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

struct Errors {
  int checked = 0, within_1px = 0;
  int far = 0, far_over_1px = 0;  // markers the lens moves by >= 3 px
  double worst = 0, sum = 0;      // centroid vs projected truth, px
  double worst_far = 0;
  double ray_worst = 0, ray_sum = 0;  // the measured 3D point vs the true centre, px (true lens)
  double point_sum_mm = 0;            // the same across the viewing ray, mm

  void print(const char* what) const {
    std::cout << what << ": markers checked " << checked << ", centroid within 1 px of the projected truth "
              << 100.0 * within_1px / checked << " %, mean " << sum / checked << " px, worst " << worst
              << " px; moved >= 3 px by the lens: " << far << ", of them over 1 px: " << far_over_1px
              << ", worst there " << worst_far << " px; 3D point's ray vs truth: mean " << ray_sum / checked
              << " px, worst " << ray_worst << " px; 3D point error across the ray: mean " << point_sum_mm / checked
              << " mm\n";
  }
};

TEST(DistortionSim, RenderedLensIsTheRigsOrTheSimulationsOwn) {
  // simulation.*_distortion renders the same frames as the rig's own distortion.
  sim::SimConfig cfg;
  cfg.parallel = false;
  sim::MultiKinectSimulator a(cfg, lens_lab(true)), b(cfg, lens_lab(false)), pinhole(cfg, sim::default_lab_cameras());
  std::vector<sim::SimFrame> fa, fb, fp;
  for (std::uint64_t t : {0u, 57u, 200u}) {
    a.render(t, fa);
    b.render(t, fb);
    pinhole.render(t, fp);
    for (std::size_t c = 0; c < fa.size(); ++c) {
      EXPECT_EQ(cv::norm(fa[c].raw_disparity, fb[c].raw_disparity, cv::NORM_INF), 0.0);
      EXPECT_EQ(cv::norm(fa[c].bgr, fb[c].bgr, cv::NORM_INF), 0.0);
      // And the lens changes the images.
      EXPECT_GT(cv::norm(fa[c].bgr, fp[c].bgr, cv::NORM_L1), 0.0);
    }
  }
}

// One configuration's errors over ticks 0-399 (room light on): markers of camera-frames where all
// three are fully visible at a minor axis of 10 px or more.
struct LabRun {
  Errors err;
  int eligible = 0, detected = 0;
};

// Renders `rendered` and runs depth.pipeline -> markers.detect with `told` (the rig the pipeline
// is given). Projected truth through told's IR model; the lens shift and the 3D point's ray error
// through the rendered (true) IR lens.
LabRun run_lab(const std::vector<CameraSpec>& rendered, const std::vector<CameraSpec>& told) {
  sim::SimConfig cfg;
  sim::MultiKinectSimulator simulator(cfg, rendered);
  const auto rig = make_rig(told);
  const int n = static_cast<int>(told.size());
  std::vector<std::unique_ptr<StageRunner>> depth, detect;
  for (int c = 0; c < n; ++c) {
    depth.push_back(
        std::make_unique<StageRunner>(vision_registry(), "depth.pipeline", nlohmann::json::object(), rig, c));
    detect.push_back(
        std::make_unique<StageRunner>(vision_registry(), "markers.detect", nlohmann::json::object(), rig, c));
  }
  const double radius = cfg.robot.markers.radius;
  LabRun run;
  Errors& r = run.err;
  std::vector<sim::SimFrame> frames;
  for (std::uint64_t t = 0; t < 400; ++t) {  // the room light is on until tick 405
    simulator.render(t, frames);
    const sim::GroundTruth gt = simulator.truth(t);
    for (int c = 0; c < n; ++c) {
      const auto pose = detect[c]->run<PoseMeasurement>(t, {depth[c]->run<DepthFrame>(t, {frame_message(frames[c])})});
      const RigidTransform w2c = rendered[c].sim.true_camera_to_world.inverse();
      Intrinsics lens = rendered[c].ir;  // the true IR lens
      if (rendered[c].sim.ir_distortion) lens.distortion = *rendered[c].sim.ir_distortion;
      const Intrinsics& model = told[c].ir;
      const Intrinsics pinhole(model.width, model.height, model.fx, model.fy, model.cx, model.cy);
      std::array<Eigen::Vector3d, 3> p;
      std::array<Eigen::Vector2d, 3> truth_lens;
      bool full = true;
      for (int m = 0; m < 3; ++m) {
        p[m] = w2c.apply(gt.markers[m]);
        truth_lens[m] = lens.project(p[m]);
        const Eigen::Vector3d up = w2c.R * Eigen::Vector3d::UnitZ();
        const double minor_px = 2.0 * radius * lens.fx / p[m].z() * std::abs(up.dot(p[m].normalized()));
        full = full && minor_px >= 10.0 && fully_visible(simulator, gt, c, m, radius, truth_lens[m]);
      }
      if (!full) continue;
      ++run.eligible;
      if (!pose->valid) continue;
      ++run.detected;
      EXPECT_EQ(pose->markers.size(), 3u);
      for (const Marker& mk : pose->markers) {
        int best = 0;
        for (int m = 1; m < 3; ++m)
          if ((mk.centroid - truth_lens[m]).norm() < (mk.centroid - truth_lens[best]).norm()) best = m;
        // The projected truth: through the camera model of the rig the pipeline is given.
        const double e = (mk.centroid - model.project(p[best])).norm();
        const double shift = (truth_lens[best] - pinhole.project(p[best])).norm();
        ++r.checked;
        r.sum += e;
        r.worst = std::max(r.worst, e);
        if (e <= 1.0) ++r.within_1px;
        if (shift >= 3.0) {
          ++r.far;
          r.worst_far = std::max(r.worst_far, e);
          if (e > 1.0) ++r.far_over_1px;
        }
        // Where the pipeline puts the marker in 3D, seen through the true lens, and the error
        // across the viewing ray in mm (the error along it is the depth's, bias included).
        if (mk.valid) {
          const double ray_e = (lens.project(mk.point) - truth_lens[best]).norm();
          r.ray_worst = std::max(r.ray_worst, ray_e);
          r.ray_sum += ray_e;
          const Eigen::Vector3d d = mk.point - p[best], along = p[best].normalized();
          r.point_sum_mm += 1000.0 * (d - d.dot(along) * along).norm();
        }
      }
    }
  }
  return run;
}

TEST(DistortionSim, MarkerCentroidsWithinOnePixelOnlyWhenTheRigGivesTheLens) {
  const LabRun given = run_lab(lens_lab(true), lens_lab(true));
  const LabRun not_given = run_lab(lens_lab(false), lens_lab(false));
  const LabRun today = run_lab(sim::default_lab_cameras(), sim::default_lab_cameras());  // no lens
  given.err.print("lens rendered and given");
  not_given.err.print("lens rendered, not given");
  today.err.print("no lens (as before)");
  for (const LabRun* r : {&given, &not_given, &today}) {
    std::cout << "  camera-frames with all three fully visible " << r->eligible << ", detected " << r->detected << "\n";
    ASSERT_GT(r->eligible, 300);
    EXPECT_GE(r->detected, 0.99 * r->eligible);  // as markers_sim_test.cpp
  }
  // Given: every centroid within 1 px of the projected truth, as without a lens, markers the
  // lens moves by 3 px or more included; the 3D points' rays as good as without a lens.
  EXPECT_EQ(today.err.within_1px, today.err.checked);
  EXPECT_EQ(given.err.within_1px, given.err.checked);
  ASSERT_GT(given.err.far, 500);
  EXPECT_LE(given.err.ray_sum / given.err.checked, 1.25 * today.err.ray_sum / today.err.checked);
  EXPECT_LE(given.err.ray_worst, today.err.ray_worst + 0.5);
  // Not given: the projected truth misses every marker the lens moves by 3 px or more by more
  // than 1 px, and the measured points' rays miss by as much.
  ASSERT_EQ(not_given.err.far, given.err.far);  // the same frames
  EXPECT_EQ(not_given.err.far_over_1px, not_given.err.far);
  EXPECT_GT(not_given.err.sum / not_given.err.checked, 3.0);
  EXPECT_GT(not_given.err.ray_sum / not_given.err.checked, 5.0 * given.err.ray_sum / given.err.checked);
}

}  // namespace
}  // namespace rgbdflow::testing

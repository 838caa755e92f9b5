// The TUM sample (first 50 frames of freiburg1_xyz; data/tum_fr1_xyz/README.md: depth PNG / 5000 =
// metres, 0 = no data, registered to colour) through depth.pipeline and markers.detect in
// single-blob mode on the red tape dispenser.
#include "plugin_registry.hpp"

#include <rgbdflow/messages.hpp>
#include <rgbdflow/testing/stage_runner.hpp>

#include <opencv2/imgcodecs.hpp>

#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

namespace rgbdflow::testing {
namespace {

const std::string kDir = std::string(RGBDFLOW_DATA_DIR) + "/tum_fr1_xyz/";

std::vector<std::pair<std::string, std::string>> frames() {  // (rgb, depth) files
  std::ifstream in(kDir + "associations.txt");
  std::vector<std::pair<std::string, std::string>> out;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ss(line);
    double t0, t1;
    std::string rgb, depth;
    ss >> t0 >> rgb >> t1 >> depth;
    out.emplace_back(rgb, depth);
  }
  return out;
}

CameraSpec tum_camera() {
  CameraSpec c;
  c.id = "tum";
  c.ir = c.rgb = {640, 480, 525.0, 525.0, 319.5, 239.5};
  c.depth_registered = true;
  c.depth_scale = 5000.0;
  return c;
}

std::shared_ptr<RgbdFrame> tum_frame(const std::pair<std::string, std::string>& f) {
  auto m = std::make_shared<RgbdFrame>();
  m->delivered = true;
  m->depth_kind = RgbdFrame::DepthKind::kMillimetreLike;
  m->depth_scale = 5000.0;
  m->registered = true;
  m->depth = cv::imread(kDir + f.second, cv::IMREAD_UNCHANGED);
  m->bgr = cv::imread(kDir + f.first, cv::IMREAD_COLOR);
  return m;
}

TEST(TumStages, ValidFractionAndDepthRangeThroughDepthPipeline) {
  const auto list = frames();
  ASSERT_EQ(list.size(), 50u);
  // A rig that does not know the data is TUM: the stage follows the frame's own description.
  CameraSpec kinect_rig_camera = tum_camera();
  kinect_rig_camera.depth_scale = 0.0;
  kinect_rig_camera.depth_registered = false;
  for (const auto& cam : {tum_camera(), kinect_rig_camera}) {
    StageRunner depth(vision_registry(), "depth.pipeline", {{"validity", false}, {"temporal_filter", false}},
                      make_rig({cam}), 0);
    for (std::size_t i = 0; i < list.size(); ++i) {
      const auto f = tum_frame(list[i]);
      ASSERT_EQ(f->depth.type(), CV_16UC1);
      const auto d = depth.run<DepthFrame>(i, {f});
      ASSERT_TRUE(d->valid);
      const int with_data = cv::countNonZero(f->depth);
      EXPECT_EQ(cv::countNonZero(d->depth), with_data);  // every pixel with data, nothing else
      EXPECT_GT(with_data, 0.6 * 640 * 480);
      double lo, hi, raw_lo, raw_hi;
      cv::minMaxLoc(d->depth, nullptr, &hi);
      cv::minMaxLoc(f->depth, &raw_lo, &raw_hi, nullptr, nullptr, f->depth > 0);
      cv::minMaxLoc(d->depth, &lo, nullptr, nullptr, nullptr, d->depth > 0);
      EXPECT_NEAR(hi, raw_hi / 5000.0, 1e-6);
      EXPECT_NEAR(lo, raw_lo / 5000.0, 1e-6);
      EXPECT_GE(lo, 0.4);
      EXPECT_LE(hi, 5.0);
      // xyz on the colour grid with the colour intrinsics: the point of pixel (u, v) at depth z.
      const cv::Vec3f p = d->xyz.at<cv::Vec3f>(240, 320);
      EXPECT_NEAR(p[0], (320 - 319.5) * p[2] / 525.0, 1e-6);
      EXPECT_EQ(d->bgr.size(), f->bgr.size());
    }
  }
}

TEST(TumStages, SingleBlobFindsTheRedTapeDispenserOnEveryFrame) {
  const auto rig = make_rig({tum_camera()});
  StageRunner depth(vision_registry(), "depth.pipeline", {{"min_depth", 0.4}, {"max_depth", 5.0}}, rig, 0);
  // OpenCV's red wraps around hue 0 (markers::red_range()).
  StageRunner blob(vision_registry(), "markers.detect",
                   {{"single_blob", true}, {"h_min", 170}, {"h_max", 8}, {"s_min", 120}, {"v_min", 60}}, rig, 0);
  std::uint64_t t = 0;
  for (const auto& f : frames()) {
    const auto pose = blob.run<PoseMeasurement>(t, {depth.run<DepthFrame>(t, {tum_frame(f)})});
    ASSERT_TRUE(pose->valid) << f.first;
    ASSERT_EQ(pose->markers.size(), 1u);
    EXPECT_EQ(pose->position, pose->markers[0].point);
    EXPECT_TRUE(pose->position.allFinite());
    EXPECT_GT(pose->position.z(), 0.4);
    if (t == 0) {  // where the dispenser is in the first image (bottom left)
      EXPECT_GT(pose->markers[0].centroid.x(), 55);
      EXPECT_LT(pose->markers[0].centroid.x(), 125);
      EXPECT_GT(pose->markers[0].centroid.y(), 380);
      EXPECT_LT(pose->markers[0].centroid.y(), 435);
    }
    ++t;
  }
  EXPECT_EQ(t, 50u);
}

}  // namespace
}  // namespace rgbdflow::testing

// Real Kinect v1 data: the first 50 frames of TUM freiburg1_xyz (data/tum_fr1_xyz/README.md: depth
// PNG value / 5000 = metres, 0 = no data, registered to colour; a static office desk).
#include <rgbdflow/depth/depth_pipeline.hpp>
#include <rgbdflow/markers/marker_detector.hpp>

#include "tum_truth.hpp"

#include <Eigen/Geometry>
#include <opencv2/imgcodecs.hpp>

#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

namespace rgbdflow {
namespace {

using tum::associations;
using tum::GroundTruth;
const std::string& kDir = tum::kDir;

CameraSpec tum_camera() {
  CameraSpec c;
  c.rgb = {640, 480, 525.0, 525.0, 319.5, 239.5};  // TUM's defaults for registered depth
  c.depth_registered = true;
  c.depth_scale = 5000.0;
  return c;
}

TEST(TumData, ValidFractionAndDepthRange) {
  const auto frames = associations();
  ASSERT_EQ(frames.size(), 50u);
  depth::DepthPipelineOptions o;
  o.lut.validity = false;  // keep every pixel with data, to compare with the PNG's own count
  o.lut.correction = false;
  o.temporal_filter = false;
  o.outputs = depth::kOutputDepth;
  depth::DepthPipeline pipeline(tum_camera(), o);
  for (const auto& f : frames) {
    const cv::Mat raw = cv::imread(kDir + f.depth, cv::IMREAD_UNCHANGED);
    ASSERT_EQ(raw.type(), CV_16UC1) << f.depth;
    pipeline.process(raw, {});
    // Independent count: non-zero PNG values are exactly the pixels with data.
    const int expected = cv::countNonZero(raw);
    EXPECT_EQ(cv::countNonZero(pipeline.depth()), expected) << f.depth;
    // A desk scene seen from about 1 m: most pixels have depth (the black monitor screens and
    // far background are holes).
    EXPECT_GT(expected, 0.6 * 640 * 480) << f.depth;
    double lo, hi;
    cv::minMaxLoc(pipeline.depth(), nullptr, &hi);
    cv::Mat masked = pipeline.depth().clone();
    masked.setTo(100.0, pipeline.depth() == 0);
    cv::minMaxLoc(masked, &lo, nullptr);
    // A Kinect v1 measures from about 0.4 m; the office is smaller than 5 m deep.
    EXPECT_GE(lo, 0.4) << f.depth;
    EXPECT_LE(hi, 5.0) << f.depth;
    // Values are exactly PNG / 5000.
    double raw_max;
    cv::minMaxLoc(raw, nullptr, &raw_max);
    EXPECT_NEAR(hi, raw_max / 5000.0, 1e-6);
  }
}

TEST(TumData, SingleBlobModeFollowsTheRedTapeDispenser) {
  auto frames = associations();
  const GroundTruth gt;
  depth::DepthPipelineOptions o;
  o.lut.min_depth = 0.4;
  o.lut.max_depth = 5.0;
  depth::DepthPipeline pipeline(tum_camera(), o);
  markers::MarkerDetectorOptions mo;
  mo.range = markers::red_range();
  mo.single_blob = true;
  mo.filter.kernel_size = 5;  // as graphs/tum_dispenser.json: the object's colour fringes go
  markers::MarkerDetector detector(mo);
  std::vector<Eigen::Vector3d> world;
  int frame = 0;
  // The frames before the dispenser reaches the image's left edge (frame 18 on): the detector alone
  // searches each frame in full. The 50 frames through markers.detect, with its search window that
  // follows the object while it is cut by the edge, are tests/e2e/real_data_test.cpp's.
  frames.resize(18);
  for (const auto& f : frames) {
    const cv::Mat raw = cv::imread(kDir + f.depth, cv::IMREAD_UNCHANGED);
    const cv::Mat bgr = cv::imread(kDir + f.rgb, cv::IMREAD_COLOR);
    pipeline.process(raw, bgr);
    const auto& d = detector.detect(pipeline.colour(), pipeline.xyz());
    ASSERT_TRUE(d.pose.valid) << f.rgb;
    ASSERT_TRUE(d.pose.position.allFinite());
    const Eigen::Vector2d px = d.markers[0].pixel;
    if (frame == 0) {
      // Frame 0 viewed by hand: the red dispenser body spans about u 60-120, v 385-430.
      EXPECT_GT(px.x(), 55);
      EXPECT_LT(px.x(), 125);
      EXPECT_GT(px.y(), 380);
      EXPECT_LT(px.y(), 435);
    }
    world.push_back(gt.at(f.t_rgb).apply(d.pose.position));
    std::cout << f.rgb << " px " << px.transpose() << " area " << d.markers[0].area << " cam "
              << d.pose.position.transpose() << " world " << world.back().transpose() << "\n";
    ++frame;
  }
  // The dispenser is static: in the world frame (camera pose from groundtruth.txt) its point
  // must stay put while the camera moves about 12 cm (ground-truth rows nearest the first and last
  // images: (1.3405, 0.6266, 1.6575) -> (1.2033, 0.6233, 1.5320)). A point that moved with the
  // camera would spread by about half of that around its mean, so 3 cm tells the two apart.
  ASSERT_EQ(world.size(), frames.size());
  EXPECT_GT((gt.at(frames.back().t_rgb).T - gt.at(frames.front().t_rgb).T).norm(), 0.1);
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : world) mean += p / world.size();
  double worst = 0;
  for (const auto& p : world) worst = std::max(worst, (p - mean).norm());
  std::cout << "world spread " << worst << "\n";
  EXPECT_LT(worst, 0.03);
}

}  // namespace
}  // namespace rgbdflow

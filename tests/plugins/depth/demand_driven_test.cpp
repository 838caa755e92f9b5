// Demand-driven work across depth.pipeline and markers.detect (docs/architecture.md
// "Demand-driven work"): a depth.pipeline whose only consumers read regions sends frames with
// on-demand colour and xyz (DepthFrame::regions) that equal, bit for bit, the full-frame images
// of a depth.pipeline whose output is read whole, on the same input; markers.detect finds the
// same markers on both; a full-frame search through the coarse grid finds what the
// full-resolution search finds; and a camera that starts seeing the robot picks it up at once.
#include "test_camera.hpp"
#include "plugin_registry.hpp"

#include <rgbdflow/depth/depth_lut.hpp>
#include <rgbdflow/messages.hpp>
#include <rgbdflow/serialize.hpp>
#include <rgbdflow/testing/stage_runner.hpp>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <cstring>
#include <random>
#include <vector>

namespace rgbdflow::testing {
namespace {

const std::vector<OutputUse> kRegionsOnly = {{true, true}};

using rgbdflow::depth::test::kinect_camera;

std::shared_ptr<RgbdFrame> random_frame(std::mt19937& rng) {
  std::uniform_int_distribution<int> level(600, 1030), hole(0, 9);
  auto f = std::make_shared<RgbdFrame>();
  f->delivered = true;
  f->depth = cv::Mat(480, 640, CV_16UC1);
  for (int v = 0; v < 480; ++v)
    for (int u = 0; u < 640; ++u)
      f->depth.at<std::uint16_t>(v, u) = hole(rng) == 0 ? 2047 : static_cast<std::uint16_t>(level(rng));
  f->bgr = cv::Mat(480, 640, CV_8UC3);
  cv::randu(f->bgr, 0, 256);
  return f;
}

bool same_bytes(const cv::Mat& a, const cv::Mat& b) {
  if (a.size() != b.size() || a.type() != b.type()) return false;
  for (int v = 0; v < a.rows; ++v)
    if (std::memcmp(a.ptr(v), b.ptr(v), a.cols * a.elemSize()) != 0) return false;
  return true;
}

std::vector<std::uint8_t> serialised(const Message& m) {
  BinaryWriter w;
  write_message(m, w);
  return w.bytes();
}

TEST(DemandDriven, OnDemandColourAndXyzEqualTheFullFrameBitForBit) {
  const auto rig = make_rig({kinect_camera()});
  StageRunner whole(vision_registry(), "depth.pipeline", {}, rig, 0);  // read whole (a recorder)
  StageRunner lazy(vision_registry(), "depth.pipeline", {}, rig, 0, {}, kRegionsOnly);
  StageRunner forced(vision_registry(), "depth.pipeline", {{"full_frame", true}}, rig, 0, {}, kRegionsOnly);
  std::mt19937 rng(23);
  const auto first = random_frame(rng);
  for (std::uint64_t t = 0; t < 4; ++t) {
    // Tick 1 repeats tick 0 (the filter averages), later ticks move every pixel (resets).
    const auto in = t <= 1 ? first : random_frame(rng);
    const auto a = whole.run<DepthFrame>(t, {in});
    const auto b = lazy.run<DepthFrame>(t, {in});
    const auto c = forced.run<DepthFrame>(t, {in});
    ASSERT_TRUE(a->valid && b->valid);
    EXPECT_FALSE(a->regions);
    EXPECT_TRUE(a->xyz.size() == cv::Size(640, 480) && a->bgr.size() == cv::Size(640, 480));
    ASSERT_TRUE(b->regions);
    EXPECT_TRUE(b->xyz.empty() && b->bgr.empty());  // left to the consumer
    EXPECT_FALSE(c->regions);                       // full_frame: computed whole as before
    EXPECT_TRUE(same_bytes(c->bgr, a->bgr) && same_bytes(c->xyz, a->xyz));
    ASSERT_TRUE(same_bytes(a->depth, b->depth)) << "tick " << t;
    // Regions: the corners, single pixels, a band, the whole frame.
    for (const cv::Rect roi : {cv::Rect(0, 0, 640, 480), cv::Rect(0, 0, 1, 1), cv::Rect(639, 479, 1, 1),
                               cv::Rect(100, 50, 81, 33), cv::Rect(600, 400, 200, 200), cv::Rect(0, 240, 640, 1)}) {
      cv::Mat colour(480, 640, CV_8UC3, cv::Scalar(1, 2, 3)), xyz(480, 640, CV_32FC3, cv::Scalar(-1, -1, -1));
      b->regions->colour(b->depth, roi, colour);
      b->regions->xyz(b->depth, roi, xyz);
      const cv::Rect r = roi & cv::Rect(0, 0, 640, 480);
      EXPECT_TRUE(same_bytes(colour(r), a->bgr(r))) << "tick " << t << " roi " << roi;
      EXPECT_TRUE(same_bytes(xyz(r), a->xyz(r))) << "tick " << t << " roi " << roi;
      if (r.x > 0) {
        EXPECT_EQ(colour.at<cv::Vec3b>(r.y, r.x - 1), cv::Vec3b(1, 2, 3));  // nothing else written
      }
    }
    for (int step : {2, 3}) {
      cv::Mat coarse;
      b->regions->colour_subsampled(b->depth, step, coarse);
      ASSERT_EQ(coarse.size(), cv::Size((640 + step - 1) / step, (480 + step - 1) / step));
      for (int j = 0; j < coarse.rows; ++j)
        for (int i = 0; i < coarse.cols; ++i)
          ASSERT_EQ(coarse.at<cv::Vec3b>(j, i), a->bgr.at<cv::Vec3b>(j * step, i * step)) << "step " << step;
    }
    // Whole images on request, and a recording that does not depend on who read the frame.
    EXPECT_TRUE(same_bytes(b->colour_image(), a->bgr) && same_bytes(b->xyz_image(), a->xyz));
    EXPECT_EQ(serialised(*b), serialised(*a));
  }
  EXPECT_GT(cv::countNonZero(whole.output<DepthFrame>("depth")->bgr.reshape(1)), 100000);  // not all black
}

// A camera facing a plane at the depth of one raw level, colour registered pixel for pixel
// (same intrinsics, no offset), and the robot's three yellow markers drawn where its triangle
// (markers.detect's default) projects: the hand-computed centroids.
struct Scene {
  CameraSpec camera;
  std::uint16_t level = 0;
  double z = 0;
  std::vector<cv::Point2d> centroids;

  Scene() {
    camera.id = "k0";
    camera.ir = {640, 480, 580, 580, 320, 240};
    camera.rgb = camera.ir;
    const depth::DepthLut lut = depth::DepthLut::kinect(camera.disparity, camera.correction, {});
    for (std::uint16_t l = 400; l < 1040; ++l)
      if (lut.data()[l] > 2.2f) {
        level = l;
        z = lut.data()[l];
        break;
      }
    // Robot (x forward, y left) seen from above: x to the image's right, y up the image.
    const double tri[3][2] = {{0.15, 0}, {-0.12, 0.12}, {-0.12, -0.12}};
    for (const auto& m : tri) centroids.emplace_back(580 * (0.05 + m[0]) / z + 320, 580 * (0.02 - m[1]) / z + 240);
  }

  std::shared_ptr<RgbdFrame> frame(bool robot) const {
    auto f = std::make_shared<RgbdFrame>();
    f->delivered = true;
    f->depth = cv::Mat(480, 640, CV_16UC1, cv::Scalar(level));
    f->bgr = cv::Mat(480, 640, CV_8UC3, cv::Scalar(90, 100, 110));
    // A yellowish patch that is not a marker (too dull): the coarse search must look past it.
    cv::rectangle(f->bgr, cv::Rect(30, 400, 60, 40), cv::Scalar(60, 110, 120), cv::FILLED);
    if (robot)
      for (const auto& c : centroids)
        cv::circle(f->bgr, cv::Point(cvRound(c.x), cvRound(c.y)), 5, {0, 230, 240}, cv::FILLED);
    return f;
  }
};

TEST(DemandDriven, CameraThatStartsSeeingTheRobotPicksItUpAtOnceOnEveryPath) {
  const Scene scene;
  ASSERT_GT(scene.z, 2.0);
  const auto rig = make_rig({scene.camera});
  StageRunner depth_whole(vision_registry(), "depth.pipeline", {}, rig, 0);
  StageRunner depth_lazy(vision_registry(), "depth.pipeline", {}, rig, 0, {}, kRegionsOnly);
  StageRunner coarse(vision_registry(), "markers.detect", {}, rig, 0);  // coarse_step 3 (default)
  StageRunner coarse_lazy(vision_registry(), "markers.detect", {}, rig, 0);
  StageRunner fine(vision_registry(), "markers.detect", {{"coarse_step", 1}}, rig, 0);  // as before
  const std::uint64_t appears = 6;
  for (std::uint64_t t = 0; t < 12; ++t) {
    const auto in = scene.frame(t >= appears);
    const auto dw = depth_whole.run<DepthFrame>(t, {in});
    const auto dl = depth_lazy.run<DepthFrame>(t, {in});
    ASSERT_TRUE(dl->regions);
    const auto a = coarse.run<PoseMeasurement>(t, {dw});
    const auto b = coarse_lazy.run<PoseMeasurement>(t, {dl});
    const auto c = fine.run<PoseMeasurement>(t, {dw});
    if (t < appears) {
      EXPECT_FALSE(a->valid || b->valid || c->valid) << "tick " << t;
      continue;
    }
    // Picked up on the first tick the markers are in view (the issue asks within 3).
    ASSERT_TRUE(a->valid && b->valid && c->valid) << "tick " << t;
    ASSERT_EQ(a->markers.size(), 3u);
    ASSERT_EQ(b->markers.size(), 3u);
    ASSERT_EQ(c->markers.size(), 3u);
    for (std::size_t i = 0; i < 3; ++i) {
      EXPECT_EQ(b->markers[i].centroid, a->markers[i].centroid);  // on demand = full frame
      EXPECT_EQ(b->markers[i].point, a->markers[i].point);
      EXPECT_NEAR(a->markers[i].centroid.x(), c->markers[i].centroid.x(), 1e-9);  // coarse = full resolution
      EXPECT_NEAR(a->markers[i].centroid.y(), c->markers[i].centroid.y(), 1e-9);
      EXPECT_EQ(a->markers[i].area, c->markers[i].area);
      EXPECT_NEAR(a->markers[i].centroid.x(), scene.centroids[i].x, 1.0) << "marker " << i;  // by hand
      EXPECT_NEAR(a->markers[i].centroid.y(), scene.centroids[i].y, 1.0) << "marker " << i;
      EXPECT_NEAR(a->markers[i].point.z(), scene.z, 0.01);
    }
    EXPECT_NEAR(a->position.z(), scene.z, 0.01);
  }
}

TEST(DemandDriven, CoarseStepIsCappedAtTheOpeningKernel) {
  // A 2 x 2 marker-coloured square survives no 3 x 3 opening, but with the opening off
  // (kernel 1) it is a blob: the coarse grid must then fall back to every pixel.
  const Scene scene;
  const auto rig = make_rig({scene.camera});
  auto frame = std::make_shared<DepthFrame>();
  frame->valid = true;
  frame->depth = cv::Mat(480, 640, CV_32FC1, cv::Scalar(2.0f));
  frame->xyz = cv::Mat(480, 640, CV_32FC3, cv::Scalar(0, 0, 2));
  frame->bgr = cv::Mat(480, 640, CV_8UC3, cv::Scalar(90, 100, 110));
  const nlohmann::json params = {
      {"kernel", 1}, {"close_kernel", 1}, {"min_area", 1}, {"min_depth_pixels", 1}, {"single_blob", true}, {"coarse_step", 3}};
  for (const cv::Point at : {cv::Point(301, 121), cv::Point(302, 122), cv::Point(304, 124)}) {
    frame->bgr.setTo(cv::Scalar(90, 100, 110));
    frame->bgr.at<cv::Vec3b>(at) = cv::Vec3b(0, 230, 240);  // one pixel off the 3-grid for two of them
    StageRunner one(vision_registry(), "markers.detect", params, rig, 0);
    const auto p = one.run<PoseMeasurement>(0, {frame});
    ASSERT_TRUE(p->valid) << at;
    EXPECT_EQ(p->markers.at(0).centroid, Eigen::Vector2d(at.x, at.y));
  }
}

}  // namespace
}  // namespace rgbdflow::testing

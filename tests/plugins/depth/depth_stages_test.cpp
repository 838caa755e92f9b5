// The depth stages run by hand: registration pinned against hand-computed pixels (the R, T
// convention p' = R p + T, IR -> RGB), dropouts, the validity stage against the fused pipeline
// on every raw level, the TUM fixed-point format through depth.pipeline, and depth.pipeline's
// warm-up (a frame run and forgotten before the first tick) changing none of its frames.
#include "plugin_registry.hpp"

#include <rgbdflow/messages.hpp>
#include <rgbdflow/testing/stage_runner.hpp>

#include <rgbdflow/depth/depth_lut.hpp>
#include <rgbdflow/depth/depth_pipeline.hpp>

#include <gtest/gtest.h>

namespace rgbdflow::testing {
namespace {

// IR and RGB cameras with round numbers so the registered pixels can be computed by hand.
CameraSpec hand_camera() {
  CameraSpec c;
  c.id = "k0";
  c.ir = {640, 480, 500, 500, 320, 240};
  c.rgb = {640, 480, 500, 500, 320, 240};
  c.ir_to_rgb.R << 0, -1, 0, 1, 0, 0, 0, 0, 1;  // 90 degrees about z: (x, y, z) -> (-y, x, z)
  c.ir_to_rgb.T = {0.044, 0.012, 0.0};
  return c;
}

std::shared_ptr<RgbdFrame> colour_frame(const cv::Mat& bgr) {
  auto f = std::make_shared<RgbdFrame>();
  f->delivered = true;
  f->bgr = bgr;
  f->depth = cv::Mat(480, 640, CV_16UC1, cv::Scalar(2047));
  return f;
}

TEST(DepthProjectStage, RegistrationLandsOnTheHandComputedPixel) {
  // Depth pixel (400, 240) at z = 2: p = ((400 - 320) 2 / 500, 0, 2) = (0.32, 0, 2).
  //   p' = R p + T = (0, 0.32, 2) + (0.044, 0.012, 0) = (0.044, 0.332, 2)
  //        -> (u', v') = (320 + 500 * 0.022, 240 + 500 * 0.166) = (331, 323).
  //   The other convention p' = R^T (p - T) = R^T (0.276, -0.012, 2) = (-0.012, -0.276, 2)
  //        -> (317, 171): painted in another colour, it must not be picked.
  // The hole fill (default 3 px) registers pixel (401, 240), without depth, with its left
  // neighbour's 2 m: p = (81 * 2 / 500, 0, 2) = (0.324, 0, 2), p' = (0.044, 0.336, 2)
  //        -> (u', v') = (320 + 500 * 0.022, 240 + 500 * 0.168) = (331, 324).
  cv::Mat bgr(480, 640, CV_8UC3, cv::Scalar(10, 10, 10));
  bgr.at<cv::Vec3b>(323, 331) = {0, 0, 255};
  bgr.at<cv::Vec3b>(171, 317) = {255, 0, 0};
  bgr.at<cv::Vec3b>(324, 331) = {0, 255, 0};
  auto depth = std::make_shared<DepthFrame>();
  depth->valid = true;
  depth->depth = cv::Mat(480, 640, CV_32FC1, cv::Scalar(0));
  depth->depth.at<float>(240, 400) = 2.0f;
  const auto rig = make_rig({hand_camera()});
  StageRunner project(vision_registry(), "depth.project", {{"colour_hole_fill", 3}, {"colour_fallback_depth", 0}}, rig,
                      0);
  const auto out = project.run<DepthFrame>(0, {depth, colour_frame(bgr)});
  ASSERT_TRUE(out->valid);
  EXPECT_EQ(out->bgr.at<cv::Vec3b>(240, 400), cv::Vec3b(0, 0, 255));
  EXPECT_EQ(out->bgr.at<cv::Vec3b>(240, 401), cv::Vec3b(0, 255, 0));
  EXPECT_EQ(out->bgr.at<cv::Vec3b>(240, 404), cv::Vec3b(0, 0, 0));  // 4 px from depth: black
  EXPECT_EQ(out->depth.at<float>(240, 401), 0.0f);                  // the depth keeps its hole
  StageRunner no_fill(vision_registry(), "depth.project", {{"colour_hole_fill", 0}, {"colour_fallback_depth", 0}}, rig,
                      0);
  const auto plain = no_fill.run<DepthFrame>(0, {depth, colour_frame(bgr)});
  EXPECT_EQ(plain->bgr.at<cv::Vec3b>(240, 400), cv::Vec3b(0, 0, 255));
  EXPECT_EQ(plain->bgr.at<cv::Vec3b>(240, 401), cv::Vec3b(0, 0, 0));  // no depth: black
  const cv::Vec3f p = out->xyz.at<cv::Vec3f>(240, 400);
  EXPECT_NEAR(p[0], 0.32, 1e-6);
  EXPECT_NEAR(p[1], 0.0, 1e-6);
  EXPECT_NEAR(p[2], 2.0, 1e-6);
  EXPECT_EQ(out->xyz.at<cv::Vec3f>(0, 0), cv::Vec3f(0, 0, 0));

  // The fused pipeline agrees: raw level for z = 2 exactly is not a level, so use the level's
  // depth and recompute by hand: z_l = b f / ((doff - kd) / 8) for kd = 1090 - 8 * 43.5 / 2.
  const KinectDisparityModel model;
  const int kd = 916;  // d = (1090 - 916) / 8 = 21.75 px -> z = 43.5 / 21.75 = 2.0 m exactly
  ASSERT_DOUBLE_EQ(model.depth(kd), 2.0);
  auto raw = colour_frame(bgr);
  raw->depth.at<std::uint16_t>(240, 400) = kd;
  StageRunner pipeline(vision_registry(), "depth.pipeline", {{"temporal_filter", false}}, rig, 0);
  const auto fused = pipeline.run<DepthFrame>(0, {raw});
  ASSERT_TRUE(fused->valid);
  EXPECT_FLOAT_EQ(fused->depth.at<float>(240, 400), 2.0f);
  EXPECT_EQ(fused->bgr.at<cv::Vec3b>(240, 400), cv::Vec3b(0, 0, 255));
  EXPECT_EQ(cv::countNonZero(fused->depth), 1);
}

TEST(DepthProjectStage, RegisteredDepthTakesTheColourOfTheSamePixelUpToTheImagesLastByte) {
  CameraSpec cam = hand_camera();
  cam.depth_registered = true;
  cv::Mat bgr(480, 640, CV_8UC3);
  cv::randu(bgr, 0, 256);
  auto frame = colour_frame(bgr);
  frame->registered = true;
  auto depth = std::make_shared<DepthFrame>();
  depth->valid = true;
  depth->depth = cv::Mat(480, 640, CV_32FC1, cv::Scalar(1.5));
  depth->depth.at<float>(0, 1) = 0.0f;
  StageRunner project(vision_registry(), "depth.project", {{"colour_hole_fill", 0}, {"colour_fallback_depth", 0}},
                      make_rig({cam}), 0);
  const auto out = project.run<DepthFrame>(0, {depth, frame});
  cv::Mat expected = bgr.clone();
  expected.at<cv::Vec3b>(0, 1) = {0, 0, 0};
  EXPECT_EQ(cv::norm(out->bgr, expected, cv::NORM_INF), 0.0);
  EXPECT_EQ(out->bgr.at<cv::Vec3b>(479, 639), bgr.at<cv::Vec3b>(479, 639));
  // With the hole fill (default), the pixel without depth takes its own colour too.
  StageRunner filled(vision_registry(), "depth.project", {}, make_rig({cam}), 0);
  EXPECT_EQ(cv::norm(filled.run<DepthFrame>(0, {depth, frame})->bgr, bgr, cv::NORM_INF), 0.0);
}

TEST(DepthStages, DropoutTicksEmitInvalidFrames) {
  const auto rig = make_rig({hand_camera()});
  auto dropped = std::make_shared<RgbdFrame>();
  dropped->delivered = false;
  for (const char* s : {"depth.pipeline", "depth.from_raw"}) {
    StageRunner r(vision_registry(), s, {}, rig, 0);
    const auto out = r.run<DepthFrame>(5, {dropped});
    ASSERT_NE(out, nullptr);
    EXPECT_FALSE(out->valid) << s;
    EXPECT_EQ(out->tick, 5u);
  }
  auto invalid = std::make_shared<DepthFrame>();
  for (const char* s : {"depth.validity", "depth.correction", "depth.temporal_filter", "depth.project"}) {
    StageRunner r(vision_registry(), s, {}, rig, 0);
    EXPECT_FALSE(r.run<DepthFrame>(5, {invalid})->valid) << s;
  }
}

TEST(DepthStages, FromRawThenValidityEqualsThePipelineOnEveryLevel) {
  // One image holding every raw level 0..2047 (and a few above, read as "none").
  CameraSpec cam = hand_camera();
  cam.ir_to_rgb = {};
  const auto rig = make_rig({cam});
  auto frame = std::make_shared<RgbdFrame>();
  frame->delivered = true;
  frame->depth = cv::Mat(480, 640, CV_16UC1);
  for (int i = 0; i < 480 * 640; ++i)
    frame->depth.at<std::uint16_t>(i / 640, i % 640) = static_cast<std::uint16_t>(i % 2100);
  for (const double lo : {0.8, 1.2}) {
    const nlohmann::json p = {{"min_depth", lo}, {"max_depth", 4.5}};
    StageRunner from_raw(vision_registry(), "depth.from_raw", {}, rig, 0),
        validity(vision_registry(), "depth.validity", p, rig, 0);
    nlohmann::json pp = p;
    pp["temporal_filter"] = false;
    pp["registration"] = false;
    StageRunner pipeline(vision_registry(), "depth.pipeline", pp, rig, 0);
    const auto chain = validity.run<DepthFrame>(0, {from_raw.run<DepthFrame>(0, {frame})});
    const auto fused = pipeline.run<DepthFrame>(0, {frame});
    EXPECT_EQ(cv::norm(chain->depth, fused->depth, cv::NORM_INF), 0.0) << "min_depth " << lo;
    // And against the model directly: level kd is kept iff lo <= depth(kd) <= 4.5.
    const KinectDisparityModel model;
    for (int kd = 0; kd < 2048; ++kd) {
      const double z = model.depth(kd);
      const float got = chain->depth.at<float>(kd / 640, kd % 640);
      if (z >= lo && z <= 4.5)
        ASSERT_FLOAT_EQ(got, static_cast<float>(z)) << kd;
      else
        ASSERT_EQ(got, 0.0f) << kd;
    }
  }
}

TEST(DepthStages, CorrectionWithoutPolynomialPassesTheImageThrough) {
  const auto rig = make_rig({hand_camera()});
  auto d = std::make_shared<DepthFrame>();
  d->valid = true;
  d->depth = cv::Mat(480, 640, CV_32FC1, cv::Scalar(2.5));
  StageRunner corr(vision_registry(), "depth.correction", {}, rig, 0);
  const auto out = corr.run<DepthFrame>(0, {d});
  EXPECT_EQ(out->depth.data, d->depth.data);  // shared, not copied
}

TEST(DepthStages, ValidityRejectsInvertedBounds) {
  const auto rig = make_rig({hand_camera()});
  try {
    StageRunner r(vision_registry(), "depth.validity", {{"min_depth", 3.0}, {"max_depth", 2.0}}, rig, 0);
    FAIL() << "no error";
  } catch (const InputError& e) {
    // The rule declared with the stage, checked with the parameters as `rgbdflow validate` does.
    ASSERT_EQ(e.problems().size(), 1u);
    EXPECT_EQ(e.problems()[0].pointer, "/nodes/0/params/min_depth");
    EXPECT_STREQ(e.what(),
                 "test.json: /nodes/0/params/min_depth = 3.0. Violated constraint: min_depth < max_depth "
                 "(stage depth.validity, node test).");
  }
  // configure() checks it again (a stage configured without validation).
  const auto stage = vision_registry().create("depth.validity");
  StageContext ctx;
  ctx.node_id = "valid_k0";
  ctx.rig = rig;
  ctx.camera = 0;
  try {
    stage->configure({{"min_depth", 3.0}, {"max_depth", 2.0}}, ctx);
    FAIL() << "no error";
  } catch (const InputError& e) {
    ASSERT_EQ(e.problems().size(), 1u);
    EXPECT_EQ(e.problems()[0].pointer, "/params/min_depth");
    EXPECT_STREQ(e.what(),
                 "node valid_k0: /params/min_depth = 3.0. Violated constraint: min_depth < max_depth "
                 "(stage depth.validity)");
  }
}

TEST(DepthStages, BoundsTheGraphLeavesOutAreTheRigCamerasWorkingRange) {
  // Levels of the default Kinect model around the bounds (z = b f / ((doff - kd) / 8) =
  // 348 / (1090 - kd)): kd 540 is 0.6327 m, kd 600 0.7102 m, kd 700 0.8923 m.
  const KinectDisparityModel model;
  ASSERT_NEAR(model.depth(540), 0.075 * 580.0 * 8.0 / 550.0, 1e-9);
  CameraSpec cam = hand_camera();
  cam.ir_to_rgb = {};
  auto frame = std::make_shared<RgbdFrame>();
  frame->delivered = true;
  frame->depth = cv::Mat(480, 640, CV_16UC1, cv::Scalar(KinectDisparityModel::kNoDisparity));
  frame->depth.at<std::uint16_t>(0, 0) = 540;
  frame->depth.at<std::uint16_t>(0, 1) = 600;
  frame->depth.at<std::uint16_t>(0, 2) = 700;
  const auto kept = [&](const std::shared_ptr<const Rig>& rig, nlohmann::json p) {
    StageRunner from_raw(vision_registry(), "depth.from_raw", {}, rig, 0),
        validity(vision_registry(), "depth.validity", p, rig, 0);
    p["temporal_filter"] = false;
    p["registration"] = false;
    StageRunner pipeline(vision_registry(), "depth.pipeline", p, rig, 0);
    const auto chain = validity.run<DepthFrame>(0, {from_raw.run<DepthFrame>(0, {frame})});
    const auto fused = pipeline.run<DepthFrame>(0, {frame});
    std::string k;
    for (int u = 0; u < 3; ++u) {
      EXPECT_EQ(chain->depth.at<float>(0, u), fused->depth.at<float>(0, u)) << u;
      k += fused->depth.at<float>(0, u) > 0.0f ? '1' : '0';
    }
    return k;
  };
  const auto plain = make_rig({cam});
  EXPECT_EQ(kept(plain, nlohmann::json::object()), "001");  // 0.8 m: the paper's range
  cam.min_depth = 0.7;
  cam.max_depth = 4.5;
  const auto ranged = make_rig({cam});
  EXPECT_EQ(kept(ranged, nlohmann::json::object()), "011");  // the rig's 0.7 m
  EXPECT_EQ(kept(ranged, {{"min_depth", 0.6}}), "111");      // the graph's bound wins
  EXPECT_EQ(kept(ranged, {{"max_depth", 0.8}}), "010");      // the rig's min, the graph's max
  // A graph bound that crosses the rig's: refused when the stage is configured, naming both.
  cam.min_depth = 2.0;
  const auto far = make_rig({cam});
  try {
    StageRunner r(vision_registry(), "depth.pipeline", {{"max_depth", 1.5}}, far, 0);
    FAIL() << "no error";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("min_depth = 2 m, max_depth = 1.5 m (the graph's, or camera k0's "
                                         "working_range in the rig). Violated constraint: min_depth < max_depth"),
              std::string::npos)
        << e.what();
  }
}

TEST(DepthStages, AWarmedUpPipelineGivesTheFramesOfOneThatNeverRan) {
  // StageRunner warms depth.pipeline up as the executor does; the class DepthPipeline made here
  // never ran. A plane approaching 3 mm a frame, with a ramp across it, so that the temporal
  // filter's state (depth and rate) matters from the second frame on.
  const auto rig = make_rig({hand_camera()});
  StageRunner stage(vision_registry(), "depth.pipeline", {{"full_frame", true}}, rig, 0);
  depth::DepthPipelineOptions o;
  o.filter.disparity = hand_camera().disparity;
  depth::DepthPipeline fresh(hand_camera(), o);
  cv::Mat bgr(480, 640, CV_8UC3);
  cv::randu(bgr, 0, 256);
  for (std::uint64_t t = 0; t < 4; ++t) {
    auto f = colour_frame(bgr);
    for (int v = 0; v < 480; ++v)
      for (int u = 0; u < 640; ++u)
        f->depth.at<std::uint16_t>(v, u) = static_cast<std::uint16_t>(760 + u / 64 + 2 * t + ((u + v + t) % 3));
    const auto out = stage.run<DepthFrame>(t, {f});
    fresh.process(f->depth, f->bgr);
    ASSERT_GT(cv::countNonZero(fresh.depth()), 640 * 480 / 2) << "the plane is in range";
    EXPECT_EQ(cv::norm(out->depth, fresh.depth(), cv::NORM_INF), 0.0) << "tick " << t;
    EXPECT_EQ(cv::norm(out->xyz, fresh.xyz(), cv::NORM_INF), 0.0) << "tick " << t;
    EXPECT_EQ(cv::norm(out->bgr, fresh.colour(), cv::NORM_INF), 0.0) << "tick " << t;
  }
}

TEST(DepthStages, EmittedImagesAreNotReusedWhileHeld) {
  // The pool hands out an image again only once no message holds it.
  const auto rig = make_rig({hand_camera()});
  StageRunner from_raw(vision_registry(), "depth.from_raw", {}, rig, 0);
  auto f = colour_frame(cv::Mat(480, 640, CV_8UC3, cv::Scalar(0)));
  f->depth.setTo(900);
  auto a = from_raw.run<DepthFrame>(0, {f});
  const float za = a->depth.at<float>(0, 0);
  f->depth.setTo(700);
  const auto b = from_raw.run<DepthFrame>(1, {f});
  EXPECT_NE(a->depth.data, b->depth.data);
  EXPECT_EQ(a->depth.at<float>(0, 0), za);
  const uchar* b_data = b->depth.data;
  const auto* a_data = a->depth.data;
  a.reset();
  const auto c = from_raw.run<DepthFrame>(2, {f});
  EXPECT_EQ(c->depth.data, a_data);  // a's image came back to the pool
  EXPECT_NE(c->depth.data, b_data);
}

}  // namespace
}  // namespace rgbdflow::testing

// Messages: serialisation round trip of every core type, field by field.
#include <rgbdflow/messages.hpp>

#include <gtest/gtest.h>

namespace rgbdflow {
namespace {

template <typename T>
std::shared_ptr<const T> round_trip(const T& m) {
  BinaryWriter w;
  write_message(m, w);
  BinaryReader r(w.bytes());
  MessagePtr back = read_message(r);
  EXPECT_TRUE(r.at_end());
  EXPECT_EQ(back->type_name(), T::kTypeName);
  return std::static_pointer_cast<const T>(back);
}

TEST(Messages, RgbdFrameRoundTripKeepsPixelsHeaderAndTruth) {
  RgbdFrame f;
  f.tick = 42;
  f.stamp = 1.4;
  f.camera = 3;
  f.delivered = true;
  f.depth = cv::Mat(4, 5, CV_16UC1);
  for (int i = 0; i < 20; ++i) f.depth.at<std::uint16_t>(i / 5, i % 5) = static_cast<std::uint16_t>(600 + i);
  f.bgr = cv::Mat(4, 5, CV_8UC3, cv::Scalar(1, 2, 3));
  auto t = std::make_shared<GroundTruth>();
  t->valid = true;
  t->position = {1, 2, 0.24};
  t->markers[0] = {1.15, 2, 0.24};
  f.truth = t;
  auto b = round_trip(f);
  EXPECT_EQ(b->tick, 42u);
  EXPECT_EQ(b->stamp, 1.4);
  EXPECT_EQ(b->camera, 3);
  EXPECT_TRUE(b->delivered);
  ASSERT_EQ(b->depth.type(), CV_16UC1);
  EXPECT_EQ(b->depth.at<std::uint16_t>(3, 4), 619);
  EXPECT_EQ(b->bgr.at<cv::Vec3b>(2, 2), cv::Vec3b(1, 2, 3));
  ASSERT_TRUE(b->truth);
  EXPECT_EQ(b->truth->markers[0], Eigen::Vector3d(1.15, 2, 0.24));
}

TEST(Messages, TrackAndFusedEstimatesRoundTrip) {
  TrackEstimate e;
  e.valid = e.measured = true;
  e.x << 1, 2, 3, 4, 5, 6;
  e.P = Matrix6d::Identity() * 0.5;
  e.P(0, 5) = 0.1;
  e.distance = 2.5;
  e.K = Eigen::Matrix3d::Identity() * 1e-4;
  e.measurement_share = 0.375;
  auto b = round_trip(e);
  EXPECT_EQ(b->measurement_share, 0.375);
  EXPECT_EQ(b->x, e.x);
  EXPECT_EQ(b->P, e.P);
  EXPECT_EQ(b->K, e.K);
  EXPECT_EQ(b->distance, 2.5);
  EXPECT_EQ(b->truth, nullptr);

  FusedEstimate f;
  f.valid = true;
  f.position = {0.5, 1.5, 0.2};
  f.weights = {0.2, 0.0, 0.8};
  f.cameras_used = 2;
  f.status = TrackStatus::kCoasting;
  f.coast_s = 0.4;
  f.P(0, 2) = f.P(2, 0) = 0.25;
  auto fb = round_trip(f);
  EXPECT_EQ(fb->status, TrackStatus::kCoasting);
  EXPECT_EQ(fb->coast_s, 0.4);
  EXPECT_EQ(fb->P, f.P);
  EXPECT_EQ(fb->fields()["status"], "coasting");
  EXPECT_EQ(fb->fields()["p_xz"], 0.25);
  EXPECT_EQ(fb->weights, f.weights);
  EXPECT_EQ(fb->cameras_used, 2);
  EXPECT_EQ(fb->position, f.position);
}

TEST(Messages, DerivedMessageCarriesStampAndTruth) {
  auto truth = std::make_shared<GroundTruth>();
  truth->valid = true;
  auto frame = std::make_shared<RgbdFrame>();
  frame->stamp = 12.5;
  frame->truth = truth;
  const auto depth = derived_message<DepthFrame>(std::shared_ptr<const RgbdFrame>(frame));
  EXPECT_EQ(depth->stamp, 12.5);
  EXPECT_EQ(depth->truth, truth);
  EXPECT_FALSE(depth->valid);
  const auto none = derived_message<PoseMeasurement>(std::shared_ptr<const DepthFrame>());
  ASSERT_NE(none, nullptr);
  EXPECT_EQ(none->stamp, 0.0);
  EXPECT_EQ(none->truth, nullptr);
}

TEST(Messages, TruncatedDataIsAnError) {
  PoseMeasurement p;
  p.valid = true;
  p.markers.resize(3);
  BinaryWriter w;
  write_message(p, w);
  std::vector<std::uint8_t> cut(w.bytes().begin(), w.bytes().end() - 5);
  BinaryReader r(cut);
  EXPECT_THROW(read_message(r), std::runtime_error);
}

}  // namespace
}  // namespace rgbdflow

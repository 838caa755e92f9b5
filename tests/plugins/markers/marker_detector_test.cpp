// The whole detector on synthetic frames: a plane at known depth, yellow discs drawn at the
// projections of the robot's markers and of distractors.
#include <rgbdflow/markers/marker_detector.hpp>

#include <rgbdflow/camera_model.hpp>

#include <opencv2/imgproc.hpp>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

namespace rgbdflow::markers {
namespace {

const Intrinsics kK{640, 480, 525.0, 525.0, 319.5, 239.5};
constexpr double kZ = 2.5;

cv::Mat plane_xyz() {
  cv::Mat xyz(480, 640, CV_32FC3);
  for (int v = 0; v < 480; ++v)
    for (int u = 0; u < 640; ++u) {
      const Eigen::Vector3d p = kK.back_project(u, v, kZ);
      xyz.at<cv::Vec3f>(v, u) = cv::Vec3f(p.x(), p.y(), p.z());
    }
  return xyz;
}

Eigen::Vector2d pixel_of(const Eigen::Vector3d& p) { return kK.project(p); }

void disc(cv::Mat& img, const Eigen::Vector2d& px, double r, const cv::Scalar& colour) {
  cv::circle(img, {static_cast<int>(px.x() * 16), static_cast<int>(px.y() * 16)}, static_cast<int>(r * 16), colour,
             cv::FILLED, cv::LINE_8, 4);
}

struct Scene {
  cv::Mat colour, xyz;
  Eigen::Vector3d front, back_a, back_b;
};

Scene robot_scene(double light) {
  Scene s;
  s.xyz = plane_xyz();
  s.colour = cv::Mat(480, 640, CV_8UC3, cv::Scalar(90, 110, 120) * light);
  const double a = -25 * M_PI / 180;
  const Eigen::Vector3d c(-0.2, 0.1, kZ);
  auto put = [&](double x, double y) {
    return Eigen::Vector3d(c.x() + std::cos(a) * x - std::sin(a) * y, c.y() + std::sin(a) * x + std::cos(a) * y, kZ);
  };
  s.front = put(0.15, 0);
  s.back_a = put(-0.12, 0.12);
  s.back_b = put(-0.12, -0.12);
  const cv::Scalar yellow = cv::Scalar(0, 255, 255) * light;
  for (const auto& p : {s.front, s.back_a, s.back_b}) disc(s.colour, pixel_of(p), 6.0, yellow);
  // Distractors: a larger yellow blob 0.6 m to the right, a small one far up, a red disc.
  disc(s.colour, pixel_of(c + Eigen::Vector3d(0.6, 0.0, 0)), 9.0, yellow);
  disc(s.colour, pixel_of(c + Eigen::Vector3d(0.2, -0.5, 0)), 5.0, yellow);
  disc(s.colour, pixel_of(c + Eigen::Vector3d(0.0, 0.35, 0)), 6.0, cv::Scalar(0, 0, 255) * light);
  return s;
}

void expect_robot(const MarkerDetection& d, const Scene& s, std::size_t min_blobs = 5) {
  ASSERT_TRUE(d.pose.valid);
  ASSERT_EQ(d.markers.size(), 3u);
  EXPECT_GE(d.blobs.size(), min_blobs);  // the distractors were candidates
  EXPECT_NEAR((d.markers[0].pixel - pixel_of(s.front)).norm(), 0.0, 0.15);
  EXPECT_NEAR((d.markers[0].point - s.front).norm(), 0.0, 0.002);
  const Eigen::Vector3d centre = (s.front + s.back_a + s.back_b) / 3.0;
  EXPECT_NEAR((d.pose.position - centre).norm(), 0.0, 0.002);
  const Eigen::Vector3d heading = (s.front - centre).normalized();
  EXPECT_GT(d.pose.heading.dot(heading), std::cos(1.0 * M_PI / 180));
}

TEST(MarkerDetector, FindsTheRobotAmongDistractors) {
  const Scene s = robot_scene(1.0);
  MarkerDetector det;
  expect_robot(det.detect(s.colour, s.xyz), s);
}

TEST(MarkerDetector, DefaultYellowWorksAtThirtyPercentLight) {
  const Scene s = robot_scene(0.3);
  MarkerDetector det;
  expect_robot(det.detect(s.colour, s.xyz), s);
}

TEST(MarkerDetector, SearchWindowAroundThePrediction) {
  const Scene s = robot_scene(1.0);
  MarkerDetector det;
  const Eigen::Vector2d predicted = pixel_of((s.front + s.back_a + s.back_b) / 3.0);
  const cv::Rect w = MarkerDetector::window_around(predicted, 60, 60, s.colour.size());
  EXPECT_EQ(w.width, 121);
  const MarkerDetection& d = det.detect(s.colour, s.xyz, w);
  EXPECT_EQ(d.blobs.size(), 3u);  // distractors are outside the window
  expect_robot(d, s, 3);
  // A window off the robot: no measurement.
  EXPECT_FALSE(det.detect(s.colour, s.xyz, cv::Rect(500, 0, 140, 100)).pose.valid);
}

TEST(MarkerDetector, NoMarkersMeansNoMeasurement) {
  cv::Mat colour(480, 640, CV_8UC3);
  cv::randu(colour, 0, 256);
  cv::GaussianBlur(colour, colour, {0, 0}, 3);  // textured, unsaturated
  MarkerDetector det;
  const MarkerDetection& d = det.detect(colour, plane_xyz());
  EXPECT_FALSE(d.pose.valid);
  EXPECT_TRUE(d.markers.empty());
  // Two of the three markers: still no measurement.
  Scene s = robot_scene(1.0);
  disc(s.colour, pixel_of(s.back_b), 8.0, cv::Scalar(90, 110, 120));
  const MarkerDetection& d2 = det.detect(s.colour, s.xyz);
  EXPECT_FALSE(d2.pose.valid);
  EXPECT_TRUE(d2.markers.empty());
}

TEST(MarkerDetector, SingleBlobModeTakesTheLargestBlob) {
  const Scene s = robot_scene(1.0);
  MarkerDetectorOptions o;
  o.single_blob = true;
  MarkerDetector det(o);
  const MarkerDetection& d = det.detect(s.colour, s.xyz);
  ASSERT_TRUE(d.pose.valid);
  EXPECT_EQ(d.pose.markers, 1);
  // The largest yellow disc is the distractor 0.6 m right of the robot centre.
  const Eigen::Vector3d expected = Eigen::Vector3d(-0.2, 0.1, kZ) + Eigen::Vector3d(0.6, 0, 0);
  EXPECT_NEAR((d.pose.position - expected).norm(), 0.0, 0.002);
}

TEST(MarkerDetector, AMarkerWithoutDepthOnOneSideKeepsItsPointOnTheCentroidRay) {
  // The left half of a marker has colour but no depth (a Kinect hole): its pixels still make the
  // blob, the point is the disc centre's (the rays fitted over the right half and evaluated at the
  // whole blob's centroid), and half of its pixels count as holes.
  Scene s = robot_scene(1.0);
  const Eigen::Vector2d c = pixel_of(s.front);
  for (int v = 0; v < s.xyz.rows; ++v)
    for (int u = 0; u < s.xyz.cols; ++u)
      if (std::abs(v - c.y()) < 10 && u < c.x() && u > c.x() - 10) s.xyz.at<cv::Vec3f>(v, u) = cv::Vec3f(0, 0, 0);
  MarkerDetector det;
  const MarkerDetection& d = det.detect(s.colour, s.xyz);
  ASSERT_TRUE(d.pose.valid);
  EXPECT_NEAR((d.markers[0].point - s.front).norm(), 0.0, 0.002);
  EXPECT_NEAR(d.markers[0].hole_fraction(), 0.5, 0.1);
}

TEST(MarkerDetector, FragmentsOfOneMarkerMerge) {
  // A line of background colour 2 px wide splits the front marker in two: merged (gap 3 px) it is
  // one blob of nearly the disc's area, at the disc's centre; with merge_gap 0, two.
  Scene s = robot_scene(1.0);
  const Eigen::Vector2d c = pixel_of(s.front);
  const int u = static_cast<int>(std::lround(c.x()));
  const int v = static_cast<int>(std::lround(c.y()));
  cv::rectangle(s.colour, cv::Point(u, v - 10), cv::Point(u + 1, v + 10), cv::Scalar(90, 110, 120), cv::FILLED);
  MarkerDetectorOptions o;
  o.filter.close_size = 0;  // (a closing would bridge the line too)
  MarkerDetector merged(o);
  const MarkerDetection& d = merged.detect(s.colour, s.xyz);
  ASSERT_TRUE(d.pose.valid);
  EXPECT_NEAR((d.markers[0].pixel - c).norm(), 0.0, 0.6);
  EXPECT_GT(d.markers[0].area, 0.7 * M_PI * 36);
  o.filter.merge_gap = 0;
  MarkerDetector apart(o);
  const MarkerDetection& d2 = apart.detect(s.colour, s.xyz);
  const auto near_front = std::count_if(d2.blobs.begin(), d2.blobs.end(),
                                        [&](const Blob& b) { return (b.centroid - c).norm() < 8; });
  EXPECT_EQ(near_front, 2);
}

TEST(MarkerDetector, BlobsOfAnotherSizeThanTheMarkersAreNoMarkers) {
  // A yellow disc of 30 px radius at 2.5 m is 14 cm across on the plane: 12 disc areas of a 4 cm
  // marker, beyond size_ratio_max; it stays a blob but has no marker point. With marker_radius 0
  // (size unknown) it is a candidate again.
  Scene s = robot_scene(1.0);
  disc(s.colour, pixel_of(Eigen::Vector3d(0.4, -0.3, kZ)), 30.0, cv::Scalar(0, 255, 255));
  MarkerDetector det;
  const MarkerDetection& d = det.detect(s.colour, s.xyz);
  expect_robot(d, s, 6);
  const double metric_r = 30.0 * kZ / 525.0;
  const auto big = std::find_if(d.blobs.begin(), d.blobs.end(), [](const Blob& b) { return b.area > 2000; });
  ASSERT_NE(big, d.blobs.end());
  const Marker& m = d.candidates[static_cast<std::size_t>(big - d.blobs.begin())];
  EXPECT_FALSE(m.valid);
  EXPECT_NEAR(m.metric_area, M_PI * metric_r * metric_r, 0.05 * M_PI * metric_r * metric_r);
  // Ranked: the three markers (ratio about 0.4) come before the distractors that fail the size.
  for (std::size_t i = 1; i < d.costs.size(); ++i) EXPECT_LE(d.costs[i - 1], d.costs[i]);
  MarkerDetectorOptions o;
  o.marker_radius = 0;
  MarkerDetector unsized(o);
  const MarkerDetection& d2 = unsized.detect(s.colour, s.xyz);
  const auto big2 = std::find_if(d2.blobs.begin(), d2.blobs.end(), [](const Blob& b) { return b.area > 2000; });
  ASSERT_NE(big2, d2.blobs.end());
  EXPECT_TRUE(d2.candidates[static_cast<std::size_t>(big2 - d2.blobs.begin())].valid);
}

}  // namespace
}  // namespace rgbdflow::markers

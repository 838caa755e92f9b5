// HSV thresholds on hand-made pixels (hues derived by hand from the HSV formulas, OpenCV 8-bit
// H = degrees / 2) and blob moments on drawn discs.
#include <rgbdflow/markers/blob_detection.hpp>

#include <opencv2/imgproc.hpp>

#include <gtest/gtest.h>

namespace rgbdflow::markers {
namespace {

// One row of BGR pixels and the mask of a range over them.
std::vector<bool> classify(const std::vector<cv::Vec3b>& px, const HsvRange& r) {
  cv::Mat bgr(1, static_cast<int>(px.size()), CV_8UC3);
  for (std::size_t i = 0; i < px.size(); ++i) bgr.at<cv::Vec3b>(0, static_cast<int>(i)) = px[i];
  cv::Mat hsv, mask;
  threshold_hsv(bgr, r, hsv, mask);
  std::vector<bool> out;
  for (std::size_t i = 0; i < px.size(); ++i) out.push_back(mask.at<uchar>(0, static_cast<int>(i)) == 255);
  return out;
}

TEST(ThresholdHsv, HandMadePixels) {
  const std::vector<cv::Vec3b> px{
      {0, 255, 255},    // yellow: H = 60 deg -> 30, S 255, V 255
      {0, 77, 77},      // yellow at 30 % light: H 30, S 255, V 77
      {0, 0, 255},      // red: H 0
      {30, 0, 255},     // red-magenta: H = 360 - 60 * 30 / 255 = 352.9 deg -> 176
      {0, 128, 255},    // orange: H = 60 * 128 / 255 = 30.1 deg -> 15
      {0, 255, 0},      // green: H 60
      {255, 0, 255},    // magenta: H 150
      {128, 128, 128},  // grey: S 0
      {0, 20, 20},      // very dark yellow: V 20
      {0, 40, 255},     // red-orange: H = 60 * 40 / 255 = 9.4 deg -> 5
  };
  EXPECT_EQ(classify(px, yellow_range()),
            (std::vector<bool>{true, true, false, false, false, false, false, false, false, false}));
  // Red wraps around 0: 170..8.
  EXPECT_EQ(classify(px, red_range()),
            (std::vector<bool>{false, false, true, true, false, false, false, false, false, true}));
  // A wrap-around range that excludes the pure red hue 0... and includes 176: 175..179 only? Use
  // 172..178 (no wrap) vs 178..3 (wrap): H 176 in the first, H 0 in the second.
  HsvRange a{172, 178, 100, 255, 50, 255}, b{178, 3, 100, 255, 50, 255};
  EXPECT_EQ(classify(px, a)[3], true);
  EXPECT_EQ(classify(px, a)[2], false);
  EXPECT_EQ(classify(px, b)[2], true);
  EXPECT_EQ(classify(px, b)[3], false);
  EXPECT_THROW(classify(px, HsvRange{0, 200, 0, 255, 0, 255}), std::invalid_argument);
}

TEST(BlobDetector, CentroidOfADrawnDiscIsItsCentre) {
  cv::Mat img(240, 320, CV_8UC3, cv::Scalar(200, 200, 200));
  cv::circle(img, {100, 80}, 12, cv::Scalar(0, 255, 255), cv::FILLED);
  // Sub-pixel centre (200.3, 150.6) with 4 fractional bits.
  cv::circle(img, {static_cast<int>(200.3 * 16), static_cast<int>(150.6 * 16)}, 15 * 16, cv::Scalar(0, 255, 255),
             cv::FILLED, cv::LINE_8, 4);
  BlobDetector det;
  const auto& blobs = det.detect(img);
  ASSERT_EQ(blobs.size(), 2u);
  // Sorted by area: the larger disc first. Area near pi r^2.
  EXPECT_NEAR(blobs[0].centroid.x(), 200.3125, 0.1);  // 200.3 * 16 = 3204.8 -> 3204 / 16
  EXPECT_NEAR(blobs[0].centroid.y(), 150.5625, 0.1);  // 150.6 * 16 = 2409.6 -> 2409 / 16
  // cv::circle fills the pixels within about r + 0.5 of the centre.
  EXPECT_NEAR(blobs[0].area, M_PI * 15.5 * 15.5, 0.03 * M_PI * 15.5 * 15.5);
  EXPECT_NEAR(blobs[1].centroid.x(), 100.0, 0.1);
  EXPECT_NEAR(blobs[1].centroid.y(), 80.0, 0.1);
  // The 3x3 opening shaves the one-pixel tips of the raster disc: box 88..112 becomes 89..111.
  EXPECT_EQ(blobs[1].box, cv::Rect(89, 69, 23, 23));
  BlobFilter no_opening;
  no_opening.kernel_size = 0;
  BlobDetector plain(yellow_range(), no_opening);
  EXPECT_EQ(plain.detect(img)[1].box, cv::Rect(88, 68, 25, 25));
}

TEST(BlobDetector, RejectsByAreaAndShapeAndOpensSpecks) {
  cv::Mat img(240, 320, CV_8UC3, cv::Scalar(0, 0, 0));
  const cv::Scalar yellow(0, 255, 255);
  cv::circle(img, {60, 60}, 8, yellow, cv::FILLED);                // accepted
  cv::rectangle(img, {100, 100}, {199, 105}, yellow, cv::FILLED);  // aspect 100 / 6: rejected
  cv::circle(img, {250, 50}, 2, yellow, cv::FILLED);               // 13 px: below min_area
  cv::line(img, {20, 200}, {120, 230}, yellow, 1);                 // 1 px line: removed by opening
  img.at<cv::Vec3b>(10, 300) = cv::Vec3b(0, 255, 255);             // speck: removed by opening
  cv::circle(img, {250, 180}, 45, yellow, cv::FILLED);             // area 6360 > max_area below
  BlobFilter f;
  f.max_area = 5000;
  f.min_area = 30;
  BlobDetector det(yellow_range(), f);
  const auto& blobs = det.detect(img);
  ASSERT_EQ(blobs.size(), 1u);
  EXPECT_NEAR(blobs[0].centroid.x(), 60, 0.1);
  // Without the opening and without limits the speck and the line come back.
  BlobFilter none{0, 0, 1e9, 0.0, 1e9};
  BlobDetector raw(yellow_range(), none);
  EXPECT_EQ(raw.detect(img).size(), 6u);
}

TEST(BlobDetector, SearchWindowFindsOnlyInsideAndReportsFullImageCoordinates) {
  cv::Mat img(240, 320, CV_8UC3, cv::Scalar(0, 0, 0));
  cv::circle(img, {60, 60}, 8, cv::Scalar(0, 255, 255), cv::FILLED);
  cv::circle(img, {250, 180}, 8, cv::Scalar(0, 255, 255), cv::FILLED);
  BlobDetector det;
  const auto& blobs = det.detect(img, cv::Rect(200, 130, 100, 100));
  ASSERT_EQ(blobs.size(), 1u);
  EXPECT_NEAR(blobs[0].centroid.x(), 250, 0.1);
  EXPECT_NEAR(blobs[0].centroid.y(), 180, 0.1);
  EXPECT_EQ(blobs[0].box, cv::Rect(243, 173, 15, 15));  // 242..258 less the opened tips
  EXPECT_EQ(det.detect(img).size(), 2u);                // full frame again
}

// Discs cut by each of the image's four edges are rejected (their centroid is pulled inward: a
// cut disc's visible part has its centroid on the image's side of the centre); a disc whose box
// ends 3 px before the edge, and one cut only by the search window, are kept.
TEST(BlobDetector, RejectsBlobsCutByTheImageEdge) {
  cv::Mat img(240, 320, CV_8UC3, cv::Scalar(0, 0, 0));
  const cv::Scalar yellow(0, 255, 255);
  cv::circle(img, {4, 120}, 10, yellow, cv::FILLED);    // cut by the left edge
  cv::circle(img, {315, 60}, 10, yellow, cv::FILLED);   // right
  cv::circle(img, {160, 3}, 10, yellow, cv::FILLED);    // top
  cv::circle(img, {80, 236}, 10, yellow, cv::FILLED);   // bottom
  cv::circle(img, {240, 226}, 10, yellow, cv::FILLED);  // box rows 217..235 after the opening: 4 px free
  cv::circle(img, {160, 120}, 10, yellow, cv::FILLED);  // inside
  BlobDetector det;
  const auto& blobs = det.detect(img);
  ASSERT_EQ(blobs.size(), 2u);
  for (const Blob& b : blobs) {
    EXPECT_GE(b.box.x, 2);
    EXPECT_LE(b.box.y + b.box.height, 240 - 2);
  }
  // A window whose edge cuts the inner disc: it is cut by the window, not by the image.
  EXPECT_EQ(det.detect(img, cv::Rect(100, 100, 65, 60)).size(), 1u);
  // border_margin 0 keeps the cut ones, and the left one's centroid is inside of its centre.
  BlobFilter keep;
  keep.border_margin = 0;
  BlobDetector all(yellow_range(), keep);
  const auto& every = all.detect(img);
  ASSERT_EQ(every.size(), 6u);
  bool left_seen = false;
  for (const Blob& b : every) {
    if (b.box.x != 0 || b.centroid.y() < 110 || b.centroid.y() > 130) continue;
    left_seen = true;
    EXPECT_GT(b.centroid.x(), 4.0 + 1.0);
  }
  EXPECT_TRUE(left_seen);
  BlobFilter bad;
  bad.border_margin = -1;
  EXPECT_THROW(BlobDetector(yellow_range(), bad), std::invalid_argument);
}

}  // namespace
}  // namespace rgbdflow::markers

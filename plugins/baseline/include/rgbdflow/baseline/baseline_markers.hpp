// BaselineMarkers: markers.detect written "the obvious way" (the work of baseline.markers, and
// what bench/baseline times step by step): every frame searched in full, one OpenCV call per
// step, then markers.detect's own blob acceptance, 3D points, triangle and pose (the markers
// library). Plain library: no framework types.
//   threshold   cv::cvtColor BGR2HSV, cv::inRange (no hue wrap-around: h_min <= h_max)
//   open, close cv::erode + cv::dilate, cv::dilate + cv::erode (rectangular kernels)
//   components  cv::connectedComponentsWithStats, 8-connected, OpenCV's default algorithm
//   blobs       markers::accepted_blobs (area, fill, aspect, convex-hull centroid)
//   pose        markers::detect_from_blobs (3D points, triangle selection, pose)
#pragma once

#include <rgbdflow/markers/marker_detector.hpp>

#include <opencv2/core.hpp>

#include <vector>

namespace rgbdflow::baseline {

class BaselineMarkers {
 public:
  // Throws std::invalid_argument when a range has min > max (cv::inRange has no wrap-around).
  explicit BaselineMarkers(const markers::MarkerDetectorOptions& options);

  // The whole search on one frame: bgr and xyz on the same grid.
  const markers::MarkerDetection& detect(const cv::Mat& bgr, const cv::Mat& xyz);

  // The steps of detect(), in its order.
  void threshold(const cv::Mat& bgr);
  void open();
  void close();
  int components();
  void blobs(int n, const cv::Mat& xyz);
  const markers::MarkerDetection& pose(const cv::Mat& xyz);

  const cv::Mat& mask() const { return mask_; }

 private:
  markers::MarkerDetectorOptions options_;
  cv::Scalar lo_, hi_;
  cv::Mat open_, close_;
  cv::Mat hsv_, mask_, tmp_, labels_, stats_, centroids_;
  markers::MarkerDetection detection_;
  std::vector<float> scratch_;
  std::vector<cv::Point> points_, hullpts_;
};

}  // namespace rgbdflow::baseline

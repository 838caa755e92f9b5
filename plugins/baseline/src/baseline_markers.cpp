// BaselineMarkers (baseline_markers.hpp): markers.detect, full frame, one OpenCV call per step.
#include <rgbdflow/baseline/baseline_markers.hpp>

#include <opencv2/imgproc.hpp>

#include <stdexcept>

namespace rgbdflow::baseline {

BaselineMarkers::BaselineMarkers(const markers::MarkerDetectorOptions& o) : options_(o) {
  if (o.range.h_min > o.range.h_max || o.range.s_min > o.range.s_max || o.range.v_min > o.range.v_max)
    throw std::invalid_argument("baseline.markers: h_min <= h_max, s_min <= s_max, v_min <= v_max (no wrap-around)");
  lo_ = cv::Scalar(o.range.h_min, o.range.s_min, o.range.v_min);
  hi_ = cv::Scalar(o.range.h_max, o.range.s_max, o.range.v_max);
  const int k = o.filter.kernel_size, c = o.filter.close_size;
  if (k > 1) open_ = cv::getStructuringElement(cv::MORPH_RECT, {k, k});
  if (c > 1) close_ = cv::getStructuringElement(cv::MORPH_RECT, {c, c});
}

const markers::MarkerDetection& BaselineMarkers::detect(const cv::Mat& bgr, const cv::Mat& xyz) {
  threshold(bgr);
  open();
  close();
  blobs(components(), xyz);
  return pose(xyz);
}

void BaselineMarkers::threshold(const cv::Mat& bgr) {
  cv::cvtColor(bgr, hsv_, cv::COLOR_BGR2HSV);
  cv::inRange(hsv_, lo_, hi_, mask_);
}

void BaselineMarkers::open() {
  if (open_.empty()) return;
  cv::erode(mask_, tmp_, open_);
  cv::dilate(tmp_, mask_, open_);
}

void BaselineMarkers::close() {
  if (close_.empty()) return;
  cv::dilate(mask_, tmp_, close_);
  cv::erode(tmp_, mask_, close_);
}

int BaselineMarkers::components() {
  return cv::connectedComponentsWithStats(mask_, labels_, stats_, centroids_, 8, CV_32S);
}

void BaselineMarkers::blobs(int n, const cv::Mat& xyz) {
  detection_.blobs.clear();
  markers::accepted_blobs(markers::detector_filter(options_), n, labels_, stats_, centroids_, {0, 0}, labels_.size(), points_, hullpts_,
                          detection_.blobs, xyz);
}

const markers::MarkerDetection& BaselineMarkers::pose(const cv::Mat& xyz) {
  return markers::detect_from_blobs(options_, labels_, xyz, scratch_, detection_);
}

}  // namespace rgbdflow::baseline

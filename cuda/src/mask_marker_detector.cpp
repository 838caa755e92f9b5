#include <rgbdflow/cuda/mask_marker_detector.hpp>

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <stdexcept>
#include <string>

namespace rgbdflow::cuda {

using markers::MarkerDetection;

MaskMarkerDetector::MaskMarkerDetector(const markers::MarkerDetectorOptions& options) : options_(options) {
  // The CPU detector's constructor checks every option with its own messages.
  const markers::MarkerDetector check(options);
  result_.blobs.reserve(64);
  result_.candidates.reserve(64);
  result_.markers.reserve(3);
  scratch_.reserve(4096);
}

const MarkerDetection& MaskMarkerDetector::detect(const cv::Mat& mask, const cv::Mat& xyz, cv::Rect window) {
  if (mask.type() != CV_8UC1 || xyz.type() != CV_32FC3 || mask.size() != xyz.size())
    throw std::invalid_argument("mask marker detector: need mask CV_8UC1 and xyz CV_32FC3 of the same size");
  if (labels_.size() != mask.size()) labels_.create(mask.size(), CV_32SC1);
  MarkerDetection& r = result_;
  r.blobs.clear();
  const cv::Rect full(0, 0, mask.cols, mask.rows);
  window_ = window.area() > 0 ? (window & full) : full;
  if (window_.area() == 0) return markers::detect_from_blobs(options_, labels_, xyz, scratch_, r);

  cv::Mat labels = labels_(window_);
  const int n = cv::connectedComponentsWithStats(mask(window_), labels, stats_, centroids_, 8, CV_32S, cv::CCL_BBDT);
  markers::accepted_blobs(markers::detector_filter(options_), n, labels, stats_, centroids_, window_.tl(), mask.size(), points_, hull_,
                          r.blobs, xyz);
  return markers::detect_from_blobs(options_, labels_, xyz, scratch_, r);
}

}  // namespace rgbdflow::cuda

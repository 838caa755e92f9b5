#include <rgbdflow/cuda/mask_marker_detector.hpp>

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <stdexcept>
#include <string>

namespace rgbdflow::cuda {

using markers::Blob;
using markers::Marker;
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
  r.candidates.clear();
  r.markers.clear();
  r.triangle_cost = 0;
  r.pose = markers::RobotPose{};
  const cv::Rect full(0, 0, mask.cols, mask.rows);
  window_ = window.area() > 0 ? (window & full) : full;
  if (window_.area() == 0) return r;

  cv::Mat labels = labels_(window_);
  const markers::BlobFilter& f = options_.filter;
  const int n = cv::connectedComponentsWithStats(mask(window_), labels, stats_, centroids_, 8, CV_32S, cv::CCL_BBDT);
  for (int l = 1; l < n; ++l) {
    const int* s = stats_.ptr<int>(l);
    const double area = s[cv::CC_STAT_AREA];
    const int w = s[cv::CC_STAT_WIDTH], h = s[cv::CC_STAT_HEIGHT];
    const double fill = area / (static_cast<double>(w) * h);
    const double aspect = static_cast<double>(std::max(w, h)) / std::min(w, h);
    if (area < f.min_area || area > f.max_area || fill < f.min_fill || aspect > f.max_aspect) continue;
    Blob b;
    b.centroid = {centroids_.at<double>(l, 0) + window_.x, centroids_.at<double>(l, 1) + window_.y};
    b.area = area;
    b.box = cv::Rect(s[cv::CC_STAT_LEFT] + window_.x, s[cv::CC_STAT_TOP] + window_.y, w, h);
    b.label = l;
    Eigen::Vector2d c;
    if (f.hull_centroid &&
        markers::hull_centroid(labels, l, {s[cv::CC_STAT_LEFT], s[cv::CC_STAT_TOP], s[cv::CC_STAT_WIDTH], s[cv::CC_STAT_HEIGHT]},
                               points_, hull_, c))
      b.centroid = c + Eigen::Vector2d(window_.x, window_.y);
    r.blobs.push_back(b);
  }
  std::sort(r.blobs.begin(), r.blobs.end(), [](const Blob& a, const Blob& b) { return a.area > b.area; });
  for (const Blob& b : r.blobs) r.candidates.push_back(markers::marker_from_blob(b, labels_, xyz, scratch_));

  if (options_.single_blob) {
    const auto it = std::find_if(r.candidates.begin(), r.candidates.end(), [](const Marker& m) { return m.valid; });
    if (it == r.candidates.end()) return r;
    r.markers.push_back(*it);
    r.pose.valid = true;
    r.pose.markers = 1;
    r.pose.position = it->point;
    return r;
  }
  const markers::TripleMatch match =
      markers::select_triangle(r.candidates, options_.triangle, options_.tolerance, options_.max_candidates);
  if (!match.found) return r;
  for (int i : match.index) r.markers.push_back(r.candidates[i]);
  r.triangle_cost = match.cost;
  r.pose = markers::pose_from_markers(r.markers[0].point, r.markers[1].point, r.markers[2].point);
  if (!r.pose.valid) r.markers.clear();
  return r;
}

}  // namespace rgbdflow::cuda

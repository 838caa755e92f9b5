#include <rgbdflow/markers/marker_detector.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace rgbdflow::markers {

BlobFilter detector_filter(const MarkerDetectorOptions& o) {
  BlobFilter f = o.filter;
  if (o.single_blob) {
    f.keep_cut = true;
    f.hull_centroid = false;  // the hull is a convex marker's outline, not an object's of any shape
  }
  return f;
}

MarkerDetector::MarkerDetector(const MarkerDetectorOptions& options)
    : options_(options), blobs_(options.range, detector_filter(options)) {
  if (!(options.tolerance > 0.0) || options.max_candidates < 3 || options.min_depth_pixels < 1 ||
      !(options.marker_radius >= 0.0) || !(options.size_ratio_min >= 0.0) ||
      !(options.size_ratio_max >= options.size_ratio_min) ||
      !(options.max_area_spread == 0 || options.max_area_spread >= 1))
    throw std::invalid_argument("marker detector: tolerance = " + std::to_string(options.tolerance) +
                                ", max_candidates = " + std::to_string(options.max_candidates) +
                                ", min_depth_pixels = " + std::to_string(options.min_depth_pixels) +
                                ", marker_radius = " + std::to_string(options.marker_radius) + ", size_ratio " +
                                std::to_string(options.size_ratio_min) + ".." + std::to_string(options.size_ratio_max) +
                                ". Violated constraint: tolerance > 0, max_candidates >= 3, min_depth_pixels >= 1, "
                                "marker_radius >= 0, 0 <= size_ratio_min <= size_ratio_max, max_area_spread = 0 or >= "
                                "1");
  result_.blobs.reserve(64);
  result_.candidates.reserve(64);
  result_.markers.reserve(3);
  scratch_.reserve(4096);
}

cv::Rect MarkerDetector::window_around(const Eigen::Vector2d& pixel, int half_width, int half_height, cv::Size image) {
  const int u = static_cast<int>(std::floor(pixel.x() + 0.5));
  const int v = static_cast<int>(std::floor(pixel.y() + 0.5));
  const cv::Rect r(u - half_width, v - half_height, 2 * half_width + 1, 2 * half_height + 1);
  return r & cv::Rect(0, 0, image.width, image.height);
}

const MarkerDetection& MarkerDetector::detect(const cv::Mat& colour, const cv::Mat& xyz, cv::Rect window) {
  if (colour.type() != CV_8UC3 || xyz.type() != CV_32FC3 || colour.size() != xyz.size())
    throw std::invalid_argument(
        "marker detector: need colour CV_8UC3 and xyz CV_32FC3 of the same size (the depth grid)");
  result_.blobs = blobs_.detect(colour, window, xyz);
  return detect_from_blobs(options_, blobs_.labels(), xyz, scratch_, result_);
}

void rank_candidates(const MarkerDetectorOptions& options, MarkerDetection& r) {
  const std::size_t n = r.blobs.size();
  r.costs.assign(n, 0.0);
  const bool sized = !options.single_blob && options.marker_radius > 0.0;
  const double disc = M_PI * options.marker_radius * options.marker_radius;
  for (std::size_t i = 0; i < n; ++i) {
    Marker& m = r.candidates[i];
    const Blob& b = r.blobs[i];
    const double fill = b.box.area() > 0 ? b.area / b.box.area() : 0.0;
    const double shape = std::pow((0.785 - std::min(fill, 0.785)) / 0.3, 2);
    double cost = shape;
    if (sized && m.valid && m.metric_area > 0.0) {
      const double ratio = m.metric_area / disc;
      if (ratio < options.size_ratio_min || ratio > options.size_ratio_max) m.valid = false;
      cost += std::pow(std::log(ratio / 0.6), 2);
    } else if (!sized) {
      cost -= std::log(std::max(b.area, 1.0));
    }
    if (b.cut) cost += std::log(4.0);  // cut by the image's edge: as if a quarter of its size
    r.costs[i] = m.valid ? cost : std::numeric_limits<double>::infinity();
  }
  // A stable sort of the three parallel arrays by cost, through an index (no allocation beyond
  // the scratch held by r once grown).
  r.order.resize(n);
  for (std::size_t i = 0; i < n; ++i) r.order[i] = static_cast<int>(i);
  std::stable_sort(r.order.begin(), r.order.end(), [&r](int a, int b) { return r.costs[a] < r.costs[b]; });
  r.sorted_blobs.clear();
  r.sorted_candidates.clear();
  r.sorted_costs.clear();
  for (const int i : r.order) {
    r.sorted_blobs.push_back(r.blobs[i]);
    r.sorted_candidates.push_back(r.candidates[i]);
    r.sorted_costs.push_back(r.costs[i]);
  }
  r.blobs.swap(r.sorted_blobs);
  r.candidates.swap(r.sorted_candidates);
  r.costs.swap(r.sorted_costs);
}

MarkerDetection& detect_from_blobs(const MarkerDetectorOptions& options, const cv::Mat& labels, const cv::Mat& xyz,
                                   std::vector<float>& scratch, MarkerDetection& r) {
  r.candidates.clear();
  r.markers.clear();
  r.partly_hidden = 0;
  r.triangle_cost = 0;
  r.pose = RobotPose{};
  for (const Blob& b : r.blobs)
    r.candidates.push_back(marker_from_blob(b, labels, xyz, scratch, options.min_depth_pixels));
  rank_candidates(options, r);

  if (options.single_blob) {
    // Ranked: the first with a 3D point is the object.
    const auto it = std::find_if(r.candidates.begin(), r.candidates.end(), [](const Marker& m) { return m.valid; });
    if (it == r.candidates.end()) return r;
    r.markers.push_back(*it);
    r.pose.valid = true;
    r.pose.markers = 1;
    r.pose.position = it->point;
    return r;
  }
  const TripleMatch match = select_triangle(r.candidates, options.triangle, options.tolerance, options.max_candidates);
  if (!match.found) return r;
  // The three discs lie in one plane at about one range: their areas on the surface agree unless
  // a marker is partly hidden (an edge of the robot or of an obstacle), whose centroid then
  // moves with nothing else to tell. Such a triangle is no measurement.
  if (options.max_area_spread > 0) {
    double lo = std::numeric_limits<double>::infinity(), hi = 0;
    for (int i : match.index) {
      lo = std::min(lo, r.candidates[i].metric_area);
      hi = std::max(hi, r.candidates[i].metric_area);
    }
    if (lo > 0 && hi > options.max_area_spread * lo) {
      ++r.partly_hidden;
      return r;
    }
  }
  for (int i : match.index) r.markers.push_back(r.candidates[i]);
  r.triangle_cost = match.cost;
  r.pose = pose_from_markers(r.markers[0].point, r.markers[1].point, r.markers[2].point);
  if (!r.pose.valid) r.markers.clear();
  return r;
}

}  // namespace rgbdflow::markers

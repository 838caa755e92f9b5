#include <rgbdflow/markers/blob_detection.hpp>

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <stdexcept>
#include <string>

namespace rgbdflow::markers {

void check_range(const HsvRange& r) {
  const bool ok = r.h_min >= 0 && r.h_min <= 179 && r.h_max >= 0 && r.h_max <= 179 && r.s_min >= 0 &&
                  r.s_min <= r.s_max && r.s_max <= 255 && r.v_min >= 0 && r.v_min <= r.v_max && r.v_max <= 255;
  if (!ok)
    throw std::invalid_argument(
        "HSV range h " + std::to_string(r.h_min) + ".." + std::to_string(r.h_max) + ", s " + std::to_string(r.s_min) +
        ".." + std::to_string(r.s_max) + ", v " + std::to_string(r.v_min) + ".." + std::to_string(r.v_max) +
        ". Violated constraint: 0 <= h <= 179, 0 <= s_min <= s_max <= 255, 0 <= v_min <= v_max <= 255");
}

bool hull_centroid(const cv::Mat& labels, int label, const cv::Rect& box, std::vector<cv::Point>& points,
                   std::vector<cv::Point>& hull, Eigen::Vector2d& centroid) {
  points.clear();
  for (int v = box.y; v < box.y + box.height; ++v) {
    const int* row = labels.ptr<int>(v);
    int lo = -1, hi = -1;
    for (int u = box.x; u < box.x + box.width; ++u)
      if (row[u] == label) {
        if (lo < 0) lo = u;
        hi = u;
      }
    if (lo < 0) continue;
    points.emplace_back(lo, v);
    if (hi != lo) points.emplace_back(hi, v);
  }
  if (points.size() < 3) return false;
  cv::convexHull(points, hull);
  const cv::Moments m = cv::moments(hull);
  if (!(m.m00 > 0.0)) return false;  // collinear pixels: keep the mask's centroid
  centroid = {m.m10 / m.m00, m.m01 / m.m00};
  return true;
}

void threshold_hsv(const cv::Mat& bgr, const HsvRange& r, cv::Mat& hsv, cv::Mat& mask) {
  check_range(r);
  if (bgr.type() != CV_8UC3) throw std::invalid_argument("threshold_hsv: colour must be CV_8UC3");
  cv::cvtColor(bgr, hsv, cv::COLOR_BGR2HSV);
  if (r.h_min <= r.h_max) {
    cv::inRange(hsv, cv::Scalar(r.h_min, r.s_min, r.v_min), cv::Scalar(r.h_max, r.s_max, r.v_max), mask);
    return;
  }
  // Wrap-around: [h_min, 179] or [0, h_max]. Shifting hue by (180 - h_min) mod 180 maps the
  // range onto [0, h_max + 180 - h_min]; one in-place LUT on the hue channel does it.
  const int shift = 180 - r.h_min;
  cv::Mat lut(1, 256, CV_8UC3);
  for (int i = 0; i < 256; ++i) {
    const int h = i < 180 ? (i + shift) % 180 : 255;  // hues > 179 never occur
    lut.at<cv::Vec3b>(0, i) = cv::Vec3b(static_cast<uchar>(h), static_cast<uchar>(i), static_cast<uchar>(i));
  }
  cv::LUT(hsv, lut, hsv);
  cv::inRange(hsv, cv::Scalar(0, r.s_min, r.v_min), cv::Scalar(r.h_max + shift, r.s_max, r.v_max), mask);
}

void accepted_blobs(const BlobFilter& f, int n, const cv::Mat& labels, const cv::Mat& stats, const cv::Mat& centroids,
                    cv::Point offset, cv::Size image, std::vector<cv::Point>& points, std::vector<cv::Point>& hull,
                    std::vector<Blob>& out) {
  const int m = f.border_margin;
  const std::size_t first = out.size();
  for (int l = 1; l < n; ++l) {
    const int* s = stats.ptr<int>(l);
    const double area = s[cv::CC_STAT_AREA];
    const int w = s[cv::CC_STAT_WIDTH], h = s[cv::CC_STAT_HEIGHT];
    const double fill = area / (static_cast<double>(w) * h);
    const double aspect = static_cast<double>(std::max(w, h)) / std::min(w, h);
    if (area < f.min_area || area > f.max_area || fill < f.min_fill || aspect > f.max_aspect) continue;
    const cv::Rect local(s[cv::CC_STAT_LEFT], s[cv::CC_STAT_TOP], w, h);
    const cv::Rect box = local + offset;
    if (m > 0 && (box.x < m || box.y < m || box.x + box.width > image.width - m || box.y + box.height > image.height - m))
      continue;  // cut by the image's edge
    Blob b;
    b.centroid = {centroids.at<double>(l, 0) + offset.x, centroids.at<double>(l, 1) + offset.y};
    b.area = area;
    b.box = box;
    b.label = l;
    Eigen::Vector2d c;
    if (f.hull_centroid && hull_centroid(labels, l, local, points, hull, c))
      b.centroid = c + Eigen::Vector2d(offset.x, offset.y);
    out.push_back(b);
  }
  std::sort(out.begin() + static_cast<std::ptrdiff_t>(first), out.end(),
            [](const Blob& a, const Blob& b) { return a.area > b.area; });
}

BlobDetector::BlobDetector(const HsvRange& range, const BlobFilter& filter) : range_(range), filter_(filter) {
  check_range(range);
  if (filter.kernel_size < 0 || filter.close_size < 0 || !(filter.min_area >= 0) ||
      !(filter.max_area >= filter.min_area) || !(filter.min_fill >= 0 && filter.min_fill <= 1) ||
      !(filter.max_aspect >= 1) || filter.border_margin < 0)
    throw std::invalid_argument(
        "blob filter: kernel_size = " + std::to_string(filter.kernel_size) +
        ", close_size = " + std::to_string(filter.close_size) + ", min_area = " + std::to_string(filter.min_area) +
        ", max_area = " + std::to_string(filter.max_area) + ", min_fill = " + std::to_string(filter.min_fill) +
        ", max_aspect = " + std::to_string(filter.max_aspect) + ", border_margin = " +
        std::to_string(filter.border_margin) +
        ". Violated constraint: kernel_size >= 0, close_size >= 0, 0 <= min_area <= max_area, 0 <= min_fill <= 1, "
        "max_aspect >= 1, border_margin >= 0");
  if (filter.kernel_size > 1)
    kernel_ = cv::getStructuringElement(cv::MORPH_RECT, {filter.kernel_size, filter.kernel_size});
  if (filter.close_size > 1)
    close_kernel_ = cv::getStructuringElement(cv::MORPH_RECT, {filter.close_size, filter.close_size});
  blobs_.reserve(64);
}

const std::vector<Blob>& BlobDetector::detect(const cv::Mat& bgr, cv::Rect window) {
  if (bgr.type() != CV_8UC3) throw std::invalid_argument("blob detector: colour must be CV_8UC3");
  if (hsv_.size() != bgr.size()) {  // first frame or a new size: allocate once
    hsv_.create(bgr.size(), CV_8UC3);
    mask_.create(bgr.size(), CV_8UC1);
    opened_.create(bgr.size(), CV_8UC1);
    closed_.create(bgr.size(), CV_8UC1);
    labels_.create(bgr.size(), CV_32SC1);
  }
  const cv::Rect full(0, 0, bgr.cols, bgr.rows);
  window_ = window.area() > 0 ? (window & full) : full;
  blobs_.clear();
  if (window_.area() == 0) return blobs_;

  // Views into the full-size buffers: OpenCV writes into them without reallocating.
  cv::Mat hsv = hsv_(window_), mask = mask_(window_), opened = opened_(window_), closed = closed_(window_);
  cv::Mat labels = labels_(window_);
  threshold_hsv(bgr(window_), range_, hsv, mask);
  cv::Mat* binary = &mask;
  // BORDER_ISOLATED: the window is all there is. Without it OpenCV's morphology reads the parent
  // buffer's pixels around a window view, which hold another frame's mask or were never written
  // (valgrind: uninitialised values reaching connectedComponentsWithStats).
  constexpr int kBorder = cv::BORDER_CONSTANT | cv::BORDER_ISOLATED;
  if (!kernel_.empty()) {
    cv::morphologyEx(mask, opened, cv::MORPH_OPEN, kernel_, {-1, -1}, 1, kBorder);
    binary = &opened;
  }
  if (!close_kernel_.empty()) {
    cv::morphologyEx(*binary, closed, cv::MORPH_CLOSE, close_kernel_, {-1, -1}, 1, kBorder);
    binary = &closed;
  }
  const int n = cv::connectedComponentsWithStats(*binary, labels, stats_, centroids_, 8, CV_32S, cv::CCL_BBDT);
  accepted_blobs(filter_, n, labels, stats_, centroids_, window_.tl(), bgr.size(), points_, hull_, blobs_);
  return blobs_;
}

}  // namespace rgbdflow::markers

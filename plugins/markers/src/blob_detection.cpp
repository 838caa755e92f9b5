#include <rgbdflow/markers/blob_detection.hpp>

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <array>
#include <cmath>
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

namespace {

// Fragments of one physical blob (a marker split by a highlight, a thin occluder's edge or a
// line of pixels outside the colour range) joined. Two components merge when both have at least
// `min_area` pixels (a fragment the filter would keep on its own: specks of colour noise beside a
// blob stay apart, as they would be dropped), some pixels of the two lie within `gap` pixels of
// each other (their boxes first, widened by `gap`; then the pixels, since the box of a long
// diagonal blob such as floor tape covers much it does not touch), and their depths (the mean z
// of their pixels with depth in `xyz`, when both have some) agree within kFragmentDepth (a marker
// and the floor seen beside it are no fragments). Groups form by union-find; a group's pixels take
// its first member's label in `labels`, and that member's stats and centroid become the group's
// (summed area, united box, area-weighted centroid); the others' area becomes 0 (they are
// skipped). More than kMaxMerge components (a frame full of colour noise) are left as they are.
constexpr int kMaxMerge = 256;
constexpr double kFragmentDepth = 0.05;  // m

// Whether a pixel of label a (inside box_a) lies within `gap` pixels (chessboard distance) of a
// pixel of label b: the boxes of a long diagonal blob (floor tape) overlap much that it does not
// touch. Scans a's pixels; the caller passes the smaller component as a.
bool within_gap(const cv::Mat& labels, int a, const cv::Rect& box_a, int b, int gap) {
  for (int v = box_a.y; v < box_a.y + box_a.height; ++v) {
    const int* row = labels.ptr<int>(v);
    for (int u = box_a.x; u < box_a.x + box_a.width; ++u) {
      if (row[u] != a) continue;
      for (int y = std::max(0, v - gap); y <= std::min(labels.rows - 1, v + gap); ++y) {
        const int* r = labels.ptr<int>(y);
        for (int x = std::max(0, u - gap); x <= std::min(labels.cols - 1, u + gap); ++x)
          if (r[x] == b) return true;
      }
    }
  }
  return false;
}

// Mean z of label l's pixels with depth inside its box (labels' coordinates; xyz at + offset), or
// 0 without any (or without xyz).
double mean_depth(const cv::Mat& labels, const cv::Mat& xyz, cv::Point offset, int l, const cv::Rect& box) {
  if (xyz.empty()) return 0.0;
  double sum = 0.0;
  int n = 0;
  for (int v = box.y; v < box.y + box.height; ++v) {
    const int* lab = labels.ptr<int>(v);
    const cv::Vec3f* p = xyz.ptr<cv::Vec3f>(v + offset.y) + offset.x;
    for (int u = box.x; u < box.x + box.width; ++u)
      if (lab[u] == l && p[u][2] > 0.0f) {
        sum += p[u][2];
        ++n;
      }
  }
  return n > 0 ? sum / n : 0.0;
}

void merge_fragments(int gap, double min_area, int n, cv::Mat& labels, cv::Mat& stats, cv::Mat& centroids,
                     const cv::Mat& xyz, cv::Point offset) {
  if (gap <= 0 || n <= 2 || n > kMaxMerge) return;
  std::array<int, kMaxMerge> parent{};
  for (int l = 0; l < n; ++l) parent[l] = l;
  auto find = [&parent](int l) {
    while (parent[l] != l) l = parent[l] = parent[parent[l]];
    return l;
  };
  auto box = [&stats](int l) {
    const int* s = stats.ptr<int>(l);
    return cv::Rect(s[cv::CC_STAT_LEFT], s[cv::CC_STAT_TOP], s[cv::CC_STAT_WIDTH], s[cv::CC_STAT_HEIGHT]);
  };
  bool merged = false;
  auto large = [&stats, min_area](int l) { return stats.ptr<int>(l)[cv::CC_STAT_AREA] >= min_area; };
  for (int a = 1; a < n; ++a) {
    if (!large(a)) continue;
    cv::Rect ra = box(a);
    ra = cv::Rect(ra.x - gap, ra.y - gap, ra.width + 2 * gap, ra.height + 2 * gap);
    for (int b = a + 1; b < n; ++b) {
      if (!large(b) || (ra & box(b)).area() == 0) continue;
      const int pa = find(a), pb = find(b);
      if (pa == pb) continue;
      const bool a_smaller = stats.ptr<int>(a)[cv::CC_STAT_AREA] <= stats.ptr<int>(b)[cv::CC_STAT_AREA];
      if (!within_gap(labels, a_smaller ? a : b, box(a_smaller ? a : b), a_smaller ? b : a, gap)) continue;
      const double za = mean_depth(labels, xyz, offset, a, box(a)), zb = mean_depth(labels, xyz, offset, b, box(b));
      if (za > 0 && zb > 0 && std::abs(za - zb) > kFragmentDepth) continue;
      parent[std::max(pa, pb)] = std::min(pa, pb);
      merged = true;
    }
  }
  if (!merged) return;
  for (int l = 1; l < n; ++l) {
    const int root = find(l);
    if (root == l) continue;
    const cv::Rect rl = box(l);
    for (int v = rl.y; v < rl.y + rl.height; ++v) {
      int* row = labels.ptr<int>(v);
      for (int u = rl.x; u < rl.x + rl.width; ++u)
        if (row[u] == l) row[u] = root;
    }
    int* sr = stats.ptr<int>(root);
    int* sl = stats.ptr<int>(l);
    const double ar = sr[cv::CC_STAT_AREA], al = sl[cv::CC_STAT_AREA];
    for (int k = 0; k < 2; ++k)
      centroids.at<double>(root, k) = (centroids.at<double>(root, k) * ar + centroids.at<double>(l, k) * al) / (ar + al);
    const cv::Rect u = box(root) | rl;
    sr[cv::CC_STAT_LEFT] = u.x;
    sr[cv::CC_STAT_TOP] = u.y;
    sr[cv::CC_STAT_WIDTH] = u.width;
    sr[cv::CC_STAT_HEIGHT] = u.height;
    sr[cv::CC_STAT_AREA] += sl[cv::CC_STAT_AREA];
    sl[cv::CC_STAT_AREA] = 0;
  }
}

}  // namespace

void accepted_blobs(const BlobFilter& f, int n, cv::Mat& labels, cv::Mat& stats, cv::Mat& centroids, cv::Point offset,
                    cv::Size image, std::vector<cv::Point>& points, std::vector<cv::Point>& hull, std::vector<Blob>& out,
                    const cv::Mat& xyz) {
  merge_fragments(f.merge_gap, f.min_area, n, labels, stats, centroids, xyz, offset);
  const int m = f.border_margin;
  const std::size_t first = out.size();
  for (int l = 1; l < n; ++l) {
    const int* s = stats.ptr<int>(l);
    const double area = s[cv::CC_STAT_AREA];
    if (!(area > 0)) continue;  // merged into another fragment
    const int w = s[cv::CC_STAT_WIDTH], h = s[cv::CC_STAT_HEIGHT];
    const double fill = area / (static_cast<double>(w) * h);
    const double aspect = static_cast<double>(std::max(w, h)) / std::min(w, h);
    if (area < f.min_area || area > f.max_area || fill < f.min_fill || aspect > f.max_aspect) continue;
    const cv::Rect local(s[cv::CC_STAT_LEFT], s[cv::CC_STAT_TOP], w, h);
    const cv::Rect box = local + offset;
    const bool cut =
        m > 0 && (box.x < m || box.y < m || box.x + box.width > image.width - m || box.y + box.height > image.height - m);
    if (cut && !f.keep_cut) continue;  // cut by the image's edge
    Blob b;
    b.cut = cut;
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

const std::vector<Blob>& BlobDetector::detect(const cv::Mat& bgr, cv::Rect window, const cv::Mat& xyz) {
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
  accepted_blobs(filter_, n, labels, stats_, centroids_, window_.tl(), bgr.size(), points_, hull_, blobs_, xyz);
  return blobs_;
}

}  // namespace rgbdflow::markers

// rgbdflow/markers/blob_detection.hpp: colour segmentation and blobs (paper sec. IV.B, eq. 15;
// docs/algorithms.md §7).
//
// BGR -> HSV (OpenCV 8-bit: H = hue/2 in 0..179, S and V in 0..255), threshold, erode then
// dilate (a morphological opening, removing specks smaller than the kernel), optionally a
// closing (filling small holes), 8-connected
// components with their moments: area m00, centroid (m10/m00, m01/m00) (eq. 15, on the binary
// mask), bounding box. Blobs are accepted by area and shape (fill ratio of the box, aspect
// ratio of the box), which rejects thin lines and ragged regions of similar colour, and away from
// the image's edge (a blob cut by it is part of a marker).
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <vector>

namespace rgbdflow::markers {

// Inclusive HSV ranges (OpenCV 8-bit units). h_min > h_max wraps around 0 (red: e.g. 170..10).
struct HsvRange {
  int h_min = 20, h_max = 40;    // yellow is H = 30 (60 degrees)
  int s_min = 100, s_max = 255;  // saturation stays high when light dims; greys are rejected
  int v_min = 40, v_max = 255;   // pure yellow at 30 % room light has V about 75
};

// Throws std::invalid_argument naming the bounds unless 0 <= h <= 179 (h_max < h_min wraps
// around 0), 0 <= s_min <= s_max <= 255 and 0 <= v_min <= v_max <= 255.
void check_range(const HsvRange& range);

// Default range for the simulator's yellow markers, down to about 16 % light.
inline HsvRange yellow_range() { return {}; }
// A red range (hue wraps around 0), as used on the TUM data's red tape dispenser.
inline HsvRange red_range() { return {170, 8, 120, 255, 60, 255}; }

// mask (CV_8UC1, 255 inside) of the pixels of bgr (CV_8UC3) inside the range; hsv is scratch.
// Throws std::invalid_argument for ranges outside OpenCV's 8-bit HSV units.
void threshold_hsv(const cv::Mat& bgr, const HsvRange& range, cv::Mat& hsv, cv::Mat& mask);

struct BlobFilter {
  int kernel_size = 3;   // opening kernel (square, pixels); 0 or 1 = off
  double min_area = 12;  // m00, pixels
  double max_area = 40000;
  double min_fill = 0.35;   // area / (box width * box height); a disc has 0.785
  double max_aspect = 3.0;  // max(w, h) / min(w, h) of the box
  // (Added last so positional initialisers of the fields above keep their meaning.)
  // Closing kernel applied after the opening (square, pixels; 0 or 1 = off). It fills pinholes
  // of colour noise and, where the colour registration has no hole fill, the holes that pixels
  // without depth leave in a blob (they register as black: IR interference drops 3 x 3
  // clusters). 3 by default (markers.detect's default), behind depth.pipeline's hole fill.
  int close_size = 3;
  // Centroid of the blob's convex hull (polygon moments) instead of the mask's moments. Holes
  // bitten into a small marker's rim (pixels without colour, noise) pull the mask centroid by up
  // to 2-3 px; the hull bridges them. A convex marker's hull is its outline, so
  // the centroid of an intact blob barely changes (the hull through pixel centres is half a
  // pixel smaller all round, symmetrically). On by default (markers.detect's default).
  bool hull_centroid = true;
  // Blobs whose bounding box comes within this many pixels of the image's edge are rejected: a
  // marker cut by the edge keeps only part of its disc, so its centroid (and the median depth on
  // its ray) moves inward. Measured on the flying path: a marker leaving the view at u = 603-625
  // of 640 gave a 3D point 5-20 mm off, with nothing in the blob to tell. 0 keeps them. 2 by
  // default (markers.detect's default): the outermost pixel and the one the opening may clear.
  int border_margin = 2;
  // Fragments of one blob (each of at least min_area pixels) whose bounding boxes come within
  // this many pixels of each other merge into one blob before the filter (a marker split by a
  // highlight or a thin occluder's edge); smaller specks are not merged. 0 keeps them apart. 3 by default (markers.detect's default): well below the gap between two
  // markers of the triangle at the rig's farthest range (about 20 px at 4.5 m).
  int merge_gap = 3;
  // Keep the blobs cut by the image's edge (Blob::cut) instead of rejecting them: set by the
  // detector in single-blob mode, where a cut blob is still the object (ranked after whole ones).
  bool keep_cut = false;
};

struct Blob {
  Eigen::Vector2d centroid{0, 0};  // eq. 15, pixels of the full image
  double area = 0;                 // m00, pixels
  cv::Rect box;                    // full-image pixels
  int label = 0;                   // label in BlobDetector::labels() (within the search window)
  bool cut = false;                // within border_margin of the image's edge (kept with keep_cut)
};

// Centroid of a blob's convex hull, in the coordinates of `labels`: the hull of the leftmost and
// rightmost pixel of each row of `label` inside `box`, and its polygon centroid. Robust to holes
// bitten into the blob's rim. False (centroid untouched) when the pixels are fewer than three or
// collinear. `points` and `hull` are the caller's scratch buffers (no allocation once grown).
bool hull_centroid(const cv::Mat& labels, int label, const cv::Rect& box, std::vector<cv::Point>& points,
                   std::vector<cv::Point>& hull, Eigen::Vector2d& centroid);

// The blobs of one labelling that pass the filter, appended to `out` largest first: `n`, `labels`,
// `stats` and `centroids` are cv::connectedComponentsWithStats' outputs over a window whose
// top-left corner in the image is `offset`, in an image of size `image` (for border_margin);
// centroids (the hull's with filter.hull_centroid) and boxes are in image pixels, labels those of
// `labels`. points and hull are scratch. One copy for every detector (BlobDetector, the GPU mask
// detector, the OpenCV baseline).
// Fragments within filter.merge_gap pixels of each other, and at one depth in `xyz` (CV_32FC3 of
// the image's size; empty: no depth check), are merged first (their pixels relabelled in
// `labels`, their stats and centroids united in place).
void accepted_blobs(const BlobFilter& filter, int n, cv::Mat& labels, cv::Mat& stats, cv::Mat& centroids,
                    cv::Point offset, cv::Size image, std::vector<cv::Point>& points, std::vector<cv::Point>& hull,
                    std::vector<Blob>& out, const cv::Mat& xyz = cv::Mat());

// Owns the buffers of the segmentation, allocated for one image size and reused.
class BlobDetector {
 public:
  BlobDetector(const HsvRange& range = {}, const BlobFilter& filter = {});

  // Accepted blobs of bgr inside `window` (clipped to the image; an empty rect = whole image),
  // sorted by decreasing area; xyz (optional, of bgr's size) tells fragments at other depths apart.
  // The returned reference stays valid until the next call.
  const std::vector<Blob>& detect(const cv::Mat& bgr, cv::Rect window = {}, const cv::Mat& xyz = cv::Mat());

  const cv::Mat& mask() const { return mask_; }      // full size; valid inside window()
  const cv::Mat& labels() const { return labels_; }  // CV_32S, full size; valid inside window()
  cv::Rect window() const { return window_; }
  const HsvRange& range() const { return range_; }
  const BlobFilter& filter() const { return filter_; }

 private:
  HsvRange range_;
  BlobFilter filter_;
  cv::Mat kernel_, close_kernel_;
  cv::Mat hsv_, mask_, opened_, closed_, labels_, stats_, centroids_;
  cv::Rect window_;
  std::vector<Blob> blobs_;
  std::vector<cv::Point> points_, hull_;
};

}  // namespace rgbdflow::markers

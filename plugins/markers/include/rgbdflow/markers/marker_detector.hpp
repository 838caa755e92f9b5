// rgbdflow/markers/marker_detector.hpp: markers and robot pose of one camera frame
// (paper sec. IV.B; docs/algorithms.md §7).
//
// Input: the colour registered on the depth grid (CV_8UC3 BGR) and the xyz image of the same
// grid (CV_32FC3, z = 0: no depth), so a marker's pixels give its 3D point directly.
// Steps: BlobDetector (HSV threshold, opening, components, area/shape rejection) -> a 3D point
// per blob (median depth on the centroid ray) -> either
//   - triangle mode: the three blobs matching the robot's triangle (front marker first) and the
//     pose from them; fewer than three matching markers = "no measurement"; or
//   - single-blob mode: the largest accepted blob with a 3D point is the position (one coloured
//     object, e.g. the TUM data's red tape dispenser).
// A search window (a rectangle around a predicted pixel position) restricts the work; the
// caller passes the full frame when the track is lost.
#pragma once

#include <rgbdflow/markers/blob_detection.hpp>
#include <rgbdflow/markers/robot_pose.hpp>

#include <opencv2/core.hpp>

#include <vector>

namespace rgbdflow::markers {

struct MarkerDetectorOptions {
  HsvRange range;  // default: yellow
  BlobFilter filter;
  TriangleModel triangle;
  double tolerance = 0.05;  // m, per distance of the triangle
  int max_candidates = 10;  // best-ranked blobs considered for the triangle
  bool single_blob = false;
  // Fewest blob pixels with valid depth that give a marker its 3D point (robot_pose.hpp).
  int min_depth_pixels = 4;
  // The markers' disc radius, m (triangle mode; 0 = unknown): a blob whose area on the surface
  // (Marker::metric_area) is not within [size_ratio_min, size_ratio_max] times the disc's
  // pi r^2 is no marker (a poster, a bin, a speck), and candidates are ranked by how well their
  // area fits (see rank_candidates).
  double marker_radius = 0.04;
  double size_ratio_min = 0.15;  // a disc seen at 81 degrees from its normal
  double size_ratio_max = 2.5;   // the blur and the colour noise of a small blob's rim
  // Triangle mode: the largest of the three markers' areas on the surface may be at most this
  // many times the smallest (0 = no check); beyond, a marker is partly hidden and its centroid
  // off, so the triangle is no measurement. On the flying path a marker sliding behind the
  // robot's edge kept 50 % of its area and put the pose 5 mm off.
  double max_area_spread = 1.6;
};

struct MarkerDetection {
  std::vector<Blob> blobs;         // accepted blobs, best-ranked first (rank_candidates)
  std::vector<Marker> candidates;  // their 3D points, same order
  std::vector<double> costs;       // their ranking costs, same order
  std::vector<Marker> markers;     // chosen markers: 3 (front first) or 1 (single-blob); else empty
  double triangle_cost = 0;        // m (triangle mode)
  int partly_hidden = 0;           // 1: the triangle was found but refused (max_area_spread)
  RobotPose pose;
  // Scratch of rank_candidates (kept so that ranking allocates nothing once grown).
  std::vector<int> order;
  std::vector<Blob> sorted_blobs;
  std::vector<Marker> sorted_candidates;
  std::vector<double> sorted_costs;
};

// Ranking of the candidates, best first, by a cost that says how unlike a marker a blob is
// (docs/algorithms.md §7): with a known marker size (triangle mode, marker_radius > 0),
//   cost = ln(metric_area / (0.6 pi r^2))^2 + shape
// (0.6: a disc seen 53 degrees from its normal, the middle of the rig's views), blobs whose
// ratio metric_area / (pi r^2) leaves [size_ratio_min, size_ratio_max] losing their point
// (valid = false: no marker); with an unknown size (single-blob mode: one coloured object),
//   cost = -ln(area) + shape,
// the largest blob first; in both, shape = ((0.785 - min(fill, 0.785)) / 0.3)^2 penalises a
// ragged blob against a disc's box fill of pi / 4, and a blob cut by the image's edge (kept in
// single-blob mode only) adds ln 4, as if a quarter of its size. Candidates without a point go last. The
// track's consistency is the search window's (detect_stage_base.hpp): while a track exists, only
// blobs near its predicted markers are candidates. Reorders r.blobs and r.candidates alike
// (stable) and fills r.costs.
void rank_candidates(const MarkerDetectorOptions& options, MarkerDetection& r);

// The blob filter every detector runs with: options.filter, except in single-blob mode, where
// the blobs cut by the image's edge are kept (a cut blob is still the object; rank_candidates
// puts it after whole ones) and the centroid is the mask's (the convex hull is a disc marker's
// outline, not that of an object of any shape: on the real TUM frames the hull's centroid of the
// red dispenser spreads 8.4 mm in the world, the mask's 8.2 mm).
BlobFilter detector_filter(const MarkerDetectorOptions& options);

// The rest of a detection once r.blobs holds the accepted blobs: each blob's 3D marker from xyz
// through `labels` (the labelling the blobs' labels refer to), their ranking (rank_candidates),
// then the single blob or the triangle, and the pose. Clears r's other fields first; scratch is
// reused. One copy for every detector (MarkerDetector, the GPU mask detector, the OpenCV
// baseline).
MarkerDetection& detect_from_blobs(const MarkerDetectorOptions& options, const cv::Mat& labels, const cv::Mat& xyz,
                                   std::vector<float>& scratch, MarkerDetection& r);

class MarkerDetector {
 public:
  explicit MarkerDetector(const MarkerDetectorOptions& options = {});

  // Throws std::invalid_argument when the images' types or sizes disagree.
  const MarkerDetection& detect(const cv::Mat& colour, const cv::Mat& xyz, cv::Rect window = {});

  // Rectangle of half-size (half_width, half_height) around a predicted pixel, clipped to the
  // image; empty when it falls outside (then search the full frame).
  static cv::Rect window_around(const Eigen::Vector2d& pixel, int half_width, int half_height, cv::Size image);

  const BlobDetector& blobs() const { return blobs_; }
  const MarkerDetectorOptions& options() const { return options_; }

 private:
  MarkerDetectorOptions options_;
  BlobDetector blobs_;
  MarkerDetection result_;
  std::vector<float> scratch_;
};

}  // namespace rgbdflow::markers

// rgbdflow/markers/robot_pose.hpp: 3D markers from the xyz image, choice of the three markers by
// the robot's known triangle, and the robot pose (docs/algorithms.md §7).
#pragma once

#include <rgbdflow/markers/blob_detection.hpp>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <algorithm>
#include <array>
#include <vector>

namespace rgbdflow::markers {

// The markers' positions on the robot (robot frame: x forward, y left, metres); index 0 is
// the front marker (the apex). Only the pairwise distances are used.
struct TriangleModel {
  std::array<Eigen::Vector2d, 3> markers{Eigen::Vector2d(0.15, 0.0), Eigen::Vector2d(-0.12, 0.12),
                                         Eigen::Vector2d(-0.12, -0.12)};
  double distance(int i, int j) const { return (markers[i] - markers[j]).norm(); }
};

struct Marker {
  Eigen::Vector2d pixel{0, 0};  // blob centroid (eq. 15)
  double area = 0;              // pixels
  cv::Rect box;
  Eigen::Vector3d point{0, 0, 0};  // camera frame, m
  int depth_pixels = 0;            // blob pixels with valid depth used for the point
  bool valid = false;              // a 3D point exists
  // The blob's area on the surface, m^2, seen square-on: area times the solid angle of a pixel
  // at the blob's depth (from the xyz image's rays); 0 without a point.
  double metric_area = 0;
  // The share of the blob's pixels without depth (0..1): the depth holes its point is made without.
  double hole_fraction() const { return area > 0 ? std::clamp(1.0 - depth_pixels / area, 0.0, 1.0) : 1.0; }
};

// The blob's 3D point. A marker's pixels are its colour pixels, with or without depth: the depth
// is the median z of those that have it (label == blob.label inside blob.box of `labels`, xyz
// z > 0) and lie within 8 cm plus four sigmas of the axial noise (5.7 mm z^2) behind the 20th
// percentile of them (the foreground: a blob's edge pixels may see the background behind the
// object), robust to the holes; at least
// `min_depth_pixels` of them, else no point (valid = false). The point lies on the ray through
// the blob's centroid (Marker::pixel): the rays (x/z, y/z) of the pixels with depth are fitted by
// least squares as an affine function of (u, v), exact for a pinhole grid and within a small
// fraction of a pixel for a lens over a blob's extent, and evaluated at the centroid; so a hole
// in one side of the blob does not pull its point towards the other side, and no intrinsics
// are needed. Pixels with depth along a single row or column (no 2D fit) take their mean ray. A
// plain mean of the blob's xyz lands 5-14 cm behind the surface (docs/algorithms.md §7).
// `scratch` holds the depths (no allocation once its capacity suffices).
Marker marker_from_blob(const Blob& blob, const cv::Mat& labels, const cv::Mat& xyz, std::vector<float>& scratch,
                        int min_depth_pixels = 1);

// Result of matching candidate markers against the triangle.
struct TripleMatch {
  bool found = false;
  std::array<int, 3> index{-1, -1, -1};  // candidate indices; index[0] is the front marker
  double cost = 0;                       // RMS of the three distance errors, m
};

// Among the valid candidates (the first max_candidates of them), the triple and assignment of
// model markers whose three 3D distances best match the model (least RMS distance error), with
// every distance within `tolerance` (m) of the model's.
TripleMatch select_triangle(const std::vector<Marker>& candidates, const TriangleModel& model, double tolerance,
                            int max_candidates = 10);

struct RobotPose {
  bool valid = false;                                         // false: "no measurement"
  int markers = 0;                                            // markers used: 3 (triangle) or 1 (single-blob mode)
  Eigen::Vector3d position{0, 0, 0};                          // camera frame, m
  Eigen::Vector3d heading{0, 0, 0};                           // unit, camera frame (zero in single-blob mode)
  Eigen::Matrix3d orientation = Eigen::Matrix3d::Identity();  // columns: robot x, y, z axes
};

// Pose from the front marker and the two back ones: position = centre of the triangle (mean
// of the three points); x = heading = unit(front - centre); z = unit normal of the marker plane,
// signed to point towards the camera (z . position < 0): the camera sees the markers' top
// side, so this is the robot's up for any camera that can see them, and it is the camera's up
// side (negative camera y) for the wall cameras looking down; y = z x x.
RobotPose pose_from_markers(const Eigen::Vector3d& front, const Eigen::Vector3d& back_a, const Eigen::Vector3d& back_b);

}  // namespace rgbdflow::markers

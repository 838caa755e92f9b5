// rgbdflow/depth/projection.hpp: back-projection of depth to 3D and colour registration
// (paper eqs. 7-11; ALGORITHMS.md 2).
//
// Back-projection (eqs. 7-9): a depth pixel (u, v) at depth z is the camera-frame point
//   p = ((u - cx) z / fx, (v - cy) z / fy, z)   (metres; OpenCV camera frame)
// with the intrinsics of the grid the depth lives on (IR for Kinect raw depth, RGB for TUM).
// Invalid depth (0) gives the point (0, 0, 0); z == 0 marks "no point" in every xyz image.
//
// Colour registration (eqs. 10-11, with the RGB camera's own intrinsics, as meant): for each
// depth pixel p_rgb = R p + T (ir_to_rgb), projected with the RGB intrinsics and sampled NEAREST
// (u' = floor(x + 0.5)). Pixels without valid depth, behind the RGB camera or projecting outside
// the colour image are black (0, 0, 0).
//
// Why colour is brought to the depth grid (and not depth to the colour grid): the markers are
// then found on the depth grid, so each marker pixel's 3D point is simply the xyz of the same
// pixel, with no second lookup, no holes from forward-splatting depth onto the colour grid and
// no mixing of foreground and background depth at the markers' edges. The cost is colour
// resolution where the RGB camera sees more detail, which does not matter for coloured blobs.
#pragma once

#include <rgbdflow/camera_model.hpp>

#include <opencv2/core.hpp>

#include <vector>

namespace rgbdflow::depth {

// Per-column (u - cx) / fx and per-row (v - cy) / fy of a grid: the ray of pixel (u, v) is
// (ax[u], by[v], 1).
struct RayTable {
  std::vector<float> ax, by;
  explicit RayTable(const Intrinsics& k);
  RayTable() = default;
};

// xyz(v, u) = depth(v, u) * (ax[u], by[v], 1); depth CV_32FC1, xyz CV_32FC3.
void back_project(const cv::Mat& depth, const Intrinsics& k, cv::Mat& xyz);

class ColourRegistration {
 public:
  // depth_grid: the depth image's intrinsics; rgb: the colour camera's. `identity` (TUM data,
  // depth already registered) skips the projection: colour at the same pixel where depth is
  // valid, black elsewhere; it then requires depth_grid's size to equal rgb's.
  ColourRegistration(const Intrinsics& depth_grid, const Intrinsics& rgb,
                     const RigidTransform& ir_to_rgb, bool identity = false);

  // depth CV_32FC1 (m), colour CV_8UC3 of the RGB intrinsics' size; out CV_8UC3 on the depth grid.
  void apply(const cv::Mat& depth, const cv::Mat& colour, cv::Mat& out) const;

  // Linear index v' * w_rgb + u' into the colour image for each pixel of one depth row, or -1.
  // `row` is the depth row's index; `depth_row` its values.
  void row_indices(int row, const float* depth_row, int* index_out) const;

  bool identity() const { return identity_; }
  int width() const { return w_; }
  int height() const { return h_; }
  int rgb_width() const { return rgb_w_; }
  int rgb_height() const { return rgb_h_; }

 private:
  RayTable rays_;
  int w_ = 0, h_ = 0;          // depth grid
  int rgb_w_ = 0, rgb_h_ = 0;  // colour image
  float r_[9]{}, t_[3]{};
  float fx_ = 0, fy_ = 0, cx_ = 0, cy_ = 0;  // RGB intrinsics
  bool identity_ = false;
};

}  // namespace rgbdflow::depth

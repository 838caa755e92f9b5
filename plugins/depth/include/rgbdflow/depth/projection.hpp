// rgbdflow/depth/projection.hpp: back-projection of depth to 3D and colour registration
// (paper eqs. 7-11; docs/algorithms.md §2).
//
// Back-projection (eqs. 7-9): a depth pixel (u, v) at depth z is the camera-frame point
//   p = ((u - cx) z / fx, (v - cy) z / fy, z)   (metres; OpenCV camera frame)
// with the intrinsics of the grid the depth lives on (IR for Kinect raw depth, RGB for TUM).
// With lens distortion (Intrinsics::distortion, OpenCV's model) p = z (x, y, 1), (x, y) the
// undistorted normalised coordinates of the pixel (Intrinsics::ray), looked up in a per-pixel
// table built once per camera (RayTable); a pinhole grid keeps the separable per-column and
// per-row table.
// Invalid depth (0) gives the point (0, 0, 0); z == 0 marks "no point" in every xyz image.
//
// Colour registration (eqs. 10-11, with the RGB camera's own intrinsics, as meant): for each
// depth pixel p_rgb = R p + T (ir_to_rgb), projected with the RGB intrinsics (through the RGB
// lens where it has distortion) and sampled NEAREST
// (u' = floor(x + 0.5)). Pixels behind the RGB camera or projecting outside the colour image are
// black (0, 0, 0). A pixel without valid depth is registered with the depth of the nearest valid
// pixel of its row at most hole_fill pixels away, else at a nominal fallback depth (either may be
// off: then it is black). The depth and xyz keep their holes; only the colour is filled.
// Why: a marker's pixels are its colour pixels, whether or not the Kinect measured their depth.
// It loses depth in clusters (IR interference between cameras, speckle), in the projector's
// shadow beside near objects, on dark and shiny surfaces and in the invalid band at the image's
// left edge, where the colour camera still sees the surface; a blob segmented only where depth
// exists falls apart into fragments there (on the real TUM frames, 26-42 px fragments of a
// 1,900 px blob). A neighbour's depth differs from the missing one by at most the local relief,
// and the colour lookup moves by f_rgb |T| |1/z - 1/z'|: 0.4 px for a 0.3 m step at 3 m with the
// Kinect's 2.5 cm IR-RGB baseline; the fallback (2.5 m by default) puts it within 2-3 px for any
// depth of 1.5-5 m. Registered data (identity) needs no depth at all: with a fill, every pixel
// has its colour. Row-wise, so the fused single-pass pipeline keeps one row in cache.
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

// The rays of a grid's pixels. A pinhole grid: per-column ax[u] = (u - cx) / fx and per-row
// by[v] = (v - cy) / fy, the ray of pixel (u, v) being (ax[u], by[v], 1). A grid with lens
// distortion: per-pixel tables rx, ry (row-major, width x height) of the undistorted
// (x / z, y / z), the ray (rx[i], ry[i], 1) with i = v width + u; ax and by are then empty.
// Constructed once per camera (the undistortion is iterative: about 20 ms for 640 x 480).
// Throws std::invalid_argument for bad intrinsics or a distortion that cannot be inverted at
// some pixel.
struct RayTable {
  std::vector<float> ax, by;  // separable rays (pinhole grids)
  std::vector<float> rx, ry;  // per-pixel rays (distorted grids, or per_pixel requested)
  int width = 0, height = 0;
  // per_pixel: also fill rx, ry for a pinhole grid (the same floats as ax[u], by[v]).
  explicit RayTable(const Intrinsics& k, bool per_pixel = false);
  RayTable() = default;

  bool per_pixel() const { return !rx.empty(); }
  const float* rx_row(int v) const { return rx.data() + static_cast<std::size_t>(v) * width; }
  const float* ry_row(int v) const { return ry.data() + static_cast<std::size_t>(v) * width; }
};

// xyz(v, u) = depth(v, u) * (ray of (u, v)); depth CV_32FC1, xyz CV_32FC3.
void back_project(const cv::Mat& depth, const Intrinsics& k, cv::Mat& xyz);
// The same for the pixels of `roi` only, with a grid's RayTable: xyz (CV_32FC3 of depth's size,
// allocated when it differs) gets at each pixel of roi (clipped to the image) the value
// back_project writes there, bit for bit; its other pixels are left as they were.
void back_project_region(const cv::Mat& depth, const RayTable& rays, cv::Rect roi, cv::Mat& xyz);

class ColourRegistration {
 public:
  // depth_grid: the depth image's intrinsics; rgb: the colour camera's. `identity` (TUM data,
  // depth already registered) skips the projection: colour at the same pixel where depth is
  // valid (or filled: everywhere with a fallback depth), black elsewhere; it then requires depth_grid's size to equal rgb's.
  // hole_fill: the largest distance along a row, in pixels, from a pixel without depth to the
  // valid pixel whose depth registers it (0: no fill). fallback_depth: the depth, m, at which a
  // pixel without depth that the fill does not reach is registered (0: it stays black), so that
  // every pixel the colour camera sees has its colour (markers are segmented on colour, with or
  // without depth). Throws std::invalid_argument when either is negative.
  ColourRegistration(const Intrinsics& depth_grid, const Intrinsics& rgb, const RigidTransform& ir_to_rgb,
                     bool identity = false, int hole_fill = 0, float fallback_depth = 0.0f);

  // depth CV_32FC1 (m), colour CV_8UC3 of the RGB intrinsics' size; out CV_8UC3 on the depth grid.
  void apply(const cv::Mat& depth, const cv::Mat& colour, cv::Mat& out) const;

  // Linear index v' * w_rgb + u' into the colour image for each pixel of one depth row, or -1.
  // `row` is the depth row's index; `depth_row` its values; `scratch` a row of width() floats
  // (the hole-filled depth; unused without a hole fill).
  void row_indices(int row, const float* depth_row, float* scratch, int* index_out) const;

  // The same indices for the pixels [u0, u1) of one depth row only (0 <= u0 <= u1 <= width()):
  // index_out[i] is what row_indices() gives at pixel u0 + i, bit for bit (the hole fill reads
  // depth_row within hole_fill() pixels of the segment). `scratch`: width() floats.
  void segment_indices(int row, const float* depth_row, int u0, int u1, float* scratch, int* index_out) const;
  // The indices of the pixels 0, step, 2 step, ... of one depth row (ceil(width() / step) of
  // them), each what row_indices() gives at that pixel. `scratch`: 4 width() floats.
  void subsampled_indices(int row, const float* depth_row, int step, float* scratch, int* index_out) const;

  bool identity() const { return identity_; }
  int hole_fill() const { return hole_fill_; }
  float fallback_depth() const { return fallback_; }
  // Whether pixels without depth are registered (a hole fill or a fallback depth).
  bool fills() const { return hole_fill_ > 0 || fallback_ > 0.0f; }
  // True when the projection goes through per-pixel rays and the RGB lens (a distorted depth
  // grid or colour camera); the GPU twin supports only the pinhole projection.
  bool lens() const { return lens_; }
  // The RGB lens as floats k1, k2, p1, p2, k3, and the largest undistorted r^2 that can land in
  // the colour image (with a 10 % margin on r): points beyond are outside.
  const float* rgb_distortion() const { return dist_; }
  float rgb_r2_max() const { return r2_max_; }
  const RayTable& rays() const { return rays_; }
  // The float parameters of the per-pixel projection (the GPU twin uploads the same ones):
  // row-major R and T of ir_to_rgb, the RGB intrinsics.
  const float* rotation() const { return r_; }
  const float* translation() const { return t_; }
  float rgb_fx() const { return fx_; }
  float rgb_fy() const { return fy_; }
  float rgb_cx() const { return cx_; }
  float rgb_cy() const { return cy_; }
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
  bool lens_ = false;
  float dist_[5]{};
  float r2_max_ = 0;
  int hole_fill_ = 0;
  float fallback_ = 0.0f;
};

}  // namespace rgbdflow::depth

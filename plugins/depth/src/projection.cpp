#include <rgbdflow/depth/projection.hpp>

#include "depth_kernels.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace rgbdflow::depth {

RayTable::RayTable(const Intrinsics& k, bool per_pixel) : width(k.width), height(k.height) {
  if (!(k.fx > 0.0 && k.fy > 0.0) || k.width <= 0 || k.height <= 0)
    throw std::invalid_argument("intrinsics: need fx > 0, fy > 0 and a positive size");
  const std::size_t n = static_cast<std::size_t>(k.width) * k.height;
  if (!k.distorted()) {
    ax.resize(k.width);
    by.resize(k.height);
    for (int u = 0; u < k.width; ++u) ax[u] = static_cast<float>((u - k.cx) / k.fx);
    for (int v = 0; v < k.height; ++v) by[v] = static_cast<float>((v - k.cy) / k.fy);
    if (per_pixel) {
      rx.resize(n);
      ry.resize(n);
      for (int v = 0; v < k.height; ++v)
        for (int u = 0; u < k.width; ++u) {
          rx[static_cast<std::size_t>(v) * k.width + u] = ax[u];
          ry[static_cast<std::size_t>(v) * k.width + u] = by[v];
        }
    }
    return;
  }
  int bad_u = 0, bad_v = 0;
  if (!k.lens_invertible(&bad_u, &bad_v))
    throw std::invalid_argument("intrinsics: the lens distortion cannot be inverted at pixel (" +
                                std::to_string(bad_u) + ", " + std::to_string(bad_v) + ") (it folds within the image)");
  // Undistorted once per pixel, in double (Newton, from the pixel's distorted coordinates).
  rx.resize(n);
  ry.resize(n);
  for (int v = 0; v < k.height; ++v)
    for (int u = 0; u < k.width; ++u) {
      bool converged = false;
      const Eigen::Vector2d r = k.ray(u, v, &converged);
      if (!converged)
        throw std::invalid_argument("intrinsics: the lens distortion cannot be inverted at pixel (" +
                                    std::to_string(u) + ", " + std::to_string(v) + ")");
      rx[static_cast<std::size_t>(v) * k.width + u] = static_cast<float>(r.x());
      ry[static_cast<std::size_t>(v) * k.width + u] = static_cast<float>(r.y());
    }
}

RGBDFLOW_PIXEL_CLONES void back_project(const cv::Mat& depth, const Intrinsics& k, cv::Mat& xyz) {
  if (depth.type() != CV_32FC1 || depth.cols != k.width || depth.rows != k.height)
    throw std::invalid_argument("back_project: depth must be CV_32FC1 of the intrinsics' size");
  // Built per call: the one-off stage wraps DepthPipeline, which keeps its table.
  const RayTable rays(k);
  xyz.create(depth.size(), CV_32FC3);
  for (int v = 0; v < depth.rows; ++v)
    detail::back_project_table_row(rays, v, depth.ptr<float>(v), xyz.ptr<float>(v), depth.cols);
}

RGBDFLOW_PIXEL_CLONES void back_project_region(const cv::Mat& depth, const RayTable& rays, cv::Rect roi, cv::Mat& xyz) {
  if (depth.type() != CV_32FC1 || depth.cols != rays.width || depth.rows != rays.height)
    throw std::invalid_argument("back_project_region: depth must be CV_32FC1 of the ray table's size");
  xyz.create(depth.size(), CV_32FC3);
  roi &= cv::Rect(0, 0, depth.cols, depth.rows);
  if (roi.area() == 0) return;
  const int u0 = roi.x, n = roi.width;
  for (int v = roi.y; v < roi.y + roi.height; ++v) {
    const float* z = depth.ptr<float>(v) + u0;
    float* out = xyz.ptr<float>(v) + 3 * u0;
    if (rays.per_pixel())
      detail::back_project_rays_row(z, rays.rx_row(v) + u0, rays.ry_row(v) + u0, out, n);
    else
      detail::back_project_row(z, rays.ax.data() + u0, rays.by[v], out, n);
  }
}

namespace {

// The largest undistorted r^2 of the image's border pixels, with a 10 % margin on r: a point
// further out projects outside the image (for a model that does not fold within the margin).
float border_r2_max(const Intrinsics& k) {
  double r2 = 0.0;
  auto at = [&](int u, int v) { r2 = std::max(r2, k.ray(u, v).squaredNorm()); };
  for (int u = 0; u < k.width; ++u) {
    at(u, 0);
    at(u, k.height - 1);
  }
  for (int v = 0; v < k.height; ++v) {
    at(0, v);
    at(k.width - 1, v);
  }
  return static_cast<float>(1.21 * r2);
}

// The RGB lens of a registration in the form the row kernels take.
detail::LensParams lens_params(const ColourRegistration& reg) {
  const float* d = reg.rgb_distortion();
  detail::LensParams lens;
  lens.k1 = d[0];
  lens.k2 = d[1];
  lens.p1 = d[2];
  lens.p2 = d[3];
  lens.k3 = d[4];
  lens.r2_max = reg.rgb_r2_max();
  return lens;
}

}  // namespace

ColourRegistration::ColourRegistration(const Intrinsics& depth_grid, const Intrinsics& rgb,
                                       const RigidTransform& ir_to_rgb, bool identity, int hole_fill,
                                       float fallback_depth)
    // Per-pixel rays when the projection goes through a lens (of either camera).
    : rays_(depth_grid, !identity && (depth_grid.distorted() || rgb.distorted())),
      w_(depth_grid.width),
      h_(depth_grid.height),
      rgb_w_(rgb.width),
      rgb_h_(rgb.height),
      fx_(static_cast<float>(rgb.fx)),
      fy_(static_cast<float>(rgb.fy)),
      cx_(static_cast<float>(rgb.cx)),
      cy_(static_cast<float>(rgb.cy)),
      identity_(identity),
      lens_(!identity && (depth_grid.distorted() || rgb.distorted())),
      hole_fill_(hole_fill),
      fallback_(fallback_depth) {
  if (hole_fill < 0)
    throw std::invalid_argument("colour registration: hole fill must be >= 0 pixels, got " + std::to_string(hole_fill));
  if (!(fallback_depth >= 0.0f) || !std::isfinite(fallback_depth))
    throw std::invalid_argument("colour registration: fallback depth must be finite and >= 0 m, got " +
                                std::to_string(fallback_depth));
  if (identity && (w_ != rgb_w_ || h_ != rgb_h_))
    throw std::invalid_argument("colour registration: registered depth must have the colour size");
  for (int i = 0; i < 3; ++i) {
    t_[i] = static_cast<float>(ir_to_rgb.T[i]);
    for (int j = 0; j < 3; ++j) r_[3 * i + j] = static_cast<float>(ir_to_rgb.R(i, j));
  }
  if (lens_) {
    const Distortion& d = rgb.distortion;
    const double k[5] = {d.k1, d.k2, d.p1, d.p2, d.k3};
    for (int i = 0; i < 5; ++i) dist_[i] = static_cast<float>(k[i]);
    // A pinhole colour camera has no fold: any r^2 may land in the image.
    r2_max_ = rgb.distorted() ? border_r2_max(rgb) : std::numeric_limits<float>::infinity();
  }
}

RGBDFLOW_PIXEL_CLONES void ColourRegistration::row_indices(int row, const float* depth_row, float* scratch,
                                                           int* index_out) const {
  if (fills()) {
    detail::hole_fill_row(depth_row, scratch, w_, hole_fill_, fallback_);
    depth_row = scratch;
  }
  if (identity_) {
    detail::identity_row(depth_row, row, w_, index_out, w_);
  } else if (lens_) {
    const detail::LensParams lens = lens_params(*this);
    detail::registration_lens_row(depth_row, rays_.rx_row(row), rays_.ry_row(row), r_, t_, fx_, fy_, cx_, cy_, lens,
                                  rgb_w_, rgb_h_, index_out, w_);
  } else {
    detail::registration_row(depth_row, rays_.ax.data(), rays_.by[row], r_, t_, fx_, fy_, cx_, cy_, rgb_w_, rgb_h_,
                             index_out, w_);
  }
}

RGBDFLOW_PIXEL_CLONES void ColourRegistration::segment_indices(int row, const float* depth_row, int u0, int u1,
                                                               float* scratch, int* index_out) const {
  const int n = u1 - u0;
  if (n <= 0) return;
  const float* z = depth_row + u0;
  if (fills()) {
    // The fill of pixel u reads depth within hole_fill_ of u: fill the widened segment (clipped to
    // the row, whose ends the full-row fill treats alike) and keep its middle.
    const int a = std::max(0, u0 - hole_fill_), b = std::min(w_, u1 + hole_fill_);
    detail::hole_fill_row(depth_row + a, scratch, b - a, hole_fill_, fallback_);
    z = scratch + (u0 - a);
  }
  if (identity_) {
    const int base = row * w_ + u0;
    for (int i = 0; i < n; ++i) index_out[i] = z[i] > 0.0f ? base + i : -1;
  } else if (lens_) {
    const detail::LensParams lens = lens_params(*this);
    detail::registration_lens_row(z, rays_.rx_row(row) + u0, rays_.ry_row(row) + u0, r_, t_, fx_, fy_, cx_, cy_, lens,
                                  rgb_w_, rgb_h_, index_out, n);
  } else {
    detail::registration_row(z, rays_.ax.data() + u0, rays_.by[row], r_, t_, fx_, fy_, cx_, cy_, rgb_w_, rgb_h_,
                             index_out, n);
  }
}

RGBDFLOW_PIXEL_CLONES void ColourRegistration::subsampled_indices(int row, const float* depth_row, int step,
                                                                  float* scratch, int* index_out) const {
  if (step < 1) throw std::invalid_argument("colour registration: subsampling step must be >= 1");
  const int n = (w_ + step - 1) / step;
  const float* z = depth_row;
  if (fills()) {
    detail::hole_fill_row(depth_row, scratch, w_, hole_fill_, fallback_);
    z = scratch;
  }
  // The sampled pixels' depth and rays, contiguous, through the same per-pixel formulas.
  float* zs = scratch + w_;
  float* xs = scratch + 2 * w_;
  float* ys = scratch + 3 * w_;
  for (int i = 0; i < n; ++i) zs[i] = z[i * step];
  if (identity_) {
    const int base = row * w_;
    for (int i = 0; i < n; ++i) index_out[i] = zs[i] > 0.0f ? base + i * step : -1;
  } else if (lens_) {
    const detail::LensParams lens = lens_params(*this);
    for (int i = 0; i < n; ++i) {
      xs[i] = rays_.rx_row(row)[i * step];
      ys[i] = rays_.ry_row(row)[i * step];
    }
    detail::registration_lens_row(zs, xs, ys, r_, t_, fx_, fy_, cx_, cy_, lens, rgb_w_, rgb_h_, index_out, n);
  } else {
    for (int i = 0; i < n; ++i) xs[i] = rays_.ax[static_cast<std::size_t>(i) * step];
    detail::registration_row(zs, xs, rays_.by[row], r_, t_, fx_, fy_, cx_, cy_, rgb_w_, rgb_h_, index_out, n);
  }
}

void ColourRegistration::apply(const cv::Mat& depth, const cv::Mat& colour, cv::Mat& out) const {
  if (depth.type() != CV_32FC1 || depth.cols != w_ || depth.rows != h_)
    throw std::invalid_argument("colour registration: depth must be CV_32FC1 of " + std::to_string(w_) + "x" +
                                std::to_string(h_));
  if (colour.type() != CV_8UC3 || colour.cols != rgb_w_ || colour.rows != rgb_h_ || !colour.isContinuous())
    throw std::invalid_argument("colour registration: colour must be continuous CV_8UC3 of " + std::to_string(rgb_w_) +
                                "x" + std::to_string(rgb_h_));
  out.create(depth.size(), CV_8UC3);
  std::vector<int> index(w_);  // one row each; the fused pipeline keeps its own
  std::vector<float> filled(w_);
  for (int v = 0; v < h_; ++v) {
    row_indices(v, depth.ptr<float>(v), filled.data(), index.data());
    detail::gather_row(colour.data, index.data(), out.ptr<std::uint8_t>(v), w_, rgb_w_ * rgb_h_ - 1);
  }
}

}  // namespace rgbdflow::depth

// Private: launchers of the CUDA kernels (kernels.cu), callable from plain C++ (no CUDA syntax).
// All pointers are device pointers; every launch is asynchronous on `stream`.
#pragma once

#include <rgbdflow/cuda/hsv.hpp>

#include <cuda_runtime_api.h>

#include <cstdint>

namespace rgbdflow::cuda::detail {

// The fused depth chain of depth::DepthPipeline, one thread per pixel of the w x h depth grid
// (see depth_kernels.hpp of plugins/depth for the per-pixel formulas this reproduces): a depth
// kernel (LUT, filter, depth, xyz), then, with colour_out, a registration kernel that reads the
// finished depth image (its hole fill needs the row's neighbours). depth_out is required.
struct DepthKernelArgs {
  const std::uint16_t* raw = nullptr;  // w x h
  const float* lut = nullptr;          // lut_last + 1 entries
  std::uint32_t lut_last = 0;
  float* z_state = nullptr;  // w x h, null: no temporal filter
  float* p_state = nullptr;
  float* w_state = nullptr;  // w x h each; non-null: the constant-velocity pixel model
  float* p12_state = nullptr;
  float* p22_state = nullptr;
  float q_abs = 0, q_rel = 0, r_coeff = 0, gate2 = 0;  // KalmanCoefficients
  float accel_var = 0, velocity_var0 = 0;
  const float* ax = nullptr;                           // w: (u - cx) / fx
  const float* by = nullptr;                           // h: (v - cy) / fy
  const std::uint8_t* colour = nullptr;                // rgb_w x rgb_h BGR, null: no registration
  float R[9]{}, T[3]{};                                // ir_to_rgb (row-major R)
  float fx = 0, fy = 0, cx = 0, cy = 0;                // RGB intrinsics
  int rgb_w = 0, rgb_h = 0;
  bool identity = false;               // depth already on the colour grid
  int hole_fill = 0;                   // registration hole fill, px along a row
  float fallback_depth = 0.0f;         // registration depth of the holes the fill leaves, m (0: none)
  float* depth_out = nullptr;          // w x h
  float* xyz_out = nullptr;            // w x h x 3, may be null
  std::uint8_t* colour_out = nullptr;  // w x h x 3, may be null
  int w = 0, h = 0;
};
void launch_depth(const DepthKernelArgs& a, cudaStream_t stream);

// mask = 255 where the OpenCV HSV of bgr (w x h, continuous) is inside `bounds`, else 0.
// tables: device copy of HsvTables.
void launch_hsv_threshold(const std::uint8_t* bgr, int w, int h, const HsvBounds& bounds, const HsvTables* tables,
                          std::uint8_t* mask, cudaStream_t stream);

// One pass of a rectangular erode (min) or dilate (max) along rows (horizontal = true) or
// columns: out(x) = op over in(x + lo .. x + hi) clipped to the image (pixels outside are
// ignored, OpenCV's default morphology border).
void launch_morph_pass(const std::uint8_t* in, std::uint8_t* out, int w, int h, int lo, int hi, bool is_min,
                       bool horizontal, cudaStream_t stream);

}  // namespace rgbdflow::cuda::detail

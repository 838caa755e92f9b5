// CUDA kernels of the GPU per-pixel stages. Compiled with --fmad=false and IEEE division and
// square root (cuda/CMakeLists.txt) so every float expression rounds as the CPU's C++ does
// (-std=c++20: no contraction), giving bit-identical depth, xyz and registration indices.
#include "kernels.hpp"

#include "pixel_kernels.hpp"  // plugins/depth/src: the per-pixel formulas of the CPU rows

namespace rgbdflow::cuda::detail {
namespace {

constexpr int kBlock = 256;

__global__ void depth_kernel(DepthKernelArgs a) {
  const int i = blockIdx.x * blockDim.x + threadIdx.x;
  if (i >= a.w * a.h) return;
  const int u = i % a.w, v = i / a.w;
  // LUT (depth_lut.hpp): table[min(raw, last)].
  const std::uint32_t raw = a.raw[i];
  float z = a.lut[raw < a.lut_last ? raw : a.lut_last];
  // Temporal Kalman (temporal_filter.hpp, eqs. 2-6): kalman_row's per-pixel function, or
  // kalman_cv_row's for the constant-velocity pixel model.
  if (a.w_state != nullptr) {
    float zs = a.z_state[i], ws = a.w_state[i], p11 = a.p_state[i], p12 = a.p12_state[i], p22 = a.p22_state[i];
    depth::detail::kalman_cv_pixel(z, zs, ws, p11, p12, p22, a.accel_var, a.velocity_var0, a.r_coeff, a.gate2);
    a.z_state[i] = zs;
    a.w_state[i] = ws;
    a.p_state[i] = p11;
    a.p12_state[i] = p12;
    a.p22_state[i] = p22;
    z = zs;
  } else if (a.z_state != nullptr) {
    float zs = a.z_state[i], ps = a.p_state[i];
    depth::detail::kalman_pixel(z, zs, ps, a.q_abs, a.q_rel, a.r_coeff, a.gate2);
    a.z_state[i] = zs;
    a.p_state[i] = ps;
    z = zs;
  }
  a.depth_out[i] = z;
  const float axu = a.ax[u], byv = a.by[v];
  if (a.xyz_out != nullptr) {  // back_project_row
    a.xyz_out[3 * i + 0] = axu * z;
    a.xyz_out[3 * i + 1] = byv * z;
    a.xyz_out[3 * i + 2] = z;
  }
}

// Registration of colour to the depth grid, after depth_kernel has written the whole depth image
// (the hole fill reads neighbours of the same row). The same expressions as hole_fill_row,
// registration_row / identity_row and gather_row of depth_kernels.hpp.
__global__ void registration_kernel(DepthKernelArgs a) {
  const int i = blockIdx.x * blockDim.x + threadIdx.x;
  if (i >= a.w * a.h) return;
  const int u = i % a.w, v = i / a.w;
  const float* row = a.depth_out + (i - u);
  float z = row[u];
  for (int k = 1; k <= a.hole_fill && k < a.w && !(z > 0.0f); ++k) {  // hole_fill_row
    if (u - k >= 0 && row[u - k] > 0.0f)
      z = row[u - k];
    else if (u + k < a.w && row[u + k] > 0.0f)
      z = row[u + k];
  }
  z = z > 0.0f ? z : a.fallback_depth;
  int index;
  if (a.identity) {  // identity_row
    index = z > 0.0f ? i : -1;
  } else {  // registration_row's per-pixel function
    const float byv = a.by[v];
    index =
        depth::detail::registration_index(z, a.ax[u], byv * a.R[1] + a.R[2], byv * a.R[4] + a.R[5],
                                          byv * a.R[7] + a.R[8], a.R, a.T, a.fx, a.fy, a.cx, a.cy, a.rgb_w, a.rgb_h);
  }
  std::uint8_t b = 0, g = 0, rr = 0;  // gather_row: black without a colour pixel
  if (index >= 0) {
    b = a.colour[3 * index + 0];
    g = a.colour[3 * index + 1];
    rr = a.colour[3 * index + 2];
  }
  a.colour_out[3 * i + 0] = b;
  a.colour_out[3 * i + 1] = g;
  a.colour_out[3 * i + 2] = rr;
}

__global__ void hsv_threshold_kernel(const std::uint8_t* bgr, int n, HsvBounds bounds, const HsvTables* tables,
                                     std::uint8_t* mask) {
  __shared__ int sdiv[256], hdiv[256];
  for (int k = threadIdx.x; k < 256; k += blockDim.x) {
    sdiv[k] = tables->sdiv[k];
    hdiv[k] = tables->hdiv180[k];
  }
  __syncthreads();
  const int i = blockIdx.x * blockDim.x + threadIdx.x;
  if (i >= n) return;
  const Hsv8 p = bgr_to_hsv(bgr[3 * i + 0], bgr[3 * i + 1], bgr[3 * i + 2], sdiv, hdiv);
  mask[i] = hsv_inside(p, bounds) ? 255 : 0;
}

__global__ void morph_pass_kernel(const std::uint8_t* in, std::uint8_t* out, int w, int h, int lo, int hi, bool is_min,
                                  bool horizontal) {
  const int i = blockIdx.x * blockDim.x + threadIdx.x;
  if (i >= w * h) return;
  const int u = i % w, v = i / w;
  const int pos = horizontal ? u : v, len = horizontal ? w : h, stride = horizontal ? 1 : w;
  const int first = pos + lo < 0 ? 0 : pos + lo;
  const int last = pos + hi >= len ? len - 1 : pos + hi;
  const std::uint8_t* p = in + (i - pos * stride);  // start of the row or column
  unsigned acc = is_min ? 255u : 0u;
  for (int k = first; k <= last; ++k) {
    const unsigned x = p[k * stride];
    acc = is_min ? (x < acc ? x : acc) : (x > acc ? x : acc);
  }
  out[i] = static_cast<std::uint8_t>(acc);
}

int blocks(int n) { return (n + kBlock - 1) / kBlock; }

}  // namespace

void launch_depth(const DepthKernelArgs& a, cudaStream_t stream) {
  depth_kernel<<<blocks(a.w * a.h), kBlock, 0, stream>>>(a);
  if (a.colour_out != nullptr) registration_kernel<<<blocks(a.w * a.h), kBlock, 0, stream>>>(a);
}

void launch_hsv_threshold(const std::uint8_t* bgr, int w, int h, const HsvBounds& bounds, const HsvTables* tables,
                          std::uint8_t* mask, cudaStream_t stream) {
  hsv_threshold_kernel<<<blocks(w * h), kBlock, 0, stream>>>(bgr, w * h, bounds, tables, mask);
}

void launch_morph_pass(const std::uint8_t* in, std::uint8_t* out, int w, int h, int lo, int hi, bool is_min,
                       bool horizontal, cudaStream_t stream) {
  morph_pass_kernel<<<blocks(w * h), kBlock, 0, stream>>>(in, out, w, h, lo, hi, is_min, horizontal);
}

}  // namespace rgbdflow::cuda::detail

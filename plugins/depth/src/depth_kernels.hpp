// Private per-pixel kernels shared by the separate depth steps and the fused DepthPipeline, so
// both give identical results. Each is branch-free (selects only) so rows vectorise under
// -fno-trapping-math.
#pragma once

#include "pixel_kernels.hpp"

#include <rgbdflow/depth/projection.hpp>
#include <rgbdflow/depth/temporal_filter.hpp>

#include <cmath>
#include <cstdint>
#include <cstring>

// Hot per-row loops are compiled twice, for AVX2 (8-wide float vectors) and the x86-64 baseline
// (SSE2), and the dynamic loader picks one per machine (GCC function multiversioning). The
// kernels below are inlined into each clone. AVX2 alone implies no FMA, and no -ffast-math is
// used, so both clones round every operation the same way: results are bit-identical.
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && !defined(RGBDFLOW_NO_MULTIVERSIONING)
#define RGBDFLOW_PIXEL_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define RGBDFLOW_PIXEL_CLONES
#endif

namespace rgbdflow::depth::detail {

// One row of the LUT: out[i] = table[min(raw[i], last)].
inline void lut_row(const std::uint16_t* raw, const float* table, std::uint32_t last, float* out, int n) {
  for (int i = 0; i < n; ++i) {
    const std::uint32_t r = raw[i];
    out[i] = table[r < last ? r : last];
  }
}

// The per-row loops of the temporal filter work in place: `depth` holds the measured row
// (0 = invalid) and receives the filtered one. Every pointer is __restrict (the rows are distinct
// images): GCC vectorises a loop over pointers that may alias only behind run-time overlap
// checks, which fail when the output is the input (the fused pipeline) and which it gives up on
// beyond a few pointers (vect-max-version-for-alias-checks): the constant-velocity row, with six
// pointers, ran scalar and 15x slower.

// One row of the random-walk filter (kalman_pixel); z/p: state rows (updated).
inline void kalman_row(float* __restrict depth, float* __restrict z_state, float* __restrict p_state,
                       const KalmanCoefficients& c, int n) {
  for (int i = 0; i < n; ++i) {
    float z = z_state[i], p = p_state[i];
    kalman_pixel(depth[i], z, p, c.q_abs, c.q_rel, c.r_coeff, c.gate2);
    z_state[i] = z;
    p_state[i] = p;
    depth[i] = z;
  }
}

// One row of the constant-velocity filter (kalman_cv_pixel): state rows z, w, p11, p12, p22.
inline void kalman_cv_row(float* __restrict depth, float* __restrict z_state, float* __restrict w_state,
                          float* __restrict p11_state, float* __restrict p12_state, float* __restrict p22_state,
                          const KalmanCoefficients& c, int n) {
  for (int i = 0; i < n; ++i) {
    float z = z_state[i], w = w_state[i], p11 = p11_state[i], p12 = p12_state[i], p22 = p22_state[i];
    kalman_cv_pixel(depth[i], z, w, p11, p12, p22, c.accel_var, c.velocity_var0, c.r_coeff, c.gate2);
    z_state[i] = z;
    w_state[i] = w;
    p11_state[i] = p11;
    p12_state[i] = p12;
    p22_state[i] = p22;
    depth[i] = z;
  }
}

// One row of the temporal filter with the model of `c`, in place, on the state rows of a
// TemporalDepthFilter.
inline void filter_row(const TemporalDepthFilter::StateRow& s, float* depth, const KalmanCoefficients& c, int n) {
  if (c.constant_velocity)
    kalman_cv_row(depth, s.z, s.w, s.p, s.p12, s.p22, c, n);
  else
    kalman_row(depth, s.z, s.p, c, n);
}

// One row of back-projection: xyz = z (ax[u], by, 1).
inline void back_project_row(const float* z, const float* ax, float by, float* xyz, int n) {
  for (int i = 0; i < n; ++i) {
    xyz[3 * i + 0] = ax[i] * z[i];
    xyz[3 * i + 1] = by * z[i];
    xyz[3 * i + 2] = z[i];
  }
}

// One row of back-projection with per-pixel rays (a lens): xyz = z (rx[u], ry[u], 1).
inline void back_project_rays_row(const float* z, const float* rx, const float* ry, float* xyz, int n) {
  for (int i = 0; i < n; ++i) {
    xyz[3 * i + 0] = rx[i] * z[i];
    xyz[3 * i + 1] = ry[i] * z[i];
    xyz[3 * i + 2] = z[i];
  }
}

// Row v of back-projection with a RayTable: per-pixel rays where the table has them, else the
// separable ones (the same floats for a pinhole grid).
inline void back_project_table_row(const RayTable& rays, int v, const float* z, float* xyz, int n) {
  if (rays.per_pixel())
    back_project_rays_row(z, rays.rx_row(v), rays.ry_row(v), xyz, n);
  else
    back_project_row(z, rays.ax.data(), rays.by[v], xyz, n);
}

// One row of registration depth: a valid depth (> 0) is kept; a pixel without depth takes the
// depth of the nearest valid pixel of the same row at most `radius` pixels away (the left one on
// a tie), else `fallback` (0: it stays 0; negative and NaN depths count as none). Used only to
// look up colour for pixels without depth (IR interference, speckle, shadows, dark or shiny
// surfaces, the invalid band): the colour camera still sees those surfaces, and a neighbour's
// depth puts the lookup within a fraction of a pixel of the right colour pixel (the parallax
// error is f_rgb |T| |1/z - 1/z'|); the fallback, a nominal depth, within a few pixels. The CUDA
// twin (cuda/src/kernels.cu) searches k = 1..radius per pixel, which selects the same neighbour.
inline void hole_fill_row(const float* z, float* out, int n, int radius, float fallback = 0.0f) {
  for (int i = 0; i < n; ++i) out[i] = z[i] > 0.0f ? z[i] : 0.0f;
  // Pass k fills what is still empty from distance k, left first: the nearest valid pixel,
  // left on a tie. Each pass is a branch-free select over the row (vectorised), with the few
  // pixels within k of the row's ends done apart; the last pass puts the fallback in the rest.
  for (int k = 1; k <= radius && k < n; ++k) {
    auto at = [z, n](int j) { return j >= 0 && j < n ? z[j] : 0.0f; };
    for (int i = 0; i < k; ++i) {
      const float l = at(i - k), r = at(i + k);
      out[i] = out[i] > 0.0f ? out[i] : (l > 0.0f ? l : (r > 0.0f ? r : 0.0f));
    }
    for (int i = k; i < n - k; ++i) {
      const float l = z[i - k], r = z[i + k];
      out[i] = out[i] > 0.0f ? out[i] : (l > 0.0f ? l : (r > 0.0f ? r : 0.0f));
    }
    for (int i = n - k > k ? n - k : k; i < n; ++i) {
      const float l = at(i - k), r = at(i + k);
      out[i] = out[i] > 0.0f ? out[i] : (l > 0.0f ? l : (r > 0.0f ? r : 0.0f));
    }
  }
  if (fallback > 0.0f)
    for (int i = 0; i < n; ++i) out[i] = out[i] > 0.0f ? out[i] : fallback;
}

// One row of registration indices: for depth z at ray (ax[u], by, 1),
// p' = R (z ray) + T = z (ax R.col0 + (by R.col1 + R.col2)) + T, projected and rounded to the
// nearest RGB pixel (floor(x + 0.5)); -1 when z <= 0, p'.z <= 0 or outside the colour image.
inline void registration_row(const float* z_row, const float* ax, float by, const float* R, const float* T, float fx,
                             float fy, float cx, float cy, int rgb_w, int rgb_h, int* index, int n) {
  const float b0 = by * R[1] + R[2];
  const float b1 = by * R[4] + R[5];
  const float b2 = by * R[7] + R[8];
  for (int i = 0; i < n; ++i)
    index[i] = registration_index(z_row[i], ax[i], b0, b1, b2, R, T, fx, fy, cx, cy, rgb_w, rgb_h);
}

// One row of registration indices through the colour camera's lens, with per-pixel rays (rx, ry)
// of the depth row: registration_index_lens per pixel.
inline void registration_lens_row(const float* z_row, const float* rx, const float* ry, const float* R, const float* T,
                                  float fx, float fy, float cx, float cy, const LensParams& lens, int rgb_w, int rgb_h,
                                  int* index, int n) {
  for (int i = 0; i < n; ++i)
    index[i] = registration_index_lens(z_row[i], rx[i], ry[i], R, T, fx, fy, cx, cy, lens, rgb_w, rgb_h);
}

// Identity registration indices (depth already on the colour grid).
inline void identity_row(const float* z_row, int row, int w, int* index, int n) {
  const int base = row * w;
  for (int i = 0; i < n; ++i) index[i] = z_row[i] > 0.0f ? base + i : -1;
}

// Gather of one registered colour row: out[i] = colour[index[i]] or black. `last` is the index
// of the colour image's last pixel. Each pixel moves as one unaligned 4-byte load and store (the
// store's 4th byte is rewritten by the next pixel); the row's last pixel is stored bytewise so
// nothing past the row is written, and the image's last pixel is loaded as the 4 bytes ending
// at it (shifted), so nothing past the image is read; branch-free. Same bytes as three
// single-byte copies, about 1.4-2x faster (0.26 -> 0.19 ms per 640 x 480 frame).
inline void gather_row(const std::uint8_t* colour, const int* index, std::uint8_t* out, int n, int last) {
  if (n <= 0) return;
  auto load = [colour, last](int j) -> std::uint32_t {
    const int s = j < 0 ? 0 : j;
    const int back = s >= last ? 1 : 0;  // the image's last pixel: the 4 bytes ending at it
    std::uint32_t w;
    std::memcpy(&w, colour + 3 * s - back, 4);
    w >>= 8 * back;
    return j < 0 ? 0u : w;
  };
  for (int i = 0; i + 1 < n; ++i) {
    const std::uint32_t w = load(index[i]);
    std::memcpy(out + 3 * i, &w, 4);
  }
  const std::uint32_t w = load(index[n - 1]);
  out[3 * (n - 1) + 0] = static_cast<std::uint8_t>(w);
  out[3 * (n - 1) + 1] = static_cast<std::uint8_t>(w >> 8);
  out[3 * (n - 1) + 2] = static_cast<std::uint8_t>(w >> 16);
}

}  // namespace rgbdflow::depth::detail

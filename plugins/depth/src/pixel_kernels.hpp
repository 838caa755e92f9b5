// Private: the per-pixel formulas of the depth chain, written once for the CPU rows
// (depth_kernels.hpp) and the CUDA kernels (cuda/src/kernels.cu), so both round every float
// expression the same way (the CUDA build uses --fmad=false and IEEE division; the CPU build no
// contraction). No dependencies: nvcc includes it without OpenCV.
#pragma once

#if defined(__CUDACC__)
#define RGBDFLOW_PIXEL_FN __host__ __device__ __forceinline__
#else
#define RGBDFLOW_PIXEL_FN inline
#endif

namespace rgbdflow::depth::detail {

// One pixel of the temporal filter (see temporal_filter.hpp for the equations): measurement m,
// state z and P updated in place; the filtered depth is the new z. Branch-free (selects only).
RGBDFLOW_PIXEL_FN void kalman_pixel(float m, float& z, float& p, float q_abs, float q_rel, float r_coeff, float gate2) {
  const float m2 = m * m;
  const float r = r_coeff * (m2 * m2);       // sigma_z(m)^2
  const float pp = p + (q_abs + q_rel * r);  // P- = P + q
  const float nu = m - z;                    // innovation
  const float s = pp + r;                    // innovation variance
  const bool keep = (m > 0.0f) & (z > 0.0f) & (nu * nu <= gate2 * s);
  const float k = pp / (s + 1e-30f);               // eq. 4 (guard only matters when s = 0)
  const float z_new = keep ? z + k * nu : m;       // eq. 5, or reset to the measurement
  const float p_new = keep ? (1.0f - k) * pp : r;  // eq. 6, or reset to r (0 when invalid)
  z = z_new;
  p = p_new;
}

// One pixel of the constant-velocity temporal filter (see temporal_filter.hpp): state z and its
// rate w (m per frame) with covariance [p11 p12; p12 p22], updated in place; the filtered depth is
// the new z. Prediction with F = [1 1; 0 1] and a white acceleration of variance qa per frame^2,
// Q = qa [1/4 1/2; 1/2 1]; a reset (invalid m, no state, or outside the gate) restarts at
// z = m, w = 0, P = diag(r, pw0) (all 0 when m is invalid). Branch-free (selects only).
RGBDFLOW_PIXEL_FN void kalman_cv_pixel(float m, float& z, float& w, float& p11, float& p12, float& p22, float qa,
                                       float pw0, float r_coeff, float gate2) {
  const float m2 = m * m;
  const float r = r_coeff * (m2 * m2);
  const float zp = z + w;                                      // z- = z + w
  const float a11 = ((p11 + p12) + (p12 + p22)) + 0.25f * qa;  // P- = F P F' + Q
  const float a12 = (p12 + p22) + 0.5f * qa;
  const float a22 = p22 + qa;
  const float nu = m - zp;
  const float s = a11 + r;
  const bool keep = (m > 0.0f) & (z > 0.0f) & (nu * nu <= gate2 * s);
  const float inv = 1.0f / (s + 1e-30f);
  const float k1 = a11 * inv, k2 = a12 * inv;  // K = P- H' / s
  const float z_new = keep ? zp + k1 * nu : m;
  const float w_new = keep ? w + k2 * nu : 0.0f;
  const float p11_new = keep ? (1.0f - k1) * a11 : r;  // P = (I - K H) P-
  const float p12_new = keep ? (1.0f - k1) * a12 : 0.0f;
  const float p22_new = keep ? a22 - k2 * a12 : (m > 0.0f ? pw0 : 0.0f);
  z = z_new;
  w = w_new;
  p11 = p11_new;
  p12 = p12_new;
  p22 = p22_new;
}

// Registration index of one pixel: for depth z at ray (ax, by, 1) with the row's
// b = (by R.col1 + R.col2) (b0, b1, b2), p' = R (z ray) + T = z (ax R.col0 + b) + T, projected
// with the RGB intrinsics and rounded to the nearest pixel (floor(x + 0.5)); the linear index
// v' * rgb_w + u', or -1 when z <= 0, p'.z <= 0 or outside the colour image. Branch-free.
RGBDFLOW_PIXEL_FN int registration_index(float z, float ax, float b0, float b1, float b2, const float* R,
                                         const float* T, float fx, float fy, float cx, float cy, int rgb_w, int rgb_h) {
  const float px = z * (ax * R[0] + b0) + T[0];
  const float py = z * (ax * R[3] + b1) + T[1];
  const float pz = z * (ax * R[6] + b2) + T[2];
  const bool front = (z > 0.0f) & (pz > 1e-6f);
  const float inv = 1.0f / (front ? pz : 1.0f);
  // Nearest pixel floor(x + 0.5): inside the image x + 0.5 >= 0, where truncation is floor, so
  // no floor() call is needed (it blocks vectorisation without SSE4.1).
  const float u = fx * px * inv + cx + 0.5f;
  const float v = fy * py * inv + cy + 0.5f;
  const bool inside =
      front & (u >= 0.0f) & (u < static_cast<float>(rgb_w)) & (v >= 0.0f) & (v < static_cast<float>(rgb_h));
  const int ui = static_cast<int>(inside ? u : 0.0f);
  const int vi = static_cast<int>(inside ? v : 0.0f);
  return inside ? vi * rgb_w + ui : -1;
}

// The colour camera's lens for registration_index_lens (floats, OpenCV's model; camera_model.hpp):
// r^2 = x^2 + y^2, x_d = x (1 + k1 r^2 + k2 r^4 + k3 r^6) + 2 p1 x y + p2 (r^2 + 2 x^2), y_d
// likewise with p1 and p2 swapped. r2_max: the largest r^2 that can land in the image (points
// beyond are outside; where a strong model folds back, they would land inside by mistake).
struct LensParams {
  float k1 = 0, k2 = 0, p1 = 0, p2 = 0, k3 = 0;
  float r2_max = 0;
};

// Registration index of one pixel through the colour camera's lens: the ray (rx, ry, 1) of the
// depth pixel (per pixel, undistorted), p' = R (z ray) + T, its normalised (x, y) = p'.xy / p'.z
// distorted by `lens`, then as registration_index: the nearest pixel floor(x + 0.5), -1 when
// z <= 0, p'.z <= 0, r^2 > lens.r2_max or outside the colour image. Branch-free.
RGBDFLOW_PIXEL_FN int registration_index_lens(float z, float rx, float ry, const float* R, const float* T, float fx,
                                              float fy, float cx, float cy, const LensParams& lens, int rgb_w,
                                              int rgb_h) {
  const float px = z * (rx * R[0] + (ry * R[1] + R[2])) + T[0];
  const float py = z * (rx * R[3] + (ry * R[4] + R[5])) + T[1];
  const float pz = z * (rx * R[6] + (ry * R[7] + R[8])) + T[2];
  const bool front = (z > 0.0f) & (pz > 1e-6f);
  const float inv = 1.0f / (front ? pz : 1.0f);
  const float x = px * inv, y = py * inv;
  const float x2 = x * x, y2 = y * y, xy = x * y;
  const float r2 = x2 + y2;
  const float radial = 1.0f + r2 * (lens.k1 + r2 * (lens.k2 + r2 * lens.k3));
  const float xd = x * radial + 2.0f * lens.p1 * xy + lens.p2 * (r2 + 2.0f * x2);
  const float yd = y * radial + lens.p1 * (r2 + 2.0f * y2) + 2.0f * lens.p2 * xy;
  const float u = fx * xd + cx + 0.5f;
  const float v = fy * yd + cy + 0.5f;
  const bool inside = front & (r2 <= lens.r2_max) & (u >= 0.0f) & (u < static_cast<float>(rgb_w)) & (v >= 0.0f) &
                      (v < static_cast<float>(rgb_h));
  const int ui = static_cast<int>(inside ? u : 0.0f);
  const int vi = static_cast<int>(inside ? v : 0.0f);
  return inside ? vi * rgb_w + ui : -1;
}

}  // namespace rgbdflow::depth::detail

// rgbdflow/depth/temporal_filter.hpp: per-pixel temporal Kalman filter on depth
// (paper eqs. 2-6, with the corrections of docs/algorithms.md §3).
//
// Each pixel carries a scalar state (z, P) (m, m^2). Per frame, with measurement m (0 = invalid):
//   r  = sigma_z(m)^2                      measurement variance from the depth noise model
//   P- = P + q,  q = q_abs + q_rel r       prediction with process noise (random-walk depth)
//   nu = m - z                             innovation
//   reset when m is invalid, when the pixel has no state (z = 0), or when nu^2 > g^2 (P- + r):
//       z = m, P = r                       (an invalid m gives z = 0, P = 0: "no depth")
//   else K = P- / (P- + r)                 (eq. 4)
//        z = z + K nu,  P = (1 - K) P-     (eqs. 5-6)
// Without q the gain decays like 1/k and the filter turns into a running mean that lags moving
// surfaces; the gate resets a pixel as soon as a surface moves, so moving surfaces are followed
// at once and static ones are smoothed. q is relative to r by default (q_rel) because r spans
// three orders of magnitude over the working range: the steady-state gain, hence the smoothing
// (about 3.8x lower temporal std for q_rel = 0.02), is then the same at every depth.
//
// A random walk has no notion of a ramp: a surface moving along the ray at a steady rate (a
// marker rising towards a camera that looks down) is trailed by about (1 - K) / K frames of its
// motion until the gate resets the pixel, and a blob's pixels average to a depth behind the
// truth (the flying path: 13-18 mm above 0.5 m/s, docs/results.md). The constant-velocity model
// (pixel_model = constant_velocity) carries the depth rate w (m per frame) as well:
//   x = (z, w), P 2 x 2; x- = (z + w, w), P- = F P F' + qa [1/4 1/2; 1/2 1], F = [1 1; 0 1]
//   qa = accel_sigma^2: a white change of the rate per frame (a physical bound of the motion,
//        so absolute, not relative to r); nu, s = P-_11 + r and the gate as above
//   K = P- (1, 0)' / s; x = x- + K nu; P = (I - K (1, 0)) P-
//   reset: z = m, w = 0, P = diag(r, velocity_sigma^2)
// A steady ramp is then followed without lag and an accelerating one with a lag of about
// a (1 - alpha) / beta (the alpha-beta filter's steady state).
//
// Noise models (docs/algorithms.md §2):
//   kAxial:             sigma_z = k z^2, k = 1.425e-3 m^-1 (Khoshelham & Elberink 2012);
//   kQuantisationAware: sigma_z^2 = (k z^2)^2 + dz^2 / 12 with dz = z^2 / (8 b f), the variance of
//                       the uniform rounding to a raw disparity level (default; at 3 m it raises
//                       sigma_z from 12.8 mm to 14.8 mm). Both are r = c z^4, c computed once.
// The loop is branch-free (selects only) so it vectorises under -fno-trapping-math.
#pragma once

#include <rgbdflow/camera_model.hpp>

#include <opencv2/core.hpp>

namespace rgbdflow::depth {

enum class DepthNoiseModel { kAxial, kQuantisationAware };
enum class PixelMotionModel { kRandomWalk, kConstantVelocity };

struct TemporalFilterOptions {
  double q_abs = 0.0;             // m^2 per frame
  double q_rel = 0.02;            // process noise as a fraction of r, per frame
  double gate_sigma = 3.0;        // innovation gate g, in standard deviations of (P- + r)
  double sigma_coeff = 1.425e-3;  // k of sigma_z = k z^2, m^-1
  DepthNoiseModel noise = DepthNoiseModel::kQuantisationAware;
  PixelMotionModel model = PixelMotionModel::kConstantVelocity;  // kRandomWalk: the paper's
  double accel_sigma = 5e-4;     // constant velocity: std of the rate's change, m per frame^2
  double velocity_sigma = 0.02;  // constant velocity: std of the rate after a reset, m per frame
  KinectDisparityModel disparity;  // b and f for the quantisation step
};

// Constants of the per-pixel update, derived once from the options.
struct KalmanCoefficients {
  float q_abs = 0, q_rel = 0, r_coeff = 0, gate2 = 0;
  bool constant_velocity = false;
  float accel_var = 0, velocity_var0 = 0;  // constant velocity: qa and the reset's P_22
  static KalmanCoefficients from(const TemporalFilterOptions& o);
};

class TemporalDepthFilter {
 public:
  TemporalDepthFilter(int width, int height, const TemporalFilterOptions& options = {});

  // in: CV_32FC1 depth (m, 0 = invalid) of the filter's size; out: filtered depth (may alias in).
  void update(const cv::Mat& in, cv::Mat& out);
  // Forgets every pixel's state (next frame resets all pixels to their measurements).
  void reset();

  const cv::Mat& state() const { return z_; }     // CV_32FC1, m
  const cv::Mat& variance() const { return p_; }  // CV_32FC1, m^2 (P_11 with constant velocity)
  // Constant velocity only (empty otherwise): the rate w (m per frame), P_12 and P_22.
  const cv::Mat& rate() const { return w_; }
  const cv::Mat& covariance12() const { return p12_; }
  const cv::Mat& rate_variance() const { return p22_; }
  const KalmanCoefficients& coefficients() const { return c_; }

  // Row v of every state image, for the fused per-row loops (DepthPipeline); w, p12 and p22 are
  // null with the random walk.
  struct StateRow {
    float *z, *p, *w, *p12, *p22;
  };
  StateRow row(int v);

 private:
  KalmanCoefficients c_;
  cv::Mat z_, p_, w_, p12_, p22_;
};

}  // namespace rgbdflow::depth

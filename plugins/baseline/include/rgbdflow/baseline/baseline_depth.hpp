// BaselineDepth: the per-camera depth chain of depth.pipeline written "the obvious way", as an
// engineer writes it in an afternoon with OpenCV (the work of baseline.depth, and what
// bench/baseline times step by step): one OpenCV call per step where OpenCV has one, and where
// it has none the obvious plain C++ loop over the frame (scalar, one loop per step, no
// intrinsics, no fused passes; the project's normal flags: -O3 -fno-trapping-math
// -fno-math-errno, no -march). Plain library: no framework types.
//   to_depth          raw -> corrected metres by a 2048-entry table indexed by the 11-bit raw
//                     level, built once in the constructor in double: z = b f / ((doff - raw) / 8),
//                     0 for no disparity (2047) or d <= 0, 0 outside [min_depth, max_depth] (the
//                     validity, on the measured depth), then z -= f(z) (the correction
//                     polynomial, DepthCorrection::corrected), 0 when that is <= 0; plain loop
//                     (cv::LUT takes 8-bit input only)
//   filter            the per-pixel temporal Kalman filter (temporal_filter.hpp: eqs. 4-6 with
//                     the gate, or the constant-velocity model) as a naive per-pixel loop, state
//                     (z, P) or (z, w, P 2 x 2) in cv::Mat
//   back_project      xyz = z (ax, ay, 1) by cv::multiply + cv::merge
//   registration_maps p' = R (z ray) + T projected with the RGB intrinsics (through the RGB
//                     lens: OpenCV's model, camera_model.hpp) as a naive per-pixel loop
//   remap             cv::remap INTER_NEAREST of the colour on those maps (the nearest colour
//                     pixel, as depth.pipeline), black without depth
// Only Kinect raw disparity on the IR grid is supported (no TUM fixed-point depth).
#pragma once

#include <rgbdflow/depth/depth_pipeline.hpp>
#include <rgbdflow/depth/temporal_filter.hpp>
#include <rgbdflow/rig.hpp>

#include <opencv2/core.hpp>

#include <vector>

namespace rgbdflow::baseline {

class BaselineDepth {
 public:
  // options: depth.pipeline's (lut, temporal_filter, filter; colour_hole_fill and outputs unused).
  // Throws std::invalid_argument for a camera that is not Kinect raw disparity on the IR grid.
  BaselineDepth(const CameraSpec& camera, const depth::DepthPipelineOptions& options);

  // The whole chain on one frame (raw: CV_16UC1 of the IR grid's size): depth (m, 0 = invalid),
  // xyz, and the registered colour when bgr is not empty (else colour is left alone).
  void process(const cv::Mat& raw, const cv::Mat& bgr, cv::Mat& depth, cv::Mat& xyz, cv::Mat& colour);

  // The steps of process(), in its order (each reads what the one before left).
  void to_depth(const cv::Mat& raw);  // validity and correction included (in the table)
  void filter(cv::Mat& depth);        // depth = filtered z (or z when the filter is off)
  void filter_constant_velocity(cv::Mat& depth);  // filter() with the constant-velocity pixel model
  void back_project(const cv::Mat& depth, cv::Mat& xyz);
  void registration_maps(const cv::Mat& depth);
  void remap(const cv::Mat& bgr, cv::Mat& colour);

  const std::vector<float>& table() const { return table_; }  // corrected metres per raw level
  const cv::Mat& map_x() const { return map_x_; }             // the maps of the last registration_maps()
  const cv::Mat& map_y() const { return map_y_; }
  bool validity_on() const { return validity_; }
  bool correction_on() const { return correction_; }
  bool filter_on() const { return filter_; }

 private:
  CameraSpec cam_;
  bool validity_ = true, correction_ = true, filter_ = true;
  double min_depth_ = 0.8, max_depth_ = 4.5;
  depth::KalmanCoefficients kc_;
  std::vector<float> table_;  // 2048 entries
  cv::Mat ax_, ay_;           // per-pixel rays (x/z, y/z) of the IR grid
  cv::Mat zs_, ps_;           // the filter's state: z estimate (m) and variance (m^2)
  cv::Mat ws_, p12s_, p22s_;  // constant velocity: the rate (m per frame), P_12 and P_22
  cv::Mat z_, x_, y_, map_x_, map_y_;
};

}  // namespace rgbdflow::baseline

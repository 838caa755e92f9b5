// BaselineDepth: the per-camera depth chain of depth.pipeline written "the obvious way", one
// OpenCV call per step over the whole frame (the work of baseline.depth, and what
// bench/baseline times step by step). Plain library: no framework types.
//   to_depth          raw -> float (convertTo), depth = b f / ((doff - raw) / 8) (cv::divide),
//                     no disparity (2047) or d <= 0 invalid (cv::compare masks)
//   validity          [min_depth, max_depth] by cv::compare + cv::bitwise_and
//   correct           z -= f(z), the correction polynomial by Clenshaw's recurrence in
//                     whole-frame cv::Mat arithmetic (cv::LUT takes 8-bit input only)
//   mask_invalid      depth 0 where invalid (cv::setTo under the mask)
//   filter            the per-pixel temporal Kalman filter (temporal_filter.hpp: eqs. 4-6 with
//                     the gate) in whole-frame cv::Mat arithmetic
//   back_project      xyz = z (ax, ay, 1) by cv::multiply + cv::merge
//   registration_maps p' = R (z ray) + T projected with the RGB intrinsics (through the RGB
//                     lens: OpenCV's model, camera_model.hpp) in cv::Mat arithmetic
//   remap             cv::remap INTER_NEAREST of the colour on those maps (the nearest colour
//                     pixel, as depth.pipeline), black without depth
// Only Kinect raw disparity on the IR grid is supported (no TUM fixed-point depth).
#pragma once

#include <rgbdflow/depth/depth_pipeline.hpp>
#include <rgbdflow/depth/temporal_filter.hpp>
#include <rgbdflow/rig.hpp>

#include <opencv2/core.hpp>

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
  void to_depth(const cv::Mat& raw);
  void validity();
  void correct();
  void mask_invalid();
  void filter(cv::Mat& depth);  // depth = filtered z (or z when the filter is off)
  void back_project(const cv::Mat& depth, cv::Mat& xyz);
  void registration_maps(const cv::Mat& depth);
  void remap(const cv::Mat& bgr, cv::Mat& colour);

  const cv::Mat& map_x() const { return map_x_; }  // the maps of the last registration_maps()
  const cv::Mat& map_y() const { return map_y_; }
  bool validity_on() const { return validity_; }
  bool correction_on() const { return correction_; }
  bool filter_on() const { return filter_; }

 private:
  void kalman(const cv::Mat& m, cv::Mat& out);

  CameraSpec cam_;
  bool validity_ = true, correction_ = true, filter_ = true;
  double min_depth_ = 0.8, max_depth_ = 4.5;
  depth::KalmanCoefficients kc_;
  cv::Mat ax_, ay_, zs_, ps_;
  cv::Mat rawf_, d_, z_, valid_, mask_, t_, b1_, b2_, tmp_;
  cv::Mat r_, pp_, nu_, s_, k_, keep_, x_, y_, map_x_, map_y_;
  cv::Mat nx_, ny_, x2_, y2_, xy_, r2_, radial_;  // the RGB lens (distorted cameras only)
};

}  // namespace rgbdflow::baseline

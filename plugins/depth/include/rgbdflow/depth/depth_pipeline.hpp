// rgbdflow/depth/depth_pipeline.hpp: the per-camera depth steps fused into one pass per pixel
// (LUT -> temporal Kalman -> back-projection -> colour registration).
//
// Results equal those of the separate steps (DepthLut::apply, TemporalDepthFilter::update,
// back_project, ColourRegistration::apply) bit for bit: both use the same inline per-pixel
// kernels. Each step can be switched off (ablations): without the LUT's validity/correction the
// table still converts raw levels to metres; without the filter the LUT's depth is passed on.
// All buffers are allocated in the constructor; process() allocates nothing.
//
// Two inputs are supported, chosen by the CameraSpec:
//   - Kinect raw 11-bit disparity on the IR grid (depth_scale == 0): IR intrinsics for the xyz,
//     ir_to_rgb and RGB intrinsics for the registration;
//   - 16-bit fixed-point depth already registered to colour (TUM: depth_scale = 5000,
//     depth_registered = true): RGB intrinsics for the xyz, registration is the identity.
#pragma once

#include <rgbdflow/depth/depth_lut.hpp>
#include <rgbdflow/depth/projection.hpp>
#include <rgbdflow/depth/temporal_filter.hpp>
#include <rgbdflow/rig.hpp>

#include <opencv2/core.hpp>

#include <memory>
#include <optional>
#include <vector>

namespace rgbdflow::depth {

enum DepthOutput : unsigned {
  kOutputDepth = 1u << 0,   // CV_32FC1 metres (0 = invalid), after LUT and filter
  kOutputXyz = 1u << 1,     // CV_32FC3 camera-frame points (z = 0: none)
  kOutputColour = 1u << 2,  // CV_8UC3 BGR registered to the depth grid
  kOutputAll = kOutputDepth | kOutputXyz | kOutputColour,
};

struct DepthPipelineOptions {
  DepthLutOptions lut;  // validity and correction switches
  bool temporal_filter = true;
  TemporalFilterOptions filter;
  unsigned outputs = kOutputAll;  // DepthOutput bits
  int colour_hole_fill = 3;       // ColourRegistration's hole fill, px along a row (0: none,
                                  // the paper's registration); depth.pipeline's default
  double colour_fallback_depth = 2.5;  // m: ColourRegistration's fallback depth for the pixels
                                       // the fill does not reach (0: they stay black)
};

class DepthPipeline {
 public:
  DepthPipeline(const CameraSpec& camera, const DepthPipelineOptions& options = {});

  // raw: CV_16UC1 on the depth grid; colour: CV_8UC3 of the RGB size (ignored, may be empty,
  // without kOutputColour). Throws std::invalid_argument on a size or type mismatch.
  void process(const cv::Mat& raw, const cv::Mat& colour);
  // The same, writing into caller-owned images (a stage's buffer pool, so emitted messages own
  // their pixels without a copy). Each requested output is (re)created only when its size or type
  // differs; outputs not requested by the options are left untouched. The filter state and the
  // member images of depth() / xyz() / colour() are not used for the outputs.
  void process_into(const cv::Mat& raw, const cv::Mat& colour, cv::Mat& depth_out, cv::Mat& xyz_out,
                    cv::Mat& colour_out);
  void reset_filter();

  const cv::Mat& depth() const { return depth_; }
  const cv::Mat& xyz() const { return xyz_; }
  const cv::Mat& colour() const { return colour_; }
  const Intrinsics& grid() const { return grid_; }
  const DepthLut& lut() const { return lut_; }
  const DepthPipelineOptions& options() const { return options_; }
  // The registration of this camera (shared: a frame's on-demand colour keeps it alive).
  const std::shared_ptr<const ColourRegistration>& registration() const { return registration_; }

 private:
  DepthPipelineOptions options_;
  Intrinsics grid_;
  DepthLut lut_;
  std::optional<TemporalDepthFilter> filter_;
  std::shared_ptr<const ColourRegistration> registration_;
  RayTable rays_;
  cv::Mat depth_, xyz_, colour_;
  std::vector<float> row_depth_;   // one row, when depth output is off
  std::vector<float> row_filled_;  // one row of hole-filled depth for the registration
  std::vector<int> row_index_;     // one row of registration indices
};

}  // namespace rgbdflow::depth

// markers.detect_cuda: markers.detect with the per-pixel half on the GPU (MarkerMaskCuda: OpenCV's
// 8-bit BGR -> HSV, the HSV range, opening and closing) and the rest on the CPU from the mask
// (MaskMarkerDetector: components, blob limits, 3D points, triangle, pose; the markers library's
// functions). The same ports and parameters as markers.detect (tests/cuda/twin_stages_test.cpp),
// the same search-window logic; the mask is computed over the whole frame once per tick and the
// window only restricts the labelling.
// Inputs:  depth  DepthFrame        xyz and bgr on the depth grid (depth.pipeline[_cuda]); the
//                                   host bgr is uploaded again (the message carries no device buffer)
// Outputs: pose   PoseMeasurement   camera frame; valid = false: no measurement this tick
// Params:  as markers.detect: h_min, h_max, s_min, s_max, v_min, v_max, kernel, close_kernel,
//          hull_centroid, border_margin, min_area, max_area, min_fill, max_aspect, triangle, tolerance,
//          max_candidates, single_blob, search_window, window_margin_px, lost_after_ticks
// Example: {"id": "markers_${camera}", "stage": "markers.detect_cuda"}
// Throws at configure when there is no CUDA device ("...; use markers.detect").
#include "detect_stage_base.hpp"  // plugins/markers/src: the CPU twin's ports, parameters, search window

#include <rgbdflow/cuda/device.hpp>
#include <rgbdflow/cuda/marker_mask_cuda.hpp>
#include <rgbdflow/cuda/mask_marker_detector.hpp>
#include <rgbdflow/plugin.hpp>

#include <memory>
#include <optional>
#include <stdexcept>
#include <string>

namespace rgbdflow::cuda {
namespace {

using markers::MarkerDetection;
using markers::MarkerDetectorOptions;

class DetectCudaStage final : public markers::DetectStageBase {
 public:
  void declare(StageSpec<markers::DetectStageOptions>& s) override {
    s.stage("markers.detect_cuda",
            "coloured markers (HSV blobs, mask on the GPU) to the robot's 3D pose, with a predicted search window");
    DetectStageBase::declare(s);
  }

 protected:
  void configure_detector(const MarkerDetectorOptions& o, const StageContext&) override {
    std::string error;
    if (device_count(&error) == 0)
      throw std::runtime_error(no_device_message("markers.detect_cuda", "markers.detect", error));
    detector_.emplace(o);  // checks the ranges and limits
    mask_options_.range = {o.range.h_min, o.range.h_max, o.range.s_min, o.range.s_max, o.range.v_min, o.range.v_max};
    mask_options_.open_size = o.filter.kernel_size;
    mask_options_.close_size = o.filter.close_size;
  }

  // The mask of the whole frame, once per tick; the window only restricts the labelling.
  void prepare(const DepthFrame& in) override {
    if (!mask_ || mask_->width() != in.bgr.cols || mask_->height() != in.bgr.rows)
      mask_ = std::make_unique<MarkerMaskCuda>(in.bgr.cols, in.bgr.rows, mask_options_);
    mask_->submit(in.bgr);
    mask_->wait();
  }

  const MarkerDetection& detect(const DepthFrame& in, const cv::Rect& window) override {
    return window.area() > 0 ? detector_->detect(mask_->mask(), in.xyz, window)
                             : detector_->detect(mask_->mask(), in.xyz);
  }

 private:
  std::optional<MaskMarkerDetector> detector_;
  MarkerMaskOptions mask_options_;
  std::unique_ptr<MarkerMaskCuda> mask_;
};

RGBDFLOW_REGISTER_STAGE(DetectCudaStage);

}  // namespace
}  // namespace rgbdflow::cuda

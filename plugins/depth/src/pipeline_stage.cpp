// depth.pipeline: the per-camera depth chain fused into one pass per pixel (paper sec. IV.A,
// eqs. 2-11): raw level -> metres with validity and sensor correction (one lookup table), the
// per-pixel temporal Kalman filter, back-projection to xyz and colour registration onto the
// depth grid. Wraps depth::DepthPipeline; the same results as the chain depth.from_raw ->
// depth.validity -> depth.correction -> depth.temporal_filter -> depth.project.
// Inputs:  frame  RgbdFrame   Kinect raw disparity on the IR grid, or fixed-point depth already
//                             registered to colour (TUM); delivered = false on dropout ticks
// Outputs: depth  DepthFrame  depth (m, 0 = invalid), xyz (camera frame), bgr on the depth grid;
//                             valid = false when the frame was not delivered
// Params:  validity        bool, default true     drop depths outside [min_depth, max_depth]
//          min_depth       number > 0, 0.8 m      lower bound of the measured depth
//          max_depth       number > 0, 4.5 m      upper bound of the measured depth
//          correction      bool, default true     apply the rig camera's depth correction
//          temporal_filter bool, default true     per-pixel Kalman filter (docs/algorithms.md §3)
//          q_abs, q_rel, gate_sigma, sigma_coeff, noise_model, pixel_model (constant_velocity|
//          random_walk), accel_sigma, velocity_sigma   its options (temporal_filter.hpp)
//          registration    bool, default true     colour registered to the depth grid (bgr)
//          colour_hole_fill int px, default 3     colour also for depth holes, from the nearest
//                                                 valid depth of the row (projection.hpp)
//          colour_fallback_depth m, default 2.5   the depth of the holes the fill does not reach
//                                                 (0: black), so blobs are found on colour
//          full_frame      bool, default false    bgr and xyz of every pixel even when every
//                                                 consumer reads regions only (see below)
// Demand-driven (docs/architecture.md): when every consumer of `depth` reads regions only
// (markers.detect), the frame carries depth and, instead of bgr and xyz, DepthFrame::regions:
// registration and back-projection computed by the consumer for the pixels it reads, bit for
// bit the full-frame values. With any consumer reading the frame whole (a recorder, a user's
// stage), bgr and xyz are computed for every pixel as before.
// Example: {"id": "depth_${camera}", "stage": "depth.pipeline", "params": {"temporal_filter": true}}
#include "depth_regions.hpp"
#include "pipeline_stage_base.hpp"

#include <rgbdflow/depth/depth_pipeline.hpp>
#include <rgbdflow/plugin.hpp>

#include <optional>

namespace rgbdflow::depth {
namespace {

class PipelineStage final : public PipelineStageBase<stage::MatPool> {
 public:
  void declare(StageSpec<PipelineStageOptions>& s) override {
    s.stage("depth.pipeline",
            "fused per-camera depth: validity, correction, temporal Kalman, xyz, colour registration");
    PipelineStageBase::declare(s);
  }

 protected:
  void make_pipeline(const CameraSpec& camera, const DepthPipelineOptions& options) override {
    pipeline_.emplace(camera, options);
  }
  void run(const cv::Mat& raw, const cv::Mat& colour, cv::Mat& depth, cv::Mat& xyz, cv::Mat& bgr) override {
    pipeline_->process_into(raw, colour, depth, xyz, bgr);
  }
  void reset_filter() override { pipeline_->reset_filter(); }
  bool regions_supported() const override { return true; }
  std::shared_ptr<const DepthRegions> regions_for(const cv::Mat& colour) override {
    return std::make_shared<const RegionProjector>(pipeline_->registration(), colour);
  }

 private:
  std::optional<DepthPipeline> pipeline_;
};

RGBDFLOW_REGISTER_STAGE(PipelineStage);

}  // namespace
}  // namespace rgbdflow::depth

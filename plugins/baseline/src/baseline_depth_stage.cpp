// baseline.depth: the per-camera depth chain of depth.pipeline written "the obvious way" (a
// reference for the benchmarks, not for use): one OpenCV call per step where OpenCV has one, the
// obvious plain loop where it has none. The stage runs BaselineDepth
// (rgbdflow/baseline/baseline_depth.hpp, which lists the steps): raw -> corrected metres by a
// 2048-entry table built once in double (disparity formula, validity bounds, correction
// polynomial), the per-pixel temporal Kalman filter (temporal_filter.hpp: eqs. 4-6 with the gate,
// or the constant-velocity pixel model) as a naive per-pixel loop, back-projection by cv::multiply + cv::merge, and colour registration
// with cv::remap INTER_NEAREST (the nearest colour pixel, as depth.pipeline) on maps computed by
// a naive per-pixel loop.
// Differences from depth.pipeline (documented in docs/performance.md):
//   - pixels without depth are black here, while depth.pipeline registers colour into those
//     within colour_hole_fill (3) px of valid depth along the row; elsewhere the registered
//     colour is depth.pipeline's (both take the nearest colour pixel; they can differ where a
//     map lands within float rounding of a pixel boundary: the maps here are computed in double);
//   - the filter's arithmetic is written out as the equations read (r = c m m m m, K = P- / s),
//     so filtered depth differs from depth.pipeline's by float rounding (about 1e-7 relative);
//   - only Kinect raw disparity on the IR grid is supported (no TUM fixed-point depth).
// Inputs:  frame  RgbdFrame   Kinect raw disparity on the IR grid and colour
// Outputs: depth  DepthFrame  depth (m, 0 = invalid), xyz, bgr on the depth grid (valid = false
//                             when the frame was not delivered)
// Params:  validity true, min_depth 0.8, max_depth 4.5, correction true, temporal_filter true,
//          q_abs 0, q_rel 0.02, gate_sigma 3, sigma_coeff 1.425e-3,
//          noise_model quantisation_aware|axial, pixel_model constant_velocity|random_walk,
//          accel_sigma, velocity_sigma, registration true: depth.pipeline's parameters
//          (the same declaration, pipeline_stage_base.hpp) without colour_hole_fill
// Example: {"id": "depth_${camera}", "stage": "baseline.depth"}
#include "pipeline_stage_base.hpp"  // plugins/depth/src: depth.pipeline's parameters

#include <rgbdflow/baseline/baseline_depth.hpp>
#include <rgbdflow/messages.hpp>
#include <rgbdflow/plugin.hpp>

#include <memory>
#include <optional>
#include <stdexcept>
#include <string>

namespace rgbdflow::baseline {
namespace {

// The options are depth.pipeline's (PipelineStageOptions; colour_hole_fill and outputs unused).
class BaselineDepthStage final : public StageOf<depth::PipelineStageOptions> {
 public:
  void declare(StageSpec<depth::PipelineStageOptions>& s) override {
    s.stage("baseline.depth",
            "depth.pipeline done the obvious way: OpenCV calls, plain loops where none (benchmark baseline)");
    s.input(frame_, "frame", "raw Kinect disparity on the IR grid and colour");
    s.output(depth_, "depth", "depth (m), xyz and colour on the depth grid");
    depth::declare_depth_chain_params(s);
    s.stateful();
    s.needs_camera();  // the rig camera's intrinsics and depth model
  }

  void configure(const depth::PipelineStageOptions& o, const StageContext& ctx) override {
    if (ctx.camera < 0) throw std::invalid_argument("baseline.depth must be a per-camera node");
    depth::DepthPipelineOptions options = o;
    depth::stage::resolve_depth_bounds(o.bounds, ctx.camera_spec(), options.lut);
    chain_.emplace(ctx.camera_spec(), options);
    registration_ = o.registration;
  }

  void process(StageIO& io) override {
    const auto frame = io.get(frame_);
    auto out = derived_message<DepthFrame>(frame);
    if (!frame || !frame->delivered || frame->depth.empty()) return io.emit(depth_, std::move(out));
    chain_->process(frame->depth, registration_ ? frame->bgr : cv::Mat(), out->depth, out->xyz, out->bgr);
    out->valid = true;
    io.emit(depth_, std::move(out));
  }

 private:
  Input<RgbdFrame> frame_;
  Output<DepthFrame> depth_;
  std::optional<BaselineDepth> chain_;
  bool registration_ = true;
};

RGBDFLOW_REGISTER_STAGE(BaselineDepthStage);

}  // namespace
}  // namespace rgbdflow::baseline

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
//          temporal_filter bool, default true     per-pixel Kalman filter (ALGORITHMS.md 3)
//          q_abs, q_rel, gate_sigma, sigma_coeff, noise_model   its options (temporal_filter.hpp)
//          registration    bool, default true     colour registered to the depth grid (bgr)
// Example: {"id": "depth_${camera}", "stage": "depth.pipeline", "params": {"temporal_filter": true}}
#include "depth_stage_util.hpp"

#include <rgbdflow/depth/depth_pipeline.hpp>
#include <rgbdflow/plugin.hpp>

#include <memory>
#include <optional>

namespace rgbdflow::depth {
namespace {

class PipelineStage final : public Stage {
 public:
  static StageInfo info() {
    StageInfo info("depth.pipeline",
                   "fused per-camera depth: validity, correction, temporal Kalman, xyz, colour registration");
    info.input<RgbdFrame>("frame", "raw Kinect disparity (or TUM fixed-point depth) and colour")
        .output<DepthFrame>("depth", "depth (m), xyz and colour on the depth grid")
        .param("validity", Param::boolean(true).describe("drop depths outside [min_depth, max_depth]"))
        .param("min_depth", Param::number(0.8).exclusive_minimum(0).describe("lowest valid measured depth, m"))
        .param("max_depth", Param::number(4.5).exclusive_minimum(0).describe("highest valid measured depth, m"))
        .param("correction", Param::boolean(true).describe(
                                 "apply the rig camera's depth correction polynomial (as a lookup table)"))
        .param("temporal_filter", Param::boolean(true).describe("per-pixel temporal Kalman filter"))
        .param("registration", Param::boolean(true).describe("register the colour onto the depth grid"));
    stage::add_filter_params(info);
    return info.stateful();
  }

  void configure(const nlohmann::json& p, const StageContext& ctx) override {
    camera_ = stage::camera_of(ctx);
    options_.lut.validity = p.at("validity").get<bool>();
    options_.lut.min_depth = p.at("min_depth").get<double>();
    options_.lut.max_depth = p.at("max_depth").get<double>();
    if (options_.lut.validity && !(options_.lut.min_depth < options_.lut.max_depth))
      throw std::invalid_argument("min_depth = " + std::to_string(options_.lut.min_depth) +
                                  ", max_depth = " + std::to_string(options_.lut.max_depth) +
                                  ". Violated constraint: min_depth < max_depth");
    options_.lut.correction = p.at("correction").get<bool>();
    options_.temporal_filter = p.at("temporal_filter").get<bool>();
    options_.filter = stage::filter_options(p, &camera_);
    options_.outputs = kOutputDepth | kOutputXyz;
    registration_ = p.at("registration").get<bool>();
    // Built now for the rig's description (checks the options); rebuilt once if the frames say
    // otherwise (a TUM recording on a Kinect rig).
    build(camera_, registration_);
  }

  void process(StageIO& io) override {
    const auto frame = io.input<RgbdFrame>(0);
    auto out = std::make_shared<DepthFrame>();
    if (frame) {
      out->stamp = frame->stamp;
      out->truth = frame->truth;
    }
    if (!frame || !frame->delivered || frame->depth.empty()) {
      io.emit(0, std::move(out));
      return;
    }
    const bool colour = registration_ && !frame->bgr.empty();
    if (!matches(*frame, colour)) build(stage::camera_for_frame(camera_, *frame), colour);
    const cv::Size size = frame->depth.size();
    out->depth = depth_pool_.acquire(size, CV_32FC1);
    out->xyz = xyz_pool_.acquire(size, CV_32FC3);
    cv::Mat unused;
    if (colour) out->bgr = bgr_pool_.acquire(size, CV_8UC3);
    pipeline_->process_into(frame->depth, colour ? frame->bgr : cv::Mat(), out->depth, out->xyz,
                            colour ? out->bgr : unused);
    out->valid = true;
    io.emit(0, std::move(out));
  }

 private:
  // The pipeline in use was built for this frame's kind, size and colour switch.
  bool matches(const RgbdFrame& f, bool colour) const {
    const bool scaled = f.depth_kind == RgbdFrame::DepthKind::kMillimetreLike;
    const Intrinsics& grid = built_for_.depth_registered ? built_for_.rgb : built_for_.ir;
    return pipeline_ && colour == built_colour_ && scaled == (built_for_.depth_scale > 0.0) &&
           f.registered == built_for_.depth_registered &&
           (!scaled || f.depth_scale <= 0.0 || f.depth_scale == built_for_.depth_scale) &&
           grid.width == f.depth.cols && grid.height == f.depth.rows &&
           (!colour || (f.bgr.cols == built_for_.rgb.width && f.bgr.rows == built_for_.rgb.height));
  }

  void build(const CameraSpec& camera, bool colour) {
    DepthPipelineOptions o = options_;
    if (colour) o.outputs |= kOutputColour;
    pipeline_.emplace(camera, o);
    built_for_ = camera;
    built_colour_ = colour;
  }

  CameraSpec camera_, built_for_;
  DepthPipelineOptions options_;
  bool registration_ = true, built_colour_ = false;
  std::optional<DepthPipeline> pipeline_;
  stage::MatPool depth_pool_, xyz_pool_, bgr_pool_;
};

RGBDFLOW_REGISTER_STAGE(PipelineStage);

}  // namespace
}  // namespace rgbdflow::depth

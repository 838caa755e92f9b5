// pipeline_stage_base.hpp: what depth.pipeline and its GPU twin depth.pipeline_cuda share, so the
// twins cannot drift apart: ports and parameters, their translation into DepthPipelineOptions,
// the choice of pipeline for each frame's kind (Kinect raw or registered fixed-point depth), and
// process() writing into pooled images. A derived stage builds its pipeline and runs it.
// Header-only: each plugin compiles its own copy (plugins have hidden visibility).
#pragma once

#include "depth_stage_util.hpp"

#include <rgbdflow/depth/depth_pipeline.hpp>

#include <memory>
#include <stdexcept>
#include <string>

namespace rgbdflow::depth {

inline StageInfo pipeline_stage_info(std::string name, std::string summary) {
  StageInfo info(std::move(name), std::move(summary));
  info.input<RgbdFrame>("frame", "raw Kinect disparity (or TUM fixed-point depth) and colour")
      .output<DepthFrame>("depth", "depth (m), xyz and colour on the depth grid")
      .param("validity", Param::boolean(true).describe("drop depths outside [min_depth, max_depth]"))
      .param("min_depth", Param::number(0.8).exclusive_minimum(0).describe("lowest valid measured depth, m"))
      .param("max_depth", Param::number(4.5).exclusive_minimum(0).describe("highest valid measured depth, m"))
      .param("correction", Param::boolean(true).describe(
                               "apply the rig camera's depth correction polynomial (as a lookup table)"))
      .param("temporal_filter", Param::boolean(true).describe("per-pixel temporal Kalman filter"))
      .param("registration", Param::boolean(true).describe("register the colour onto the depth grid"))
      .param("colour_hole_fill", stage::colour_hole_fill_param());
  stage::add_filter_params(info);
  return info.stateful();
}

// Pool: an image pool with acquire(size, type) (stage::MatPool, or a pinned one for the GPU).
template <typename Pool>
class PipelineStageBase : public Stage {
 public:
  void configure(const nlohmann::json& p, const StageContext& ctx) override {
    check_available();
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
    options_.colour_hole_fill = p.at("colour_hole_fill").get<int>();
    // Built now for the rig's description (checks the options); rebuilt once if the frames say
    // otherwise (a TUM recording on a Kinect rig).
    build(camera_, registration_);
  }

  void process(StageIO& io) override {
    const auto frame = io.input<RgbdFrame>(0);
    auto out = derived_message<DepthFrame>(frame);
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
    run(frame->depth, colour ? frame->bgr : cv::Mat(), out->depth, out->xyz, colour ? out->bgr : unused);
    out->valid = true;
    io.emit(0, std::move(out));
  }

 protected:
  // Throws when the stage cannot run here (the GPU twin: no device).
  virtual void check_available() {}
  // (Re)builds the pipeline for a camera description and options.
  virtual void make_pipeline(const CameraSpec& camera, const DepthPipelineOptions& options) = 0;
  // Runs it on one frame, writing into the given images.
  virtual void run(const cv::Mat& raw, const cv::Mat& colour, cv::Mat& depth, cv::Mat& xyz, cv::Mat& bgr) = 0;

  // Declared in the base: destroyed after the derived stage's pipeline, so nothing is still
  // written into them.
  Pool depth_pool_, xyz_pool_, bgr_pool_;

 private:
  // The pipeline in use was built for this frame's kind, size and colour switch.
  bool matches(const RgbdFrame& f, bool colour) const {
    const bool scaled = f.depth_kind == RgbdFrame::DepthKind::kMillimetreLike;
    const Intrinsics& grid = built_for_.depth_registered ? built_for_.rgb : built_for_.ir;
    return built_ && colour == built_colour_ && scaled == (built_for_.depth_scale > 0.0) &&
           f.registered == built_for_.depth_registered &&
           (!scaled || f.depth_scale <= 0.0 || f.depth_scale == built_for_.depth_scale) &&
           grid.width == f.depth.cols && grid.height == f.depth.rows &&
           (!colour || (f.bgr.cols == built_for_.rgb.width && f.bgr.rows == built_for_.rgb.height));
  }

  void build(const CameraSpec& camera, bool colour) {
    DepthPipelineOptions o = options_;
    if (colour) o.outputs |= kOutputColour;
    make_pipeline(camera, o);
    built_ = true;
    built_for_ = camera;
    built_colour_ = colour;
  }

  CameraSpec camera_, built_for_;
  DepthPipelineOptions options_;
  bool registration_ = true, built_colour_ = false, built_ = false;
};

}  // namespace rgbdflow::depth

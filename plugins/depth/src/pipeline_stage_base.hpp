// pipeline_stage_base.hpp: what depth.pipeline and its GPU twin depth.pipeline_cuda share, so the
// twins cannot drift apart: ports and parameters (declared once, bound to DepthPipelineOptions),
// the choice of pipeline for each frame's kind (Kinect raw or registered fixed-point depth), and
// process() writing into pooled images. A derived stage names itself, builds its pipeline and
// runs it. baseline.depth declares its parameters with declare_depth_chain_params() too.
// Header-only: each plugin compiles its own copy (plugins have hidden visibility).
#pragma once

#include "depth_stage_util.hpp"

#include <rgbdflow/depth/depth_pipeline.hpp>
#include <rgbdflow/stage_spec.hpp>

#include <memory>
#include <stdexcept>
#include <string>

namespace rgbdflow::depth {

// The parameters of depth.pipeline and depth.pipeline_cuda: the fused pipeline's own options
// (DepthPipelineOptions, whose defaults are the parameters' defaults) and the registration switch
// (kOutputColour, set per frame when the frame has colour). baseline.depth reads the same struct.
struct PipelineStageOptions : DepthPipelineOptions {
  bool registration = true;
  // Compute the registered colour and xyz of every pixel even when every consumer reads regions
  // only (the behaviour before demand-driven work; for benchmarks and comparisons).
  bool full_frame = false;
  // The validity bounds as the graph gives them; configure() resolves them into lut with the
  // rig camera's working range (stage::resolve_depth_bounds).
  stage::DepthBounds bounds;
};

// The parameters the twins share with baseline.depth (which has no hole fill): validity and its
// bounds, correction, the temporal filter and its options, registration.
inline void declare_depth_chain_params(StageSpec<PipelineStageOptions>& s) {
  using O = PipelineStageOptions;
  s.param("validity", &O::lut, &DepthLutOptions::validity).describe("drop depths outside [min_depth, max_depth]");
  stage::declare_depth_bounds(s, [](const O& o) { return o.lut.validity; }, &O::bounds);
  s.param("correction", &O::lut, &DepthLutOptions::correction)
      .describe("apply the rig camera's depth correction polynomial");
  s.param("temporal_filter", &O::temporal_filter).describe("per-pixel temporal Kalman filter");
  stage::declare_filter_params(s, &O::filter);
  stage::declare_registration(s, &O::registration);
}

// Ports "frame" (in) and "depth" (out) and the parameters; a derived declare() names the stage
// and calls this one. Pool: an image pool with acquire(size, type) (stage::MatPool, or a pinned
// one for the GPU).
template <typename Pool>
class PipelineStageBase : public StageOf<PipelineStageOptions> {
 public:
  void declare(StageSpec<PipelineStageOptions>& s) override {
    s.input(frame_, "frame", "raw Kinect disparity (or TUM fixed-point depth) and colour");
    s.output(depth_, "depth", "depth (m), xyz and colour on the depth grid");
    declare_depth_chain_params(s);
    stage::declare_colour_fill(s, &PipelineStageOptions::colour_hole_fill, &PipelineStageOptions::colour_fallback_depth);
    s.param("full_frame", &PipelineStageOptions::full_frame)
        .describe("registered colour and xyz of every pixel even when every consumer reads regions only");
    s.stateful();
    s.needs_camera();  // the rig camera's intrinsics and depth model
  }

  void configure(const PipelineStageOptions& o, const StageContext& ctx) override {
    camera_ = stage::camera_of(ctx);
    check_camera(camera_, ctx);
    check_available();
    options_ = static_cast<const DepthPipelineOptions&>(o);
    stage::resolve_depth_bounds(o.bounds, camera_, options_.lut);
    options_.filter.disparity = camera_.disparity;
    options_.outputs = kOutputDepth | kOutputXyz;
    registration_ = o.registration;
    // Demand-driven: when no consumer reads the frame whole (every one reads regions, or the
    // output is not connected), the full-frame registration and back-projection are left out
    // and the frame carries them on demand (DepthFrame::regions) instead. Only for frames with
    // colour; a twin without on-demand support always computes everything.
    on_demand_ = regions_supported() && !o.full_frame && !ctx.output_read_whole(depth_);
    // Built now for the rig's description (checks the options); rebuilt once if the frames say
    // otherwise (a TUM recording on a Kinect rig).
    build(camera_, registration_);
  }

  // One frame without depth (and black colour) through the chain into images of the pools, then
  // the filter forgets it: the first tick finds its buffers made and touched, and the chain's
  // code and tables used once.
  void warm_up() override {
    const Intrinsics& grid = built_for_.depth_grid();
    if (grid.width <= 0 || grid.height <= 0) return;
    const cv::Size size(grid.width, grid.height);
    const bool scaled = built_for_.depth_scale > 0.0;
    const cv::Mat raw(size, CV_16UC1, cv::Scalar(scaled ? 0 : KinectDisparityModel::kNoDisparity));
    cv::Mat depth = depth_pool_.acquire(size, CV_32FC1), xyz, bgr, unused;
    if (built_colour_ && on_demand_) {
      run(raw, cv::Mat(), depth, unused, unused);
    } else {
      xyz = xyz_pool_.acquire(size, CV_32FC3);
      cv::Mat colour;
      if (built_colour_) {
        colour = cv::Mat::zeros(built_for_.rgb.height, built_for_.rgb.width, CV_8UC3);
        bgr = bgr_pool_.acquire(size, CV_8UC3);
      }
      run(raw, colour, depth, xyz, built_colour_ ? bgr : unused);
    }
    reset_filter();
  }

  void process(StageIO& io) override {
    const auto frame = io.get(frame_);
    auto out = derived_message<DepthFrame>(frame);
    if (!frame || !frame->delivered || frame->depth.empty()) return io.emit(depth_, std::move(out));
    const bool colour = registration_ && !frame->bgr.empty();
    if (!matches(*frame, colour)) build(stage::camera_for_frame(camera_, *frame), colour);
    const cv::Size size = frame->depth.size();
    out->depth = depth_pool_.acquire(size, CV_32FC1);
    cv::Mat unused;
    if (colour && on_demand_) {
      run(frame->depth, cv::Mat(), out->depth, unused, unused);
      out->regions = regions_for(frame->bgr);
      out->valid = true;
      return io.emit(depth_, std::move(out));
    }
    out->xyz = xyz_pool_.acquire(size, CV_32FC3);
    if (colour) out->bgr = bgr_pool_.acquire(size, CV_8UC3);
    run(frame->depth, colour ? frame->bgr : cv::Mat(), out->depth, out->xyz, colour ? out->bgr : unused);
    out->valid = true;
    io.emit(depth_, std::move(out));
  }

 protected:
  // Throws when the stage cannot run this camera (the GPU twin: lens distortion), before
  // check_available so that it is reported (and testable) without the device.
  virtual void check_camera(const CameraSpec& /*camera*/, const StageContext& /*ctx*/) {}
  // Throws when the stage cannot run here (the GPU twin: no device).
  virtual void check_available() {}
  // (Re)builds the pipeline for a camera description and options.
  virtual void make_pipeline(const CameraSpec& camera, const DepthPipelineOptions& options) = 0;
  // Runs it on one frame, writing into the given images (only depth when built on demand).
  virtual void run(const cv::Mat& raw, const cv::Mat& colour, cv::Mat& depth, cv::Mat& xyz, cv::Mat& bgr) = 0;
  // Forgets the temporal filter's state (the next frame resets every pixel).
  virtual void reset_filter() = 0;
  // Whether the stage can attach on-demand colour and xyz (regions_for) instead of computing them.
  virtual bool regions_supported() const { return false; }
  // The on-demand colour and xyz of the frame just run, with its raw colour.
  virtual std::shared_ptr<const DepthRegions> regions_for(const cv::Mat& /*colour*/) { return nullptr; }

  // Declared in the base: destroyed after the derived stage's pipeline, so nothing is still
  // written into them.
  Pool depth_pool_, xyz_pool_, bgr_pool_;

 private:
  // The pipeline in use was built for this frame's kind, size and colour switch.
  bool matches(const RgbdFrame& f, bool colour) const {
    const bool scaled = f.depth_kind == RgbdFrame::DepthKind::kMillimetreLike;
    const Intrinsics& grid = built_for_.depth_grid();
    return built_ && colour == built_colour_ && scaled == (built_for_.depth_scale > 0.0) &&
           f.registered == built_for_.depth_registered &&
           (!scaled || f.depth_scale <= 0.0 || f.depth_scale == built_for_.depth_scale) && grid.width == f.depth.cols &&
           grid.height == f.depth.rows &&
           (!colour || (f.bgr.cols == built_for_.rgb.width && f.bgr.rows == built_for_.rgb.height));
  }

  void build(const CameraSpec& camera, bool colour) {
    DepthPipelineOptions o = options_;
    if (colour && on_demand_)
      o.outputs = kOutputDepth;  // registration and xyz on demand
    else if (colour)
      o.outputs |= kOutputColour;
    make_pipeline(camera, o);
    built_ = true;
    built_for_ = camera;
    built_colour_ = colour;
  }

  Input<RgbdFrame> frame_;
  Output<DepthFrame> depth_;
  CameraSpec camera_, built_for_;
  DepthPipelineOptions options_;
  bool registration_ = true, built_colour_ = false, built_ = false, on_demand_ = false;
};

}  // namespace rgbdflow::depth

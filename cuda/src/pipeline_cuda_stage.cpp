// depth.pipeline_cuda: depth.pipeline on the GPU (DepthPipelineCuda): the same ports, parameters
// and results (bit for bit), selected in a graph by its "stage" field. One CUDA stream per
// camera node, so the cameras' frames overlap on the GPU while each node waits for its own.
// Inputs:  frame  RgbdFrame   Kinect raw disparity on the IR grid, or fixed-point depth already
//                             registered to colour (TUM); delivered = false on dropout ticks
// Outputs: depth  DepthFrame  depth (m, 0 = invalid), xyz (camera frame), bgr on the depth grid
//                             (host images, as depth.pipeline); valid = false when not delivered
// Params:  as depth.pipeline: validity, min_depth, max_depth, correction, temporal_filter,
//          registration, q_abs, q_rel, gate_sigma, sigma_coeff, noise_model
// Example: {"id": "depth_${camera}", "stage": "depth.pipeline_cuda"}
// Throws at configure when there is no CUDA device ("...; use depth.pipeline").
#include "depth_stage_util.hpp"  // plugins/depth/src: the CPU twin's parameters and helpers

#include <rgbdflow/cuda/depth_pipeline_cuda.hpp>
#include <rgbdflow/cuda/device.hpp>
#include <rgbdflow/plugin.hpp>

#include <cuda_runtime_api.h>

#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace rgbdflow::cuda {
namespace {

// depth::stage::MatPool whose images are page-locked once (cudaHostRegister), so the GPU
// downloads straight into the emitted messages' pixels, asynchronously.
class PinnedMatPool {
 public:
  PinnedMatPool() = default;
  PinnedMatPool(const PinnedMatPool&) = delete;
  PinnedMatPool& operator=(const PinnedMatPool&) = delete;
  ~PinnedMatPool() {
    for (cv::Mat& m : mats_) cudaHostUnregister(m.data);
  }
  cv::Mat acquire(cv::Size size, int type) {
    for (cv::Mat& m : mats_)
      if (m.u != nullptr && m.u->refcount == 1 && m.size() == size && m.type() == type) return m;
    mats_.emplace_back(size, type);
    check(cudaHostRegister(mats_.back().data, mats_.back().total() * mats_.back().elemSize(),
                           cudaHostRegisterDefault),
          "cudaHostRegister");
    return mats_.back();
  }

 private:
  std::vector<cv::Mat> mats_;
};

class PipelineCudaStage final : public Stage {
 public:
  static StageInfo info() {
    // Same ports and parameters as depth.pipeline (tests/cuda/twin_schema_test.cpp checks it).
    StageInfo info("depth.pipeline_cuda",
                   "fused per-camera depth on the GPU: validity, correction, temporal Kalman, xyz, colour registration");
    info.input<RgbdFrame>("frame", "raw Kinect disparity (or TUM fixed-point depth) and colour")
        .output<DepthFrame>("depth", "depth (m), xyz and colour on the depth grid")
        .param("validity", Param::boolean(true).describe("drop depths outside [min_depth, max_depth]"))
        .param("min_depth", Param::number(0.8).exclusive_minimum(0).describe("lowest valid measured depth, m"))
        .param("max_depth", Param::number(4.5).exclusive_minimum(0).describe("highest valid measured depth, m"))
        .param("correction", Param::boolean(true).describe(
                                 "apply the rig camera's depth correction polynomial (as a lookup table)"))
        .param("temporal_filter", Param::boolean(true).describe("per-pixel temporal Kalman filter"))
        .param("registration", Param::boolean(true).describe("register the colour onto the depth grid"));
    depth::stage::add_filter_params(info);
    return info.stateful();
  }

  void configure(const nlohmann::json& p, const StageContext& ctx) override {
    std::string error;
    if (device_count(&error) == 0)
      throw std::runtime_error(no_device_message("depth.pipeline_cuda", "depth.pipeline", error));
    camera_ = depth::stage::camera_of(ctx);
    options_.lut.validity = p.at("validity").get<bool>();
    options_.lut.min_depth = p.at("min_depth").get<double>();
    options_.lut.max_depth = p.at("max_depth").get<double>();
    if (options_.lut.validity && !(options_.lut.min_depth < options_.lut.max_depth))
      throw std::invalid_argument("min_depth = " + std::to_string(options_.lut.min_depth) +
                                  ", max_depth = " + std::to_string(options_.lut.max_depth) +
                                  ". Violated constraint: min_depth < max_depth");
    options_.lut.correction = p.at("correction").get<bool>();
    options_.temporal_filter = p.at("temporal_filter").get<bool>();
    options_.filter = depth::stage::filter_options(p, &camera_);
    options_.outputs = depth::kOutputDepth | depth::kOutputXyz;
    registration_ = p.at("registration").get<bool>();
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
    if (!matches(*frame, colour)) build(depth::stage::camera_for_frame(camera_, *frame), colour);
    const cv::Size size = frame->depth.size();
    out->depth = depth_pool_.acquire(size, CV_32FC1);
    out->xyz = xyz_pool_.acquire(size, CV_32FC3);
    cv::Mat unused;
    if (colour) out->bgr = bgr_pool_.acquire(size, CV_8UC3);
    pipeline_->submit_into(frame->depth, colour ? frame->bgr : cv::Mat(), out->depth, out->xyz,
                           colour ? out->bgr : unused);
    pipeline_->wait();
    out->valid = true;
    io.emit(0, std::move(out));
  }

 private:
  // As depth.pipeline: the pipeline in use was built for this frame's kind, size and colour switch.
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
    depth::DepthPipelineOptions o = options_;
    if (colour) o.outputs |= depth::kOutputColour;
    pipeline_.reset();
    pipeline_ = std::make_unique<DepthPipelineCuda>(camera, o);
    built_for_ = camera;
    built_colour_ = colour;
  }

  CameraSpec camera_, built_for_;
  depth::DepthPipelineOptions options_;
  bool registration_ = true, built_colour_ = false;
  // Declared before the pipeline: destroyed after it, so no download is in flight into them.
  PinnedMatPool depth_pool_, xyz_pool_, bgr_pool_;
  std::unique_ptr<DepthPipelineCuda> pipeline_;
};

RGBDFLOW_REGISTER_STAGE(PipelineCudaStage);

}  // namespace
}  // namespace rgbdflow::cuda

// depth.pipeline_cuda: depth.pipeline on the GPU (DepthPipelineCuda): the same ports, parameters
// and results (bit for bit), selected in a graph by its "stage" field. One CUDA stream per
// camera node, so the cameras' frames overlap on the GPU while each node waits for its own.
// Inputs:  frame  RgbdFrame   Kinect raw disparity on the IR grid, or fixed-point depth already
//                             registered to colour (TUM); delivered = false on dropout ticks
// Outputs: depth  DepthFrame  depth (m, 0 = invalid), xyz (camera frame), bgr on the depth grid
//                             (host images, as depth.pipeline); valid = false when not delivered
// Params:  as depth.pipeline: validity, min_depth, max_depth, correction, temporal_filter,
//          registration, colour_hole_fill, colour_fallback_depth, q_abs, q_rel, gate_sigma, sigma_coeff, noise_model
// Example: {"id": "depth_${camera}", "stage": "depth.pipeline_cuda"}
// Throws at configure when there is no CUDA device ("...; use depth.pipeline"), and with an
// InputError naming the rig file, the camera and its distortion's JSON pointer when the camera
// has lens distortion in the depth grid or (for Kinect raw depth) the colour camera: the kernels
// have the separable pinhole rays only (checked before the device, so it is reported anywhere).
#include "pipeline_stage_base.hpp"  // plugins/depth/src: the CPU twin's ports, parameters, process()

#include <rgbdflow/cuda/depth_pipeline_cuda.hpp>
#include <rgbdflow/cuda/device.hpp>
#include <rgbdflow/error.hpp>
#include <rgbdflow/plugin.hpp>

#include <fmt/format.h>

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
    check(cudaHostRegister(mats_.back().data, mats_.back().total() * mats_.back().elemSize(), cudaHostRegisterDefault),
          "cudaHostRegister");
    return mats_.back();
  }

 private:
  std::vector<cv::Mat> mats_;
};

class PipelineCudaStage final : public depth::PipelineStageBase<PinnedMatPool> {
 public:
  void declare(StageSpec<depth::PipelineStageOptions>& s) override {
    // Same ports and parameters as depth.pipeline (tests/cuda/twin_stages_test.cpp checks it).
    s.stage("depth.pipeline_cuda",
            "fused per-camera depth on the GPU: validity, correction, temporal Kalman, xyz, colour registration");
    PipelineStageBase::declare(s);
  }

 protected:
  void check_camera(const CameraSpec& c, const StageContext& ctx) override {
    const char* lens = nullptr;  // the intrinsics whose distortion the kernels cannot apply
    if (c.depth_registered ? c.rgb.distorted() : c.ir.distorted())
      lens = c.depth_registered ? "rgb" : "ir";
    else if (!c.depth_registered && c.rgb.distorted())
      lens = "rgb";
    if (lens == nullptr) return;
    throw InputError(ctx.rig->file.string(),
                     ctx.camera >= 0 ? fmt::format("/cameras/{}/{}/distortion", ctx.camera, lens) : std::string(),
                     fmt::format("depth.pipeline_cuda does not support lens distortion (camera '{}', {} camera); use "
                                 "depth.pipeline",
                                 c.id, lens));
  }
  void check_available() override {
    std::string error;
    if (device_count(&error) == 0)
      throw std::runtime_error(no_device_message("depth.pipeline_cuda", "depth.pipeline", error));
  }
  void make_pipeline(const CameraSpec& camera, const depth::DepthPipelineOptions& options) override {
    pipeline_.reset();
    pipeline_ = std::make_unique<DepthPipelineCuda>(camera, options);
  }
  void run(const cv::Mat& raw, const cv::Mat& colour, cv::Mat& depth, cv::Mat& xyz, cv::Mat& bgr) override {
    pipeline_->submit_into(raw, colour, depth, xyz, bgr);
    pipeline_->wait();
  }
  void reset_filter() override { pipeline_->reset_filter(); }

 private:
  std::unique_ptr<DepthPipelineCuda> pipeline_;  // destroyed before the base's pinned pools
};

RGBDFLOW_REGISTER_STAGE(PipelineCudaStage);

}  // namespace
}  // namespace rgbdflow::cuda

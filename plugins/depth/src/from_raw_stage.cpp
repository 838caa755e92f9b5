// depth.from_raw: raw depth levels to metres, nothing else (the first step of the separate
// depth chain; docs/algorithms.md §1). Kinect raw disparity: z = b f / ((doff - kd) / 8) with the rig
// camera's disparity model; fixed-point depth (TUM): z = level / depth_scale. No validity bounds
// and no correction here (depth.validity, depth.correction), so every level with a positive
// disparity keeps its measured depth.
// Inputs:  frame  RgbdFrame   raw disparity or fixed-point depth; delivered = false on dropouts
// Outputs: depth  DepthFrame  depth only (m, 0 = no data); valid = false when not delivered
// Params:  (none)
// Example: {"id": "raw_${camera}", "stage": "depth.from_raw"}
#include "depth_stage_util.hpp"

#include <rgbdflow/plugin.hpp>

#include <memory>
#include <optional>

namespace rgbdflow::depth {
namespace {

class FromRawStage final : public StageOf<> {
 public:
  void declare(StageSpec<NoOptions>& s) override {
    s.stage("depth.from_raw", "raw Kinect disparity or fixed-point depth to metres (no bounds, no correction)");
    s.input(frame_, "frame", "raw disparity (or TUM fixed-point depth)");
    s.output(depth_, "depth", "measured depth, m (0 = no data); xyz and bgr empty");
    s.stateful();  // serial: owns an image pool
    s.needs_camera();  // the rig camera's intrinsics and depth model
  }

  void configure(const NoOptions&, const StageContext& ctx) override { camera_ = stage::camera_of(ctx); }

  void process(StageIO& io) override {
    const auto frame = io.get(frame_);
    auto out = derived_message<DepthFrame>(frame);
    if (frame && frame->delivered && !frame->depth.empty()) {
      const CameraSpec cam = stage::camera_for_frame(camera_, *frame);
      if (!lut_ || cam.depth_scale != scale_) {
        lut_ = DepthLut::for_camera(cam, {false, 0.8, 4.5, false});
        scale_ = cam.depth_scale;
      }
      out->depth = pool_.acquire(frame->depth.size(), CV_32FC1);
      lut_->apply(frame->depth, out->depth);
      out->valid = true;
    }
    io.emit(depth_, std::move(out));
  }

 private:
  Input<RgbdFrame> frame_;
  Output<DepthFrame> depth_;
  CameraSpec camera_;
  std::optional<DepthLut> lut_;
  double scale_ = -1.0;
  stage::MatPool pool_;
};

RGBDFLOW_REGISTER_STAGE(FromRawStage);

}  // namespace
}  // namespace rgbdflow::depth

// depth.project: back-projection of depth to camera-frame points and colour registration onto
// the depth grid (paper eqs. 7-11, with the RGB camera's own intrinsics; projection.hpp). The
// depth grid is the IR camera's for Kinect raw data and the colour camera's for registered depth
// (TUM), where registration is the identity. Nearest-pixel colour; black where the point
// projects outside the colour image; pixels without depth are registered with the nearest valid
// depth of their row within colour_hole_fill pixels, else at colour_fallback_depth.
// Inputs:  depth  DepthFrame  depth, m (0 = none)
//          frame  RgbdFrame   (optional) the camera frame whose colour is registered
// Outputs: depth  DepthFrame  depth (shared, not copied), xyz, bgr (empty without `frame` or
//                             with registration off)
// Params:  registration      bool, default true
//          colour_hole_fill  int px, default 3: colour for depth holes from the nearest valid
//                            depth of the row (projection.hpp); 0: off
//          colour_fallback_depth  m, default 2.5: the depth of the holes the fill does not
//                            reach; 0 leaves them black
// Example: {"id": "proj_${camera}", "stage": "depth.project"}
#include "depth_kernels.hpp"
#include "depth_stage_util.hpp"

#include <rgbdflow/depth/projection.hpp>
#include <rgbdflow/plugin.hpp>

#include <memory>
#include <optional>

namespace rgbdflow::depth {
namespace {

// depth.project's parameters: the registration switch (on, as depth.pipeline's) and the hole fill
// (DepthPipelineOptions' default).
struct ProjectOptions {
  bool registration = true;
  int colour_hole_fill = DepthPipelineOptions{}.colour_hole_fill;
  double colour_fallback_depth = DepthPipelineOptions{}.colour_fallback_depth;
};

class ProjectStage final : public StageOf<ProjectOptions> {
 public:
  void declare(StageSpec<ProjectOptions>& s) override {
    s.stage("depth.project", "back-project depth to xyz and register the colour onto the depth grid");
    s.input(in_, "depth", "depth, m (0 = none)");
    s.optional_input(frame_, "frame", "the camera frame whose colour is registered");
    s.output(out_, "depth", "depth with xyz and registered bgr");
    stage::declare_registration(s, &ProjectOptions::registration);
    stage::declare_colour_fill(s, &ProjectOptions::colour_hole_fill, &ProjectOptions::colour_fallback_depth);
    s.stateful();  // serial: owns image pools
    s.needs_camera();  // the rig camera's intrinsics and depth model
  }

  void configure(const ProjectOptions& o, const StageContext& ctx) override {
    camera_ = stage::camera_of(ctx);
    registration_ = o.registration;
    hole_fill_ = o.colour_hole_fill;
    fallback_ = o.colour_fallback_depth;
  }

  void process(StageIO& io) override {
    const auto in = io.get(in_);
    const auto frame = io.get(frame_);
    auto out = derived_message<DepthFrame>(in);
    if (!in || !in->valid || in->depth.empty()) return io.emit(out_, std::move(out));
    const bool registered = frame ? frame->registered : camera_.depth_registered;
    CameraSpec cam = frame ? stage::camera_for_frame(camera_, *frame) : camera_;
    cam.depth_registered = registered;
    const Intrinsics& grid = registered ? cam.rgb : cam.ir;
    if (grid.width != in->depth.cols || grid.height != in->depth.rows)
      throw std::invalid_argument("depth.project: depth is " + std::to_string(in->depth.cols) + "x" +
                                  std::to_string(in->depth.rows) + ", the camera's depth grid " +
                                  std::to_string(grid.width) + "x" + std::to_string(grid.height));
    const bool colour = registration_ && frame && frame->delivered && !frame->bgr.empty();
    if (colour && (frame->bgr.type() != CV_8UC3 || !frame->bgr.isContinuous()))
      throw std::invalid_argument("depth.project: colour must be a continuous CV_8UC3 image");
    if (!rays_ || registered != built_registered_ || (colour && !registration_for(cam))) {
      registration_map_.emplace(grid, cam.rgb, cam.ir_to_rgb, registered, hole_fill_, static_cast<float>(fallback_));
      rays_.emplace(registration_map_->rays());
      built_registered_ = registered;
      index_.assign(grid.width, -1);
      filled_.assign(grid.width, 0.0f);
    }
    const cv::Mat& depth = in->depth;
    out->depth = depth;
    out->xyz = xyz_pool_.acquire(depth.size(), CV_32FC3);
    if (colour) out->bgr = bgr_pool_.acquire(depth.size(), CV_8UC3);
    for (int v = 0; v < depth.rows; ++v) {
      const float* z = depth.ptr<float>(v);
      detail::back_project_table_row(*rays_, v, z, out->xyz.ptr<float>(v), depth.cols);
      if (colour) {
        registration_map_->row_indices(v, z, filled_.data(), index_.data());
        detail::gather_row(frame->bgr.data, index_.data(), out->bgr.ptr<std::uint8_t>(v), depth.cols,
                           frame->bgr.cols * frame->bgr.rows - 1);
      }
    }
    out->valid = true;
    io.emit(out_, std::move(out));
  }

 private:
  bool registration_for(const CameraSpec& cam) const {
    return registration_map_ && registration_map_->rgb_width() == cam.rgb.width &&
           registration_map_->rgb_height() == cam.rgb.height;
  }

  Input<DepthFrame> in_;
  Input<RgbdFrame> frame_;
  Output<DepthFrame> out_;
  CameraSpec camera_;
  bool registration_ = true, built_registered_ = false;
  int hole_fill_ = 3;
  double fallback_ = 2.5;
  std::optional<RayTable> rays_;
  std::optional<ColourRegistration> registration_map_;
  std::vector<int> index_;
  std::vector<float> filled_;
  stage::MatPool xyz_pool_, bgr_pool_;
};

RGBDFLOW_REGISTER_STAGE(ProjectStage);

}  // namespace
}  // namespace rgbdflow::depth

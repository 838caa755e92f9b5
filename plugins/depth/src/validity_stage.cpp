// depth.validity: keeps depths inside the sensor's working range (docs/algorithms.md §1: 0.8-4.5 m),
// 0 elsewhere. Applied to the MEASURED depth (before depth.correction), as depth.pipeline does.
// The bounds are turned into the smallest and largest measured level depth that pass (in
// double precision, like the fused pipeline's table), so on measured depths the result equals
// the pipeline's bit for bit; other depths are compared with those bounds.
// Inputs:  depth  DepthFrame  depth (m, 0 = none)
// Outputs: depth  DepthFrame  depth with out-of-range pixels set to 0 (xyz, bgr dropped)
// Params:  min_depth  number > 0;  max_depth  number > 0 (default: the rig camera's working_range,
//          else 0.8 m and 4.5 m)
// Example: {"id": "valid_${camera}", "stage": "depth.validity", "params": {"max_depth": 4.0}}
#include "depth_stage_util.hpp"

#include <rgbdflow/plugin.hpp>

#include <limits>
#include <memory>

namespace rgbdflow::depth {
namespace {

// The bounds as depth.pipeline's (stage::DepthBounds, resolved with the rig camera's working range).
class ValidityStage final : public StageOf<stage::DepthBounds> {
 public:
  void declare(StageSpec<stage::DepthBounds>& s) override {
    s.stage("depth.validity", "zero depths outside [min_depth, max_depth] (the sensor's working range)");
    s.input(in_, "depth", "measured depth, m");
    s.output(out_, "depth", "depth inside the range, 0 elsewhere");
    // The bounds and the rule min_depth < max_depth; this stage always applies them.
    stage::declare_depth_bounds(s, [](const stage::DepthBounds&) { return true; });
    s.stateful();                    // serial: owns an image pool
    s.needs_camera();  // the rig camera's intrinsics and depth model
  }

  void configure(const stage::DepthBounds& b, const StageContext& ctx) override {
    const CameraSpec cam = stage::camera_of(ctx);
    DepthLutOptions o;
    stage::resolve_depth_bounds(b, cam, o);
    const double lo = o.min_depth, hi = o.max_depth;
    // Float bounds that select exactly the levels whose double depth lies in [lo, hi].
    const stage::LevelMap levels(cam);
    lo_ = std::numeric_limits<float>::infinity();
    hi_ = 0.0f;
    const auto table = levels.measured().table();
    for (std::size_t l = 0; l < table.size(); ++l) {
      const double z = cam.depth_scale > 0.0 ? l / cam.depth_scale : cam.disparity.depth(static_cast<int>(l));
      if (!(table[l] > 0.0f) || z < lo || z > hi) continue;
      lo_ = std::min(lo_, table[l]);
      hi_ = std::max(hi_, table[l]);
    }
    if (!(lo_ <= hi_)) lo_ = static_cast<float>(lo), hi_ = static_cast<float>(hi);
  }

  void process(StageIO& io) override {
    const auto in = io.get(in_);
    auto out = derived_message<DepthFrame>(in);
    if (in && in->valid && !in->depth.empty()) {
      out->depth = pool_.acquire(in->depth.size(), CV_32FC1);
      const float lo = lo_, hi = hi_;
      for (int v = 0; v < in->depth.rows; ++v) {
        const float* z = in->depth.ptr<float>(v);
        float* o = out->depth.ptr<float>(v);
        for (int u = 0; u < in->depth.cols; ++u) o[u] = (z[u] >= lo) & (z[u] <= hi) ? z[u] : 0.0f;
      }
      out->valid = true;
    }
    io.emit(out_, std::move(out));
  }

 private:
  Input<DepthFrame> in_;
  Output<DepthFrame> out_;
  float lo_ = 0, hi_ = 0;
  stage::MatPool pool_;
};

RGBDFLOW_REGISTER_STAGE(ValidityStage);

}  // namespace
}  // namespace rgbdflow::depth

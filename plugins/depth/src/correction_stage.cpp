// depth.correction: the sensor's systematic depth error removed, z_cor = z - f(z) with the rig
// camera's DepthCorrection (paper sec. IV.A, Table 2; f a Chebyshev series fitted by
// `rgbdflow calibrate-depth`). Measured depths (values of a raw level) are looked up in a table
// over the levels, the same table depth.pipeline uses; any other depth (after a filter) is
// corrected by evaluating the series. Results <= 0 become 0. Without a correction in the rig
// the input passes through unchanged (no copy).
// Inputs:  depth  DepthFrame  measured depth, m (0 = none)
// Outputs: depth  DepthFrame  corrected depth (xyz, bgr dropped)
// Params:  (none: the polynomial is the rig camera's `correction`)
// Example: {"id": "corr_${camera}", "stage": "depth.correction"}
#include "depth_stage_util.hpp"

#include <rgbdflow/plugin.hpp>

#include <memory>
#include <optional>

namespace rgbdflow::depth {
namespace {

class CorrectionStage final : public StageOf<> {
 public:
  void declare(StageSpec<NoOptions>& s) override {
    s.stage("depth.correction", "remove the sensor's systematic depth error (rig camera's correction polynomial)");
    s.input(in_, "depth", "measured depth, m");
    s.output(out_, "depth", "corrected depth, m (0 = none)");
    s.stateful();  // serial: owns an image pool
    s.needs_camera();  // the rig camera's intrinsics and depth model
  }

  void configure(const NoOptions&, const StageContext& ctx) override {
    camera_ = stage::camera_of(ctx);
    if (!camera_.correction.enabled()) return;
    levels_.emplace(camera_);
    corrected_ = DepthLut::for_camera(camera_, {false, 0.8, 4.5, true});
  }

  void process(StageIO& io) override {
    const auto in = io.get(in_);
    auto out = derived_message<DepthFrame>(in);
    if (in && in->valid && !in->depth.empty()) {
      out->valid = true;
      if (!levels_) {
        out->depth = in->depth;  // immutable: shared, not copied
      } else {
        out->depth = pool_.acquire(in->depth.size(), CV_32FC1);
        const DepthCorrection& corr = camera_.correction;
        for (int v = 0; v < in->depth.rows; ++v) {
          const float* z = in->depth.ptr<float>(v);
          float* o = out->depth.ptr<float>(v);
          for (int u = 0; u < in->depth.cols; ++u) {
            if (!(z[u] > 0.0f)) {
              o[u] = 0.0f;
              continue;
            }
            const int level = levels_->level_of(z[u]);
            if (level >= 0) {
              o[u] = corrected_->at(static_cast<std::uint32_t>(level));
            } else {
              const double c = corr.corrected(z[u]);
              o[u] = c > 0.0 ? static_cast<float>(c) : 0.0f;
            }
          }
        }
      }
    }
    io.emit(out_, std::move(out));
  }

 private:
  Input<DepthFrame> in_;
  Output<DepthFrame> out_;
  CameraSpec camera_;
  std::optional<stage::LevelMap> levels_;
  std::optional<DepthLut> corrected_;
  stage::MatPool pool_;
};

RGBDFLOW_REGISTER_STAGE(CorrectionStage);

}  // namespace
}  // namespace rgbdflow::depth

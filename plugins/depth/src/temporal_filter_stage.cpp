// depth.temporal_filter: per-pixel temporal Kalman filter on depth (paper eqs. 2-6 with the
// process noise, measurement variance from the noise model and innovation gate of
// docs/algorithms.md §3; by default each pixel also carries its depth rate, so ramps are followed
// without lag). Static surfaces are smoothed (about 2.4x lower temporal std at 3 m with the
// defaults, 3.8x with the paper's random walk); a pixel whose measurement leaves the gate, or turns invalid, resets to it, so moving
// surfaces are followed at once. The state per pixel lives in the stage; a tick without a
// frame keeps it.
// Inputs:  depth  DepthFrame  depth, m (0 = none)
// Outputs: depth  DepthFrame  filtered depth (xyz, bgr dropped: they would be stale)
// Params:  q_abs 0 m^2, q_rel 0.02, gate_sigma 3, sigma_coeff 1.425e-3 /m,
//          noise_model quantisation_aware|axial, pixel_model constant_velocity|random_walk,
//          accel_sigma 5e-4 m/frame^2, velocity_sigma 0.02 m/frame   (temporal_filter.hpp)
// Example: {"id": "tkf_${camera}", "stage": "depth.temporal_filter", "params": {"q_rel": 0.02}}
#include "depth_stage_util.hpp"

#include <rgbdflow/plugin.hpp>

#include <memory>
#include <optional>

namespace rgbdflow::depth {
namespace {

// The parameters are TemporalFilterOptions' (depth.pipeline's filter has the same).
class TemporalFilterStage final : public StageOf<TemporalFilterOptions> {
 public:
  void declare(StageSpec<TemporalFilterOptions>& s) override {
    s.stage("depth.temporal_filter",
            "per-pixel temporal Kalman filter on depth with process noise and innovation gate");
    s.input(in_, "depth", "depth, m (0 = none)");
    s.output(out_, "depth", "filtered depth, m");
    stage::declare_filter_params(s);
    s.stateful();
    s.needs_camera();  // the rig camera's intrinsics and depth model
  }

  void configure(const TemporalFilterOptions& o, const StageContext& ctx) override {
    options_ = o;
    options_.disparity = stage::camera_of(ctx).disparity;
    KalmanCoefficients::from(options_);  // checks the options now
  }

  void process(StageIO& io) override {
    const auto in = io.get(in_);
    auto out = derived_message<DepthFrame>(in);
    if (in && in->valid && !in->depth.empty()) {
      if (!filter_ || filter_->state().size() != in->depth.size())
        filter_.emplace(in->depth.cols, in->depth.rows, options_);
      out->depth = pool_.acquire(in->depth.size(), CV_32FC1);
      filter_->update(in->depth, out->depth);
      out->valid = true;
    }
    io.emit(out_, std::move(out));
  }

 private:
  Input<DepthFrame> in_;
  Output<DepthFrame> out_;
  TemporalFilterOptions options_;
  std::optional<TemporalDepthFilter> filter_;
  stage::MatPool pool_;
};

RGBDFLOW_REGISTER_STAGE(TemporalFilterStage);

}  // namespace
}  // namespace rgbdflow::depth

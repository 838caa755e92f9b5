// baseline.markers: markers.detect written "the obvious way" (a reference for the benchmarks),
// the stage running BaselineMarkers (rgbdflow/baseline/baseline_markers.hpp): every frame
// searched in full, one OpenCV call per step: cvtColor BGR2HSV, inRange, erode, dilate
// (opening), dilate, erode (closing), connectedComponentsWithStats with OpenCV's default
// algorithm, then the same blob acceptance (area, fill, aspect), convex-hull centroid, 3D point
// (markers::marker_from_blob), triangle selection and pose as markers.detect, through the
// markers library. Differences from markers.detect: no search window (each frame is a full-frame
// search), and no hue wrap-around (h_min <= h_max is required).
// Inputs:  depth  DepthFrame        xyz and bgr on the depth grid
// Outputs: pose   PoseMeasurement   camera frame; valid = false: no measurement this tick
// Params:  h_min 20, h_max 40, s_min 100, s_max 255, v_min 40, v_max 255; kernel 3;
//          close_kernel 3; hull_centroid true; border_margin 2; min_area 12; max_area 40000; min_fill 0.35;
//          max_aspect 3; tolerance 0.05; max_candidates 10 (as markers.detect)
// Example: {"id": "markers_${camera}", "stage": "baseline.markers"}
#include <rgbdflow/baseline/baseline_markers.hpp>
#include <rgbdflow/markers/marker_stage.hpp>
#include <rgbdflow/messages.hpp>
#include <rgbdflow/plugin.hpp>

#include <memory>
#include <optional>
#include <string>

namespace rgbdflow::baseline {
namespace {

class BaselineMarkersStage final : public StageOf<markers::MarkerDetectorOptions> {
 public:
  using Options = markers::MarkerDetectorOptions;
  void declare(StageSpec<Options>& s) override {
    s.stage("baseline.markers", "markers.detect done with one OpenCV call per step, full frame (benchmark baseline)");
    s.input(depth_, "depth", "xyz and colour registered on the depth grid");
    s.output(pose_, "pose", "robot pose in the camera frame (valid = false: no measurement)");
    s.stateful();
    markers::declare_detector_params(s);
    s.rule("/h_max", "h_min <= h_max, s_min <= s_max, v_min <= v_max (cv::inRange: no hue wrap-around)",
           [](const Options& o) {
             return o.range.h_min <= o.range.h_max && o.range.s_min <= o.range.s_max && o.range.v_min <= o.range.v_max;
           });
  }

  void configure(const Options& o, const StageContext&) override { search_.emplace(o); }

  void process(StageIO& io) override {
    const auto in = io.get(depth_);
    auto out = derived_message<PoseMeasurement>(in);
    if (!in || !in->valid || in->xyz.empty() || in->bgr.empty()) return io.emit(pose_, std::move(out));
    markers::fill_pose_measurement(search_->detect(in->bgr, in->xyz), *out);
    io.emit(pose_, std::move(out));
  }

 private:
  Input<DepthFrame> depth_;
  Output<PoseMeasurement> pose_;
  std::optional<BaselineMarkers> search_;
};

RGBDFLOW_REGISTER_STAGE(BaselineMarkersStage);

}  // namespace
}  // namespace rgbdflow::baseline

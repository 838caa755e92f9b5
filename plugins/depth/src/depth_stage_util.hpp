// Helpers shared by the depth stages (plugins/depth/src/*_stage.cpp): the image pool that lets a
// stage emit images without allocating per frame, the declarations of the parameters several
// depth stages share (bound to the algorithm options), and the recovery of a raw level from a
// measured depth.
#pragma once

#include <rgbdflow/depth/depth_lut.hpp>
#include <rgbdflow/depth/depth_pipeline.hpp>
#include <rgbdflow/depth/temporal_filter.hpp>
#include <rgbdflow/messages.hpp>
#include <rgbdflow/rig.hpp>
#include <rgbdflow/stage_spec.hpp>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include <cmath>
#include <cstdint>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace rgbdflow::depth::stage {

// Images handed out to emitted messages and taken back once every message holding them is gone
// (OpenCV reference count back to 1: only the pool holds it). The pool grows to the number of
// ticks in flight downstream (bounded by the executor's in-flight limit) and then stops
// allocating. Not thread-safe: owned by a serial (stateful) stage.
class MatPool {
 public:
  cv::Mat acquire(cv::Size size, int type) {
    for (cv::Mat& m : mats_)
      if (m.u != nullptr && m.u->refcount == 1 && m.size() == size && m.type() == type) return m;
    mats_.emplace_back(size, type);
    return mats_.back();
  }
  std::size_t size() const { return mats_.size(); }

 private:
  std::vector<cv::Mat> mats_;
};

// The field a path of member pointers leads to from a stage's options (no path: the options).
template <typename O, typename... Path>
const auto& at_path(const O& o, Path... path) {
  if constexpr (sizeof...(Path) == 0) {
    return o;
  } else {
    return spec_detail::field_at(o, path...);
  }
}

// Each parameter below is declared once for every depth stage that has it; `path` leads from the
// stage's options to the algorithm options holding the field (their defaults are the parameters').

// The colour registration switch, shared by depth.pipeline, its GPU twin, baseline.depth and
// depth.project; `path` leads to a bool.
template <typename O, typename... Path>
void declare_registration(StageSpec<O>& s, Path... path) {
  s.param("registration", path...).describe("register the colour onto the depth grid");
}

// The colour registration's fill of pixels without depth (projection.hpp), shared by
// depth.pipeline, its GPU twin and depth.project: the hole fill (an int, px) and the fallback
// depth (a double, m) of the options struct T (defaults DepthPipelineOptions').
template <typename O, typename T>
void declare_colour_fill(StageSpec<O>& s, int T::*hole_fill, double T::*fallback_depth) {
  s.param("colour_hole_fill", hole_fill)
      .minimum(0)
      .maximum(32)
      .describe(
          "register colour into depth holes: a pixel without depth takes the depth of the nearest valid "
          "pixel of its row at most this many pixels away (0: off); the depth keeps its holes");
  s.param("colour_fallback_depth", fallback_depth)
      .minimum(0)
      .maximum(20)
      .describe(
          "depth, m, at which the pixels without depth that the hole fill does not reach are registered, so that "
          "markers are segmented on colour whether or not they have depth (0: those pixels stay black)");
}

// The validity bounds on the measured depth as a graph gives them, shared by depth.pipeline, its
// GPU twin, baseline.depth and depth.validity. A bound the graph leaves out is the rig camera's
// ("working_range", CameraSpec::min_depth/max_depth), else DepthLutOptions' (0.8 m, 4.5 m):
// resolve_depth_bounds() at configure.
struct DepthBounds {
  std::optional<double> min_depth, max_depth;
};

// validity_of(options): whether the stage applies the bounds (the rule holds only then, as
// resolve_depth_bounds checks); path leads to the DepthBounds.
template <typename O, typename Validity, typename... Path>
void declare_depth_bounds(StageSpec<O>& s, Validity validity_of, Path... path) {
  s.param("min_depth", path..., &DepthBounds::min_depth)
      .exclusive_minimum(0)
      .describe("lowest valid measured depth, m (default: the rig camera's working_range, else 0.8)");
  s.param("max_depth", path..., &DepthBounds::max_depth)
      .exclusive_minimum(0)
      .describe("highest valid measured depth, m (default: the rig camera's working_range, else 4.5)");
  // Checked here when the graph gives both (validate knows no camera); a bound against the rig
  // camera's working range is checked when the stage is configured (resolve_depth_bounds).
  s.rule("/min_depth", "min_depth < max_depth", [=](const O& o) {
    const DepthBounds& b = at_path(o, path...);
    return !validity_of(o) || !b.min_depth || !b.max_depth || *b.min_depth < *b.max_depth;
  });
}

// The bounds in `lut`: the graph's, else the camera's working range, else lut's own defaults.
// Throws when they cross while validity is on (a graph bound against the rig's); the executor
// names the node.
inline void resolve_depth_bounds(const DepthBounds& b, const CameraSpec& camera, DepthLutOptions& lut) {
  lut.min_depth = b.min_depth.value_or(camera.min_depth > 0.0 ? camera.min_depth : lut.min_depth);
  lut.max_depth = b.max_depth.value_or(camera.max_depth > 0.0 ? camera.max_depth : lut.max_depth);
  if (lut.validity && !(lut.min_depth < lut.max_depth)) {
    std::ostringstream m;
    m << "min_depth = " << lut.min_depth << " m, max_depth = " << lut.max_depth << " m (the graph's, or camera "
      << camera.id << "'s working_range in the rig). Violated constraint: min_depth < max_depth";
    throw std::invalid_argument(m.str());
  }
}

// The per-pixel temporal filter's options (TemporalFilterOptions), shared by depth.pipeline, its
// GPU twin, baseline.depth and depth.temporal_filter. The disparity model is the camera's, not a
// parameter.
template <typename O, typename... Path>
void declare_filter_params(StageSpec<O>& s, Path... path) {
  using F = TemporalFilterOptions;
  s.param("q_abs", path..., &F::q_abs).minimum(0).describe("absolute process noise per frame, m^2");
  s.param("q_rel", path..., &F::q_rel)
      .minimum(0)
      .describe("process noise per frame as a fraction of the measurement variance r");
  s.param("gate_sigma", path..., &F::gate_sigma)
      .exclusive_minimum(0)
      .describe("innovation gate in standard deviations; beyond it a pixel resets");
  s.param("sigma_coeff", path..., &F::sigma_coeff)
      .exclusive_minimum(0)
      .describe("k of sigma_z = k z^2, 1/m (Khoshelham & Elberink 2012)");
  s.choice("noise_model",
           Choices<DepthNoiseModel>{{"quantisation_aware", DepthNoiseModel::kQuantisationAware},
                                    {"axial", DepthNoiseModel::kAxial}},
           path..., &F::noise)
      .describe("measurement variance: k^2 z^4 (+ dz^2 / 12 when quantisation_aware)");
  s.choice("pixel_model",
           Choices<PixelMotionModel>{{"random_walk", PixelMotionModel::kRandomWalk},
                                     {"constant_velocity", PixelMotionModel::kConstantVelocity}},
           path..., &F::model)
      .describe("per-pixel model: random_walk (the paper's; q_abs, q_rel) or constant_velocity (depth and its "
                "rate; accel_sigma, velocity_sigma), which follows a depth ramp without lag");
  s.param("accel_sigma", path..., &F::accel_sigma)
      .exclusive_minimum(0)
      .describe("constant_velocity: std of the depth rate's change per frame, m/frame^2");
  s.param("velocity_sigma", path..., &F::velocity_sigma)
      .exclusive_minimum(0)
      .describe("constant_velocity: std of the depth rate after a reset, m/frame");
}

// The camera a depth stage works on: a per-camera node's, the one a node outside per_camera
// names, or the rig's only camera (graph validation refuses a node without one: the stages
// declare needs_camera()).
inline CameraSpec camera_of(const StageContext& ctx) { return ctx.camera_spec(); }

// The camera as a frame describes its depth: a recording in fixed-point depth (TUM) overrides a
// rig that says raw Kinect disparity, and the other way round.
inline CameraSpec camera_for_frame(CameraSpec c, const RgbdFrame& f) {
  if (f.depth_kind == RgbdFrame::DepthKind::kMillimetreLike) {
    c.depth_scale = f.depth_scale > 0.0 ? f.depth_scale : (c.depth_scale > 0.0 ? c.depth_scale : 5000.0);
  } else {
    c.depth_scale = 0.0;
  }
  c.depth_registered = f.registered;
  if (f.registered && (c.rgb.width != f.depth.cols || c.rgb.height != f.depth.rows)) {
    c.rgb.width = f.depth.cols;
    c.rgb.height = f.depth.rows;
  }
  return c;
}

// Maps a measured depth (a value of the camera's level table without validity or correction,
// as depth.from_raw produces) back to its raw level, so per-level operations stay table lookups
// and give exactly the fused pipeline's values. Depths that are no level value (after the
// temporal filter, say) report -1 and the caller computes them directly.
class LevelMap {
 public:
  explicit LevelMap(const CameraSpec& camera)
      : measured_(DepthLut::for_camera(camera, {false, 0.8, 4.5, false})),
        scaled_(camera.depth_scale > 0.0),
        scale_(camera.depth_scale),
        doff_(camera.disparity.doff),
        bf8_(8.0 * camera.disparity.baseline * camera.disparity.focal) {}

  int level_of(float z) const {
    if (!(z > 0.0f)) return -1;
    const double level = scaled_ ? z * scale_ : doff_ - bf8_ / z;
    const long l = std::lround(level);
    if (l < 0 || l > static_cast<long>(measured_.last_index())) return -1;
    return measured_.at(static_cast<std::uint32_t>(l)) == z ? static_cast<int>(l) : -1;
  }
  const DepthLut& measured() const { return measured_; }

 private:
  DepthLut measured_;
  bool scaled_;
  double scale_, doff_, bf8_;
};

}  // namespace rgbdflow::depth::stage

// Helpers shared by the depth stages (plugins/depth/src/*_stage.cpp): the image pool that lets a
// stage emit images without allocating per frame, the conversion of stage parameters to the
// algorithm options, and the recovery of a raw level from a measured depth.
#pragma once

#include <rgbdflow/depth/depth_lut.hpp>
#include <rgbdflow/depth/depth_pipeline.hpp>
#include <rgbdflow/depth/temporal_filter.hpp>
#include <rgbdflow/messages.hpp>
#include <rgbdflow/rig.hpp>
#include <rgbdflow/stage.hpp>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include <cmath>
#include <cstdint>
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

// The colour registration's hole fill (projection.hpp), shared by depth.pipeline, its GPU twin
// and depth.project.
inline Param colour_hole_fill_param() {
  return Param::integer(DepthPipelineOptions{}.colour_hole_fill).minimum(0).maximum(32).describe(
      "register colour into depth holes: a pixel without depth takes the depth of the nearest valid "
      "pixel of its row at most this many pixels away (0: holes stay black); the depth keeps its holes");
}

// Parameters of the per-pixel temporal filter, shared by depth.pipeline and depth.temporal_filter.
inline StageInfo& add_filter_params(StageInfo& info) {
  return info
      .param("q_abs", Param::number(0.0).minimum(0).describe("absolute process noise per frame, m^2"))
      .param("q_rel", Param::number(0.02).minimum(0).describe(
                          "process noise per frame as a fraction of the measurement variance r"))
      .param("gate_sigma", Param::number(3.0).exclusive_minimum(0).describe(
                               "innovation gate in standard deviations; beyond it a pixel resets"))
      .param("sigma_coeff", Param::number(1.425e-3).exclusive_minimum(0).describe(
                                "k of sigma_z = k z^2, 1/m (Khoshelham & Elberink 2012)"))
      .param("noise_model", Param::string_enum({"quantisation_aware", "axial"}, "quantisation_aware")
                                .describe("measurement variance: k^2 z^4 (+ dz^2 / 12 when quantisation_aware)"));
}

inline TemporalFilterOptions filter_options(const nlohmann::json& p, const CameraSpec* camera) {
  TemporalFilterOptions o;
  o.q_abs = p.at("q_abs").get<double>();
  o.q_rel = p.at("q_rel").get<double>();
  o.gate_sigma = p.at("gate_sigma").get<double>();
  o.sigma_coeff = p.at("sigma_coeff").get<double>();
  o.noise = p.at("noise_model").get<std::string>() == "axial" ? DepthNoiseModel::kAxial
                                                              : DepthNoiseModel::kQuantisationAware;
  if (camera != nullptr) o.disparity = camera->disparity;
  return o;
}

// The camera of a per-camera node, or a default Kinect when the node is not per camera (a
// single-camera graph without a rig).
inline CameraSpec camera_of(const StageContext& ctx) {
  if (ctx.camera >= 0) return ctx.camera_spec();
  CameraSpec c;
  c.ir = {640, 480, 594.21, 591.04, 339.31, 242.74};
  c.rgb = {640, 480, 529.22, 525.56, 328.94, 267.48};
  return c;
}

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

// rgbdflow/markers/marker_stage.hpp: the parameters of MarkerDetectorOptions as stage
// parameters, declared once for every stage that detects markers (markers.detect, its GPU twin
// markers.detect_cuda and baseline.markers). Header-only, for stage code (it needs the SDK's
// stage_spec.hpp); the defaults are MarkerDetectorOptions' own.
#pragma once

#include <rgbdflow/markers/marker_detector.hpp>
#include <rgbdflow/messages.hpp>
#include <rgbdflow/stage_spec.hpp>

#include <concepts>
#include <stdexcept>
#include <string>

namespace rgbdflow {

// The marker triangle as a parameter: the (x, y) of the front, back-left and back-right markers
// on the robot, six numbers.
template <>
struct ParamTraits<markers::TriangleModel> {
  static nlohmann::json schema() {
    return {{"type", "array"}, {"items", {{"type", "number"}}}, {"minItems", 6}, {"maxItems", 6}};
  }
  static nlohmann::json to_json(const markers::TriangleModel& t) {
    nlohmann::json a = nlohmann::json::array();
    for (const auto& m : t.markers) {
      a.push_back(m.x());
      a.push_back(m.y());
    }
    return a;
  }
  static void from_json(const nlohmann::json& j, markers::TriangleModel& t) {
    if (!j.is_array() || j.size() != 6)
      throw std::invalid_argument("Violated constraint: 6 numbers (x, y of the front, back left, back right markers)");
    for (std::size_t i = 0; i < 3; ++i) t.markers[i] = {j[2 * i].get<double>(), j[2 * i + 1].get<double>()};
  }
};

namespace markers {

// HSV range, blob filter, triangle tolerance and candidate count: what every marker stage has.
template <typename O>
requires std::derived_from<O, MarkerDetectorOptions>
void declare_detector_params(StageSpec<O>& s) {
  using D = MarkerDetectorOptions;
  s.param("h_min", &D::range, &HsvRange::h_min)
      .minimum(0)
      .maximum(179)
      .describe("hue lower bound (OpenCV H = hue / 2)");
  s.param("h_max", &D::range, &HsvRange::h_max)
      .minimum(0)
      .maximum(179)
      .describe("hue upper bound; below h_min wraps around 0 (markers.detect)");
  s.param("s_min", &D::range, &HsvRange::s_min).minimum(0).maximum(255).describe("saturation lower bound");
  s.param("s_max", &D::range, &HsvRange::s_max).minimum(0).maximum(255).describe("saturation upper bound");
  s.param("v_min", &D::range, &HsvRange::v_min).minimum(0).maximum(255).describe("value lower bound");
  s.param("v_max", &D::range, &HsvRange::v_max).minimum(0).maximum(255).describe("value upper bound");
  s.param("kernel", &D::filter, &BlobFilter::kernel_size)
      .minimum(0)
      .maximum(31)
      .describe("opening (erode, dilate) kernel size, px (0 or 1 = off)");
  s.param("close_kernel", &D::filter, &BlobFilter::close_size)
      .minimum(0)
      .maximum(31)
      .describe("closing kernel after the opening, px (fills pinholes of colour noise; 0 or 1 = off)");
  s.param("hull_centroid", &D::filter, &BlobFilter::hull_centroid)
      .describe("centroid of the blob's convex hull (robust to holes bitten into its rim)");
  s.param("border_margin", &D::filter, &BlobFilter::border_margin)
      .minimum(0)
      .describe("blobs within this many px of the image's edge are rejected (cut markers); 0 = keep them");
  s.param("min_area", &D::filter, &BlobFilter::min_area).minimum(0).describe("smallest blob area, px");
  s.param("max_area", &D::filter, &BlobFilter::max_area).minimum(0).describe("largest blob area, px");
  s.param("min_fill", &D::filter, &BlobFilter::min_fill)
      .minimum(0)
      .maximum(1)
      .describe("blob area / bounding-box area, at least");
  s.param("max_aspect", &D::filter, &BlobFilter::max_aspect).minimum(1).describe("bounding-box aspect ratio, at most");
  s.param("merge_gap", &D::filter, &BlobFilter::merge_gap)
      .minimum(0)
      .maximum(16)
      .describe("fragments whose boxes come within this many px merge into one blob (0 = off)");
  s.param("tolerance", &D::tolerance).exclusive_minimum(0).describe("allowed error per triangle side, m");
  s.param("max_candidates", &D::max_candidates).minimum(3).describe("best-ranked blobs tried for the triangle");
  s.param("min_depth_pixels", &D::min_depth_pixels)
      .minimum(1)
      .describe("fewest blob pixels with depth that give a marker its 3D point (median depth)");
  s.param("marker_radius", &D::marker_radius)
      .minimum(0)
      .describe("marker disc radius, m: blobs of another size on the surface are no markers (0 = unknown)");
  s.param("size_ratio_min", &D::size_ratio_min)
      .minimum(0)
      .describe("smallest blob area on the surface, in disc areas pi r^2 (foreshortening)");
  s.param("size_ratio_max", &D::size_ratio_max).minimum(0).describe("largest blob area on the surface, in disc areas");
  s.param("max_area_spread", &D::max_area_spread)
      .minimum(0)
      .describe(
          "largest / smallest of the three markers' areas on the surface, at most (a partly hidden marker: no "
          "measurement; 0 = off)");
  s.rule("/max_area_spread", "max_area_spread = 0 or max_area_spread >= 1",
         [](const D& o) { return o.max_area_spread == 0 || o.max_area_spread >= 1; });
  s.rule("/s_max", "s_min <= s_max and v_min <= v_max",
         [](const D& o) { return o.range.s_min <= o.range.s_max && o.range.v_min <= o.range.v_max; });
  s.rule("/size_ratio_max", "size_ratio_min <= size_ratio_max",
         [](const D& o) { return o.size_ratio_min <= o.size_ratio_max; });
  s.rule("/max_area", "min_area <= max_area", [](const D& o) { return o.filter.min_area <= o.filter.max_area; });
}

// A detection as the pose measured this tick: valid with the pose and the markers used when the
// detector found the robot; left invalid otherwise.
inline void fill_pose_measurement(const MarkerDetection& d, PoseMeasurement& out) {
  if (!d.pose.valid) return;
  out.valid = true;
  out.position = d.pose.position;
  out.rotation = d.pose.orientation;
  out.markers.reserve(d.markers.size());
  for (const auto& m : d.markers) out.markers.push_back({m.valid, m.pixel, m.area, m.point, m.hole_fraction()});
}

}  // namespace markers
}  // namespace rgbdflow

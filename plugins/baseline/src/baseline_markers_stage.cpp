// baseline.markers: markers.detect written "the obvious way" (a reference for the benchmarks):
// every frame searched in full, one OpenCV call per step: cvtColor BGR2HSV, inRange, erode,
// dilate (opening), dilate, erode (closing), connectedComponentsWithStats with OpenCV's default
// algorithm, then the same blob acceptance (area, fill, aspect), convex-hull centroid, 3D point
// (markers::marker_from_blob), triangle selection and pose as markers.detect, through the
// markers library. Differences from markers.detect: no search window (each frame is a full-frame
// search), and no hue wrap-around (h_min <= h_max is required).
// Inputs:  depth  DepthFrame        xyz and bgr on the depth grid
// Outputs: pose   PoseMeasurement   camera frame; valid = false: no measurement this tick
// Params:  h_min 20, h_max 40, s_min 100, s_max 255, v_min 40, v_max 255; kernel 3;
//          close_kernel 3; hull_centroid true; min_area 12; max_area 40000; min_fill 0.35;
//          max_aspect 3; tolerance 0.05; max_candidates 10 (as markers.detect)
// Example: {"id": "markers_${camera}", "stage": "baseline.markers"}
#include <rgbdflow/markers/marker_detector.hpp>
#include <rgbdflow/messages.hpp>
#include <rgbdflow/plugin.hpp>

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace rgbdflow::baseline {
namespace {

class BaselineMarkersStage final : public Stage {
 public:
  static StageInfo info() {
    const markers::MarkerDetectorOptions d;  // markers.detect's defaults (its library's)
    return StageInfo("baseline.markers",
                     "markers.detect done with one OpenCV call per step, full frame (benchmark baseline)")
        .input<DepthFrame>("depth", "xyz and colour registered on the depth grid")
        .output<PoseMeasurement>("pose", "robot pose in the camera frame (valid = false: no measurement)")
        .param("h_min", Param::integer(d.range.h_min).minimum(0).maximum(179).describe("hue lower bound (OpenCV H = hue / 2)"))
        .param("h_max", Param::integer(d.range.h_max).minimum(0).maximum(179).describe("hue upper bound (>= h_min)"))
        .param("s_min", Param::integer(d.range.s_min).minimum(0).maximum(255).describe("saturation lower bound"))
        .param("s_max", Param::integer(d.range.s_max).minimum(0).maximum(255).describe("saturation upper bound"))
        .param("v_min", Param::integer(d.range.v_min).minimum(0).maximum(255).describe("value lower bound"))
        .param("v_max", Param::integer(d.range.v_max).minimum(0).maximum(255).describe("value upper bound"))
        .param("kernel", Param::integer(d.filter.kernel_size).minimum(0).maximum(31).describe("opening kernel, px (0 or 1 = off)"))
        .param("close_kernel", Param::integer(d.filter.close_size).minimum(0).maximum(31).describe("closing kernel, px (0 or 1 = off)"))
        .param("hull_centroid", Param::boolean(d.filter.hull_centroid).describe("centroid of the blob's convex hull"))
        .param("min_area", Param::number(d.filter.min_area).minimum(0).describe("smallest blob area, px"))
        .param("max_area", Param::number(d.filter.max_area).minimum(0).describe("largest blob area, px"))
        .param("min_fill", Param::number(d.filter.min_fill).minimum(0).maximum(1).describe("blob area / bounding-box area, at least"))
        .param("max_aspect", Param::number(d.filter.max_aspect).minimum(1).describe("bounding-box aspect ratio, at most"))
        .param("tolerance", Param::number(d.tolerance).exclusive_minimum(0).describe("allowed error per triangle side, m"))
        .param("max_candidates", Param::integer(d.max_candidates).minimum(3).describe("largest blobs tried for the triangle"))
        .stateful();
  }

  void configure(const nlohmann::json& p, const StageContext&) override {
    lo_ = cv::Scalar(p.at("h_min").get<int>(), p.at("s_min").get<int>(), p.at("v_min").get<int>());
    hi_ = cv::Scalar(p.at("h_max").get<int>(), p.at("s_max").get<int>(), p.at("v_max").get<int>());
    if (lo_[0] > hi_[0] || lo_[1] > hi_[1] || lo_[2] > hi_[2])
      throw std::invalid_argument("HSV range: Violated constraint: h_min <= h_max, s_min <= s_max, v_min <= v_max");
    const int k = p.at("kernel").get<int>(), c = p.at("close_kernel").get<int>();
    if (k > 1) open_ = cv::getStructuringElement(cv::MORPH_RECT, {k, k});
    if (c > 1) close_ = cv::getStructuringElement(cv::MORPH_RECT, {c, c});
    hull_ = p.at("hull_centroid").get<bool>();
    min_area_ = p.at("min_area").get<double>();
    max_area_ = p.at("max_area").get<double>();
    min_fill_ = p.at("min_fill").get<double>();
    max_aspect_ = p.at("max_aspect").get<double>();
    tolerance_ = p.at("tolerance").get<double>();
    max_candidates_ = p.at("max_candidates").get<int>();
  }

  void process(StageIO& io) override {
    const auto in = io.input<DepthFrame>(0);
    auto out = derived_message<PoseMeasurement>(in);
    if (!in || !in->valid || in->xyz.empty() || in->bgr.empty()) {
      io.emit(0, std::move(out));
      return;
    }
    cv::cvtColor(in->bgr, hsv_, cv::COLOR_BGR2HSV);
    cv::inRange(hsv_, lo_, hi_, mask_);
    if (!open_.empty()) {
      cv::erode(mask_, tmp_, open_);
      cv::dilate(tmp_, mask_, open_);
    }
    if (!close_.empty()) {
      cv::dilate(mask_, tmp_, close_);
      cv::erode(tmp_, mask_, close_);
    }
    const int n = cv::connectedComponentsWithStats(mask_, labels_, stats_, centroids_, 8, CV_32S);
    blobs_.clear();
    for (int l = 1; l < n; ++l) {
      const int* s = stats_.ptr<int>(l);
      const double area = s[cv::CC_STAT_AREA];
      const int w = s[cv::CC_STAT_WIDTH], h = s[cv::CC_STAT_HEIGHT];
      const double fill = area / (static_cast<double>(w) * h);
      const double aspect = static_cast<double>(std::max(w, h)) / std::min(w, h);
      if (area < min_area_ || area > max_area_ || fill < min_fill_ || aspect > max_aspect_) continue;
      markers::Blob b;
      b.centroid = {centroids_.at<double>(l, 0), centroids_.at<double>(l, 1)};
      b.area = area;
      b.box = cv::Rect(s[cv::CC_STAT_LEFT], s[cv::CC_STAT_TOP], w, h);
      b.label = l;
      if (hull_) markers::hull_centroid(labels_, l, b.box, points_, hullpts_, b.centroid);
      blobs_.push_back(b);
    }
    std::sort(blobs_.begin(), blobs_.end(), [](const auto& a, const auto& b) { return a.area > b.area; });
    candidates_.clear();
    for (const auto& b : blobs_) candidates_.push_back(markers::marker_from_blob(b, labels_, in->xyz, scratch_));
    const markers::TripleMatch match = markers::select_triangle(candidates_, triangle_, tolerance_, max_candidates_);
    if (match.found) {
      const auto& f = candidates_[match.index[0]];
      const auto& a = candidates_[match.index[1]];
      const auto& b = candidates_[match.index[2]];
      const markers::RobotPose pose = markers::pose_from_markers(f.point, a.point, b.point);
      if (pose.valid) {
        out->valid = true;
        out->position = pose.position;
        out->rotation = pose.orientation;
        for (int i : match.index) {
          const auto& m = candidates_[i];
          out->markers.push_back({m.valid, m.pixel, m.area, m.point});
        }
      }
    }
    io.emit(0, std::move(out));
  }

 private:
  cv::Scalar lo_, hi_;
  cv::Mat open_, close_;
  bool hull_ = true;
  double min_area_ = 12, max_area_ = 40000, min_fill_ = 0.35, max_aspect_ = 3, tolerance_ = 0.05;
  int max_candidates_ = 10;
  markers::TriangleModel triangle_;
  cv::Mat hsv_, mask_, tmp_, labels_, stats_, centroids_;
  std::vector<markers::Blob> blobs_;
  std::vector<markers::Marker> candidates_;
  std::vector<float> scratch_;
  std::vector<cv::Point> points_, hullpts_;
};

RGBDFLOW_REGISTER_STAGE(BaselineMarkersStage);

}  // namespace
}  // namespace rgbdflow::baseline

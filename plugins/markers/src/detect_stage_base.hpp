// detect_stage_base.hpp: what markers.detect and its GPU twin markers.detect_cuda share, so the
// twins cannot drift apart: the ports and parameters, their translation into
// MarkerDetectorOptions, and the search-window logic of process().
//
// Search window (stateful): after a detection the markers' pixel positions are predicted for
// the next frame with a constant velocity in the image (from the last two detections, scaled by
// the ticks elapsed); only the box around the predicted markers, widened by window_margin_px,
// is searched. When the window yields no measurement, or the track is lost (no detection for
// more than lost_after_ticks ticks), the full frame is searched in the same tick. Window hits and
// full-frame searches are counted and logged at finish.
//
// A derived stage implements prepare() (once per valid frame) and detect() (once per search).
// Header-only: each plugin compiles its own copy (plugins have hidden visibility).
#pragma once

#include <rgbdflow/markers/marker_detector.hpp>
#include <rgbdflow/messages.hpp>
#include <rgbdflow/stage.hpp>

#include <spdlog/spdlog.h>

#include <cmath>
#include <cstdint>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>

namespace rgbdflow::markers {

// The ports and parameters of markers.detect (and of its twins under another name).
inline StageInfo detect_stage_info(std::string name, std::string summary) {
  const MarkerDetectorOptions d;  // the library's defaults are the stage's
  return StageInfo(std::move(name), std::move(summary))
      .input<DepthFrame>("depth", "xyz and colour registered on the depth grid")
      .output<PoseMeasurement>("pose", "robot pose in the camera frame (valid = false: no measurement)")
      .param("h_min", Param::integer(d.range.h_min).minimum(0).maximum(179).describe("hue lower bound (OpenCV H = hue / 2)"))
      .param("h_max", Param::integer(d.range.h_max).minimum(0).maximum(179).describe("hue upper bound; below h_min wraps around 0"))
      .param("s_min", Param::integer(d.range.s_min).minimum(0).maximum(255).describe("saturation lower bound"))
      .param("s_max", Param::integer(d.range.s_max).minimum(0).maximum(255).describe("saturation upper bound"))
      .param("v_min", Param::integer(d.range.v_min).minimum(0).maximum(255).describe("value lower bound"))
      .param("v_max", Param::integer(d.range.v_max).minimum(0).maximum(255).describe("value upper bound"))
      .param("kernel", Param::integer(d.filter.kernel_size).minimum(0).maximum(31).describe("opening (erode, dilate) kernel size, px"))
      .param("close_kernel", Param::integer(d.filter.close_size).minimum(0).maximum(31).describe(
                                 "closing kernel after the opening, px (fills pinholes of colour noise; 0 or 1 = off)"))
      .param("hull_centroid", Param::boolean(d.filter.hull_centroid).describe(
                                  "centroid of the blob's convex hull (robust to holes bitten into its rim)"))
      .param("min_area", Param::number(d.filter.min_area).minimum(0).describe("smallest blob area, px"))
      .param("max_area", Param::number(d.filter.max_area).minimum(0).describe("largest blob area, px"))
      .param("min_fill", Param::number(d.filter.min_fill).minimum(0).maximum(1).describe("blob area / bounding-box area, at least"))
      .param("max_aspect", Param::number(d.filter.max_aspect).minimum(1).describe("bounding-box aspect ratio, at most"))
      .param("triangle", Param::number_array({d.triangle.markers[0].x(), d.triangle.markers[0].y(),
                                              d.triangle.markers[1].x(), d.triangle.markers[1].y(),
                                              d.triangle.markers[2].x(), d.triangle.markers[2].y()})
                             .describe("marker (x, y) on the robot (x forward, y left), m: front, back left, back right"))
      .param("tolerance", Param::number(d.tolerance).exclusive_minimum(0).describe("allowed error per triangle side, m"))
      .param("max_candidates", Param::integer(d.max_candidates).minimum(3).describe("largest blobs tried for the triangle"))
      .param("single_blob", Param::boolean(d.single_blob).describe("one coloured object: the largest blob is the target"))
      .param("search_window", Param::boolean(true).describe("search around the predicted markers first"))
      .param("window_margin_px", Param::integer(40).minimum(0).describe("margin around the predicted markers, px"))
      .param("lost_after_ticks", Param::integer(5).minimum(1).describe(
                                     "ticks without detection after which the full frame is searched at once"))
      .stateful();
}

// Parameters (validated, defaults filled) -> detector options.
inline MarkerDetectorOptions detect_options_from_params(const nlohmann::json& p) {
  MarkerDetectorOptions o;
  o.range = {p.at("h_min").get<int>(), p.at("h_max").get<int>(), p.at("s_min").get<int>(),
             p.at("s_max").get<int>(), p.at("v_min").get<int>(), p.at("v_max").get<int>()};
  o.filter.kernel_size = p.at("kernel").get<int>();
  o.filter.close_size = p.at("close_kernel").get<int>();
  o.filter.hull_centroid = p.at("hull_centroid").get<bool>();
  o.filter.min_area = p.at("min_area").get<double>();
  o.filter.max_area = p.at("max_area").get<double>();
  o.filter.min_fill = p.at("min_fill").get<double>();
  o.filter.max_aspect = p.at("max_aspect").get<double>();
  const auto tri = p.at("triangle").get<std::vector<double>>();
  if (tri.size() != 6)
    throw std::invalid_argument("triangle has " + std::to_string(tri.size()) +
                                " numbers. Violated constraint: 6 numbers (x, y of the front, back left, back right markers)");
  for (int i = 0; i < 3; ++i) o.triangle.markers[i] = {tri[2 * i], tri[2 * i + 1]};
  o.tolerance = p.at("tolerance").get<double>();
  o.max_candidates = p.at("max_candidates").get<int>();
  o.single_blob = p.at("single_blob").get<bool>();
  return o;
}

class DetectStageBase : public Stage {
 public:
  void configure(const nlohmann::json& p, const StageContext& ctx) override {
    node_ = ctx.node_id;
    window_ = p.at("search_window").get<bool>();
    margin_ = p.at("window_margin_px").get<int>();
    lost_after_ = p.at("lost_after_ticks").get<std::int64_t>();
    configure_detector(detect_options_from_params(p), ctx);
  }

  void process(StageIO& io) override {
    const auto in = io.input<DepthFrame>(0);
    auto out = derived_message<PoseMeasurement>(in);
    if (!in || !in->valid || in->xyz.empty() || in->bgr.empty()) {
      io.emit(0, std::move(out));
      return;
    }
    prepare(*in);
    const std::uint64_t tick = io.tick();
    const MarkerDetection* d = nullptr;
    const cv::Rect w = predicted_window(tick, in->bgr.size());
    if (w.area() > 0) {
      d = &detect(*in, w);
      if (d->pose.valid) {
        ++window_hits_;
      } else {
        ++window_misses_;
        d = nullptr;
      }
    }
    if (d == nullptr) {
      ++full_frame_;
      d = &detect(*in, cv::Rect());
    }
    if (d->pose.valid) {
      out->valid = true;
      out->position = d->pose.position;
      out->rotation = d->pose.orientation;
      out->markers.reserve(d->markers.size());
      for (const auto& m : d->markers) out->markers.push_back({m.valid, m.pixel, m.area, m.point});
      remember(tick, *d);
    }
    io.emit(0, std::move(out));
  }

  void finish() override {
    if (window_hits_ + window_misses_ + full_frame_ == 0) return;
    spdlog::info("{}: window hits {}, window misses {}, full-frame searches {}", node_, window_hits_, window_misses_,
                 full_frame_);
  }

 protected:
  // Builds the detector (throws for options it refuses).
  virtual void configure_detector(const MarkerDetectorOptions& options, const StageContext& ctx) = 0;
  // Work once per valid frame before the searches (the GPU twin computes its mask here).
  virtual void prepare(const DepthFrame& frame) {}
  // One search: the whole frame when `window` is empty.
  virtual const MarkerDetection& detect(const DepthFrame& frame, const cv::Rect& window) = 0;

 private:
  // Box around the markers' pixel positions predicted for `tick`, widened by the margin; empty
  // when the window search is off or the track is lost.
  cv::Rect predicted_window(std::uint64_t tick, cv::Size image) const {
    if (!window_ || !last_ || tick <= last_->tick || static_cast<std::int64_t>(tick - last_->tick) > lost_after_)
      return {};
    Eigen::Vector2d shift = Eigen::Vector2d::Zero();
    if (prev_ && last_->tick > prev_->tick)
      shift = (last_->centre - prev_->centre) * (static_cast<double>(tick - last_->tick) /
                                                 static_cast<double>(last_->tick - prev_->tick));
    const int dx = static_cast<int>(std::lround(shift.x())), dy = static_cast<int>(std::lround(shift.y()));
    cv::Rect r = last_->box + cv::Point(dx, dy);
    r.x -= margin_;
    r.y -= margin_;
    r.width += 2 * margin_;
    r.height += 2 * margin_;
    return r & cv::Rect(0, 0, image.width, image.height);
  }

  void remember(std::uint64_t tick, const MarkerDetection& d) {
    Track t;
    t.tick = tick;
    t.box = d.markers.front().box;
    Eigen::Vector2d c = Eigen::Vector2d::Zero();
    for (const auto& m : d.markers) {
      t.box |= m.box;
      c += m.pixel;
    }
    t.centre = c / static_cast<double>(d.markers.size());
    // A gap longer than the loss limit starts a new track: its velocity is unknown.
    if (last_ && static_cast<std::int64_t>(tick - last_->tick) <= lost_after_)
      prev_ = last_;
    else
      prev_.reset();
    last_ = t;
  }

  struct Track {
    std::uint64_t tick = 0;
    cv::Rect box;                  // union of the markers' boxes, px
    Eigen::Vector2d centre{0, 0};  // mean of the marker centroids, px
  };

  std::string node_;
  bool window_ = true;
  int margin_ = 40;
  std::int64_t lost_after_ = 5;
  std::optional<Track> last_, prev_;
  std::uint64_t window_hits_ = 0, window_misses_ = 0, full_frame_ = 0;
};

}  // namespace rgbdflow::markers

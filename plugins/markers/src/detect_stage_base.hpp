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
// Demand-driven input: the depth input reads regions only (PortSpec::reads_regions), so
// depth.pipeline may send frames whose colour and xyz are computed on demand
// (DepthFrame::regions); markers.detect asks for the search window's pixels only, and a twin that
// does not (reads_regions() false) gets the frame made whole first.
//
// A derived stage implements prepare() (once per valid frame) and detect() (once per search).
// Header-only: each plugin compiles its own copy (plugins have hidden visibility).
#pragma once

#include <rgbdflow/markers/marker_detector.hpp>
#include <rgbdflow/markers/marker_stage.hpp>
#include <rgbdflow/messages.hpp>
#include <rgbdflow/stage_spec.hpp>

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>

namespace rgbdflow::markers {

// The detector's options (defaults: MarkerDetectorOptions') and the search window's.
struct DetectStageOptions : MarkerDetectorOptions {
  bool search_window = true;
  int window_margin_px = 40;
  std::int64_t lost_after_ticks = 5;
  // Full-frame searches (no track) run first on every coarse_step-th pixel of every
  // coarse_step-th row, then at full resolution only around the coarse hits (markers.detect).
  int coarse_step = 3;
};

class DetectStageBase : public StageOf<DetectStageOptions> {
 public:
  // The ports and parameters of markers.detect and of its twins; each twin's declare() names it
  // with s.stage() and calls this one.
  void declare(StageSpec<DetectStageOptions>& s) override {
    using O = DetectStageOptions;
    s.region_input(depth_, "depth", "xyz and colour registered on the depth grid (read per region)");
    s.output(pose_, "pose", "robot pose in the camera frame (valid = false: no measurement)");
    s.stateful();
    declare_detector_params(s);
    s.param("triangle", &O::triangle)
        .describe("marker (x, y) on the robot (x forward, y left), m: front, back left, back right");
    s.param("single_blob", &O::single_blob).describe("one coloured object: the largest blob is the target");
    s.param("search_window", &O::search_window).describe("search around the predicted markers first");
    s.param("window_margin_px", &O::window_margin_px).minimum(0).describe("margin around the predicted markers, px");
    s.param("lost_after_ticks", &O::lost_after_ticks)
        .minimum(1)
        .describe("ticks without detection after which the full frame is searched at once");
    s.param("coarse_step", &O::coarse_step)
        .minimum(1)
        .maximum(16)
        .describe(
            "full-frame search on every n-th pixel and row first, then full resolution around the hits "
            "(at most the opening kernel; 1 = full resolution)");
  }

  void configure(const DetectStageOptions& options, const StageContext& ctx) override {
    node_ = ctx.node_id;
    window_ = options.search_window;
    margin_ = options.window_margin_px;
    lost_after_ = options.lost_after_ticks;
    // A blob that survives the opening holds a kernel x kernel square, so a grid no coarser than
    // the kernel samples at least one of its pixels: the coarse search misses nothing the
    // full-resolution search finds. Without an opening, every pixel is searched.
    const int kernel = options.filter.kernel_size > 1 ? options.filter.kernel_size : 1;
    coarse_step_ = std::min(options.coarse_step, kernel);
    configure_detector(options, ctx);
  }

  void process(StageIO& io) override {
    auto in = io.get(depth_);
    auto out = derived_message<PoseMeasurement>(in);
    const bool on_demand = in && in->regions && !in->depth.empty() && (in->xyz.empty() || in->bgr.empty());
    if (!in || !in->valid || (!on_demand && (in->xyz.empty() || in->bgr.empty())))
      return io.emit(pose_, std::move(out));
    if (on_demand && !reads_regions()) {
      auto whole = std::make_shared<DepthFrame>(*in);
      whole->bgr = in->colour_image();
      whole->xyz = in->xyz_image();
      whole->regions.reset();
      in = std::move(whole);
    }
    prepare(*in);
    const std::uint64_t tick = io.tick();
    const MarkerDetection* d = nullptr;
    const cv::Rect w = predicted_window(tick, in->depth.empty() ? in->bgr.size() : in->depth.size());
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
    partly_hidden_ += d->partly_hidden;
    fill_pose_measurement(*d, *out);
    if (d->pose.valid) remember(tick, *d);
    io.emit(pose_, std::move(out));
  }

  void finish() override {
    if (window_hits_ + window_misses_ + full_frame_ == 0) return;
    spdlog::info("{}: window hits {}, window misses {}, full-frame searches {}, triangles refused as partly hidden {}",
                 node_, window_hits_, window_misses_, full_frame_, partly_hidden_);
  }

 protected:
  // Builds the detector (throws for options it refuses).
  virtual void configure_detector(const MarkerDetectorOptions& options, const StageContext& ctx) = 0;
  // Work once per valid frame before the searches (the GPU twin computes its mask here).
  virtual void prepare(const DepthFrame& frame) {}
  // One search: the whole frame when `window` is empty.
  virtual const MarkerDetection& detect(const DepthFrame& frame, const cv::Rect& window) = 0;
  // Whether detect() handles frames with on-demand colour and xyz (DepthFrame::regions); else
  // such frames are made whole before prepare().
  virtual bool reads_regions() const { return false; }
  // The coarse grid of full-frame searches (coarse_step, at most the opening kernel).
  int coarse_step() const { return coarse_step_; }

 private:
  // Box around the markers' pixel positions predicted for `tick`, widened by the margin; empty
  // when the window search is off or the track is lost.
  cv::Rect predicted_window(std::uint64_t tick, cv::Size image) const {
    if (!window_ || !last_ || tick <= last_->tick || static_cast<std::int64_t>(tick - last_->tick) > lost_after_)
      return {};
    Eigen::Vector2d shift = Eigen::Vector2d::Zero();
    if (prev_ && last_->tick > prev_->tick)
      shift = (last_->centre - prev_->centre) *
              (static_cast<double>(tick - last_->tick) / static_cast<double>(last_->tick - prev_->tick));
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

  Input<DepthFrame> depth_;
  Output<PoseMeasurement> pose_;
  std::string node_;
  bool window_ = true;
  int margin_ = 40;
  std::int64_t lost_after_ = 5;
  int coarse_step_ = 1;
  std::optional<Track> last_, prev_;
  std::uint64_t window_hits_ = 0, window_misses_ = 0, full_frame_ = 0, partly_hidden_ = 0;
};

}  // namespace rgbdflow::markers

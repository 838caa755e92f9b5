// markers.detect: the robot's three coloured markers and its pose in one camera frame (paper
// sec. IV.B, eq. 15; docs/algorithms.md §7): HSV threshold, opening, 8-connected blobs with area and
// shape limits, a 3D point per blob (median depth on its mean ray), the triple matching the
// robot's marker triangle (front marker first) and the pose from it. Wraps MarkerDetector.
//
// Search window (stateful): see detect_stage_base.hpp, shared with the GPU twin
// markers.detect_cuda.
//
// single_blob mode: the best-ranked blob of the colour range with a 3D point is the target (one
// coloured object, e.g. the TUM data's red tape dispenser; the largest, a blob cut by the image's
// edge counting a quarter): position = its 3D point, markers[0] = the blob, valid when found.
//
// Inputs:  depth  DepthFrame        xyz and bgr on the depth grid (depth.pipeline)
// Outputs: pose   PoseMeasurement   camera frame; valid = false: no measurement this tick
// Params:  h_min 20, h_max 40, s_min 100, s_max 255, v_min 40, v_max 255   HSV range (OpenCV
//                                   8-bit: H = hue / 2; h_min > h_max wraps around red)
//          kernel 3                 opening kernel, px (0 or 1 = off)
//          close_kernel 3           closing kernel after it, px: fills pinholes of colour
//                                   noise (depth holes get colour from depth.pipeline's
//                                   colour_hole_fill); 0 or 1 = off
//          hull_centroid true       centroid of the blob's convex hull (robust to rim holes)
//          border_margin 2          blobs within 2 px of the image's edge are rejected (a marker
//                                   cut by the edge has its centroid pulled inward); 0 = keep
//          min_area 12, max_area 40000 px; min_fill 0.35; max_aspect 3   blob acceptance
//          merge_gap 3              fragments (>= min_area) within 3 px and 5 cm of depth merge
//          min_depth_pixels 4       blob pixels with depth needed for a 3D point (foreground median)
//          marker_radius 0.04 m; size_ratio_min 0.15, size_ratio_max 2.5   area on the surface,
//                                   in disc areas, of a marker (triangle mode; 0 radius = off)
//          max_area_spread 1.6      largest / smallest marker area of a triangle (partly hidden)
//          triangle [0.15, 0, -0.12, 0.12, -0.12, -0.12]   marker (x, y) on the robot, m, front first
//          tolerance 0.05 m         per triangle side; max_candidates 10
//          single_blob false; search_window true; window_margin_px 40; lost_after_ticks 5
//          coarse_step 3            full-frame search (no track) on every 3rd pixel of every 3rd
//                                   row first, then at full resolution around the hits only
//                                   (capped at the opening kernel, so nothing is missed)
// Demand-driven: the depth input reads regions only, so depth.pipeline leaves the full-frame
// colour registration and xyz out and this stage computes them for the pixels it searches
// (DepthFrame::regions).
// Example: {"id": "markers_${camera}", "stage": "markers.detect", "params": {"window_margin_px": 40}}
#include "detect_stage_base.hpp"

#include <rgbdflow/plugin.hpp>

#include <algorithm>
#include <cstdint>
#include <optional>

namespace rgbdflow::markers {
namespace {

class DetectStage final : public DetectStageBase {
 public:
  void declare(StageSpec<DetectStageOptions>& s) override {
    s.stage("markers.detect", "coloured markers (HSV blobs) to the robot's 3D pose, with a predicted search window");
    DetectStageBase::declare(s);
  }

 protected:
  void configure_detector(const MarkerDetectorOptions& options, const StageContext& ctx) override {
    detector_.emplace(options);  // checks the ranges and limits
    if (ctx.camera >= 0) {
      const Intrinsics& grid = ctx.camera_spec().depth_grid();
      grid_ = cv::Size(grid.width, grid.height);
    }
    const BlobFilter& f = options.filter;
    // Coarse hits to the full-resolution window: every pixel of a blob lies within
    // (kernel - 1) + close pixels of a hit, and its opening and closing read kernel / 2 +
    // close / 2 pixels further; a little more keeps the window's edge well away.
    pad_ = 2 * (std::max(f.kernel_size, 1) + std::max(f.close_size, 1)) + 4;
  }
  bool reads_regions() const override { return true; }

  // The buffers of a frame of the camera's depth grid made and touched, and one full-frame search
  // of a black frame (no blob, so no pose and no track): OpenCV's colour conversion, morphology
  // and labelling have run once.
  void warm_up() override {
    if (grid_.empty()) return;
    bgr_ = cv::Mat::zeros(grid_, CV_8UC3);
    xyz_ = cv::Mat::zeros(grid_, CV_32FC3);
    detector_->detect(bgr_, xyz_, cv::Rect());
    coarse_ = cv::Mat::zeros((grid_.height + coarse_step() - 1) / coarse_step(),
                             (grid_.width + coarse_step() - 1) / coarse_step(), CV_8UC3);
    threshold_hsv(coarse_, detector_->options().range, coarse_hsv_, coarse_mask_);
  }

  const MarkerDetection& detect(const DepthFrame& frame, const cv::Rect& window) override {
    const cv::Size size = frame.bgr.empty() ? frame.depth.size() : frame.bgr.size();
    const cv::Rect full(0, 0, size.width, size.height);
    cv::Rect w = window.area() > 0 ? (window & full) : cv::Rect();
    if (w.area() == 0) {
      // Full-frame search: coarse first, then full resolution around the hits only.
      if (coarse_step() > 1) {
        w = coarse_hits(frame) & full;
        if (w.area() == 0) return none_;
      } else {
        w = full;
      }
    }
    if (!frame.regions || (!frame.bgr.empty() && !frame.xyz.empty())) return detector_->detect(frame.bgr, frame.xyz, w);
    // On demand: registration and back-projection of the window's pixels only.
    frame.regions->colour(frame.depth, w, bgr_);
    frame.regions->xyz(frame.depth, w, xyz_);
    return detector_->detect(bgr_, xyz_, w);
  }

 private:
  // The box (full-resolution pixels, not clipped) around every pixel of the coarse grid whose colour
  // is in the HSV range, widened by pad_ (empty: no hit).
  cv::Rect coarse_hits(const DepthFrame& frame) {
    const int step = coarse_step();
    if (frame.regions && frame.bgr.empty()) {
      frame.regions->colour_subsampled(frame.depth, step, coarse_);
    } else {
      coarse_.create((frame.bgr.rows + step - 1) / step, (frame.bgr.cols + step - 1) / step, CV_8UC3);
      for (int j = 0; j < coarse_.rows; ++j) {
        const cv::Vec3b* src = frame.bgr.ptr<cv::Vec3b>(j * step);
        cv::Vec3b* dst = coarse_.ptr<cv::Vec3b>(j);
        for (int i = 0; i < coarse_.cols; ++i) dst[i] = src[i * step];
      }
    }
    threshold_hsv(coarse_, detector_->options().range, coarse_hsv_, coarse_mask_);
    int u0 = coarse_mask_.cols, v0 = coarse_mask_.rows, u1 = -1, v1 = -1;
    for (int j = 0; j < coarse_mask_.rows; ++j) {
      const std::uint8_t* m = coarse_mask_.ptr<std::uint8_t>(j);
      for (int i = 0; i < coarse_mask_.cols; ++i)
        if (m[i]) {
          u0 = std::min(u0, i);
          u1 = std::max(u1, i);
          v0 = std::min(v0, j);
          v1 = std::max(v1, j);
        }
    }
    if (u1 < 0) return {};
    const cv::Rect box(u0 * step - pad_, v0 * step - pad_, (u1 - u0) * step + 1 + 2 * pad_,
                       (v1 - v0) * step + 1 + 2 * pad_);
    return box;
  }

  std::optional<MarkerDetector> detector_;
  MarkerDetection none_;  // a search without candidates: no markers, pose invalid
  int pad_ = 16;
  cv::Size grid_;      // the camera's depth grid (empty: not a per-camera node)
  cv::Mat bgr_, xyz_;  // on-demand colour and xyz, full size, valid inside the window searched
  cv::Mat coarse_, coarse_hsv_, coarse_mask_;
};

RGBDFLOW_REGISTER_STAGE(DetectStage);

}  // namespace
}  // namespace rgbdflow::markers

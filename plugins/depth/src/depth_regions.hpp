// depth_regions.hpp: the on-demand colour registration and back-projection that depth.pipeline
// attaches to its DepthFrame (DepthFrame::regions) when every consumer reads regions only. It
// holds the camera's registration (shared with the pipeline that made the frame, so a rebuilt
// pipeline does not pull it away) and the frame's raw colour (a reference to the capture's pixels,
// no copy), and computes, for the pixels a consumer asks for, the values the full-frame pass of
// DepthPipeline writes there, bit for bit: the same per-pixel kernels (depth_kernels.hpp) over
// the same filtered depth. Header-only, in the plugin (the algorithm library has no framework
// types).
#pragma once

#include "depth_kernels.hpp"

#include <rgbdflow/depth/projection.hpp>
#include <rgbdflow/messages.hpp>

#include <opencv2/core.hpp>

#include <memory>
#include <stdexcept>
#include <vector>

namespace rgbdflow::depth {

class RegionProjector final : public DepthRegions {
 public:
  // colour: CV_8UC3, continuous, of the registration's RGB size.
  RegionProjector(std::shared_ptr<const ColourRegistration> registration, cv::Mat colour)
      : reg_(std::move(registration)), colour_(std::move(colour)) {
    if (!reg_ || colour_.type() != CV_8UC3 || colour_.cols != reg_->rgb_width() || colour_.rows != reg_->rgb_height() ||
        !colour_.isContinuous())
      throw std::invalid_argument("depth regions: colour must be continuous CV_8UC3 of the registration's RGB size");
  }

  void colour(const cv::Mat& depth, cv::Rect roi, cv::Mat& out) const override {
    check(depth);
    out.create(depth.size(), CV_8UC3);
    roi &= cv::Rect(0, 0, depth.cols, depth.rows);
    if (roi.area() == 0) return;
    std::vector<float> scratch(static_cast<std::size_t>(depth.cols));
    std::vector<int> index(static_cast<std::size_t>(roi.width));
    const int last = reg_->rgb_width() * reg_->rgb_height() - 1;
    for (int v = roi.y; v < roi.y + roi.height; ++v) {
      reg_->segment_indices(v, depth.ptr<float>(v), roi.x, roi.x + roi.width, scratch.data(), index.data());
      detail::gather_row(colour_.data, index.data(), out.ptr<std::uint8_t>(v) + 3 * roi.x, roi.width, last);
    }
  }

  void xyz(const cv::Mat& depth, cv::Rect roi, cv::Mat& out) const override {
    check(depth);
    back_project_region(depth, reg_->rays(), roi, out);
  }

  void colour_subsampled(const cv::Mat& depth, int step, cv::Mat& out) const override {
    check(depth);
    if (step < 1) throw std::invalid_argument("depth regions: subsampling step must be >= 1");
    const int w = (depth.cols + step - 1) / step, h = (depth.rows + step - 1) / step;
    out.create(h, w, CV_8UC3);
    std::vector<float> scratch(4 * static_cast<std::size_t>(depth.cols));
    std::vector<int> index(static_cast<std::size_t>(w));
    const int last = reg_->rgb_width() * reg_->rgb_height() - 1;
    for (int j = 0; j < h; ++j) {
      reg_->subsampled_indices(j * step, depth.ptr<float>(j * step), step, scratch.data(), index.data());
      detail::gather_row(colour_.data, index.data(), out.ptr<std::uint8_t>(j), w, last);
    }
  }

 private:
  void check(const cv::Mat& depth) const {
    if (depth.type() != CV_32FC1 || depth.cols != reg_->width() || depth.rows != reg_->height())
      throw std::invalid_argument("depth regions: depth must be CV_32FC1 of the registration's depth grid");
  }

  std::shared_ptr<const ColourRegistration> reg_;
  cv::Mat colour_;
};

}  // namespace rgbdflow::depth

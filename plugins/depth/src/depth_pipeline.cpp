#include <rgbdflow/depth/depth_pipeline.hpp>

#include "depth_kernels.hpp"

#include <stdexcept>
#include <string>

namespace rgbdflow::depth {

DepthPipeline::DepthPipeline(const CameraSpec& camera, const DepthPipelineOptions& options)
    : options_(options),
      grid_(camera.depth_grid()),
      lut_(DepthLut::for_camera(camera, options.lut)),
      registration_(std::make_shared<const ColourRegistration>(grid_, camera.rgb, camera.ir_to_rgb,
                                                               camera.depth_registered, options.colour_hole_fill,
                                                               static_cast<float>(options.colour_fallback_depth))),
      rays_(registration_->rays()),  // the same grid's rays: a lens is undistorted once
      row_depth_(grid_.width),
      row_filled_(grid_.width),
      row_index_(grid_.width) {
  if (options.temporal_filter) filter_.emplace(grid_.width, grid_.height, options.filter);
  const cv::Size size(grid_.width, grid_.height);
  if (options.outputs & kOutputDepth) depth_.create(size, CV_32FC1);
  if (options.outputs & kOutputXyz) xyz_.create(size, CV_32FC3);
  if (options.outputs & kOutputColour) colour_.create(size, CV_8UC3);
}

void DepthPipeline::reset_filter() {
  if (filter_) filter_->reset();
}

void DepthPipeline::process(const cv::Mat& raw, const cv::Mat& colour) {
  process_into(raw, colour, depth_, xyz_, colour_);
}

RGBDFLOW_PIXEL_CLONES void DepthPipeline::process_into(const cv::Mat& raw, const cv::Mat& colour, cv::Mat& depth_out,
                                                       cv::Mat& xyz_out, cv::Mat& colour_out) {
  if (raw.type() != CV_16UC1 || raw.cols != grid_.width || raw.rows != grid_.height)
    throw std::invalid_argument("depth pipeline: raw depth must be CV_16UC1 of " + std::to_string(grid_.width) + "x" +
                                std::to_string(grid_.height));
  const bool want_colour = options_.outputs & kOutputColour;
  if (want_colour && (colour.type() != CV_8UC3 || colour.cols != registration_->rgb_width() ||
                      colour.rows != registration_->rgb_height() || !colour.isContinuous()))
    throw std::invalid_argument("depth pipeline: colour must be continuous CV_8UC3 of " +
                                std::to_string(registration_->rgb_width()) + "x" +
                                std::to_string(registration_->rgb_height()));
  const bool want_depth = options_.outputs & kOutputDepth;
  const bool want_xyz = options_.outputs & kOutputXyz;
  const cv::Size size(grid_.width, grid_.height);
  if (want_depth) depth_out.create(size, CV_32FC1);
  if (want_xyz) xyz_out.create(size, CV_32FC3);
  if (want_colour) colour_out.create(size, CV_8UC3);
  const int w = grid_.width;
  const float* table = lut_.data();
  const std::uint32_t last = lut_.last_index();

  // One pass per row: LUT -> filter -> xyz -> registration indices -> gather, the row staying
  // in L1 between the steps.
  for (int v = 0; v < grid_.height; ++v) {
    float* z = want_depth ? depth_out.ptr<float>(v) : row_depth_.data();
    detail::lut_row(raw.ptr<std::uint16_t>(v), table, last, z, w);
    if (filter_) detail::filter_row(filter_->row(v), z, filter_->coefficients(), w);
    if (want_xyz) detail::back_project_table_row(rays_, v, z, xyz_out.ptr<float>(v), w);
    if (want_colour) {
      registration_->row_indices(v, z, row_filled_.data(), row_index_.data());
      detail::gather_row(colour.data, row_index_.data(), colour_out.ptr<std::uint8_t>(v), w,
                         registration_->rgb_width() * registration_->rgb_height() - 1);
    }
  }
}

}  // namespace rgbdflow::depth

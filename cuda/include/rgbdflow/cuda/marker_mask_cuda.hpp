// rgbdflow/cuda/marker_mask_cuda.hpp: the marker mask of markers::BlobDetector on the GPU.
//
// BGR -> HSV with OpenCV's 8-bit integer algorithm (hsv.hpp), the HSV range test of
// markers::threshold_hsv (hue wrap-around when h_min > h_max), then the opening (erode, dilate)
// with a open_size x open_size rectangle and the closing (dilate, erode) with a close_size x
// close_size rectangle, as cv::morphologyEx with OpenCV's default border (pixels outside the
// image are ignored) and the kernel's centre anchor; sizes 0 or 1 switch a step off. The result
// equals cv::morphologyEx on threshold_hsv's mask over the whole image.
//
// The mask is always computed over the whole frame (the GPU does not care); the CPU's labelling
// then reads only the search window. One cudaStream_t per instance (or the stream of a producer,
// e.g. DepthPipelineCuda, so the registered colour needs no round trip), pinned host buffers,
// no allocation after construction. Not thread-safe: one caller per instance.
#pragma once

#include <rgbdflow/cuda/hsv.hpp>

#include <cuda_runtime_api.h>
#include <opencv2/core.hpp>

#include <cstdint>

namespace rgbdflow::cuda {

struct MarkerMaskOptions {
  HsvBounds range;     // checked as markers::BlobDetector checks its HsvRange
  int open_size = 3;   // BlobFilter::kernel_size
  int close_size = 0;  // BlobFilter::close_size
};

class MarkerMaskCuda {
 public:
  // stream: a stream to share (not owned), or null to create one. Throws std::runtime_error
  // when CUDA fails, std::invalid_argument for bad options.
  MarkerMaskCuda(int width, int height, const MarkerMaskOptions& options, cudaStream_t stream = nullptr);
  ~MarkerMaskCuda();
  MarkerMaskCuda(const MarkerMaskCuda&) = delete;
  MarkerMaskCuda& operator=(const MarkerMaskCuda&) = delete;

  // Queues the mask of bgr (CV_8UC3 of width x height; copied to a pinned buffer first).
  void submit(const cv::Mat& bgr);
  // Queues the mask of a device image (width x height x 3 bytes, continuous) written earlier on
  // this instance's stream (or ordered before it by the caller).
  void submit_device(const std::uint8_t* d_bgr);
  void wait();
  // CV_8UC1, 255 = marker colour after the morphology; pinned; valid after wait().
  const cv::Mat& mask() const { return mask_h_; }
  cudaStream_t stream() const { return stream_; }
  int width() const { return w_; }
  int height() const { return h_; }

 private:
  void enqueue(const std::uint8_t* d_bgr);

  int w_, h_;
  MarkerMaskOptions options_;
  cudaStream_t stream_ = nullptr;
  bool own_stream_ = false;
  HsvTables* d_tables_ = nullptr;
  std::uint8_t* d_bgr_ = nullptr;
  std::uint8_t *d_a_ = nullptr, *d_b_ = nullptr;  // ping-pong masks
  std::uint8_t* h_bgr_ = nullptr;
  std::uint8_t* h_mask_ = nullptr;
  cv::Mat mask_h_;
};

}  // namespace rgbdflow::cuda

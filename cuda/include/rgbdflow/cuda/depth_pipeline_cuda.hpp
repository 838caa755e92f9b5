// rgbdflow/cuda/depth_pipeline_cuda.hpp: depth::DepthPipeline on the GPU (same inputs, same
// results bit for bit: tests/cuda/gpu_twin_test.cpp).
//
// Two kernels per frame on the pipeline's stream. The first, one thread per pixel: raw level ->
// LUT (the host's DepthLut table, uploaded once) -> per-pixel Kalman (state z, P resident on the
// GPU, the same KalmanCoefficients) -> depth and back-projection (the same RayTable). The second
// (with colour): the colour hole fill from the finished depth of the row's neighbours ->
// registration index -> gather of the colour. Kernels compile with
// --fmad=false and IEEE division, so each float expression rounds as on the CPU.
//
// Each instance owns one cudaStream_t (one per camera) and pinned host buffers for the upload of
// raw depth and colour and the download of the outputs; the constructor allocates everything,
// submit()/wait() allocate nothing. submit() returns once the copies and the kernel are queued,
// so several instances (cameras) overlap on one GPU; wait() blocks until this instance's results
// are on the host. Not thread-safe: one caller per instance.
#pragma once

#include <rgbdflow/depth/depth_pipeline.hpp>
#include <rgbdflow/rig.hpp>

#include <cuda_runtime_api.h>
#include <opencv2/core.hpp>

#include <cstdint>

namespace rgbdflow::cuda {

class DepthPipelineCuda {
 public:
  // As depth::DepthPipeline; throws std::runtime_error when CUDA fails (no device, ...), and
  // std::invalid_argument for options the CPU pipeline rejects.
  DepthPipelineCuda(const CameraSpec& camera, const depth::DepthPipelineOptions& options = {});
  ~DepthPipelineCuda();
  DepthPipelineCuda(const DepthPipelineCuda&) = delete;
  DepthPipelineCuda& operator=(const DepthPipelineCuda&) = delete;

  // Queues one frame. raw: CV_16UC1 of the depth grid; colour: continuous CV_8UC3 of the RGB
  // size (ignored without kOutputColour). The inputs are copied into pinned buffers before
  // submit() returns (the caller may reuse them). Results land in depth()/xyz()/colour() (pinned)
  // after wait(). Throws std::invalid_argument on a size or type mismatch.
  void submit(const cv::Mat& raw, const cv::Mat& colour);
  // The same, downloading into caller-owned images (created when size/type differ; outputs the
  // options do not request are left untouched). They must stay alive until wait(); pinned
  // (cudaHostRegister'ed) memory makes the download asynchronous.
  void submit_into(const cv::Mat& raw, const cv::Mat& colour, cv::Mat& depth_out, cv::Mat& xyz_out,
                   cv::Mat& colour_out);
  // Queues the kernels on frames already uploaded to device_raw()/device_colour_in() (benchmarks,
  // GPU producers) with no download; the results stay in device memory.
  void submit_device_only();
  void wait();
  void reset_filter();  // queued on the stream: state zeroed before the next frame

  const cv::Mat& depth() const { return depth_h_; }
  const cv::Mat& xyz() const { return xyz_h_; }
  const cv::Mat& colour() const { return colour_h_; }
  const Intrinsics& grid() const { return grid_; }
  const depth::DepthPipelineOptions& options() const { return options_; }
  cudaStream_t stream() const { return stream_; }
  // Device buffers: registered colour on the depth grid (w x h x 3 bytes, after the kernel) and
  // the inputs, for a consumer on the same stream (MarkerMaskCuda::submit_device).
  const std::uint8_t* device_colour() const { return d_colour_out_; }
  std::uint16_t* device_raw() { return d_raw_; }
  std::uint8_t* device_colour_in() { return d_colour_in_; }

 private:
  void check_inputs(const cv::Mat& raw, const cv::Mat& colour) const;
  void upload(const cv::Mat& raw, const cv::Mat& colour);
  void launch();

  depth::DepthPipelineOptions options_;
  Intrinsics grid_;
  int rgb_w_ = 0, rgb_h_ = 0;
  bool want_depth_, want_xyz_, want_colour_;
  cudaStream_t stream_ = nullptr;
  // device
  std::uint16_t* d_raw_ = nullptr;
  std::uint8_t* d_colour_in_ = nullptr;
  float* d_lut_ = nullptr;
  std::uint32_t lut_last_ = 0;
  float *d_z_ = nullptr, *d_p_ = nullptr, *d_ax_ = nullptr, *d_by_ = nullptr;
  float *d_w_ = nullptr, *d_p12_ = nullptr, *d_p22_ = nullptr;  // constant-velocity pixel model only
  float *d_depth_ = nullptr, *d_xyz_ = nullptr;
  std::uint8_t* d_colour_out_ = nullptr;
  depth::KalmanCoefficients coeff_;
  float R_[9]{}, T_[3]{}, fx_ = 0, fy_ = 0, cx_ = 0, cy_ = 0;
  bool identity_ = false;
  int hole_fill_ = 0;
  float fallback_depth_ = 0.0f;
  // pinned host
  std::uint16_t* h_raw_ = nullptr;
  std::uint8_t* h_colour_in_ = nullptr;
  void* h_out_[3]{};
  cv::Mat depth_h_, xyz_h_, colour_h_;  // headers over pinned memory
};

}  // namespace rgbdflow::cuda

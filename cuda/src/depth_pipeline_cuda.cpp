#include <rgbdflow/cuda/depth_pipeline_cuda.hpp>
#include <rgbdflow/cuda/device.hpp>

#include "kernels.hpp"

#include <cuda_runtime_api.h>

#include <cstring>
#include <stdexcept>
#include <string>

namespace rgbdflow::cuda {
namespace {

template <typename T>
T* device_alloc(std::size_t count, const char* what) {
  void* p = nullptr;
  check(cudaMalloc(&p, count * sizeof(T)), what);
  return static_cast<T*>(p);
}

void* host_alloc(std::size_t bytes, const char* what) {
  void* p = nullptr;
  check(cudaHostAlloc(&p, bytes, cudaHostAllocDefault), what);
  return p;
}

// True when `m`'s pixels are page-locked (cudaHostRegister / cudaHostAlloc), so copies into it
// are asynchronous.
bool pinned(const cv::Mat& m) {
  cudaPointerAttributes a{};
  if (cudaPointerGetAttributes(&a, m.data) != cudaSuccess) {
    cudaGetLastError();
    return false;
  }
  return a.type == cudaMemoryTypeHost;
}

}  // namespace

DepthPipelineCuda::DepthPipelineCuda(const CameraSpec& camera, const depth::DepthPipelineOptions& options)
    : options_(options),
      grid_(camera.depth_grid()),
      rgb_w_(camera.rgb.width),
      rgb_h_(camera.rgb.height),
      want_depth_(options.outputs & depth::kOutputDepth),
      want_xyz_(options.outputs & depth::kOutputXyz),
      want_colour_(options.outputs & depth::kOutputColour) {
  // The kernels have the separable pinhole rays and the pinhole colour projection only.
  if (grid_.distorted() || (!camera.depth_registered && camera.rgb.distorted()))
    throw std::invalid_argument("DepthPipelineCuda: camera '" + camera.id +
                                "' has lens distortion, which the GPU pipeline does not support; use the CPU "
                                "DepthPipeline");
  // The host objects give the tables and checks of the CPU pipeline (same values by construction).
  const depth::DepthLut lut = depth::DepthLut::for_camera(camera, options.lut);
  const depth::RayTable rays(grid_);
  const depth::ColourRegistration registration(grid_, camera.rgb, camera.ir_to_rgb, camera.depth_registered,
                                               options.colour_hole_fill,
                                               static_cast<float>(options.colour_fallback_depth));
  if (options.temporal_filter) coeff_ = depth::KalmanCoefficients::from(options.filter);
  identity_ = registration.identity();
  hole_fill_ = registration.hole_fill();
  fallback_depth_ = registration.fallback_depth();
  std::memcpy(R_, registration.rotation(), sizeof R_);
  std::memcpy(T_, registration.translation(), sizeof T_);
  fx_ = registration.rgb_fx();
  fy_ = registration.rgb_fy();
  cx_ = registration.rgb_cx();
  cy_ = registration.rgb_cy();

  const std::size_t n = static_cast<std::size_t>(grid_.width) * grid_.height;
  const std::size_t n_rgb = static_cast<std::size_t>(rgb_w_) * rgb_h_;
  check(cudaStreamCreateWithFlags(&stream_, cudaStreamNonBlocking), "cudaStreamCreate");
  d_raw_ = device_alloc<std::uint16_t>(n, "cudaMalloc raw");
  d_lut_ = device_alloc<float>(lut.table().size(), "cudaMalloc lut");
  lut_last_ = lut.last_index();
  check(cudaMemcpy(d_lut_, lut.data(), lut.table().size() * sizeof(float), cudaMemcpyHostToDevice), "upload lut");
  d_ax_ = device_alloc<float>(rays.ax.size(), "cudaMalloc rays");
  d_by_ = device_alloc<float>(rays.by.size(), "cudaMalloc rays");
  check(cudaMemcpy(d_ax_, rays.ax.data(), rays.ax.size() * sizeof(float), cudaMemcpyHostToDevice), "upload rays");
  check(cudaMemcpy(d_by_, rays.by.data(), rays.by.size() * sizeof(float), cudaMemcpyHostToDevice), "upload rays");
  if (options.temporal_filter) {
    d_z_ = device_alloc<float>(n, "cudaMalloc filter state");
    d_p_ = device_alloc<float>(n, "cudaMalloc filter state");
    check(cudaMemset(d_z_, 0, n * sizeof(float)), "cudaMemset");
    check(cudaMemset(d_p_, 0, n * sizeof(float)), "cudaMemset");
    if (coeff_.constant_velocity)
      for (float** d : {&d_w_, &d_p12_, &d_p22_}) {
        *d = device_alloc<float>(n, "cudaMalloc filter state");
        check(cudaMemset(*d, 0, n * sizeof(float)), "cudaMemset");
      }
  }
  // Depth is always computed on the device (xyz and colour need it); only its download is optional.
  d_depth_ = device_alloc<float>(n, "cudaMalloc depth");
  if (want_xyz_) d_xyz_ = device_alloc<float>(3 * n, "cudaMalloc xyz");
  if (want_colour_) {
    d_colour_in_ = device_alloc<std::uint8_t>(3 * n_rgb, "cudaMalloc colour");
    d_colour_out_ = device_alloc<std::uint8_t>(3 * n, "cudaMalloc colour");
    h_colour_in_ = static_cast<std::uint8_t*>(host_alloc(3 * n_rgb, "cudaHostAlloc colour"));
  }
  h_raw_ = static_cast<std::uint16_t*>(host_alloc(n * sizeof(std::uint16_t), "cudaHostAlloc raw"));
  if (want_depth_) {
    h_out_[0] = host_alloc(n * sizeof(float), "cudaHostAlloc depth");
    depth_h_ = cv::Mat(grid_.height, grid_.width, CV_32FC1, h_out_[0]);
  }
  if (want_xyz_) {
    h_out_[1] = host_alloc(3 * n * sizeof(float), "cudaHostAlloc xyz");
    xyz_h_ = cv::Mat(grid_.height, grid_.width, CV_32FC3, h_out_[1]);
  }
  if (want_colour_) {
    h_out_[2] = host_alloc(3 * n, "cudaHostAlloc colour");
    colour_h_ = cv::Mat(grid_.height, grid_.width, CV_8UC3, h_out_[2]);
  }
  check(cudaStreamSynchronize(stream_), "cudaStreamSynchronize");
}

DepthPipelineCuda::~DepthPipelineCuda() {
  if (stream_ != nullptr) cudaStreamSynchronize(stream_);
  for (void* p :
       {static_cast<void*>(d_raw_), static_cast<void*>(d_colour_in_), static_cast<void*>(d_lut_),
        static_cast<void*>(d_z_), static_cast<void*>(d_p_), static_cast<void*>(d_ax_), static_cast<void*>(d_by_),
        static_cast<void*>(d_depth_), static_cast<void*>(d_xyz_), static_cast<void*>(d_colour_out_),
        static_cast<void*>(d_w_), static_cast<void*>(d_p12_), static_cast<void*>(d_p22_)})
    if (p != nullptr) cudaFree(p);
  for (void* p : {static_cast<void*>(h_raw_), static_cast<void*>(h_colour_in_), h_out_[0], h_out_[1], h_out_[2]})
    if (p != nullptr) cudaFreeHost(p);
  if (stream_ != nullptr) cudaStreamDestroy(stream_);
}

void DepthPipelineCuda::check_inputs(const cv::Mat& raw, const cv::Mat& colour) const {
  if (raw.type() != CV_16UC1 || raw.cols != grid_.width || raw.rows != grid_.height)
    throw std::invalid_argument("depth pipeline (CUDA): raw depth must be CV_16UC1 of " + std::to_string(grid_.width) +
                                "x" + std::to_string(grid_.height));
  if (want_colour_ &&
      (colour.type() != CV_8UC3 || colour.cols != rgb_w_ || colour.rows != rgb_h_ || !colour.isContinuous()))
    throw std::invalid_argument("depth pipeline (CUDA): colour must be continuous CV_8UC3 of " +
                                std::to_string(rgb_w_) + "x" + std::to_string(rgb_h_));
}

void DepthPipelineCuda::upload(const cv::Mat& raw, const cv::Mat& colour) {
  // The previous frame's uploads must have left the staging buffers before they are rewritten.
  check(cudaStreamSynchronize(stream_), "cudaStreamSynchronize");
  const std::size_t row = static_cast<std::size_t>(grid_.width) * sizeof(std::uint16_t);
  for (int v = 0; v < grid_.height; ++v) std::memcpy(reinterpret_cast<char*>(h_raw_) + v * row, raw.ptr(v), row);
  check(cudaMemcpyAsync(d_raw_, h_raw_, row * grid_.height, cudaMemcpyHostToDevice, stream_), "upload raw");
  if (want_colour_) {
    const std::size_t bytes = static_cast<std::size_t>(rgb_w_) * rgb_h_ * 3;
    std::memcpy(h_colour_in_, colour.data, bytes);
    check(cudaMemcpyAsync(d_colour_in_, h_colour_in_, bytes, cudaMemcpyHostToDevice, stream_), "upload colour");
  }
}

void DepthPipelineCuda::launch() {
  detail::DepthKernelArgs a;
  a.raw = d_raw_;
  a.lut = d_lut_;
  a.lut_last = lut_last_;
  a.z_state = d_z_;
  a.p_state = d_p_;
  a.q_abs = coeff_.q_abs;
  a.q_rel = coeff_.q_rel;
  a.r_coeff = coeff_.r_coeff;
  a.gate2 = coeff_.gate2;
  a.w_state = d_w_;
  a.p12_state = d_p12_;
  a.p22_state = d_p22_;
  a.accel_var = coeff_.accel_var;
  a.velocity_var0 = coeff_.velocity_var0;
  a.ax = d_ax_;
  a.by = d_by_;
  a.colour = d_colour_in_;
  std::memcpy(a.R, R_, sizeof R_);
  std::memcpy(a.T, T_, sizeof T_);
  a.fx = fx_;
  a.fy = fy_;
  a.cx = cx_;
  a.cy = cy_;
  a.rgb_w = rgb_w_;
  a.rgb_h = rgb_h_;
  a.identity = identity_;
  a.hole_fill = hole_fill_;
  a.fallback_depth = fallback_depth_;
  a.depth_out = d_depth_;
  a.xyz_out = d_xyz_;
  a.colour_out = d_colour_out_;
  a.w = grid_.width;
  a.h = grid_.height;
  detail::launch_depth(a, stream_);
  check(cudaGetLastError(), "depth kernel launch");
}

void DepthPipelineCuda::submit(const cv::Mat& raw, const cv::Mat& colour) {
  check_inputs(raw, colour);
  upload(raw, colour);
  launch();
  const std::size_t n = static_cast<std::size_t>(grid_.width) * grid_.height;
  if (want_depth_)
    check(cudaMemcpyAsync(h_out_[0], d_depth_, n * 4, cudaMemcpyDeviceToHost, stream_), "download depth");
  if (want_xyz_) check(cudaMemcpyAsync(h_out_[1], d_xyz_, n * 12, cudaMemcpyDeviceToHost, stream_), "download xyz");
  if (want_colour_)
    check(cudaMemcpyAsync(h_out_[2], d_colour_out_, n * 3, cudaMemcpyDeviceToHost, stream_), "download colour");
}

void DepthPipelineCuda::submit_into(const cv::Mat& raw, const cv::Mat& colour, cv::Mat& depth_out, cv::Mat& xyz_out,
                                    cv::Mat& colour_out) {
  check_inputs(raw, colour);
  const cv::Size size(grid_.width, grid_.height);
  if (want_depth_) depth_out.create(size, CV_32FC1);
  if (want_xyz_) xyz_out.create(size, CV_32FC3);
  if (want_colour_) colour_out.create(size, CV_8UC3);
  upload(raw, colour);
  launch();
  auto download = [this](cv::Mat& dst, const void* src, std::size_t row_bytes, const char* what) {
    if (dst.isContinuous() && pinned(dst))
      check(cudaMemcpyAsync(dst.data, src, row_bytes * dst.rows, cudaMemcpyDeviceToHost, stream_), what);
    else  // pageable or strided: a 2D copy (synchronous for pageable memory)
      check(cudaMemcpy2DAsync(dst.data, dst.step, src, row_bytes, row_bytes, dst.rows, cudaMemcpyDeviceToHost, stream_),
            what);
  };
  const std::size_t w = grid_.width;
  if (want_depth_) download(depth_out, d_depth_, w * 4, "download depth");
  if (want_xyz_) download(xyz_out, d_xyz_, w * 12, "download xyz");
  if (want_colour_) download(colour_out, d_colour_out_, w * 3, "download colour");
}

void DepthPipelineCuda::submit_device_only() { launch(); }

void DepthPipelineCuda::wait() { check(cudaStreamSynchronize(stream_), "depth pipeline (CUDA)"); }

void DepthPipelineCuda::reset_filter() {
  if (d_z_ == nullptr) return;
  const std::size_t n = static_cast<std::size_t>(grid_.width) * grid_.height * sizeof(float);
  check(cudaMemsetAsync(d_z_, 0, n, stream_), "reset filter");
  check(cudaMemsetAsync(d_p_, 0, n, stream_), "reset filter");
  for (float* d : {d_w_, d_p12_, d_p22_})
    if (d != nullptr) check(cudaMemsetAsync(d, 0, n, stream_), "reset filter");
}

}  // namespace rgbdflow::cuda

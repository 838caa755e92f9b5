// Per-stage depth kernels and the fused pipeline at 640 x 480, one thread (ms per frame =
// reported time).
#include "../frames.hpp"

#include <rgbdflow/depth/depth_pipeline.hpp>

#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>

#include <random>

namespace {

using namespace rgbdflow;
using namespace rgbdflow::depth;

using bench::colour_frame;
using bench::kinect_camera;
using bench::raw_frame;

struct Setup {
  Setup() { cv::setNumThreads(1); }
} setup;

void BM_Lut(benchmark::State& st) {
  const CameraSpec cam = kinect_camera();
  const DepthLut lut = DepthLut::kinect(cam.disparity, cam.correction, {});
  const cv::Mat raw = raw_frame(1);
  cv::Mat depth(480, 640, CV_32FC1);
  for (auto _ : st) {
    lut.apply(raw, depth);
    benchmark::DoNotOptimize(depth.data);
  }
}
BENCHMARK(BM_Lut)->Unit(benchmark::kMillisecond);

void BM_TemporalFilter(benchmark::State& st) {
  const CameraSpec cam = kinect_camera();
  const DepthLut lut = DepthLut::kinect(cam.disparity, cam.correction, {});
  cv::Mat d0, d1, out(480, 640, CV_32FC1);
  lut.apply(raw_frame(1), d0);
  lut.apply(raw_frame(2), d1);
  TemporalFilterOptions o;
  o.model = st.range(0) == 0 ? PixelMotionModel::kRandomWalk : PixelMotionModel::kConstantVelocity;
  TemporalDepthFilter filter(640, 480, o);
  int k = 0;
  for (auto _ : st) {
    filter.update((k++ & 1) ? d1 : d0, out);
    benchmark::DoNotOptimize(out.data);
  }
}
// 0: the paper's random walk; 1: constant velocity (the default).
BENCHMARK(BM_TemporalFilter)->Arg(0)->Arg(1)->ArgName("constant_velocity")->Unit(benchmark::kMillisecond);

void BM_BackProject(benchmark::State& st) {
  const CameraSpec cam = kinect_camera();
  cv::Mat depth, xyz(480, 640, CV_32FC3);
  DepthLut::kinect(cam.disparity, {}, {}).apply(raw_frame(1), depth);
  for (auto _ : st) {
    back_project(depth, cam.ir, xyz);
    benchmark::DoNotOptimize(xyz.data);
  }
}
BENCHMARK(BM_BackProject)->Unit(benchmark::kMillisecond);

void BM_Registration(benchmark::State& st) {
  const CameraSpec cam = kinect_camera();
  cv::Mat depth, out(480, 640, CV_8UC3);
  DepthLut::kinect(cam.disparity, {}, {}).apply(raw_frame(1), depth);
  const cv::Mat colour = colour_frame();
  const ColourRegistration reg(cam.ir, cam.rgb, cam.ir_to_rgb, false, static_cast<int>(st.range(0)));
  for (auto _ : st) {
    reg.apply(depth, colour, out);
    benchmark::DoNotOptimize(out.data);
  }
}
BENCHMARK(BM_Registration)->Arg(0)->Arg(3)->ArgName("hole_fill")->Unit(benchmark::kMillisecond);

void BM_FusedPipeline(benchmark::State& st) {
  CameraSpec cam = kinect_camera();
  DepthPipelineOptions o;
  o.temporal_filter = st.range(0) != 0;  // 0: off, 1: random walk, 2: constant velocity
  o.filter.model = st.range(0) == 2 ? PixelMotionModel::kConstantVelocity : PixelMotionModel::kRandomWalk;
  o.colour_hole_fill = static_cast<int>(st.range(1));
  DepthPipeline p(cam, o);
  const cv::Mat r0 = raw_frame(1), r1 = raw_frame(2), colour = colour_frame();
  int k = 0;
  for (auto _ : st) {
    p.process((k++ & 1) ? r1 : r0, colour);
    benchmark::DoNotOptimize(p.colour().data);
  }
}
// filter 2 (constant velocity) and hole_fill 3 are what depth.pipeline runs by default.
BENCHMARK(BM_FusedPipeline)
    ->Args({2, 3})
    ->Args({1, 3})
    ->Args({1, 0})
    ->Args({0, 3})
    ->ArgNames({"filter", "hole_fill"})
    ->Unit(benchmark::kMillisecond);

void BM_FusedPipelineTum(benchmark::State& st) {
  CameraSpec cam;
  cam.rgb = {640, 480, 525.0, 525.0, 319.5, 239.5};
  cam.depth_registered = true;
  cam.depth_scale = 5000.0;
  DepthPipelineOptions o;
  o.colour_hole_fill = static_cast<int>(st.range(0));
  DepthPipeline p(cam, o);
  cv::Mat raw = raw_frame(1);
  raw *= 8;  // 16-bit fixed-point depth
  const cv::Mat colour = colour_frame();
  for (auto _ : st) {
    p.process(raw, colour);
    benchmark::DoNotOptimize(p.colour().data);
  }
}
// hole_fill 3 is depth.pipeline's default.
BENCHMARK(BM_FusedPipelineTum)->Arg(3)->Arg(0)->ArgName("hole_fill")->Unit(benchmark::kMillisecond);

// With lens distortion (TUM fr1's published lens on both cameras): per-pixel ray tables for the
// xyz and the RGB lens in the registration; compare with BM_FusedPipeline/filter:1/hole_fill:3.
const Distortion kFr1Lens{0.262383, -0.953104, -0.005358, 0.002628, 1.163314};

void BM_FusedPipelineLens(benchmark::State& st) {
  CameraSpec cam = kinect_camera();
  cam.ir.distortion = kFr1Lens;
  cam.rgb.distortion = kFr1Lens;
  DepthPipeline p(cam, {});
  const cv::Mat r0 = raw_frame(1), r1 = raw_frame(2), colour = colour_frame();
  int k = 0;
  for (auto _ : st) {
    p.process((k++ & 1) ? r1 : r0, colour);
    benchmark::DoNotOptimize(p.colour().data);
  }
}
BENCHMARK(BM_FusedPipelineLens)->Unit(benchmark::kMillisecond);

// The one-off cost of a lens: undistorting every pixel once, when a camera's stage is built.
void BM_RayTableLens(benchmark::State& st) {
  Intrinsics k = kinect_camera().ir;
  k.distortion = kFr1Lens;
  for (auto _ : st) {
    const RayTable r(k);
    benchmark::DoNotOptimize(r.rx.data());
  }
}
BENCHMARK(BM_RayTableLens)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();

// Marker steps at 640 x 480, one thread: a textured background, the robot's three yellow
// markers and a few distractors.
#ifdef RGBDFLOW_BENCH_SIM_LAB
#include "../frames.hpp"

#include <rgbdflow/capture/sim/lab_layout.hpp>
#include <rgbdflow/capture/sim/simulator.hpp>
#include <rgbdflow/depth/depth_pipeline.hpp>
#endif
#include <rgbdflow/markers/marker_detector.hpp>

#include <benchmark/benchmark.h>
#include <opencv2/imgproc.hpp>

namespace {

using namespace rgbdflow::markers;

const rgbdflow::bench::MarkerScene frame;

void BM_CvtColorInRange(benchmark::State& st) {
  cv::Mat hsv, mask;
  for (auto _ : st) {
    threshold_hsv(frame.colour, yellow_range(), hsv, mask);
    benchmark::DoNotOptimize(mask.data);
  }
}
BENCHMARK(BM_CvtColorInRange)->Unit(benchmark::kMillisecond);

void BM_CvtColorInRangeRedWrap(benchmark::State& st) {
  cv::Mat hsv, mask;
  for (auto _ : st) {
    threshold_hsv(frame.colour, red_range(), hsv, mask);
    benchmark::DoNotOptimize(mask.data);
  }
}
BENCHMARK(BM_CvtColorInRangeRedWrap)->Unit(benchmark::kMillisecond);

void BM_BlobDetector(benchmark::State& st) {
  BlobDetector det;
  for (auto _ : st) benchmark::DoNotOptimize(det.detect(frame.colour).size());
}
BENCHMARK(BM_BlobDetector)->Unit(benchmark::kMillisecond);

void BM_MarkerDetectorFullFrame(benchmark::State& st) {
  MarkerDetector det;
  for (auto _ : st) benchmark::DoNotOptimize(det.detect(frame.colour, frame.xyz).pose.valid);
  st.counters["valid"] = det.detect(frame.colour, frame.xyz).pose.valid;
}
BENCHMARK(BM_MarkerDetectorFullFrame)->Unit(benchmark::kMillisecond);

void BM_MarkerDetectorWindow(benchmark::State& st) {
  MarkerDetector det;
  const cv::Rect w = MarkerDetector::window_around({290, 240}, 80, 80, frame.colour.size());
  for (auto _ : st) benchmark::DoNotOptimize(det.detect(frame.colour, frame.xyz, w).pose.valid);
  st.counters["valid"] = det.detect(frame.colour, frame.xyz, w).pose.valid;
}
BENCHMARK(BM_MarkerDetectorWindow)->Unit(benchmark::kMillisecond);

#ifdef RGBDFLOW_BENCH_SIM_LAB
// The simulated lab as the graph sees it: camera k0's frame after depth.pipeline (its defaults:
// colour registered on the depth grid with the hole fill, xyz), the case of markers.detect in
// five_kinect.json: the first tick from 30 on where the detector finds all three markers.
struct SimLabFrame {
  cv::Mat colour, xyz;
  std::uint64_t tick = 0;
  SimLabFrame() {
    cv::setNumThreads(1);
    const auto cams = rgbdflow::capture::sim::default_lab_cameras();
    rgbdflow::capture::sim::SimConfig cfg;
    cfg.parallel = false;
    rgbdflow::capture::sim::MultiKinectSimulator sim(cfg, cams);
    std::vector<rgbdflow::capture::sim::SimFrame> out;
    rgbdflow::depth::DepthPipelineOptions options;  // depth.pipeline's defaults
    options.temporal_filter = false;                // but one frame on its own
    rgbdflow::depth::DepthPipeline pipe(cams[0], options);
    MarkerDetector det;
    for (tick = 30; tick < 900; ++tick) {
      sim.render(tick, out);
      pipe.process(out[0].raw_disparity, out[0].bgr);
      if (det.detect(pipe.colour(), pipe.xyz()).pose.valid) break;
    }
    colour = pipe.colour().clone();
    xyz = pipe.xyz().clone();
  }
};
const SimLabFrame& sim_frame() {
  static const SimLabFrame f;
  return f;
}

void BM_SimLabThreshold(benchmark::State& st) {
  cv::Mat hsv, mask;
  for (auto _ : st) {
    threshold_hsv(sim_frame().colour, yellow_range(), hsv, mask);
    benchmark::DoNotOptimize(mask.data);
  }
}
BENCHMARK(BM_SimLabThreshold)->Unit(benchmark::kMillisecond);

// The threshold as baseline.markers does it, two whole-frame OpenCV calls (threshold_hsv is the
// same two calls; a row pre-test that skipped rows without saturated pixels was tried and lost:
// 0.75 vs 0.55 ms on this frame, where 40-75 % of the rows hold saturated pixels).
void BM_SimLabThresholdPlainOpenCv(benchmark::State& st) {
  cv::Mat hsv, mask;
  const HsvRange r = yellow_range();
  for (auto _ : st) {
    cv::cvtColor(sim_frame().colour, hsv, cv::COLOR_BGR2HSV);
    cv::inRange(hsv, cv::Scalar(r.h_min, r.s_min, r.v_min), cv::Scalar(r.h_max, r.s_max, r.v_max), mask);
    benchmark::DoNotOptimize(mask.data);
  }
}
BENCHMARK(BM_SimLabThresholdPlainOpenCv)->Unit(benchmark::kMillisecond);

void BM_SimLabMarkerDetectorFullFrame(benchmark::State& st) {
  MarkerDetector det;
  const auto& f = sim_frame();
  for (auto _ : st) benchmark::DoNotOptimize(det.detect(f.colour, f.xyz).pose.valid);
  st.counters["valid"] = det.detect(f.colour, f.xyz).pose.valid;
  st.counters["tick"] = static_cast<double>(f.tick);
}
BENCHMARK(BM_SimLabMarkerDetectorFullFrame)->Unit(benchmark::kMillisecond);
#endif

}  // namespace

BENCHMARK_MAIN();

// The baseline's steps at 640 x 480, one thread (ms per camera-frame = reported time): each step
// of baseline.depth (BaselineDepth) and baseline.markers (BaselineMarkers) on its own, in the
// stage's order, and each stage whole. The depth frame, camera and correction are bench/depth's
// (a slanted surface 1-4 m with 5 % holes, the 8th-degree correction of a lab camera, random
// colour); the marker frame is bench/markers' (textured background, three markers, two
// distractors). A few calls that the baseline does not make are timed beside the ones it does
// (remap LINEAR, connectedComponentsWithStats with CCL_BBDT, morphologyEx OPEN), for the
// comparison in docs/performance.md.
#include "../frames.hpp"

#include <rgbdflow/baseline/baseline_depth.hpp>
#include <rgbdflow/baseline/baseline_markers.hpp>

#include <benchmark/benchmark.h>
#include <opencv2/imgproc.hpp>

namespace {

using namespace rgbdflow;
using rgbdflow::baseline::BaselineDepth;
using rgbdflow::baseline::BaselineMarkers;

using bench::kinect_camera;

struct DepthFrames {
  cv::Mat raw[2], bgr;
  DepthFrames() {
    cv::setNumThreads(1);
    raw[0] = bench::raw_frame(1);  // bench/depth's frames
    raw[1] = bench::raw_frame(2);
    bgr = bench::colour_frame();
  }
};
const DepthFrames& depth_frames() {
  static const DepthFrames f;
  return f;
}

// bench/markers' frame.
const bench::MarkerScene& marker_frame() {
  static const bench::MarkerScene f;
  return f;
}

// baseline.depth's defaults (depth.pipeline's parameters).
BaselineDepth make_depth() { return BaselineDepth(kinect_camera(), depth::DepthPipelineOptions{}); }

// ---- baseline.depth, step by step --------------------------------------------------------------

// Raw -> corrected metres: the 2048-entry table (validity and correction in it), one lookup per
// pixel.
void BM_DepthToDepth(benchmark::State& st) {
  BaselineDepth b = make_depth();
  for (auto _ : st) b.to_depth(depth_frames().raw[0]);
}
BENCHMARK(BM_DepthToDepth)->Unit(benchmark::kMillisecond);

// The filter on alternate frames (its state carried over), the depth made untimed before each.
void BM_DepthTemporalFilter(benchmark::State& st) {
  BaselineDepth b = make_depth();
  cv::Mat depth;
  int k = 0;
  for (auto _ : st) {
    st.PauseTiming();
    b.to_depth(depth_frames().raw[k++ & 1]);
    st.ResumeTiming();
    b.filter(depth);
    benchmark::DoNotOptimize(depth.data);
  }
}
BENCHMARK(BM_DepthTemporalFilter)->Unit(benchmark::kMillisecond);

struct FilteredDepth {
  BaselineDepth b = make_depth();
  cv::Mat depth, xyz, colour;
  FilteredDepth() { b.process(depth_frames().raw[0], depth_frames().bgr, depth, xyz, colour); }
};

void BM_DepthBackProject(benchmark::State& st) {
  FilteredDepth f;
  for (auto _ : st) {
    f.b.back_project(f.depth, f.xyz);
    benchmark::DoNotOptimize(f.xyz.data);
  }
}
BENCHMARK(BM_DepthBackProject)->Unit(benchmark::kMillisecond);

void BM_DepthRegistrationMaps(benchmark::State& st) {
  FilteredDepth f;
  for (auto _ : st) f.b.registration_maps(f.depth);
}
BENCHMARK(BM_DepthRegistrationMaps)->Unit(benchmark::kMillisecond);

void BM_DepthRemapNearest(benchmark::State& st) {
  FilteredDepth f;
  for (auto _ : st) {
    f.b.remap(depth_frames().bgr, f.colour);
    benchmark::DoNotOptimize(f.colour.data);
  }
}
BENCHMARK(BM_DepthRemapNearest)->Unit(benchmark::kMillisecond);

// Not a baseline step: what the remap cost with INTER_LINEAR (the baseline's choice before).
void BM_DepthRemapLinear(benchmark::State& st) {
  FilteredDepth f;
  for (auto _ : st) {
    cv::remap(depth_frames().bgr, f.colour, f.b.map_x(), f.b.map_y(), cv::INTER_LINEAR, cv::BORDER_CONSTANT,
              cv::Scalar(0, 0, 0));
    benchmark::DoNotOptimize(f.colour.data);
  }
}
BENCHMARK(BM_DepthRemapLinear)->Unit(benchmark::kMillisecond);

void BM_DepthWhole(benchmark::State& st) {
  BaselineDepth b = make_depth();
  cv::Mat depth, xyz, colour;
  int k = 0;
  for (auto _ : st) {
    b.process(depth_frames().raw[k++ & 1], depth_frames().bgr, depth, xyz, colour);
    benchmark::DoNotOptimize(colour.data);
  }
}
BENCHMARK(BM_DepthWhole)->Unit(benchmark::kMillisecond);

// ---- baseline.markers, step by step ------------------------------------------------------------

void BM_MarkersThreshold(benchmark::State& st) {
  BaselineMarkers m({});
  for (auto _ : st) m.threshold(marker_frame().colour);
}
BENCHMARK(BM_MarkersThreshold)->Unit(benchmark::kMillisecond);

// erode + dilate read the threshold's mask and write it back: the threshold is made again,
// untimed, before each (as for the closing and the components).
void BM_MarkersOpening(benchmark::State& st) {
  BaselineMarkers m({});
  for (auto _ : st) {
    st.PauseTiming();
    m.threshold(marker_frame().colour);
    st.ResumeTiming();
    m.open();
  }
}
BENCHMARK(BM_MarkersOpening)->Unit(benchmark::kMillisecond);

void BM_MarkersClosing(benchmark::State& st) {
  BaselineMarkers m({});
  for (auto _ : st) {
    st.PauseTiming();
    m.threshold(marker_frame().colour);
    m.open();
    st.ResumeTiming();
    m.close();
  }
}
BENCHMARK(BM_MarkersClosing)->Unit(benchmark::kMillisecond);

BaselineMarkers filtered_mask() {
  BaselineMarkers m({});
  m.threshold(marker_frame().colour);
  m.open();
  m.close();
  return m;
}

void BM_MarkersComponents(benchmark::State& st) {
  BaselineMarkers m = filtered_mask();
  for (auto _ : st) benchmark::DoNotOptimize(m.components());
}
BENCHMARK(BM_MarkersComponents)->Unit(benchmark::kMillisecond);

// Not a baseline step: the same components with CCL_BBDT (markers.detect's choice) and the
// opening as one morphologyEx call.
void BM_MarkersComponentsBbdt(benchmark::State& st) {
  const BaselineMarkers m = filtered_mask();
  cv::Mat labels, stats, centroids;
  for (auto _ : st)
    benchmark::DoNotOptimize(
        cv::connectedComponentsWithStats(m.mask(), labels, stats, centroids, 8, CV_32S, cv::CCL_BBDT));
}
BENCHMARK(BM_MarkersComponentsBbdt)->Unit(benchmark::kMillisecond);

void BM_MarkersMorphologyExOpen(benchmark::State& st) {
  BaselineMarkers m({});
  m.threshold(marker_frame().colour);
  const cv::Mat k = cv::getStructuringElement(cv::MORPH_RECT, {3, 3});
  cv::Mat out;
  for (auto _ : st) cv::morphologyEx(m.mask(), out, cv::MORPH_OPEN, k);
}
BENCHMARK(BM_MarkersMorphologyExOpen)->Unit(benchmark::kMillisecond);

void BM_MarkersBlobs(benchmark::State& st) {
  BaselineMarkers m = filtered_mask();
  const int n = m.components();
  for (auto _ : st) m.blobs(n, marker_frame().xyz);
}
BENCHMARK(BM_MarkersBlobs)->Unit(benchmark::kMillisecond);

void BM_MarkersPose(benchmark::State& st) {
  BaselineMarkers m = filtered_mask();
  m.blobs(m.components(), marker_frame().xyz);
  for (auto _ : st) {
    // detect_from_blobs reads the accepted blobs and leaves them as they were.
    benchmark::DoNotOptimize(m.pose(marker_frame().xyz).pose.valid);
  }
  st.counters["valid"] = m.pose(marker_frame().xyz).pose.valid;
}
BENCHMARK(BM_MarkersPose)->Unit(benchmark::kMillisecond);

void BM_MarkersWhole(benchmark::State& st) {
  BaselineMarkers m({});
  for (auto _ : st) benchmark::DoNotOptimize(m.detect(marker_frame().colour, marker_frame().xyz).pose.valid);
  st.counters["valid"] = m.detect(marker_frame().colour, marker_frame().xyz).pose.valid;
}
BENCHMARK(BM_MarkersWhole)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();

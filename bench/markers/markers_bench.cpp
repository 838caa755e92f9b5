// Marker steps at 640 x 480, one thread: a textured background, the robot's three yellow
// markers and a few distractors.
#include <rgbdflow/markers/marker_detector.hpp>

#include <benchmark/benchmark.h>
#include <opencv2/imgproc.hpp>

namespace {

using namespace rgbdflow::markers;

struct Frame {
  cv::Mat colour, xyz;
  Frame() {
    cv::setNumThreads(1);
    colour.create(480, 640, CV_8UC3);
    cv::randu(colour, 0, 256);
    cv::GaussianBlur(colour, colour, {0, 0}, 2);
    const cv::Scalar yellow(0, 230, 240);
    // Markers of a robot at 2.5 m (f = 525: 0.27 m = 57 px), 6 px radius; two distractors.
    for (const cv::Point p : {cv::Point(320, 240), cv::Point(263, 215), cv::Point(263, 265),
                              cv::Point(500, 100), cv::Point(100, 400)})
      cv::circle(colour, p, 6, yellow, cv::FILLED);
    xyz.create(480, 640, CV_32FC3);
    for (int v = 0; v < 480; ++v)
      for (int u = 0; u < 640; ++u)
        xyz.at<cv::Vec3f>(v, u) = cv::Vec3f((u - 319.5f) * 2.5f / 525, (v - 239.5f) * 2.5f / 525, 2.5f);
  }
} const frame;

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

}  // namespace

BENCHMARK_MAIN();

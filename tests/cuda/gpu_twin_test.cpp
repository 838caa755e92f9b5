// GPU vs CPU twins on simulated frames (five lab cameras, several ticks so the per-pixel filter
// state matters): DepthPipelineCuda against depth::DepthPipeline (depth and xyz within 1e-6 m,
// expected bit-equal; registered colour identical), MarkerMaskCuda against threshold_hsv +
// cv::morphologyEx (identical masks, also hue wrap-around and an even kernel), and
// MaskMarkerDetector on the GPU mask against markers::MarkerDetector (centroids within 0.01 px,
// equal poses). Every test skips without a CUDA device.
#include <rgbdflow/capture/sim/lab_layout.hpp>
#include <rgbdflow/capture/sim/simulator.hpp>
#include <rgbdflow/cuda/depth_pipeline_cuda.hpp>
#include <rgbdflow/cuda/device.hpp>
#include <rgbdflow/cuda/marker_mask_cuda.hpp>
#include <rgbdflow/cuda/mask_marker_detector.hpp>
#include <rgbdflow/depth/depth_pipeline.hpp>
#include <rgbdflow/markers/marker_detector.hpp>

#include <opencv2/imgproc.hpp>

#include <gtest/gtest.h>

#include <memory>
#include <random>
#include <vector>

namespace rgbdflow::cuda {
namespace {

using capture::sim::MultiKinectSimulator;

class GpuTwin : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string error;
    if (device_count(&error) == 0) GTEST_SKIP() << "no CUDA device (" << error << ")";
  }
};

// Frames of the five-camera lab, ticks 0, step, 2 step, ...
struct SimFrames {
  std::vector<CameraSpec> cameras;
  std::vector<std::vector<capture::sim::SimFrame>> ticks;  // [tick][camera]
};

const SimFrames& sim_frames() {
  static const SimFrames f = [] {
    SimFrames s;
    s.cameras = capture::sim::default_lab_cameras();
    capture::sim::SimConfig config;
    config.parallel = false;
    MultiKinectSimulator sim(config, s.cameras);
    for (std::uint64_t t = 0; t < 12; ++t) {
      std::vector<capture::sim::SimFrame> frames;
      sim.render(t * 5, frames);
      for (auto& fr : frames) {  // own the pixels (the simulator reuses its buffers)
        fr.raw_disparity = fr.raw_disparity.clone();
        fr.bgr = fr.bgr.clone();
      }
      s.ticks.push_back(std::move(frames));
    }
    return s;
  }();
  return f;
}

double max_abs_diff(const cv::Mat& a, const cv::Mat& b) {
  if (a.size() != b.size() || a.type() != b.type()) return 1e30;
  return cv::norm(a, b, cv::NORM_INF);
}

void expect_depth_twins(const depth::DepthPipelineOptions& options) {
  const SimFrames& s = sim_frames();
  for (std::size_t c = 0; c < s.cameras.size(); ++c) {
    depth::DepthPipeline cpu(s.cameras[c], options);
    DepthPipelineCuda gpu(s.cameras[c], options);
    for (std::size_t t = 0; t < s.ticks.size(); ++t) {
      const auto& f = s.ticks[t][c];
      if (!f.delivered) continue;
      cpu.process(f.raw_disparity, f.bgr);
      gpu.submit(f.raw_disparity, f.bgr);
      gpu.wait();
      SCOPED_TRACE("camera " + std::to_string(c) + " tick " + std::to_string(t));
      if (options.outputs & depth::kOutputDepth) {
        EXPECT_LE(max_abs_diff(cpu.depth(), gpu.depth()), 1e-6);
        EXPECT_EQ(max_abs_diff(cpu.depth(), gpu.depth()), 0.0) << "expected bit-equal depth";
      }
      if (options.outputs & depth::kOutputXyz) {
        EXPECT_LE(max_abs_diff(cpu.xyz(), gpu.xyz()), 1e-6);
      }
      if (options.outputs & depth::kOutputColour) {
        EXPECT_EQ(max_abs_diff(cpu.colour(), gpu.colour()), 0.0);
      }
    }
  }
}

TEST_F(GpuTwin, DepthPipelineEqualsCpuOverTicksWithTheFilter) { expect_depth_twins({}); }

TEST_F(GpuTwin, DepthPipelineEqualsCpuWithTheConstantVelocityPixelModel) {
  depth::DepthPipelineOptions o;
  o.filter.model = depth::PixelMotionModel::kConstantVelocity;
  expect_depth_twins(o);
}

TEST_F(GpuTwin, DepthPipelineEqualsCpuWithTheColourHoleFill) {
  for (const int fill : {1, 3, 8}) {
    SCOPED_TRACE("hole fill " + std::to_string(fill));
    depth::DepthPipelineOptions o;
    o.colour_hole_fill = fill;
    expect_depth_twins(o);
  }
}

// TUM-style registered fixed-point depth (identity registration) with random holes, and radii
// up to far beyond the row's width.
TEST_F(GpuTwin, TumDepthWithTheColourHoleFillEqualsCpu) {
  CameraSpec cam;
  cam.rgb = {640, 480, 525.0, 525.0, 319.5, 239.5};
  cam.depth_registered = true;
  cam.depth_scale = 5000.0;
  std::mt19937 rng(9);
  std::uniform_int_distribution<int> level(0, 30000), hole(0, 9);
  std::vector<cv::Mat> raws;
  for (int k = 0; k < 3; ++k) {
    cv::Mat raw(480, 640, CV_16UC1);
    for (int v = 0; v < 480; ++v)
      for (int u = 0; u < 640; ++u)
        raw.at<std::uint16_t>(v, u) = v == 100 || hole(rng) == 0 ? 0 : static_cast<std::uint16_t>(level(rng));
    raws.push_back(raw);
  }
  cv::Mat colour(480, 640, CV_8UC3);
  cv::randu(colour, 0, 256);
  for (const int fill : {0, 2, 5000}) {
    SCOPED_TRACE("hole fill " + std::to_string(fill));
    depth::DepthPipelineOptions o;
    o.colour_hole_fill = fill;
    depth::DepthPipeline cpu(cam, o);
    DepthPipelineCuda gpu(cam, o);
    for (const cv::Mat& raw : raws) {
      cpu.process(raw, colour);
      gpu.submit(raw, colour);
      gpu.wait();
      EXPECT_EQ(max_abs_diff(cpu.depth(), gpu.depth()), 0.0);
      EXPECT_EQ(max_abs_diff(cpu.colour(), gpu.colour()), 0.0);
    }
    EXPECT_GT(cv::countNonZero(gpu.colour().reshape(1)), 100000);
  }
}

TEST_F(GpuTwin, DepthPipelineEqualsCpuWithoutFilterValidityOrCorrection) {
  depth::DepthPipelineOptions o;
  o.temporal_filter = false;
  o.lut.validity = false;
  o.lut.correction = false;
  expect_depth_twins(o);
}

TEST_F(GpuTwin, SubmitIntoCallerImagesEqualsOwnBuffers) {
  const SimFrames& s = sim_frames();
  DepthPipelineCuda a(s.cameras[0]), b(s.cameras[0]);
  cv::Mat d, x, c;
  for (const auto& tick : s.ticks) {
    a.submit(tick[0].raw_disparity, tick[0].bgr);
    b.submit_into(tick[0].raw_disparity, tick[0].bgr, d, x, c);
    a.wait();
    b.wait();
    EXPECT_EQ(max_abs_diff(a.depth(), d), 0.0);
    EXPECT_EQ(max_abs_diff(a.xyz(), x), 0.0);
    EXPECT_EQ(max_abs_diff(a.colour(), c), 0.0);
  }
}

cv::Mat cpu_mask(const cv::Mat& bgr, const markers::HsvRange& r, int open, int close) {
  cv::Mat hsv, mask;
  markers::threshold_hsv(bgr, r, hsv, mask);
  if (open > 1) cv::morphologyEx(mask, mask, cv::MORPH_OPEN, cv::getStructuringElement(cv::MORPH_RECT, {open, open}));
  if (close > 1)
    cv::morphologyEx(mask, mask, cv::MORPH_CLOSE, cv::getStructuringElement(cv::MORPH_RECT, {close, close}));
  return mask;
}

TEST_F(GpuTwin, MarkerMaskEqualsOpenCvThresholdAndMorphology) {
  const SimFrames& s = sim_frames();
  struct Case {
    markers::HsvRange range;
    int open, close;
  };
  const Case cases[] = {{markers::yellow_range(), 3, 5},
                        {markers::yellow_range(), 0, 0},
                        {markers::yellow_range(), 4, 6},
                        {markers::red_range(), 3, 5},
                        {{0, 179, 0, 255, 30, 255}, 7, 3}};
  cv::Mat noise(480, 640, CV_8UC3);
  cv::randu(noise, 0, 256);
  for (const Case& k : cases) {
    const MarkerMaskOptions o{
        {k.range.h_min, k.range.h_max, k.range.s_min, k.range.s_max, k.range.v_min, k.range.v_max}, k.open, k.close};
    for (std::size_t c = 0; c < s.cameras.size(); ++c) {
      depth::DepthPipeline cpu(s.cameras[c]);
      MarkerMaskCuda gpu(640, 480, o);
      for (std::size_t t = 0; t < s.ticks.size(); t += 3) {
        cpu.process(s.ticks[t][c].raw_disparity, s.ticks[t][c].bgr);
        gpu.submit(cpu.colour());
        gpu.wait();
        EXPECT_EQ(max_abs_diff(gpu.mask(), cpu_mask(cpu.colour(), k.range, k.open, k.close)), 0.0)
            << "camera " << c << " tick " << t << " open " << k.open << " close " << k.close;
      }
    }
    MarkerMaskCuda gpu(640, 480, o);
    gpu.submit(noise);
    gpu.wait();
    EXPECT_EQ(max_abs_diff(gpu.mask(), cpu_mask(noise, k.range, k.open, k.close)), 0.0) << "noise image";
  }
}

TEST_F(GpuTwin, MarkerMaskFromTheDepthPipelinesDeviceColourNeedsNoRoundTrip) {
  const SimFrames& s = sim_frames();
  depth::DepthPipeline cpu(s.cameras[1]);
  DepthPipelineCuda gpu(s.cameras[1]);
  MarkerMaskCuda mask(640, 480, {{}, 3, 5}, gpu.stream());
  for (const auto& tick : s.ticks) {
    cpu.process(tick[1].raw_disparity, tick[1].bgr);
    gpu.submit(tick[1].raw_disparity, tick[1].bgr);
    mask.submit_device(gpu.device_colour());
    mask.wait();
    EXPECT_EQ(max_abs_diff(mask.mask(), cpu_mask(cpu.colour(), markers::yellow_range(), 3, 5)), 0.0);
  }
}

TEST_F(GpuTwin, DetectionFromTheGpuMaskEqualsTheCpuDetector) {
  const SimFrames& s = sim_frames();
  const markers::MarkerDetectorOptions o;  // markers.detect's defaults
  int poses = 0;
  for (std::size_t c = 0; c < s.cameras.size(); ++c) {
    depth::DepthPipeline cpu(s.cameras[c]);
    DepthPipelineCuda gpu(s.cameras[c]);
    markers::MarkerDetector cpu_det(o);
    MaskMarkerDetector gpu_det(o);
    MarkerMaskCuda mask(640, 480, {{}, o.filter.kernel_size, o.filter.close_size});
    for (std::size_t t = 0; t < s.ticks.size(); ++t) {
      const auto& f = s.ticks[t][c];
      if (!f.delivered) continue;
      cpu.process(f.raw_disparity, f.bgr);
      gpu.submit(f.raw_disparity, f.bgr);
      gpu.wait();
      mask.submit(gpu.colour());
      mask.wait();
      const markers::MarkerDetection& a = cpu_det.detect(cpu.colour(), cpu.xyz());
      const markers::MarkerDetection& b = gpu_det.detect(mask.mask(), gpu.xyz());
      SCOPED_TRACE("camera " + std::to_string(c) + " tick " + std::to_string(t));
      ASSERT_EQ(a.blobs.size(), b.blobs.size());
      for (std::size_t i = 0; i < a.blobs.size(); ++i) {
        EXPECT_NEAR(a.blobs[i].centroid.x(), b.blobs[i].centroid.x(), 0.01);
        EXPECT_NEAR(a.blobs[i].centroid.y(), b.blobs[i].centroid.y(), 0.01);
        EXPECT_EQ(a.blobs[i].area, b.blobs[i].area);
      }
      ASSERT_EQ(a.pose.valid, b.pose.valid);
      if (!a.pose.valid) continue;
      ++poses;
      EXPECT_EQ(a.pose.position, b.pose.position);
      EXPECT_EQ(a.pose.orientation, b.pose.orientation);
    }
  }
  EXPECT_GT(poses, 5) << "too few detections to compare";
}

}  // namespace
}  // namespace rgbdflow::cuda

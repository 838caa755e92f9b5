// bench/frames.hpp: the synthetic camera and frames the per-stage benchmarks share (bench/depth,
// bench/markers, bench/baseline), so that their figures are of the same input.
#pragma once

#include <rgbdflow/rig.hpp>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <cstdint>
#include <random>

namespace rgbdflow::bench {

// A lab Kinect with a small rotation between its cameras and an 8th-degree depth correction.
inline CameraSpec kinect_camera() {
  CameraSpec c;
  c.ir = {640, 480, 594.21, 591.04, 339.31, 242.74};
  c.rgb = {640, 480, 529.22, 525.56, 328.94, 267.48};
  c.ir_to_rgb.R = Eigen::AngleAxisd(0.01, Eigen::Vector3d::UnitY()).toRotationMatrix();
  c.ir_to_rgb.T = {0.020, -0.001, -0.011};
  c.correction.coefficients = {0.04, 0.05, 0.01, -0.003, 0.001, 0, 0, 0, 0.0005};
  return c;
}

// Raw Kinect disparity of a static scene with noise: a smooth surface 1-4 m, 5 % holes.
inline cv::Mat raw_frame(int seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> jitter(-1, 1), hole(0, 19);
  cv::Mat raw(480, 640, CV_16UC1);
  for (int v = 0; v < 480; ++v)
    for (int u = 0; u < 640; ++u)
      raw.at<std::uint16_t>(v, u) =
          hole(rng) == 0 ? 2047 : static_cast<std::uint16_t>(700 + (u + v) * 300 / 1120 + jitter(rng));
  return raw;
}

// Uniform random colour (OpenCV's default RNG state: the same image in every program).
inline cv::Mat colour_frame() {
  cv::Mat c(480, 640, CV_8UC3);
  cv::randu(c, 0, 256);
  return c;
}

// A marker scene on a blurred random background: a robot's three yellow markers at 2.5 m
// (f = 525: 0.27 m = 57 px), 6 px radius, and two yellow distractors; xyz a plane at 2.5 m.
// Sets OpenCV to one thread, as the benchmarks run.
struct MarkerScene {
  cv::Mat colour, xyz;
  MarkerScene() {
    cv::setNumThreads(1);
    colour.create(480, 640, CV_8UC3);
    cv::randu(colour, 0, 256);
    cv::GaussianBlur(colour, colour, {0, 0}, 2);
    const cv::Scalar yellow(0, 230, 240);
    for (const cv::Point p :
         {cv::Point(320, 240), cv::Point(263, 215), cv::Point(263, 265), cv::Point(500, 100), cv::Point(100, 400)})
      cv::circle(colour, p, 6, yellow, cv::FILLED);
    xyz.create(480, 640, CV_32FC3);
    for (int v = 0; v < 480; ++v)
      for (int u = 0; u < 640; ++u)
        xyz.at<cv::Vec3f>(v, u) = cv::Vec3f((u - 319.5f) * 2.5f / 525, (v - 239.5f) * 2.5f / 525, 2.5f);
  }
};

}  // namespace rgbdflow::bench

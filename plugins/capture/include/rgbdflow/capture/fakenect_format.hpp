// rgbdflow/capture/fakenect_format.hpp: recordings in libfreenect's fakenect format.
//
// libfreenect's fakenect library (a drop-in libfreenect.so that plays a folder named by
// FAKENECT_PATH) reads INDEX.txt, one file name per line, and replays them in order, sleeping to
// reproduce the recorded time differences. Names are "<type>-<time>-<timestamp>.<ext>" with time
// the wall-clock seconds (%f) and timestamp the camera's 32-bit frame counter:
//   d-...pgm   depth: one header line "P5 640 480 65535\n", then 640 x 480 uint16 raw 11-bit
//              disparity in the machine's byte order (little-endian here); fakenect memcpy()s it
//              into the FREENECT_DEPTH_11BIT buffer
//   r-...ppm   video: "P6 640 480 255\n", then 640 x 480 x 3 bytes RGB (FREENECT_VIDEO_RGB)
//   a-...dump  freenect_raw_tilt_state (12 bytes: accelerometer x, y, z int16, tilt angle int8,
//              status), here all zero (level, still)
// Fakenect supports one device; a multi-camera rig is written as one such folder per camera.
#pragma once

#include <opencv2/core.hpp>

#include <cstdint>
#include <filesystem>
#include <fstream>

namespace rgbdflow::capture {

class FakenectWriter {
 public:
  // Creates the folder and INDEX.txt (overwriting an earlier recording's index).
  explicit FakenectWriter(std::filesystem::path folder);
  // One frame: raw CV_16UC1 640 x 480 (11-bit levels, 2047 = none), bgr CV_8UC3 640 x 480 or
  // empty (then no video file). `time` in seconds (> 0 so fakenect paces from the first frame).
  void write(double time, std::uint32_t timestamp, const cv::Mat& raw, const cv::Mat& bgr);
  void flush() { index_.flush(); }

 private:
  std::filesystem::path folder_;
  std::ofstream index_;
  cv::Mat rgb_;  // conversion buffer
};

}  // namespace rgbdflow::capture

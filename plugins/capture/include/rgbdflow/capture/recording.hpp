// rgbdflow/capture/recording.hpp: the rgbdflow recording format (docs/recording-format.md).
//
// A recording is a folder:
//   rig.json            the rig the frames were captured with (a copy of the graph's rig file)
//   frames.csv          tick,stamp,camera,delivered,depth_file,rgb_file (one row per camera and tick;
//                       file names relative to the folder, empty when not delivered)
//   <id>/depth/<tick>.png   16-bit lossless PNG of the depth image as captured (raw 11-bit
//                           disparity, or depth_scale units per metre when the rig says so)
//   <id>/rgb/<tick>.png     8-bit BGR lossless PNG (OpenCV channel order on disk is RGB)
//   ground_truth.csv    tick,stamp,valid,x,y,z,vx,vy,vz,qw,qx,qy,qz,yaw,m0_x..m2_z,visible_mask
//                       (%.17g: every double survives the round trip bit for bit)
// The reader checks the folder when opened (rig parses, CSV rows well formed, every named file
// exists) and decodes images on demand; a file that does not decode, or decodes to the wrong size
// or type, throws CorruptFrame naming the file and the frame.
#pragma once

#include <rgbdflow/messages.hpp>
#include <rgbdflow/output_file.hpp>
#include <rgbdflow/rig.hpp>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace rgbdflow::capture {

// A frame file that is missing, truncated or not the image it should be.
class CorruptFrame : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Decodes an image file (cv::IMREAD_UNCHANGED) and checks its type and, when given (> 0), its
// size; throws CorruptFrame "<what>: cannot decode <file> (truncated or not a PNG)" and the like.
cv::Mat read_image_checked(const std::filesystem::path& file, int expected_type, int width, int height,
                           const std::string& what);

// ground_truth.csv columns after tick and stamp, in order.
const std::vector<std::string>& truth_columns();
// One CSV row "tick,stamp,<truth_columns>" at %.17g.
std::string truth_row(std::uint64_t tick, double stamp, const GroundTruth& gt);

class RecordingWriter {
 public:
  // Creates the folder (it must not hold a recording already), writes rig.json from rig.raw and
  // opens both CSV files. png_compression: 0..9 (lossless at every level; 1 is fast).
  RecordingWriter(std::filesystem::path folder, const Rig& rig, int png_compression = 1);
  // Writes one camera's frame of a tick: the PNGs (when delivered) and its frames.csv row.
  // Thread-safe for different cameras of one tick (PNG encoding runs outside the lock).
  void write_frame(std::uint64_t tick, double stamp, int camera, const RgbdFrame& frame);
  void write_truth(std::uint64_t tick, double stamp, const GroundTruth& gt);
  // Closes frames.csv and ground_truth.csv: until then they are written as NAME.partial (every
  // write checked; a full disk throws naming the file), so a recording cut by SIGKILL or a crash
  // is recognisably incomplete. Call once, at the end of the recording.
  void flush();
  const std::filesystem::path& folder() const { return folder_; }

 private:
  std::filesystem::path folder_;
  std::vector<std::string> camera_ids_;
  std::vector<int> png_params_;
  std::mutex mutex_;
  std::optional<OutputFile> frames_, truth_;
};

struct FrameEntry {
  bool delivered = false;
  std::filesystem::path depth_file, rgb_file;  // absolute
};

class RecordingReader {
 public:
  // Reads rig.json, frames.csv and ground_truth.csv (optional); throws InputError naming the file
  // and line of a malformed row.
  explicit RecordingReader(const std::filesystem::path& folder);

  const Rig& rig() const { return rig_; }
  // Recorded ticks, ascending; playback index i is ticks()[i].
  const std::vector<std::uint64_t>& ticks() const { return ticks_; }
  double stamp(std::size_t i) const { return stamps_[i]; }
  // The entry of recorded camera `camera` (index into rig().cameras) at playback index i, or null
  // when that camera has no row for the tick.
  const FrameEntry* frame(std::size_t i, int camera) const;
  // Ground truth at playback index i (valid = false when the recording has none for it).
  std::shared_ptr<const GroundTruth> truth(std::size_t i) const;
  // Decodes a frame into message fields (depth kind from the recorded rig camera); throws
  // CorruptFrame naming the file and "frame <tick> of camera <id>".
  void load(std::size_t i, int camera, RgbdFrame& out) const;

 private:
  std::filesystem::path folder_;
  Rig rig_;
  std::vector<std::uint64_t> ticks_;
  std::vector<double> stamps_;
  std::vector<std::vector<FrameEntry>> frames_;  // [index][camera]
  std::vector<std::vector<char>> present_;       // [index][camera]
  std::vector<std::shared_ptr<const GroundTruth>> truth_;
};

}  // namespace rgbdflow::capture

// capture.playback: plays a recording (rgbdflow format, docs/recording-format.md) or a TUM RGB-D
// sequence, all cameras in step by tick.
// Inputs:  none (source)
// Outputs: frames  RgbdFrame per camera  as recorded (raw disparity, or TUM depth at 5000 units
//                                        per metre, registered to the colour grid)
//          truth   GroundTruth           recorded truth; TUM: groundtruth.txt interpolated at the
//                                        frame stamp (position = colour camera centre)
// Params:  path         input path (required)  recording folder or TUM sequence folder
//          format       auto|rgbdflow|tum, default auto (rig.json -> rgbdflow, rgb.txt -> tum)
//          realtime     boolean, default false  pace to the recorded stamps (also --realtime)
//          skip_corrupt boolean, default false  a frame that does not decode is delivered=false
//                                               and counted (logged at finish) instead of failing
//          preload      boolean, default false  decode every frame into memory at configure, so
//                                               process() does no disk I/O or PNG decoding
//                                               (benchmarks); each tick's messages then share the
//                                               decoded pixels (no copy). Memory: about 1.5 MB
//                                               per camera-frame at 640 x 480.
//          allow_empty  boolean, default false  a recording or sequence without frames plays
//                                               nothing; without it, such a path is an error
// Cameras of the graph's rig are matched to recorded cameras by id (TUM: the rig's only camera).
// Playback tick i is the i-th recorded tick; frames_available() is the number of recorded ticks.
// Example: {"id": "play", "stage": "capture.playback", "params": {"path": "../out/sim_record/recording"}}
#pragma once

#include "pacing.hpp"

#include <rgbdflow/capture/recording.hpp>
#include <rgbdflow/capture/tum.hpp>
#include <rgbdflow/messages.hpp>
#include <rgbdflow/stage_spec.hpp>

#include <atomic>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace rgbdflow::capture {

enum class PlaybackFormat : std::uint8_t { kAuto, kRgbdflow, kTum };

struct PlaybackOptions {
  std::filesystem::path path;  // required
  PlaybackFormat format = PlaybackFormat::kAuto;
  bool realtime = false;
  bool skip_corrupt = false;
  bool preload = false;
  bool allow_empty = false;
};

class PlaybackStage final : public StageOf<PlaybackOptions> {
 public:
  void declare(StageSpec<PlaybackOptions>& s) override;
  void configure(const PlaybackOptions& options, const StageContext& ctx) override;
  void process(StageIO& io) override;
  void finish() override;
  std::optional<std::uint64_t> frames_available() const override { return count_; }
  bool more() const override { return next_.load() < count_; }

  std::uint64_t corrupt_frames() const { return corrupt_; }

 private:
  void load_tum(std::size_t i, RgbdFrame& f, const std::string& what) const;
  // Decodes camera c's frame of playback index i into f. A corrupt frame throws CorruptFrame, or
  // with skip_corrupt is logged, left delivered = false and reported by returning false.
  // Thread-safe (preload decodes ticks in parallel).
  bool load_frame(std::size_t i, std::size_t c, double stamp, RgbdFrame& f) const;

  PerCameraOutput<RgbdFrame> frames_;
  Output<GroundTruth> truth_;
  std::string node_;
  std::unique_ptr<RecordingReader> recording_;
  std::unique_ptr<TumSequence> tum_;
  std::vector<int> camera_map_;  // graph rig camera -> recorded camera (rgbdflow format)
  double tum_depth_scale_ = TumSequence::kDepthScale;
  std::uint64_t count_ = 0;
  std::atomic<std::uint64_t> next_{0};
  std::uint64_t corrupt_ = 0;
  bool skip_corrupt_ = false;
  bool realtime_ = false;
  bool preload_ = false;
  std::vector<RgbdFrame> preloaded_;  // [i * cameras + c] when preload_: decoded once at configure
  std::size_t cameras_ = 0;
  double first_stamp_ = 0.0;
  Pacer pacer_;
};

}  // namespace rgbdflow::capture

#include "playback_stage.hpp"

#include <rgbdflow/plugin.hpp>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <spdlog/spdlog.h>
#include <tbb/parallel_for.h>

#include <algorithm>

namespace rgbdflow::capture {

namespace fs = std::filesystem;

void PlaybackStage::declare(StageSpec<PlaybackOptions>& s) {
  using O = PlaybackOptions;
  s.stage("capture.playback", "plays an rgbdflow recording or a TUM RGB-D sequence, cameras in step");
  s.per_camera_output(frames_, "frames", "recorded frames; delivered=false where the recording has none");
  s.output(truth_, "truth", "recorded or interpolated ground truth (valid=false when unknown)");
  s.stateful();
  s.param("path", &O::path).input_path().describe("recording folder (rig.json, frames.csv) or TUM sequence folder");
  s.rule("/path", "path is required (a recording or TUM sequence folder)", [](const O& o) { return !o.path.empty(); });
  s.choice("format",
           Choices<PlaybackFormat>{
               {"auto", PlaybackFormat::kAuto}, {"rgbdflow", PlaybackFormat::kRgbdflow}, {"tum", PlaybackFormat::kTum}},
           &O::format)
      .describe("recording format");
  s.param("realtime", &O::realtime).describe("pace frames to their recorded stamps (also with --realtime)");
  s.param("skip_corrupt", &O::skip_corrupt)
      .describe("deliver corrupt frames as delivered=false and count them instead of failing");
  s.param("preload", &O::preload)
      .describe("decode the whole recording into memory at configure (benchmarks: no disk or PNG decoding per tick)");
  s.param("allow_empty", &O::allow_empty)
      .describe("a recording or TUM sequence without frames plays nothing (otherwise it is an error)");
}

void PlaybackStage::configure(const PlaybackOptions& options, const StageContext& ctx) {
  node_ = ctx.node_id;
  const fs::path path = ctx.resolve(options.path);
  PlaybackFormat format = options.format;
  if (format == PlaybackFormat::kAuto) {
    if (fs::exists(path / "rig.json"))
      format = PlaybackFormat::kRgbdflow;
    else if (TumSequence::looks_like(path))
      format = PlaybackFormat::kTum;
    else
      throw std::invalid_argument(fmt::format(
          "{} is neither an rgbdflow recording (rig.json) nor a TUM sequence (rgb.txt, depth.txt)", path.string()));
  }
  skip_corrupt_ = options.skip_corrupt;
  realtime_ = options.realtime || ctx.realtime;
  pacer_.bind(ctx);
  const Rig& rig = *ctx.rig;
  if (rig.cameras.empty())
    throw std::invalid_argument("capture.playback needs a rig with cameras (set the graph's \"rig\")");
  if (format == PlaybackFormat::kRgbdflow) {
    recording_ = std::make_unique<RecordingReader>(path);
    std::vector<std::string> recorded;
    for (const auto& c : recording_->rig().cameras) recorded.push_back(c.id);
    for (const auto& c : rig.cameras) {
      const int r = recording_->rig().index_of(c.id);
      if (r < 0)
        throw std::invalid_argument(fmt::format("camera '{}' of the rig is not in the recording {} (recorded: {})",
                                                c.id, path.string(), fmt::join(recorded, ", ")));
      camera_map_.push_back(r);
    }
    count_ = recording_->ticks().size();
    if (count_) first_stamp_ = recording_->stamp(0);
  } else {
    if (rig.cameras.size() != 1)
      throw std::invalid_argument(fmt::format(
          "a TUM sequence has one camera; the rig has {} (use graphs/rigs/tum_fr1.json)", rig.cameras.size()));
    tum_ = std::make_unique<TumSequence>(path);
    if (rig.cameras[0].depth_scale > 0) tum_depth_scale_ = rig.cameras[0].depth_scale;
    count_ = tum_->frames().size();
    if (count_) first_stamp_ = tum_->frames()[0].stamp;
  }
  if (count_ == 0 && !options.allow_empty)
    throw InputError((format == PlaybackFormat::kRgbdflow     ? path / "frames.csv"
                      : fs::exists(path / "associations.txt") ? path / "associations.txt"
                                                              : path / "depth.txt")
                         .string(),
                     "", "no frames to play (the file has no frame rows); set allow_empty if an empty run is intended");
  preload_ = options.preload;
  cameras_ = rig.cameras.size();
  if (preload_) {
    // Ticks decode in parallel (PNG decoding dominates configure); the reader is only read.
    preloaded_.resize(count_ * cameras_);
    std::vector<unsigned char> corrupt(count_ * cameras_, 0);
    tbb::parallel_for(std::size_t{0}, count_, [&](std::size_t i) {
      const double stamp = recording_ ? recording_->stamp(i) : tum_->frames()[i].stamp;
      for (std::size_t c = 0; c < cameras_; ++c)
        corrupt[i * cameras_ + c] = load_frame(i, c, stamp, preloaded_[i * cameras_ + c]) ? 0 : 1;
    });
    corrupt_ += static_cast<std::uint64_t>(std::count(corrupt.begin(), corrupt.end(), 1));
    spdlog::info("{}: preloaded {} ticks x {} cameras", node_, count_, cameras_);
  }
}

bool PlaybackStage::load_frame(std::size_t i, std::size_t c, double stamp, RgbdFrame& f) const {
  try {
    if (recording_) {
      recording_->load(i, camera_map_[c], f);
    } else {
      load_tum(i, f, fmt::format("frame {} (stamp {:.6f})", i, stamp));
    }
  } catch (const CorruptFrame& e) {
    if (!skip_corrupt_) throw;
    spdlog::warn("{}: {}; delivered=false", node_, e.what());
    f.delivered = false;
    f.depth.release();
    f.bgr.release();
    return false;
  }
  return true;
}

void PlaybackStage::load_tum(std::size_t i, RgbdFrame& f, const std::string& what) const {
  const TumFrame& tf = tum_->frames()[i];
  f.depth_kind = RgbdFrame::DepthKind::kMillimetreLike;
  f.depth_scale = tum_depth_scale_;
  f.registered = true;
  f.depth = read_image_checked(tf.depth_file, CV_16UC1, 0, 0, what);
  f.bgr = read_image_checked(tf.rgb_file, CV_8UC3, f.depth.cols, f.depth.rows, what);
  f.delivered = true;
}

void PlaybackStage::process(StageIO& io) {
  const std::size_t i = io.tick();
  next_.store(i + 1);
  const std::size_t ncam = io.camera_count();
  if (i >= count_) {
    // Beyond the recording (only when asked for more ticks than frames_available()).
    for (std::size_t c = 0; c < ncam; ++c) io.emit(frames_, c, std::make_shared<RgbdFrame>());
    io.emit(truth_, std::make_shared<GroundTruth>());
    return;
  }
  std::shared_ptr<const GroundTruth> truth;
  double stamp = 0.0;
  if (recording_) {
    stamp = recording_->stamp(i);
    truth = recording_->truth(i);
  } else {
    stamp = tum_->frames()[i].stamp;
    auto gt = std::make_shared<GroundTruth>(tum_->truth_at(stamp));
    truth = std::move(gt);
  }
  if (realtime_) pacer_.wait(stamp - first_stamp_);
  for (std::size_t c = 0; c < ncam; ++c) {
    // Preloaded: a new message whose cv::Mat headers share the decoded pixels (messages are
    // immutable downstream, so sharing is safe; emit() sets the tick on the fresh message).
    auto f = preload_ ? std::make_shared<RgbdFrame>(preloaded_[i * cameras_ + c]) : std::make_shared<RgbdFrame>();
    if (!preload_ && !load_frame(i, c, stamp, *f)) ++corrupt_;
    f->stamp = stamp;
    f->truth = truth;
    io.emit(frames_, c, std::move(f));
  }
  auto out = std::make_shared<GroundTruth>(*truth);
  out->stamp = stamp;
  io.emit(truth_, std::move(out));
}

void PlaybackStage::finish() {
  if (corrupt_) spdlog::warn("{}: {} corrupt frame(s) skipped (delivered=false)", node_, corrupt_);
}

RGBDFLOW_REGISTER_STAGE(PlaybackStage);

}  // namespace rgbdflow::capture

#include "recorder_stage.hpp"

#include <rgbdflow/plugin.hpp>

#include <fmt/format.h>
#include <tbb/parallel_for.h>

#include <cmath>

namespace rgbdflow::io {

namespace fs = std::filesystem;

void RecorderStage::declare(StageSpec<RecorderOptions>& s) {
  s.stage("io.recorder", "writes camera frames and ground truth as a recording (rgbdflow or fakenect format)");
  s.per_camera_input(frames_, "frames", "frames to record");
  s.optional_input(truth_, "truth", "ground truth to record (default: the truth attached to the frames)");
  s.param("path", &RecorderOptions::path).describe("recording folder, relative to the output folder");
  s.choice("format", Choices<bool>{{"rgbdflow", false}, {"fakenect", true}}, &RecorderOptions::fakenect)
      .describe("recording format");
  s.param("png_compression", &RecorderOptions::png_compression)
      .minimum(0)
      .maximum(9)
      .describe("PNG compression level (lossless)");
  s.stateful();
}

void RecorderStage::configure(const RecorderOptions& options, const StageContext& ctx) {
  rig_ = ctx.rig;
  if (rig_->cameras.empty()) throw std::invalid_argument("io.recorder needs a rig with cameras");
  const fs::path folder = ctx.output_path(options.path);
  if (!options.fakenect) {
    writer_ = std::make_unique<capture::RecordingWriter>(folder, *rig_, options.png_compression);
  } else {
    for (const auto& c : rig_->cameras) {
      const Intrinsics& k = c.depth_grid();
      if (k.width != 640 || k.height != 480)
        throw std::invalid_argument(
            fmt::format("fakenect recordings are 640 x 480; camera {} is {} x {}", c.id, k.width, k.height));
      fakenect_.push_back(std::make_unique<capture::FakenectWriter>(folder / c.id));
      raw_.emplace_back(480, 640, CV_16UC1);
    }
  }
}

// Raw 11-bit levels of a frame: as is, or converted from depth units with the camera's model
// (kd = round(doff - 8 b f / z), docs/algorithms.md §1; 2047 where there is no depth or no level).
const cv::Mat& RecorderStage::raw_of(std::size_t camera, const RgbdFrame& f) {
  if (f.depth_kind == RgbdFrame::DepthKind::kRawDisparity) return f.depth;
  const KinectDisparityModel& m = rig_->cameras[camera].disparity;
  const double bf8 = 8.0 * m.baseline * m.focal;
  const double scale = f.depth_scale;
  cv::Mat& out = raw_[camera];
  for (int r = 0; r < f.depth.rows; ++r) {
    const auto* in = f.depth.ptr<std::uint16_t>(r);
    auto* o = out.ptr<std::uint16_t>(r);
    for (int u = 0; u < f.depth.cols; ++u) {
      std::uint16_t kd = KinectDisparityModel::kNoDisparity;
      if (in[u] > 0) {
        const double level = std::round(m.doff - bf8 * scale / in[u]);
        if (level >= 0 && level < KinectDisparityModel::kNoDisparity) kd = static_cast<std::uint16_t>(level);
      }
      o[u] = kd;
    }
  }
  return out;
}

void RecorderStage::process(StageIO& io) {
  const std::size_t ncam = rig_->cameras.size();
  std::shared_ptr<const GroundTruth> truth = io.get(truth_);
  double stamp = 0.0;
  for (std::size_t c = 0; c < ncam; ++c) {
    if (!io.connected(frames_, c)) continue;
    const auto f = io.get(frames_, c);
    stamp = f->stamp;
    if (!truth) truth = f->truth;
  }
  if (truth && !io.connected(frames_, 0)) stamp = truth->stamp;
  const std::uint64_t tick = io.tick();
  if (writer_) {
    tbb::parallel_for(std::size_t{0}, ncam, [&](std::size_t c) {
      if (const auto f = io.get(frames_, c)) writer_->write_frame(tick, f->stamp, static_cast<int>(c), *f);
    });
    if (truth) writer_->write_truth(tick, stamp, *truth);
  } else {
    tbb::parallel_for(std::size_t{0}, ncam, [&](std::size_t c) {
      const auto f = io.get(frames_, c);
      if (!f) return;
      if (!f->delivered) return;
      fakenect_[c]->write(f->stamp, static_cast<std::uint32_t>(tick), raw_of(c, *f), f->bgr);
    });
  }
}

void RecorderStage::finish() {
  if (writer_) writer_->flush();
  for (auto& w : fakenect_) w->flush();
}

RGBDFLOW_REGISTER_STAGE(RecorderStage);

}  // namespace rgbdflow::io

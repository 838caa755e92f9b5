#include "simulator_stage.hpp"

#include <rgbdflow/output_file.hpp>

#include <rgbdflow/capture/sim/calibration.hpp>
#include <rgbdflow/plugin.hpp>

#include <fmt/format.h>

#include <chrono>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>
#include <thread>

namespace rgbdflow::capture {

namespace {

// Whether this process holds the only reference to a matrix's buffer (or it has none).
bool unshared(const cv::Mat& m) { return m.u == nullptr || m.u->refcount <= 1; }

}  // namespace

void SimulatorStage::declare(StageSpec<SimulatorOptions>& s) {
  using O = SimulatorOptions;
  const nlohmann::json dropout = {{"type", "object"},
                                  {"properties",
                                   {{"camera", {{"type", "string"}, {"description", "camera id of the rig"}}},
                                    {"from_tick", {{"type", "integer"}, {"minimum", 0}}},
                                    {"ticks", {{"type", "integer"}, {"minimum", 1}}}}},
                                  {"required", {"camera", "from_tick", "ticks"}},
                                  {"additionalProperties", false}};
  s.stage("capture.simulator", "simulated Kinect v1 cameras of the rig looking at a robot, with ground truth");
  s.per_camera_output(frames_, "frames", "raw 11-bit disparity + BGR per camera; delivered=false on dropout ticks");
  s.output(truth_, "truth", "robot pose and markers (world frame), visible_mask per camera");
  s.stateful();
  s.param("seed", &O::seed).describe("random seed: noise, start point, speed phase");
  s.choice("motion",
           Choices<sim::MotionKind>{{"subcircular", sim::MotionKind::subcircular},
                                    {"figure_eight", sim::MotionKind::figure_eight},
                                    {"flying", sim::MotionKind::flying}},
           &O::motion, &sim::MotionConfig::kind)
      .describe("robot path");
  s.param("fps", &O::fps).exclusive_minimum(0).describe("tick rate, frames per second");
  s.param("light_schedule", &O::light_schedule)
      .describe("switch the room light off between light_off_start_s and light_off_end_s");
  s.param("light_off_start_s", &O::light_off_start_s).minimum(0).describe("light off from, s");
  s.param("light_off_end_s", &O::light_off_end_s).minimum(0).describe("light on again at, s");
  s.rule("/light_off_end_s", "light_off_start_s < light_off_end_s",
         [](const O& o) { return !o.light_schedule || o.light_off_start_s < o.light_off_end_s; });
  s.param("dropouts", &O::dropout_list)
      .schema({{"type", "array"}, {"items", dropout}})
      .describe("cameras that deliver nothing for a while: {camera, from_tick, ticks}");
  s.param("cameras", &O::cameras)
      .describe("rig camera ids to render; [] = every camera (the others deliver nothing, at no render cost)");
  s.param("epoch_s", &O::epoch_s)
      .minimum(0)
      .describe(
          "shared capture clock, Unix s: tick k is due at epoch_s + k / fps (--realtime) and the run starts at the "
          "tick due now; 0: none");
  s.param("parallel", &O::parallel).describe("render the cameras in parallel (tbb)");
  s.param("calibration_csv", &O::calibration_csv)
      .describe("write (raw, true depth) calibration pairs of every camera to this file in the output folder");
  s.param("copy_frames", &O::copy_frames)
      .describe("copy every frame out of the simulator's buffers (measurement only)");
  s.param("depth_holes", &O::depth_holes)
      .describe(
          "depth holes of a real Kinect: the IR image's invalid left band, dark surfaces and shiny marker tape "
          "without return (besides shadows, grazing incidence and interference, always on)");
  s.param("distractors", &O::distractors)
      .describe("objects of the markers' colour in the room: a bin, a poster, floor tape, a marker-sized square");
  s.param("colour_variation", &O::colour_variation)
      .describe("marker colour that varies with light and viewing angle (highlights) and per-camera white balance");
  s.param("motion_blur", &O::motion_blur).describe("the colour exposure (15 ms) blurs the moving robot");
}

void SimulatorStage::configure(const SimulatorOptions& options, const StageContext& ctx) {
  const Rig& rig = *ctx.rig;
  if (rig.cameras.empty())
    throw std::invalid_argument("capture.simulator needs a rig with cameras (set the graph's \"rig\")");
  sim::SimConfig cfg = options;
  cfg.scene.room_size = rig.room_size;
  const sim::RealismConfig lab = sim::RealismConfig::lab();
  cfg.realism = {};
  if (options.depth_holes) {
    cfg.realism.invalid_band_px = lab.invalid_band_px;
    cfg.realism.dark_luminance = lab.dark_luminance;
    cfg.realism.dark_hole_rate = lab.dark_hole_rate;
    cfg.realism.marker_hole_rate = lab.marker_hole_rate;
  }
  cfg.realism.distractors = options.distractors;
  if (options.colour_variation) {
    cfg.realism.specular = lab.specular;
    cfg.realism.specular_exponent = lab.specular_exponent;
    cfg.realism.white_balance = lab.white_balance;
  }
  if (options.motion_blur) {
    cfg.realism.exposure_s = lab.exposure_s;
    cfg.realism.blur_samples = lab.blur_samples;
  }
  cfg.lighting.off_intervals.clear();
  if (options.light_schedule) cfg.lighting.off_intervals = {{options.light_off_start_s, options.light_off_end_s}};
  for (std::size_t i = 0; i < options.dropout_list.size(); ++i) {
    const auto& d = options.dropout_list[i];
    const std::string id = d["camera"];
    const int c = rig.index_of(id);
    if (c < 0) throw std::invalid_argument(fmt::format("dropouts[{}]: no camera '{}' in the rig", i, id));
    const auto from = d["from_tick"].get<std::uint64_t>();
    cfg.dropouts.push_back({c, from, from + d["ticks"].get<std::uint64_t>() - 1});
  }
  // Cameras not rendered: a dropout over every tick (no render time; delivered = false). The
  // rendered cameras do not change: what one camera's frame depends on of the others (their
  // views, for interference) is geometry, computed whatever they deliver.
  if (!options.cameras.empty()) {
    std::vector<bool> render(rig.cameras.size(), false);
    for (const auto& id : options.cameras) {
      const int c = rig.index_of(id);
      if (c < 0) throw std::invalid_argument(fmt::format("cameras: no camera '{}' in the rig", id));
      render[static_cast<std::size_t>(c)] = true;
    }
    for (std::size_t c = 0; c < render.size(); ++c)
      if (!render[c]) cfg.dropouts.push_back({static_cast<int>(c), 0, std::numeric_limits<std::uint64_t>::max()});
  }
  cfg.emit_depth_m = false;  // downstream stages convert raw levels themselves
  copy_frames_ = options.copy_frames;
  realtime_ = ctx.realtime;
  pacer_.bind(ctx);
  epoch_s_ = options.epoch_s;
  fps_ = options.fps;
  first_tick_.reset();
  sim_ = std::make_unique<sim::MultiKinectSimulator>(cfg, rig.cameras);

  if (!options.calibration_csv.empty()) {
    const auto file = ctx.output_path(options.calibration_csv);
    std::filesystem::create_directories(file.parent_path());
    std::ostringstream out;
    sim::CalibrationOptions opt;
    opt.seed = cfg.seed;
    for (std::size_t c = 0; c < rig.cameras.size(); ++c)
      sim::write_calibration_csv(out, rig.cameras[c].id, sim::calibration_samples(rig.cameras[c], opt), c == 0);
    write_file_atomically(file, out.str());  // complete or absent; a full disk names the file
  }
}

std::vector<sim::SimFrame>& SimulatorStage::free_slot() {
  for (auto& slot : pool_) {
    bool free = true;
    for (const auto& f : slot) free = free && unshared(f.raw_disparity) && unshared(f.bgr);
    if (free) return slot;
  }
  pool_.emplace_back();
  return pool_.back();
}

void SimulatorStage::process(StageIO& io) {
  std::uint64_t tick = io.tick();
  if (epoch_s_ > 0) {
    using clock = std::chrono::system_clock;
    const double now = std::chrono::duration<double>(clock::now().time_since_epoch()).count();
    if (!first_tick_) first_tick_ = now > epoch_s_ ? static_cast<std::uint64_t>(std::ceil((now - epoch_s_) * fps_)) : 0;
    tick += *first_tick_;
    if (realtime_) {
      const double due = epoch_s_ + sim_->stamp(tick);
      if (due > now)  // wakes on a stop request
        pacer_.sleep_for(due - now);
    }
  } else if (realtime_) {
    pacer_.wait(sim_->stamp(tick));
  }
  std::vector<sim::SimFrame>& frames = free_slot();
  sim_->render(tick, frames);

  const sim::GroundTruth gt = sim_->truth(tick);
  auto truth = std::make_shared<GroundTruth>();
  truth->stamp = sim_->stamp(tick);
  truth->valid = true;
  truth->position = gt.position;
  truth->velocity = gt.velocity;
  truth->orientation = gt.orientation;
  truth->yaw = gt.yaw;
  truth->markers = gt.markers;
  for (int c = 0; c < static_cast<int>(frames.size()); ++c) {
    bool all = true;
    for (int m = 0; m < 3 && all; ++m) all = sim_->marker_visible(gt, c, m);
    if (all) truth->visible_mask |= std::uint64_t{1} << c;
  }
  for (std::size_t c = 0; c < frames.size(); ++c) {
    auto f = std::make_shared<RgbdFrame>();
    f->stamp = truth->stamp;
    f->delivered = frames[c].delivered;
    f->depth_kind = RgbdFrame::DepthKind::kRawDisparity;
    f->registered = false;
    if (f->delivered) {
      f->depth = copy_frames_ ? frames[c].raw_disparity.clone() : frames[c].raw_disparity;
      f->bgr = copy_frames_ ? frames[c].bgr.clone() : frames[c].bgr;
    }
    f->truth = truth;
    io.emit(frames_, c, std::move(f));
  }
  io.emit(truth_, std::move(truth));
}

RGBDFLOW_REGISTER_STAGE(SimulatorStage);

}  // namespace rgbdflow::capture

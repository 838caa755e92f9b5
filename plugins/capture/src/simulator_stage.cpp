#include "simulator_stage.hpp"

#include <rgbdflow/capture/sim/calibration.hpp>
#include <rgbdflow/plugin.hpp>

#include <fmt/format.h>

#include <fstream>

namespace rgbdflow::capture {

namespace {

// Whether this process holds the only reference to a matrix's buffer (or it has none).
bool unshared(const cv::Mat& m) { return m.u == nullptr || m.u->refcount <= 1; }

sim::MotionKind motion_kind(const std::string& s) {
  if (s == "figure_eight") return sim::MotionKind::figure_eight;
  if (s == "flying") return sim::MotionKind::flying;
  return sim::MotionKind::subcircular;
}

}  // namespace

StageInfo SimulatorStage::info() {
  const nlohmann::json dropout = {
      {"type", "object"},
      {"properties",
       {{"camera", {{"type", "string"}, {"description", "camera id of the rig"}}},
        {"from_tick", {{"type", "integer"}, {"minimum", 0}}},
        {"ticks", {{"type", "integer"}, {"minimum", 1}}}}},
      {"required", {"camera", "from_tick", "ticks"}},
      {"additionalProperties", false}};
  return StageInfo("capture.simulator", "simulated Kinect v1 cameras of the rig looking at a robot, with ground truth")
      .per_camera_output<RgbdFrame>("frames", "raw 11-bit disparity + BGR per camera; delivered=false on dropout ticks")
      .output<GroundTruth>("truth", "robot pose and markers (world frame), visible_mask per camera")
      .param("seed", Param::integer(1).minimum(0).describe("random seed: noise, start point, speed phase"))
      .param("motion", Param::string_enum({"subcircular", "figure_eight", "flying"}, "subcircular").describe("robot path"))
      .param("fps", Param::number(30).exclusive_minimum(0).describe("tick rate, frames per second"))
      .param("light_schedule", Param::boolean(true).describe("switch the room light off between light_off_start_s and light_off_end_s"))
      .param("light_off_start_s", Param::number(13.5).minimum(0).describe("light off from, s"))
      .param("light_off_end_s", Param::number(16.5).minimum(0).describe("light on again at, s"))
      .param("dropouts", Param::schema({{"type", "array"}, {"items", dropout}, {"default", nlohmann::json::array()}})
                             .describe("cameras that deliver nothing for a while: {camera, from_tick, ticks}"))
      .param("parallel", Param::boolean(true).describe("render the cameras in parallel (tbb)"))
      .param("calibration_csv", Param::string("").describe("write (raw, true depth) calibration pairs of every camera to this file in the output folder"))
      .param("copy_frames", Param::boolean(false).describe("copy every frame out of the simulator's buffers (measurement only)"))
      .stateful();
}

void SimulatorStage::configure(const nlohmann::json& params, const StageContext& ctx) {
  const Rig& rig = *ctx.rig;
  if (rig.cameras.empty()) throw std::invalid_argument("capture.simulator needs a rig with cameras (set the graph's \"rig\")");
  sim::SimConfig cfg;
  cfg.seed = params["seed"].get<std::uint64_t>();
  cfg.motion.kind = motion_kind(params["motion"]);
  cfg.fps = params["fps"];
  cfg.scene.room_size = rig.room_size;
  if (params["light_schedule"].get<bool>()) {
    const double t0 = params["light_off_start_s"], t1 = params["light_off_end_s"];
    if (!(t0 < t1)) throw std::invalid_argument(fmt::format("light_off_start_s = {} must be < light_off_end_s = {}", t0, t1));
    cfg.lighting.off_intervals = {{t0, t1}};
  } else {
    cfg.lighting.off_intervals.clear();
  }
  for (std::size_t i = 0; i < params["dropouts"].size(); ++i) {
    const auto& d = params["dropouts"][i];
    const std::string id = d["camera"];
    const int c = rig.index_of(id);
    if (c < 0) throw std::invalid_argument(fmt::format("dropouts[{}]: no camera '{}' in the rig", i, id));
    const auto from = d["from_tick"].get<std::uint64_t>();
    cfg.dropouts.push_back({c, from, from + d["ticks"].get<std::uint64_t>() - 1});
  }
  cfg.parallel = params["parallel"];
  cfg.emit_depth_m = false;  // downstream stages convert raw levels themselves
  copy_frames_ = params["copy_frames"];
  realtime_ = ctx.realtime;
  sim_ = std::make_unique<sim::MultiKinectSimulator>(cfg, rig.cameras);

  const std::string csv = params["calibration_csv"];
  if (!csv.empty()) {
    const auto file = ctx.output_dir / csv;
    std::filesystem::create_directories(file.parent_path());
    std::ofstream out(file);
    if (!out) throw std::runtime_error("cannot write " + file.string());
    sim::CalibrationOptions opt;
    opt.seed = cfg.seed;
    for (std::size_t c = 0; c < rig.cameras.size(); ++c)
      sim::write_calibration_csv(out, rig.cameras[c].id, sim::calibration_samples(rig.cameras[c], opt), c == 0);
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
  const std::uint64_t tick = io.tick();
  if (realtime_) pacer_.wait(sim_->stamp(tick));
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
    io.emit(0, c, std::move(f));
  }
  io.emit(1, std::move(truth));
}

RGBDFLOW_REGISTER_STAGE(SimulatorStage);

}  // namespace rgbdflow::capture

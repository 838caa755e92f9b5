// capture.simulator: the built-in multi-Kinect simulator with ground truth (docs/architecture.md
// "Simulator"; rgbdflow/capture/sim/simulator.hpp), rendering every camera of the graph's rig.
// Inputs:  none (source)
// Outputs: frames  RgbdFrame per camera  raw 11-bit disparity (CV_16UC1, 2047 = none) on the IR
//                                        grid, BGR on the RGB grid, stamp = tick / fps,
//                                        delivered = false on dropout ticks, truth attached
//          truth   GroundTruth           robot pose, velocity, markers (world frame), visible_mask
//                                        bit c = camera c sees all three markers
// Params:  seed            integer >= 0, default 1       noise, start point and speed phase
//          motion          subcircular|figure_eight|flying, default subcircular
//          fps             number > 0, default 30        tick rate
//          light_schedule  boolean, default true          room light off in
//          light_off_start_s / light_off_end_s  13.5 / 16.5 s  [start, end)
//          dropouts        array of {camera, from_tick, ticks}, default []
//          cameras         array of rig camera ids, default [] = every camera: the cameras to
//                                        render (an edge host of a distributed rig renders the
//                                        ones it owns: "cameras": "${cameras}", graph-format.md).
//                                        The others deliver delivered = false frames every tick
//                                        and cost no render time; the rendered ones are
//                                        bit-identical to a run rendering every camera, since a
//                                        frame depends only on (configuration, rig, tick).
//          epoch_s         number >= 0, default 0         a capture clock shared by several
//                                        processes (distributed rigs): capture tick k is due at
//                                        Unix time epoch_s + k / fps (with --realtime), and the
//                                        first tick is the one due now (0 until the epoch, which
//                                        is waited for), so edges started at different times, or
//                                        restarted, capture in step; stamps stay k / fps. 0: none
//          parallel        boolean, default true          cameras rendered with tbb
//          calibration_csv string, default ""            written at configure into the output
//                                        folder: (raw, true depth) pairs of every rig camera
//          copy_frames     boolean, default false         copy each frame instead of handing out
//                                        pooled buffers (for measurement)
//          depth_holes, distractors, colour_variation, motion_blur   boolean, default false: a
//                                        real lab's failure modes (sim::RealismConfig::lab();
//                                        on in graphs/five_kinect.json)
// Frames are emitted without copying: the simulator renders into a pool of frame sets, and a set
// is rendered into again only once every message holding its images has been released (cv::Mat
// reference counts back to 1), so emitted messages stay immutable.
// Example: {"id": "sim", "stage": "capture.simulator", "params": {"seed": 3, "motion": "figure_eight"}}
#pragma once

#include "pacing.hpp"

#include <rgbdflow/capture/sim/simulator.hpp>
#include <rgbdflow/messages.hpp>
#include <rgbdflow/stage_spec.hpp>

#include <memory>
#include <optional>
#include <vector>

namespace rgbdflow::capture {

// The simulator's own options (sim::SimConfig, whose defaults are the parameters' defaults) and
// what the stage adds: the light schedule as one interval, dropouts by camera id, outputs.
struct SimulatorOptions : sim::SimConfig {
  bool light_schedule = !sim::LightingSchedule{}.off_intervals.empty();
  double light_off_start_s = sim::LightingSchedule{}.off_intervals.at(0).first;
  double light_off_end_s = sim::LightingSchedule{}.off_intervals.at(0).second;
  nlohmann::json dropout_list = nlohmann::json::array();  // "dropouts": [{camera, from_tick, ticks}]
  std::vector<std::string> cameras;                       // rendered cameras; empty: all
  double epoch_s = 0;                                     // shared capture clock (Unix s); 0: none
  std::string calibration_csv;                            // empty: none
  bool copy_frames = false;
  // A real lab's failure modes (sim::RealismConfig), each a switch with RealismConfig::lab()'s
  // values; off by default, on in the main job.
  bool depth_holes = false;       // invalid band, dark surfaces and shiny markers without return
  bool distractors = false;       // marker-coloured objects in the room
  bool colour_variation = false;  // highlights on the markers, per-camera white balance
  bool motion_blur = false;       // colour exposure over the robot's motion
};

class SimulatorStage final : public StageOf<SimulatorOptions> {
 public:
  void declare(StageSpec<SimulatorOptions>& s) override;
  void configure(const SimulatorOptions& options, const StageContext& ctx) override;
  void process(StageIO& io) override;
  // Renders tick 0 once into the first frame slot: its images and the renderer's code are warm
  // for the first tick (a frame depends only on its tick, not on the frames rendered before it).
  void warm_up() override { sim_->render(0, free_slot()); }

  std::size_t pool_size() const { return pool_.size(); }

 private:
  std::vector<sim::SimFrame>& free_slot();

  PerCameraOutput<RgbdFrame> frames_;
  Output<GroundTruth> truth_;
  std::unique_ptr<sim::MultiKinectSimulator> sim_;
  std::vector<std::vector<sim::SimFrame>> pool_;
  bool copy_frames_ = false;
  bool realtime_ = false;
  Pacer pacer_;
  double epoch_s_ = 0, fps_ = 30;
  std::optional<std::uint64_t> first_tick_;  // capture tick of the first process() (epoch_s)
};

}  // namespace rgbdflow::capture

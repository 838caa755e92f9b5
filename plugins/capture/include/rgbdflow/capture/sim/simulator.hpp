// rgbdflow/capture/sim/simulator.hpp: N simulated Kinect v1 cameras looking at one robot.
//
// Per tick and camera the simulator delivers what a Kinect v1 delivers: an 11-bit raw disparity
// image on the IR grid (CV_16UC1, 2047 = no return), optionally the depth in metres computed
// from the raw level (CV_32FC1, 0 = invalid; quantised like the real sensor) and a colour image
// (CV_8UC3 BGR) seen from the RGB camera's own pose, true_camera_to_world * inverse(ir_to_rgb),
// with the RGB intrinsics.
//
// Lenses: each image is ray-cast through its camera's TRUE lens, sim.ir_distortion /
// sim.rgb_distortion where given, else the rig's ir / rgb distortion (OpenCV's model,
// camera_model.hpp): pixel (u, v) casts the ray of its undistorted normalised coordinates,
// tabulated per pixel at construction. A rig can so render a distortion it does not tell the
// pipeline about (tests/plugins/vision_sim/distortion_sim_test.cpp).
//
// Depth model (docs/algorithms.md §1-2), per IR pixel: ray-cast true depth z (along the optical axis)
// -> z + b(z) (SensorSimulation::bias_at) -> disparity d = b f / (z + b(z)) -> d + N(0,
// disparity_noise_px) -> raw level kd = round(doff - 8 d). The lateral error of the pattern
// match is modelled by reading z at a horizontally jittered pixel (u + round(N(0,
// lateral_noise_px))): the Kinect matches along the horizontal epipolar lines. No return (2047)
// where z is outside [range_min, range_max], kd outside [0, 2046], at grazing incidence, in the
// projector's shadow (the projector sits at +baseline along the camera x axis, so a nearer
// object hides background beside it), and, with probability interference_rate in 3 x 3 pixel
// clusters, where the surface is also seen by another camera (IR interference).
//
// Speed: the static background (room + obstacles) is ray-cast once per camera at construction;
// per tick only the robot's screen bounding region (widened by the largest projector shadow) is
// ray-cast again. Per-tick noise comes from pools precomputed per camera, read at a per-row,
// per-tick offset drawn from a hash of (seed, camera, tick, row), so every pixel's noise changes
// every tick at the cost of a load. Frames are a pure function of (config, cameras, tick): the
// same seed gives bit-identical frames in any tick order and with or without parallel cameras.
#pragma once

#include <rgbdflow/capture/sim/motion.hpp>
#include <rgbdflow/capture/sim/scene.hpp>
#include <rgbdflow/rig.hpp>

#include <opencv2/core.hpp>

#include <cstdint>
#include <memory>
#include <utility>
#include <vector>

namespace rgbdflow::capture::sim {

// Room light schedule. While the light is off only a dim, uniform window light remains: every
// surface's level becomes off_level (hue kept, V drops to about off_level of a lit top surface).
struct LightingSchedule {
  std::vector<std::pair<double, double>> off_intervals{{13.5, 16.5}};  // [t0, t1) s
  double off_level = 0.28;

  bool light_on(double t) const;
};

// Camera `camera` (index into the camera list) delivers no frame for ticks first..last
// (inclusive).
struct Dropout {
  int camera = 0;
  std::uint64_t first_tick = 0;
  std::uint64_t last_tick = 0;
};

// A real lab's failure modes (docs/architecture.md "Simulator"). SimConfig{} renders the ideal
// sensor with every one off; capture.simulator's parameters switch each on, with these values
// (RealismConfig::lab()), and the main job (graphs/five_kinect.json) runs with all of them.
struct RealismConfig {
  // Depth holes where a real Kinect v1 has them (besides the projector's shadows, grazing
  // incidence and interference, always modelled):
  int invalid_band_px = 0;        // the IR image's leftmost columns deliver no disparity (Kinect: 8)
  double dark_luminance = 0;      // surfaces darker than this (8-bit luma of the albedo: the robot's
  double dark_hole_rate = 0;      // body and top plate) lose returns in 3 x 3 clusters at this rate
  double marker_hole_rate = 0;    // shiny marker tape: 3 x 3 clusters without return at this rate
  // Marker colour that varies with light and viewing angle:
  double specular = 0;            // the markers' white highlight (Phong gain; desaturates them)
  double specular_exponent = 12;  // its sharpness
  double white_balance = 0;       // per-camera spread of the colour gains: channel x (1 + N(0, s))
  // Motion blur at the robot's speed: the colour image averages the robot over the exposure
  // (centred on the frame's instant), at blur_samples sub-instants.
  double exposure_s = 0;
  int blur_samples = 3;
  // Objects of the markers' colour in the room (SceneConfig::distractors()).
  bool distractors = false;

  // The values capture.simulator switches on: a Kinect v1 in an ordinary lab.
  static RealismConfig lab();
};

struct SimConfig {
  SceneConfig scene;
  RealismConfig realism;
  RobotGeometry robot;
  MotionConfig motion;
  LightingSchedule lighting;
  std::vector<Dropout> dropouts;
  std::uint64_t seed = 1;
  double fps = 30.0;              // tick rate: t = tick / fps
  double range_min = 0.5;         // m: no disparity nearer than this
  double range_max = 5.0;         // m: no disparity beyond this
  double grazing_limit_deg = 80;  // no return where the ray meets the surface beyond this angle
  bool render_robot = true;       // false: background only (calibration-like scenes)
  bool emit_depth_m = true;       // also fill SimFrame::depth_m
  bool parallel = true;           // render cameras with tbb::parallel_for
};

struct SimFrame {
  cv::Mat raw_disparity;   // CV_16UC1, IR grid, 0..2046 or 2047 (no disparity)
  cv::Mat depth_m;         // CV_32FC1, IR grid, metres from the raw level, 0 = invalid
  cv::Mat bgr;             // CV_8UC3, RGB grid
  bool delivered = false;  // false during a dropout: the images are then left untouched
  double stamp = 0.0;      // s, tick / fps
  std::uint64_t tick = 0;
};

class MultiKinectSimulator {
 public:
  // Renders from each camera's sim.true_camera_to_world; intrinsics from ir / rgb with the true
  // lenses (sim.ir_distortion / rgb_distortion, default the rig's), raw model from disparity,
  // noise from sim. Throws std::invalid_argument for an empty camera list, a depth_bias with more
  // than 4 coefficients, non-positive image sizes or fps, or a lens that cannot be inverted at
  // some pixel.
  MultiKinectSimulator(SimConfig config, std::vector<CameraSpec> cameras);
  ~MultiKinectSimulator();
  MultiKinectSimulator(MultiKinectSimulator&&) noexcept;
  MultiKinectSimulator& operator=(MultiKinectSimulator&&) noexcept;

  // Renders all cameras at `tick` into out (resized to the camera count; its images are
  // reused when they already have the right size and type, so steady-state rendering does not
  // allocate). Not reentrant: one render at a time per simulator (it parallelises inside).
  void render(std::uint64_t tick, std::vector<SimFrame>& out);

  GroundTruth truth(std::uint64_t tick) const { return trajectory_.at(stamp(tick)); }
  double stamp(std::uint64_t tick) const { return static_cast<double>(tick) / config_.fps; }
  bool delivers(int camera, std::uint64_t tick) const;

  // Which of a Kinect's two cameras looks.
  enum class View { kIr, kRgb };
  // Whether marker m's centre is seen by camera c at this ground truth: in range of the depth
  // sensor, facing the camera, and, from the chosen view (the IR camera by default, or the
  // colour camera 2.5 cm beside it), inside the image and not hidden by an obstacle or the robot
  // body (ray cast). A marker the IR camera sees may still be cut by an obstacle's edge in colour.
  bool marker_visible(const GroundTruth& gt, int camera, int marker, View view = View::kIr) const;

  // Static IR pixels whose surface another camera also sees (where interference may drop
  // them), CV_8UC1 0/1.
  cv::Mat interference_mask(int camera) const;

  const SimConfig& config() const { return config_; }
  const std::vector<CameraSpec>& cameras() const { return cameras_; }
  const Trajectory& trajectory() const { return trajectory_; }

 private:
  struct CameraState;
  void render_camera(int c, std::uint64_t tick, const GroundTruth& gt, SimFrame& f);

  SimConfig config_;
  std::vector<CameraSpec> cameras_;
  Trajectory trajectory_;
  std::vector<std::unique_ptr<CameraState>> states_;
  std::vector<char> sees_;  // per camera, this tick: the robot is in view
};

}  // namespace rgbdflow::capture::sim

// The adapter shared by the filter stages; contracts in track_stage.hpp and track_filter.hpp.
#include "track_stage.hpp"

#include <rgbdflow/filters/robust_hinf_filter.hpp>
#include <rgbdflow/rig.hpp>

#include <spdlog/spdlog.h>

namespace rgbdflow::filters {

void TrackStage::declare(StageSpec<TrackStageOptions>& s) {
  using O = TrackStageOptions;
  s.input(pose_, "pose", "robot pose measured by this camera (camera frame; valid=false: none)");
  s.output(estimate_, "estimate", "track [x y z vx vy vz], P, camera frame (valid once initialised)");
  s.stateful();  // the track (and, for filters.none, the output buffer) is per-node state
  s.choice("noise", Choices<NoiseModel>{{"depth_model", NoiseModel::kDepth}, {"fixed", NoiseModel::kFixed}}, &O::noise)
      .describe(
          "measurement noise R: Kinect depth model at the measured point "
          "(axial 1.425e-3 z^2, lateral z lateral_px / fx) or fixed sigma");
  s.param("measurement_sigma", &O::measurement_sigma)
      .exclusive_minimum(0)
      .describe("fixed model: position noise sigma, m");
  s.param("measurement_scale", &O::measurement_scale)
      .exclusive_minimum(0)
      .describe("multiplies the sigma of either model (tuned)");
  s.param("axial_coefficient", &O::axial_coefficient).minimum(0).describe("depth model: sigma_axial = c z^2, 1/m");
  s.param("lateral_px", &O::lateral_px)
      .minimum(0)
      .describe("depth model: lateral noise, px (sigma = z lateral_px / fx)");
  s.param("covariance_scale", &O::covariance_scale)
      .exclusive_minimum(0)
      .describe("reported covariance = this x the filter's P (tuned for a consistent NEES; the track is unchanged)");
  s.param("sigma_floor", &O::sigma_floor).minimum(0).describe("lower bound of every sigma, m");
  s.param("incidence_exponent", &O::incidence_exponent)
      .minimum(0)
      .describe(
          "depth model: the axial sigma grows as cos(i)^-k with the angle i between the viewing ray and the world's "
          "vertical, the markers' normal (0 = off; tuned)");
  s.param("init_velocity_sigma", &O::init_velocity_sigma)
      .exclusive_minimum(0)
      .describe("initial velocity sigma, m/s (filters.none: P's velocity block)");
  if (kind_ == FilterKind::kNone) return;
  s.param("fps", &O::fps).exclusive_minimum(0).describe("tick rate, Hz (dt = 1/fps)");
  s.choice("motion_model",
           Choices<MotionModelKind>{{"constant_velocity", MotionModelKind::kConstantVelocity},
                                    {"constant_acceleration", MotionModelKind::kConstantAcceleration},
                                    {"imm", MotionModelKind::kImm}},
           &O::motion_model)
      .describe(
          "motion model: constant velocity (state [p v], the paper's), constant acceleration (state [p v a]) or an "
          "interacting multiple model of a quiet (accel_psd) and a manoeuvre (manoeuvre_psd) constant-velocity "
          "mode; the estimate is [p v] either way");
  s.param("accel_psd", &O::accel_psd)
      .minimum(0)
      .describe("constant velocity: acceleration noise spectral density q, m^2/s^3 (Q of the CV model)");
  s.param("manoeuvre_psd", &O::manoeuvre_psd)
      .minimum(0)
      .describe("imm: the manoeuvre mode's acceleration noise spectral density, m^2/s^3");
  s.param("switch_probability", &O::switch_probability)
      .exclusive_minimum(0)
      .describe("imm: probability per tick of switching between the quiet and the manoeuvre mode, < 1");
  s.rule("/switch_probability", "switch_probability < 1", [](const O& o) { return o.switch_probability < 1; });
  s.param("jerk_psd", &O::jerk_psd)
      .minimum(0)
      .describe("constant acceleration: jerk noise spectral density q, m^2/s^5 (Q of the CA model)");
  s.param("init_acceleration_sigma", &O::init_acceleration_sigma)
      .exclusive_minimum(0)
      .describe("constant acceleration: initial acceleration sigma, m/s^2");
  s.param("noise_update_ratio", &O::noise_update_ratio)
      .minimum(0)
      .describe(
          "depth model: rebuild R when sigma_axial changes by more than this factor (0 = only at initialisation)");
  s.rule("/noise_update_ratio", "noise_update_ratio = 0 or > 1",
         [](const O& o) { return o.noise_update_ratio == 0 || o.noise_update_ratio > 1; });
  s.param("init_position_sigma", &O::init_position_sigma).exclusive_minimum(0).describe("initial position sigma, m");
  s.param("max_coast", &O::max_coast)
      .minimum(0)
      .describe("ticks of prediction without measurement before the track is dropped");
  s.param("gate", &O::gate)
      .minimum(0)
      .describe(
          "Mahalanobis distance of a measurement from the prediction beyond which the track restarts at the "
          "measurement (0 = off)");
  s.choice("output", Choices<bool>{{"current", false}, {"predicted", true}}, &O::output_predicted)
      .describe("estimate at this tick, or the one-step prediction for the next");
}

void TrackStage::configure(const TrackStageOptions& options, const StageContext& ctx) {
  node_id_ = ctx.node_id;
  TrackFilterConfig c = options;
  c.kind = kind_;
  c.dt = 1.0 / options.fps;
  if (ctx.camera >= 0 && ctx.camera_spec().ir.fx > 0) c.focal_px = ctx.camera_spec().ir.fx;
  if (ctx.camera >= 0) c.up = world_up_in_camera(ctx.camera_spec());
  filter_ = std::make_unique<TrackFilter>(c);
  K_ = ctx.camera >= 0 ? ctx.camera_spec().correction.residual_covariance : Eigen::Matrix3d::Zero();
}

void TrackStage::process(StageIO& io) {
  const auto pose = io.get(pose_);
  const bool measured = pose && pose->valid && pose->position.allFinite();
  const TrackOutput& o =
      filter_->step(measured ? &pose->position : nullptr, measured ? hole_noise_factor(pose->hole_fraction()) : 1.0);
  if (measured) rotation_ = pose->rotation;
  if (!failed_seen_ && filter_->rf_failed_steps() > 0) {
    failed_seen_ = true;
    first_failed_tick_ = io.tick();
  }
  auto e = derived_message<TrackEstimate>(pose);
  e->valid = o.valid;
  e->measured = o.measured;
  if (measured) e->measurement = pose->position;
  if (o.valid) {
    e->x = o.x;
    e->P = o.P;  // covariance_scale applied by the filter
    e->measurement_share = o.measurement_share;
    e->distance = o.x.head<3>().norm();
  }
  e->rotation = rotation_;
  e->K = K_;
  io.emit(estimate_, std::move(e));
}

void TrackStage::finish() {
  if (!filter_) return;
  if (filter_->rf_failed_steps() > 0) {
    spdlog::warn(
        "{}: robust filter conditions failed at {} of {} steps, first at tick {} ({}); all "
        "failed conditions: {}; those steps used the Kalman fallback",
        node_id_, filter_->rf_failed_steps(), filter_->ticks(), first_failed_tick_,
        describe_conditions(filter_->rf_first_failed()), describe_conditions(filter_->rf_failed_any()));
  }
  if (filter_->rf_theta_lowered_steps() > 0) {
    spdlog::info("{}: theta lowered inside the existence bound (theta_fraction) at {} of {} steps, down to {:.3g}",
                 node_id_, filter_->rf_theta_lowered_steps(), filter_->ticks(), filter_->rf_theta_min());
  }
  if (filter_->gate_resets() > 0 || filter_->coast_drops() > 0) {
    spdlog::info("{}: {} track restarts by the gate, {} tracks dropped after max_coast", node_id_,
                 filter_->gate_resets(), filter_->coast_drops());
  }
}

}  // namespace rgbdflow::filters

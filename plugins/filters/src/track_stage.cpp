// The adapter shared by the filter stages; contracts in track_stage.hpp and track_filter.hpp.
#include "track_stage.hpp"

#include <rgbdflow/filters/robust_hinf_filter.hpp>

#include <spdlog/spdlog.h>

#include <stdexcept>

namespace rgbdflow::filters {

void add_track_ports_and_params(StageInfo& info, bool measurement_only) {
  const TrackFilterConfig d;
  info.input<PoseMeasurement>("pose", "robot pose measured by this camera (camera frame; valid=false: none)")
      .output<TrackEstimate>("estimate", "track [x y z vx vy vz], P, camera frame (valid once initialised)")
      .param("noise", Param::string_enum({"depth_model", "fixed"}, "depth_model")
                          .describe("measurement noise R: Kinect depth model at the measured point "
                                    "(axial 1.425e-3 z^2, lateral z lateral_px / fx) or fixed sigma"))
      .param("measurement_sigma", Param::number(d.measurement_sigma).exclusive_minimum(0)
                                      .describe("fixed model: position noise sigma, m"))
      .param("measurement_scale", Param::number(d.measurement_scale).exclusive_minimum(0)
                                      .describe("multiplies the sigma of either model (tuned)"))
      .param("axial_coefficient", Param::number(d.axial_coefficient).minimum(0)
                                      .describe("depth model: sigma_axial = c z^2, 1/m"))
      .param("lateral_px", Param::number(d.lateral_px).minimum(0)
                               .describe("depth model: lateral noise, px (sigma = z lateral_px / fx)"))
      .param("sigma_floor", Param::number(d.sigma_floor).minimum(0).describe("lower bound of every sigma, m"))
      .param("init_velocity_sigma", Param::number(d.init_velocity_sigma).exclusive_minimum(0)
                                        .describe("initial velocity sigma, m/s (filters.none: P's velocity block)"));
  info.stateful();  // the track (and, for filters.none, the output buffer) is per-node state
  if (measurement_only) return;
  info.param("fps", Param::number(30).exclusive_minimum(0).describe("tick rate, Hz (dt = 1/fps)"))
      .param("accel_psd", Param::number(d.accel_psd).minimum(0)
                              .describe("acceleration noise spectral density q, m^2/s^3 (Q of the CV model)"))
      .param("noise_update_ratio", Param::number(d.noise_update_ratio).minimum(0)
                                       .describe("depth model: rebuild R when sigma_axial changes by more "
                                                 "than this factor (0 = only at initialisation)"))
      .param("init_position_sigma", Param::number(d.init_position_sigma).exclusive_minimum(0)
                                        .describe("initial position sigma, m"))
      .param("max_coast", Param::integer(d.max_coast).minimum(0)
                              .describe("ticks of prediction without measurement before the track is dropped"))
      .param("gate", Param::number(8.0).minimum(0)
                         .describe("Mahalanobis distance of a measurement from the prediction beyond "
                                   "which the track restarts at the measurement (0 = off)"))
      .param("output", Param::string_enum({"current", "predicted"}, "current")
                           .describe("estimate at this tick, or the one-step prediction for the next"));
}

TrackFilterConfig track_config_from_params(const nlohmann::json& params, const StageContext& ctx,
                                           FilterKind kind) {
  TrackFilterConfig c;
  c.kind = kind;
  c.noise = params.at("noise").get<std::string>() == "fixed" ? NoiseModel::kFixed : NoiseModel::kDepth;
  c.measurement_sigma = params.at("measurement_sigma").get<double>();
  c.measurement_scale = params.at("measurement_scale").get<double>();
  c.axial_coefficient = params.at("axial_coefficient").get<double>();
  c.lateral_px = params.at("lateral_px").get<double>();
  c.sigma_floor = params.at("sigma_floor").get<double>();
  c.init_velocity_sigma = params.at("init_velocity_sigma").get<double>();
  if (ctx.camera >= 0 && ctx.camera_spec().ir.fx > 0) c.focal_px = ctx.camera_spec().ir.fx;
  if (kind == FilterKind::kNone) return c;
  c.dt = 1.0 / params.at("fps").get<double>();
  c.accel_psd = params.at("accel_psd").get<double>();
  c.noise_update_ratio = params.at("noise_update_ratio").get<double>();
  if (c.noise_update_ratio != 0 && c.noise_update_ratio <= 1) {
    throw std::invalid_argument("noise_update_ratio = " + std::to_string(c.noise_update_ratio) +
                                ". Violated constraint: noise_update_ratio = 0 or > 1");
  }
  c.init_position_sigma = params.at("init_position_sigma").get<double>();
  c.max_coast = static_cast<int>(params.at("max_coast").get<std::int64_t>());
  c.gate = params.at("gate").get<double>();
  c.output_predicted = params.at("output").get<std::string>() == "predicted";
  return c;
}

void TrackStage::configure(const nlohmann::json& params, const StageContext& ctx) {
  node_id_ = ctx.node_id;
  TrackFilterConfig c = track_config_from_params(params, ctx, kind_);
  configure_extra(params, c);
  filter_ = std::make_unique<TrackFilter>(c);
  K_ = ctx.camera >= 0 ? ctx.camera_spec().correction.residual_covariance : Eigen::Matrix3d::Zero();
}

void TrackStage::process(StageIO& io) {
  const auto pose = io.input<PoseMeasurement>(0);
  const bool measured = pose && pose->valid && pose->position.allFinite();
  const TrackOutput& o = filter_->step(measured ? &pose->position : nullptr);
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
    e->P = o.P;
    e->distance = o.x.head<3>().norm();
  }
  e->rotation = rotation_;
  e->K = K_;
  io.emit(0, std::move(e));
}

void TrackStage::finish() {
  if (!filter_) return;
  if (filter_->rf_failed_steps() > 0) {
    spdlog::warn("{}: robust filter conditions failed at {} of {} steps, first at tick {} ({}); all "
                 "failed conditions: {}; those steps used the Kalman fallback",
                 node_id_, filter_->rf_failed_steps(), filter_->ticks(), first_failed_tick_,
                 describe_conditions(filter_->rf_first_failed()), describe_conditions(filter_->rf_failed_any()));
  }
  if (filter_->gate_resets() > 0 || filter_->coast_drops() > 0) {
    spdlog::info("{}: {} track restarts by the gate, {} tracks dropped after max_coast", node_id_,
                 filter_->gate_resets(), filter_->coast_drops());
  }
}

}  // namespace rgbdflow::filters

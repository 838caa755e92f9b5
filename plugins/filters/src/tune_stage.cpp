// filters.tune: the one tuning procedure for the tracking filters (tuning.hpp), run on a graph's
// measurements: at finish, fits the measurement model's incidence exponent, then grid-searches
// the Kalman filter and the robust Kalman/H-infinity filter, each on the constant-velocity and
// the constant-acceleration motion model and the interacting multiple model, on the same
// sequences and writes the best parameters of each of the six.
// Inputs:  poses  PoseMeasurement per camera (camera frame, with ground truth)
// Outputs: none; OUT/tuning.json (the measurement model's incidence_exponent, fitted first;
//          "kf", "rf": constant velocity; "kf_ca", "rf_ca": constant
//          acceleration; "kf_imm", "rf_imm": the interacting multiple model, whose modes are the
//          tuned constant-velocity filter's; each with its covariance_scale and the fusion's
//          coasting bounds max_coast_s and max_sigma_m, tuning.hpp) and OUT/tuning.md (OUT: the
//          output folder).
// Params:  accel_psd           grid axis of both filters, constant velocity
//          jerk_psd            grid axis of both filters, constant acceleration (in place of accel_psd)
//          measurement_scale   grid axis of both filters, both models
//          theta, alpha, n_scale          extra grid axes of the robust filter
//          manoeuvre_psd, switch_probability  grid axes of the IMM (with accel_psd, measurement_scale)
//          required_sigma_m    0.02: the accuracy reported ticks must have (caps max_sigma_m)
// Procedure: each camera's sequence (measurement when the pose is valid; ground truth moved into
//   that camera's frame through its true pose, the simulator's, so that the rig's extrinsic errors,
//   which the rig's uncertainty accounts for, enter neither the score nor the covariance) is run through exactly the
//   filter the stages run (TrackFilter) for every grid point; the score is the position RMS over every tick with an
//   estimate and truth, all cameras together (sequences are chained with a gap longer than max_coast, so each camera
//   starts a fresh track). Run it on a scenario that is not the evaluation one (graphs/tuning.json: figure-eight
//   motion, another seed).
// Example: {"id": "tune", "stage": "filters.tune"}
#include "tuning.hpp"

#include <rgbdflow/messages.hpp>
#include <rgbdflow/output_file.hpp>
#include <rgbdflow/plugin.hpp>
#include <rgbdflow/rig.hpp>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <fstream>

namespace rgbdflow::filters {
namespace {

class TuneStage final : public StageOf<TuningGrid> {
 public:
  void declare(StageSpec<TuningGrid>& s) override {
    s.stage("filters.tune",
            "grid-searches the KF and RF noise parameters (both motion models) on the graph's measurements vs ground "
            "truth");
    s.per_camera_input(poses_, "poses", "each camera's pose measurements").stateful();
    const nlohmann::json axis = {{"items", {{"type", "number"}, {"exclusiveMinimum", 0}}}, {"minItems", 1}};
    s.param("accel_psd", &TuningGrid::accel_psd)
        .schema(axis)
        .describe("white-acceleration spectral density grid, m^2/s^3");
    s.param("jerk_psd", &TuningGrid::jerk_psd)
        .schema(axis)
        .describe("constant-acceleration model: white-jerk spectral density grid, m^2/s^5");
    s.param("measurement_scale", &TuningGrid::measurement_scale).schema(axis).describe("measurement sigma scale grid");
    s.param("theta", &TuningGrid::theta).schema(axis).describe("robust filter: H-infinity bound grid");
    s.param("alpha", &TuningGrid::alpha).schema(axis).describe("robust filter: uncertainty scaling grid");
    s.param("n_scale", &TuningGrid::n_scale).schema(axis).describe("robust filter: scale of N grid");
    s.param("manoeuvre_psd", &TuningGrid::manoeuvre_psd)
        .schema(axis)
        .describe("IMM: the manoeuvre mode's acceleration spectral density grid, m^2/s^3 (values above accel_psd)");
    const nlohmann::json probability = {
        {"items", {{"type", "number"}, {"exclusiveMinimum", 0}, {"exclusiveMaximum", 1}}}, {"minItems", 1}};
    s.param("switch_probability", &TuningGrid::switch_probability)
        .schema(probability)
        .describe("IMM: per-tick mode switch probability grid, in (0, 1)");
    s.param("required_sigma_m", &TuningGrid::required_sigma_m)
        .exclusive_minimum(0)
        .describe("the accuracy reported ticks must have: caps the coasting bound max_sigma_m, m");
  }

  void configure(const TuningGrid& grid, const StageContext& ctx) override {
    grid_ = grid;
    rig_ = ctx.rig;
    out_ = ctx.output_dir;
    sequences_.assign(rig_->cameras.size(), {});
  }

  void process(StageIO& io) override {
    for (std::size_t c = 0; c < sequences_.size(); ++c) {
      if (!io.connected(poses_, c)) continue;
      const auto pose = io.get(poses_, c);
      TuningSample s;
      s.measured = pose->valid;
      s.measurement = pose->position;
      s.axial_factor = hole_noise_factor(pose->hole_fraction());
      if (pose->truth && pose->truth->valid) {
        s.has_truth = true;
        s.truth = rig_->cameras[c].sim.true_camera_to_world.inverse().apply(pose->truth->position);
      }
      s.up = world_up_in_camera(rig_->cameras[c]);
      sequences_[c].push_back(s);
    }
  }

  void finish() override {
    TrackFilterConfig base;
    base.gate = 0;  // the procedure scores the filters without the restart gate
    std::vector<TuningSample> all;
    for (std::size_t c = 0; c < sequences_.size(); ++c) {
      if (sequences_[c].empty()) continue;
      all.insert(all.end(), sequences_[c].begin(), sequences_[c].end());
      all.insert(all.end(), static_cast<std::size_t>(base.max_coast) + 2, TuningSample{});  // fresh track next
    }
    if (all.empty()) {
      spdlog::warn("filters.tune: no measurements; nothing tuned");
      return;
    }
    base.focal_px = rig_->cameras.front().ir.fx;
    // The measurement model's incidence exponent from the raw measurements, for every filter.
    const IncidenceFit incidence = fit_incidence_exponent(all);
    base.incidence_exponent = incidence.exponent;
    spdlog::warn(
        "filters.tune: incidence_exponent {:.3g} from {} measured ticks at {:.1f}-{:.1f} degrees (depth exponent of "
        "the same fit {:.3g}; the model keeps 2)",
        incidence.exponent, incidence.ticks, incidence.min_deg, incidence.max_deg, incidence.depth_exponent);
    nlohmann::json j = {{"procedure", "grid search of position RMS over ticks with an estimate and truth (tuning.hpp)"},
                        {"ticks", all.size()},
                        {"incidence_exponent", incidence.exponent},
                        {"incidence_fit",
                         {{"ticks", incidence.ticks},
                          {"min_deg", incidence.min_deg},
                          {"max_deg", incidence.max_deg},
                          {"depth_exponent", incidence.depth_exponent}}}};
    std::string md =
        fmt::format(
            "Measurement model: incidence_exponent {:.3g} (fitted to {} raw measurements at {:.1f}-{:.1f} "
            "degrees of incidence; every filter below uses it).\n\n",
            incidence.exponent, incidence.ticks, incidence.min_deg, incidence.max_deg) +
        "| filter | motion_model | accel_psd | jerk_psd | manoeuvre_psd | switch_probability | measurement_scale | "
        "theta | alpha | n_scale | RMS (m) | ticks | covariance_scale | max_coast_s | max_sigma_m | coasting ticks "
        "beyond 3 sigma |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    // The constant-velocity winners, per filter: the IMM's modes are theirs.
    TrackFilterConfig tuned_cv[2];
    for (MotionModelKind model :
         {MotionModelKind::kConstantVelocity, MotionModelKind::kConstantAcceleration, MotionModelKind::kImm}) {
      const bool ca = model == MotionModelKind::kConstantAcceleration;
      const bool imm = model == MotionModelKind::kImm;
      const std::string model_name = ca ? "constant_acceleration" : imm ? "imm" : "constant_velocity";
      for (FilterKind kind : {FilterKind::kKalman, FilterKind::kRobustHinf}) {
        const bool rf = kind == FilterKind::kRobustHinf;
        TrackFilterConfig cfg = imm ? tuned_cv[rf] : base;
        cfg.kind = kind;
        cfg.motion_model = model;
        const TuningResult r = tune_filter(cfg, all, grid_);
        if (model == MotionModelKind::kConstantVelocity) tuned_cv[rf] = r.best;
        const auto& b = r.best_point;
        const double cov_scale = consistent_covariance_scale(r.best, all);
        TrackFilterConfig tuned = r.best;
        tuned.covariance_scale = cov_scale;
        const CoastBounds coast = choose_coast_bounds(study_coasting(tuned, all), 0.01, grid_.required_sigma_m);
        const std::string name = std::string(rf ? "rf" : "kf") + (ca ? "_ca" : imm ? "_imm" : "");
        j[name] = {{"motion_model", model_name},           {"measurement_scale", b.measurement_scale},
                   {"covariance_scale", cov_scale},        {"rms", b.rms},
                   {"ticks_estimated", b.ticks_estimated}, {"grid_points", r.points.size()},
                   {"max_coast_s", coast.max_coast_s},     {"max_sigma_m", coast.max_sigma_m},
                   {"coast_sigma_p99", coast.sigma_p99},   {"coast_ticks_studied", coast.ticks},
                   {"coast_beyond_3sigma", coast.beyond}};
        j[name][ca ? "jerk_psd" : "accel_psd"] = ca ? b.jerk_psd : b.accel_psd;
        if (imm) {
          j[name]["manoeuvre_psd"] = b.manoeuvre_psd;
          j[name]["switch_probability"] = b.switch_probability;
        }
        if (rf) {
          j[name]["theta"] = b.theta;
          j[name]["alpha"] = b.alpha;
          j[name]["n_scale"] = b.n_scale;
        }
        const std::string psd = (ca ? fmt::format("- | {}", b.jerk_psd) : fmt::format("{} | -", b.accel_psd)) +
                                (imm ? fmt::format(" | {} | {}", b.manoeuvre_psd, b.switch_probability) : " | - | -");
        const std::string coast_md = fmt::format("{:.3f} | {:.4f} (p99 {:.4f}) | {} of {}", coast.max_coast_s,
                                                 coast.max_sigma_m, coast.sigma_p99, coast.beyond, coast.ticks);
        md += rf ? fmt::format("| RF | {} | {} | {} | {} | {} | {} | {:.5f} | {} | {:.3g} | {} |\n", model_name, psd,
                               b.measurement_scale, b.theta, b.alpha, b.n_scale, b.rms, b.ticks_estimated, cov_scale,
                               coast_md)
                 : fmt::format("| KF | {} | {} | {} | - | - | - | {:.5f} | {} | {:.3g} | {} |\n", model_name, psd,
                               b.measurement_scale, b.rms, b.ticks_estimated, cov_scale, coast_md);
        spdlog::warn(
            "filters.tune: best {} ({}): {} {}{}, measurement_scale {}{} -> RMS {:.5f} m over {} ticks ({} grid "
            "points); "
            "covariance_scale {:.3g}; coasting: max_coast_s {:.3f}, max_sigma_m {:.4f} (p99 {:.4f}; {} of {} coasting "
            "ticks beyond 3 sigma)",
            name, model_name, ca ? "jerk_psd" : "accel_psd", ca ? b.jerk_psd : b.accel_psd,
            imm ? fmt::format(", manoeuvre_psd {}, switch_probability {}", b.manoeuvre_psd, b.switch_probability) : "",
            b.measurement_scale, rf ? fmt::format(", theta {}, alpha {}, n_scale {}", b.theta, b.alpha, b.n_scale) : "",
            b.rms, b.ticks_estimated, r.points.size(), cov_scale, coast.max_coast_s, coast.max_sigma_m, coast.sigma_p99,
            coast.beyond, coast.ticks);
      }
    }
    write_file_atomically(out_ / "tuning.json", j.dump(2) + '\n');  // complete or absent; failures fail the run
    write_file_atomically(out_ / "tuning.md", md);
  }

 private:
  PerCameraInput<PoseMeasurement> poses_;
  TuningGrid grid_;
  std::shared_ptr<const Rig> rig_;
  std::filesystem::path out_;
  std::vector<std::vector<TuningSample>> sequences_;
};
RGBDFLOW_REGISTER_STAGE(TuneStage);

}  // namespace
}  // namespace rgbdflow::filters

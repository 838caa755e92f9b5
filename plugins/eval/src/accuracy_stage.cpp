// eval.accuracy: accuracy against ground truth, per camera and fused (paper Tables 3-9;
// docs/algorithms.md §8).
// Inputs:  fused     FusedEstimate, optional (world frame)
//          estimates TrackEstimate per camera (camera frame; moved into the world with the rig's
//                    calibrated camera_to_world before comparing)
// Outputs: none; at finish accuracy_<label>.json and accuracy_<label>.md in the output folder,
//          each written atomically (complete or absent; a failed write fails the run).
// Params:  label     string, default "run" (file names and table title)
//          camera_ticks  "measured" (default) | "estimated": per-camera errors over the ticks where
//                    the camera measured the robot (so raw, KF and RF rows compare the same ticks),
//                    or over every tick with a valid estimate (predictions while coasting too).
//                    The fused error always counts every tick with a valid fused estimate.
// Definitions (a tick counts when a message carries valid truth, taken from the fused input or
//   else from the first camera's):
//   error e = estimate - truth (world, m) on ticks where the estimate is valid;
//   rms_x = sqrt(mean e_x^2) (same for y, z), rms_overall = sqrt(mean e_x^2 + mean e_y^2 +
//   mean e_z^2) (the paper's "Overall (X,Y,Z)"), over those ticks (ticks_estimated);
//   tracked_fraction = ticks with truth, some camera seeing all three markers (visible_mask != 0)
//   and a valid estimate / ticks with truth and visible_mask != 0;
//   per camera also tracked_fraction_own_view (denominator: ticks where that camera's bit is set);
//   fused also tracked_fraction_all = ticks with a valid fused estimate / ticks with truth.
//   Consistency: NEES = e^T P^-1 e with P the estimate's position covariance in the world (per
//   camera R P R^T + what the extrinsics' uncertainty adds, extrinsic_point_covariance); nees_within_95 = the fraction
//   of the compared ticks whose NEES is within the 95% chi-square bound for 3 degrees of freedom (7.8147; a covariance
//   that is not positive definite counts as outside); nees_mean over the ticks with a positive definite P; a covariance
//   that is right gives about 0.95, one too small less, one too large about 1.0 (nees_mean then far below 3);
//   tracked_fraction_consistent = ticks with the markers visible to some camera and a valid
//   estimate whose NEES is within that bound / ticks visible.
//   beyond_3sigma = the fraction of the compared ticks whose error exceeds three standard
//   deviations on some world axis (|e_i| > 3 sqrt(P_ii), rgbdflow/chi_square.hpp: at most 0.81% for
//   a consistent covariance); beyond_3sigma_coasting the same over the compared coasting ticks.
//   Measured and coasting ticks apart: rms_measured / ticks_measured over the ticks on which the
//   estimate used a measurement (a camera: its own; fused: status "measured"), rms_coasting /
//   ticks_coasting over the ticks it was a prediction only (a camera's coasting ticks count here
//   also when camera_ticks = "measured" leaves them out of rms_overall).
//   Latching: off_target_ticks = measured ticks whose measurement (a camera: its raw measured
//   position, in the world; fused: the fused position on "measured" ticks) is more than
//   off_target_m from the truth (a distractor or a wrong marker triple taken for the robot),
//   off_target_longest_run = the longest run of consecutive such ticks (warned about beyond 1).
//   Quantities without ticks are null in the JSON and "-" in the table.
// Example: {"id": "accuracy", "stage": "eval.accuracy", "params": {"label": "rf"}}
#include <rgbdflow/chi_square.hpp>
#include <rgbdflow/messages.hpp>
#include <rgbdflow/output_file.hpp>
#include <rgbdflow/plugin.hpp>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <Eigen/Cholesky>

#include <algorithm>
#include <array>
#include <cmath>
#include <fstream>
#include <string>
#include <vector>

namespace rgbdflow::eval {
namespace {

struct SquaredErrors {
  double sum_sq = 0.0;
  std::uint64_t n = 0;
  void add(const Eigen::Vector3d& e) {
    sum_sq += e.squaredNorm();
    ++n;
  }
};

struct ErrorStats {
  std::array<double, 3> sum_sq{0, 0, 0};
  std::uint64_t n = 0;
  SquaredErrors measured, coasting;
  std::uint64_t nees_n = 0, nees_within = 0;  // over the compared ticks
  std::uint64_t nees_pd = 0;                  // of which with a positive definite P
  double nees_sum = 0.0;                      // over those
  std::uint64_t consistent_visible = 0;       // valid, NEES within the bound, on a tick with visible_mask != 0
  std::uint64_t beyond_3sigma = 0;            // compared ticks with an axis error beyond 3 sigma
  std::uint64_t coasting_compared = 0, coasting_beyond_3sigma = 0;  // the same over the coasting ticks

  // NEES of error e under covariance P; false (and counted outside the bound) when P is not
  // positive definite.
  bool add_nees(const Eigen::Vector3d& e, const Eigen::Matrix3d& P, bool coasting) {
    const bool beyond = beyond_three_sigma(e, P);
    beyond_3sigma += beyond;
    coasting_compared += coasting;
    coasting_beyond_3sigma += coasting && beyond;
    const Eigen::LLT<Eigen::Matrix3d> llt(P);
    ++nees_n;
    if (llt.info() != Eigen::Success || !P.allFinite()) return false;
    const double nees = e.dot(llt.solve(e));
    nees_sum += nees;
    ++nees_pd;
    const bool within = nees <= kChi2Dof3P95;
    nees_within += within;
    return within;
  }
  std::uint64_t tracked_visible = 0;  // valid on a tick with visible_mask != 0
  std::uint64_t tracked_own = 0;      // valid on a tick with this camera's bit set
  std::uint64_t own_visible = 0;      // ticks with this camera's bit set
  std::uint64_t valid_any = 0;        // valid on any tick with truth
  // Latching (a distractor, a wrong triangle taken for the robot): measured ticks whose
  // measurement is more than off_target_m from the truth, and the longest run of such ticks.
  std::uint64_t off_target = 0, off_target_run = 0, off_target_longest = 0;
  void add_target(bool measured, double miss, double bound) {
    const bool off = measured && miss > bound;
    off_target += off;
    off_target_run = off ? off_target_run + 1 : 0;
    off_target_longest = std::max(off_target_longest, off_target_run);
  }

  void add(const Eigen::Vector3d& e) {
    for (int i = 0; i < 3; ++i) sum_sq[i] += e(i) * e(i);
    ++n;
  }
  double rms(int axis) const { return std::sqrt(sum_sq[axis] / static_cast<double>(n)); }
  double overall() const { return std::sqrt((sum_sq[0] + sum_sq[1] + sum_sq[2]) / static_cast<double>(n)); }
};

nlohmann::json ratio(std::uint64_t num, std::uint64_t den) {
  return den > 0 ? nlohmann::json(static_cast<double>(num) / static_cast<double>(den)) : nlohmann::json();
}

}  // namespace

struct AccuracyOptions {
  std::string label = "run";
  bool measured_only = true;
  double off_target_m = 0.1;
};

class AccuracyStage final : public StageOf<AccuracyOptions> {
 public:
  void declare(StageSpec<AccuracyOptions>& s) override {
    s.stage("eval.accuracy",
            "RMS error per axis and overall and tracked fraction vs ground truth, per camera and fused");
    s.optional_input(fused_in_, "fused", "fused estimate (world frame)");
    s.per_camera_input(estimates_, "estimates", "each camera's track (camera frame)");
    s.param("label", &AccuracyOptions::label).describe("names accuracy_<label>.json/.md and the table");
    s.rule("/label", "a non-empty file name part", [](const AccuracyOptions& o) {
      return !o.label.empty() && o.label.find_first_of("/\\") == std::string::npos;
    });
    s.choice("camera_ticks", Choices<bool>{{"measured", true}, {"estimated", false}}, &AccuracyOptions::measured_only)
        .describe("per-camera errors over measured ticks, or over every tick with an estimate");
    s.param("off_target_m", &AccuracyOptions::off_target_m)
        .exclusive_minimum(0)
        .describe(
            "a measured tick whose measurement is farther than this from the truth counts as off target (a distractor "
            "or a wrong marker triple taken for the robot), m");
    s.stateful();
  }

  void configure(const AccuracyOptions& options, const StageContext& ctx) override {
    label_ = options.label;
    measured_only_ = options.measured_only;
    off_target_m_ = options.off_target_m;
    rig_ = ctx.rig;
    out_dir_ = ctx.output_dir;
    cameras_.assign(rig_->cameras.size(), ErrorStats{});
  }

  void process(StageIO& io) override {
    const auto fused = io.get(fused_in_);
    if (fused) fused_connected_ = true;
    std::shared_ptr<const GroundTruth> truth = fused ? fused->truth : nullptr;
    const std::size_t n = cameras_.size();
    for (std::size_t c = 0; c < n && !truth; ++c) {
      const auto e = io.get(estimates_, c);
      if (e) truth = e->truth;
    }
    if (!truth || !truth->valid) return;
    ++ticks_truth_;
    const bool visible = truth->visible_mask != 0;
    if (visible) ++ticks_visible_;
    for (std::size_t c = 0; c < n; ++c) {
      ErrorStats& s = cameras_[c];
      const bool own = c < 64 && ((truth->visible_mask >> c) & 1u);
      if (own) ++s.own_visible;
      const auto e = io.get(estimates_, c);
      const RigidTransform& T = rig_->cameras[c].camera_to_world;
      const bool measured = e && e->valid && e->measured;
      s.add_target(measured, measured ? (T.apply(e->measurement) - truth->position).norm() : 0.0, off_target_m_);
      if (!e || !e->valid) continue;
      const Eigen::Vector3d err = T.apply(e->x.head<3>()) - truth->position;
      (e->measured ? s.measured : s.coasting).add(err);
      if (!measured_only_ || e->measured) {
        s.add(err);
        const bool consistent =
            s.add_nees(err, T.R * e->P.topLeftCorner<3, 3>() * T.R.transpose() +
                                extrinsic_point_covariance(rig_->cameras[c], truth->position + err),
                       !e->measured);
        if (visible && consistent) ++s.consistent_visible;
      }
      ++s.valid_any;
      if (visible) ++s.tracked_visible;
      if (own) ++s.tracked_own;
    }
    const bool fused_measured = fused && fused->valid && fused->status == TrackStatus::kMeasured;
    fused_.add_target(fused_measured, fused_measured ? (fused->position - truth->position).norm() : 0.0,
                      off_target_m_);
    if (fused && fused->valid) {
      const Eigen::Vector3d err = fused->position - truth->position;
      fused_.add(err);
      (fused->status == TrackStatus::kCoasting ? fused_.coasting : fused_.measured).add(err);
      if (fused_.add_nees(err, fused->P, fused->status == TrackStatus::kCoasting) && visible)
        ++fused_.consistent_visible;
      ++fused_.valid_any;
      if (visible) ++fused_.tracked_visible;
    }
  }

  void finish() override {
    nlohmann::json j = {{"label", label_}, {"ticks_with_truth", ticks_truth_}, {"ticks_visible", ticks_visible_}};
    nlohmann::json results = nlohmann::json::object();
    std::vector<std::string> ids;
    std::vector<const ErrorStats*> stats;
    for (std::size_t c = 0; c < cameras_.size(); ++c) {
      nlohmann::json r = entry(cameras_[c]);
      r["tracked_fraction_own_view"] = ratio(cameras_[c].tracked_own, cameras_[c].own_visible);
      results[rig_->cameras[c].id] = r;
      ids.push_back(rig_->cameras[c].id);
      stats.push_back(&cameras_[c]);
    }
    if (fused_connected_) {
      nlohmann::json r = entry(fused_);
      r["tracked_fraction_all"] = ratio(fused_.valid_any, ticks_truth_);
      results["fused"] = r;
      ids.push_back("fused");
      stats.push_back(&fused_);
    }
    j["results"] = results;
    const auto json_path = out_dir_ / ("accuracy_" + label_ + ".json");
    write_file_atomically(json_path, j.dump(2) + "\n");
    write_file_atomically(out_dir_ / ("accuracy_" + label_ + ".md"), table(ids, stats));
    if (ticks_truth_ == 0) spdlog::warn("eval.accuracy '{}': no tick carried ground truth", label_);
    for (std::size_t i = 0; i < ids.size(); ++i)
      if (stats[i]->off_target_longest > 1)
        spdlog::warn("eval.accuracy '{}': {} measured something else than the robot ({} m off or more) for {} ticks "
                     "in a row ({} ticks in all)",
                     label_, ids[i], off_target_m_, stats[i]->off_target_longest, stats[i]->off_target);
    spdlog::info("eval.accuracy '{}': wrote {}", label_, json_path.string());
  }

 private:
  Input<FusedEstimate> fused_in_;
  PerCameraInput<TrackEstimate> estimates_;
  nlohmann::json entry(const ErrorStats& s) const {
    nlohmann::json r;
    const auto num = [&](double v) { return s.n > 0 ? nlohmann::json(v) : nlohmann::json(); };
    r["rms_x"] = num(s.n ? s.rms(0) : 0);
    r["rms_y"] = num(s.n ? s.rms(1) : 0);
    r["rms_z"] = num(s.n ? s.rms(2) : 0);
    r["rms_overall"] = num(s.n ? s.overall() : 0);
    r["ticks_estimated"] = s.n;
    r["tracked_fraction"] = ratio(s.tracked_visible, ticks_visible_);
    const auto rms = [](const SquaredErrors& q) {
      return q.n > 0 ? nlohmann::json(std::sqrt(q.sum_sq / static_cast<double>(q.n))) : nlohmann::json();
    };
    r["rms_measured"] = rms(s.measured);
    r["ticks_measured"] = s.measured.n;
    r["rms_coasting"] = rms(s.coasting);
    r["ticks_coasting"] = s.coasting.n;
    r["nees_mean"] = s.nees_pd > 0 ? nlohmann::json(s.nees_sum / static_cast<double>(s.nees_pd)) : nlohmann::json();
    r["nees_within_95"] = ratio(s.nees_within, s.nees_n);
    r["tracked_fraction_consistent"] = ratio(s.consistent_visible, ticks_visible_);
    r["beyond_3sigma"] = ratio(s.beyond_3sigma, s.nees_n);
    r["beyond_3sigma_coasting"] = ratio(s.coasting_beyond_3sigma, s.coasting_compared);
    r["off_target_ticks"] = s.off_target;
    r["off_target_longest_run"] = s.off_target_longest;
    return r;
  }

  // The paper's Tables 3-6 in one: columns the Kinect ids (and fused), rows RMS X, Y, Z, Overall.
  std::string table(const std::vector<std::string>& ids, const std::vector<const ErrorStats*>& stats) const {
    std::string s = fmt::format("| {} RMS (m) |", label_);
    std::string rule = "|---|";
    for (const auto& id : ids) {
      s += " " + id + " |";
      rule += "---|";
    }
    s += "\n" + rule + "\n";
    const char* names[] = {"X", "Y", "Z", "Overall (X,Y,Z)"};
    for (int row = 0; row < 4; ++row) {
      s += fmt::format("| {} |", names[row]);
      for (const ErrorStats* st : stats) {
        if (st->n == 0) {
          s += " - |";
        } else {
          s += row < 3 ? fmt::format(" {:.4f} |", st->rms(row)) : fmt::format(" {:.6f} |", st->overall());
        }
      }
      s += "\n";
    }
    s += measured_only_ ? "| ticks compared (cameras: measured) |" : "| ticks compared |";
    for (const ErrorStats* st : stats) s += fmt::format(" {} |", st->n);
    s += "\n| tracked fraction |";
    for (const ErrorStats* st : stats) {
      s += ticks_visible_ > 0 ? fmt::format(" {:.3f} |", static_cast<double>(st->tracked_visible) / ticks_visible_)
                              : std::string(" - |");
    }
    s += "\n| NEES within 95% bound |";
    for (const ErrorStats* st : stats)
      s += st->nees_n > 0 ? fmt::format(" {:.3f} |", static_cast<double>(st->nees_within) / st->nees_n)
                          : std::string(" - |");
    s += "\n| beyond 3 sigma on an axis |";
    for (const ErrorStats* st : stats)
      s += st->nees_n > 0 ? fmt::format(" {:.3f} |", static_cast<double>(st->beyond_3sigma) / st->nees_n)
                          : std::string(" - |");
    s += "\n| RMS coasting (ticks) |";
    for (const ErrorStats* st : stats)
      s += st->coasting.n > 0
               ? fmt::format(" {:.4f} ({}) |", std::sqrt(st->coasting.sum_sq / st->coasting.n), st->coasting.n)
               : std::string(" - |");
    s += "\n";
    s += fmt::format("\n{} ticks with ground truth, {} with the markers visible to some camera.\n", ticks_truth_,
                     ticks_visible_);
    return s;
  }

  std::string label_;
  bool measured_only_ = true;
  double off_target_m_ = 0.1;
  std::shared_ptr<const Rig> rig_;
  std::filesystem::path out_dir_;
  std::vector<ErrorStats> cameras_;
  ErrorStats fused_;
  bool fused_connected_ = false;
  std::uint64_t ticks_truth_ = 0, ticks_visible_ = 0;
};

}  // namespace rgbdflow::eval

RGBDFLOW_REGISTER_STAGE(rgbdflow::eval::AccuracyStage);

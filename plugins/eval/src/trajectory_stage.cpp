// eval.trajectory: the fused trajectory and the ground truth as files and plots.
// Inputs:  fused FusedEstimate (world frame; its truth pointer gives the ground truth)
// Outputs: none; in the output folder:
//            fused.tum         a line per tick with a valid fused estimate
//            ground_truth.tum  a line per tick with valid truth
//                              (TUM format `t tx ty tz qx qy qz qw`, %.9f, t = message stamp)
//            trajectory.csv    tick,stamp,fused_x,fused_y,fused_z,fused_valid,truth_x,truth_y,
//                              truth_z,error_x,error_y,error_z,status,coast_s,p_xx,p_xy,p_xz,
//                              p_yy,p_yz,p_zz,weight_<camera id>...
//                              (error = fused - truth; status measured|coasting|lost and
//                              coast_s as FusedEstimate says; p_* the fused position
//                              covariance, m^2, world frame, "nan" when lost; "nan" where a
//                              value does not exist, which breaks the plotted lines)
//            fused_covariance.txt  a line per line of fused.tum: `t c0 ... c35`, the ROS
//                              PoseWithCovariance 6x6 (row-major, over x y z and the rotations
//                              about X Y Z; rgbdflow/pose_covariance.hpp): the fused position
//                              covariance, m^2, and orientation_variance on the orientation diagonal
//            cameras.dat       camera positions (camera_to_world T) and ids, for the plot
//            trajectory.gp     the gnuplot script, run at finish when gnuplot is installed:
//            trajectory_top.png  x-y from above: truth, fused, cameras labelled by id
//            error_per_axis.png  error x, y, z (m) over time (s)
//          fused.tum, ground_truth.tum, trajectory.csv and fused_covariance.txt are written as NAME.partial and renamed
//          when the run finishes; every write is checked (a full disk fails the run, naming the
//          file); cameras.dat and trajectory.gp are written atomically.
// Params:  plots   bool, default true (run gnuplot at finish; without gnuplot: a warning)
//          gnuplot string, default "gnuplot" (the program)
//          orientation_variance  number > 0, default 1e6 (rad^2; the orientation has no covariance)
// Example: {"id": "trajectory", "stage": "eval.trajectory"}
#include <rgbdflow/messages.hpp>
#include <rgbdflow/output_file.hpp>
#include <rgbdflow/plugin.hpp>
#include <rgbdflow/pose_covariance.hpp>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <memory>
#include <optional>
#include <string>

namespace rgbdflow::eval {
namespace {

// Single-quoted for /bin/sh.
std::string shell_quote(const std::string& s) {
  std::string q = "'";
  for (char ch : s) q += ch == '\'' ? std::string("'\\''") : std::string(1, ch);
  return q + "'";
}

void tum_line(OutputFile& f, double t, const Eigen::Vector3d& p, const Eigen::Quaterniond& q) {
  f.print("%.9f %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n", t, p.x(), p.y(), p.z(), q.x(), q.y(), q.z(), q.w());
}

constexpr const char* kScript =
    R"gp(# gnuplot script written by eval.trajectory; run in this folder: gnuplot trajectory.gp
if (strstrt(GPVAL_TERMINALS, "pngcairo") > 0) {
  set terminal pngcairo size 900,800 font ",10"
} else {
  set terminal png size 900,800
}
set datafile separator ","
set key outside bottom center horizontal
set grid

set output "trajectory_top.png"
set title "Trajectory seen from above (world frame)"
set xlabel "x (m)"
set ylabel "y (m)"
set size ratio -1
plot "trajectory.csv" using 7:8 skip 1 with lines lw 2 lc rgb "#1b9e77" title "ground truth", \
     "trajectory.csv" using ($6 == 1 ? $3 : NaN):4 skip 1 with points pt 7 ps 0.4 lc rgb "#d95f02" title "fused", \
     "cameras.dat" using 1:2 with points pt 5 ps 1.5 lc rgb "#444444" title "cameras", \
     "cameras.dat" using 1:2:4 with labels offset char 1.5,1 notitle
unset output

set output "error_per_axis.png"
set size noratio
set key inside top right vertical
if (strstrt(GPVAL_TERMINALS, "pngcairo") > 0) {
  set terminal pngcairo size 1000,500 font ",10"
} else {
  set terminal png size 1000,500
}
set title "Fused position error per axis (fused - ground truth)"
set xlabel "time (s)"
set ylabel "error (m)"
plot "trajectory.csv" using 2:10 skip 1 with lines lc rgb "#e41a1c" title "x", \
     "trajectory.csv" using 2:11 skip 1 with lines lc rgb "#377eb8" title "y", \
     "trajectory.csv" using 2:12 skip 1 with lines lc rgb "#4daf4a" title "z"
unset output
)gp";

}  // namespace

struct TrajectoryOptions {
  bool plots = true;
  std::string gnuplot = "gnuplot";
  double orientation_variance = kUnknownOrientationVariance;
};

class TrajectoryStage final : public StageOf<TrajectoryOptions> {
 public:
  void declare(StageSpec<TrajectoryOptions>& s) override {
    s.stage("eval.trajectory", "fused and ground-truth trajectories as TUM files and CSV, with gnuplot plots");
    s.input(fused_in_, "fused", "fused estimate (world frame), truth attached");
    s.param("plots", &TrajectoryOptions::plots).describe("run gnuplot at finish (a warning when it is missing)");
    s.param("gnuplot", &TrajectoryOptions::gnuplot).describe("the gnuplot program");
    s.param("orientation_variance", &TrajectoryOptions::orientation_variance)
        .exclusive_minimum(0)
        .describe(
            "variance (rad^2) on the orientation diagonal of fused_covariance.txt: the orientation is not estimated");
    s.stateful();
  }

  void configure(const TrajectoryOptions& options, const StageContext& ctx) override {
    plots_ = options.plots;
    gnuplot_ = options.gnuplot;
    orientation_variance_ = options.orientation_variance;
    dir_ = ctx.output_dir;
    rig_ = ctx.rig;
    fused_tum_.emplace(dir_ / "fused.tum", true);
    truth_tum_.emplace(dir_ / "ground_truth.tum", true);
    csv_.emplace(dir_ / "trajectory.csv", true);
    covariance_.emplace(dir_ / "fused_covariance.txt", true);
    covariance_->write(
        "# t c0 ... c35: ROS PoseWithCovariance 6x6, row-major over x y z rx ry rz (m^2, rad^2); one line per "
        "fused.tum line\n");
    csv_->write(
        "tick,stamp,fused_x,fused_y,fused_z,fused_valid,truth_x,truth_y,truth_z,error_x,error_y,error_z,"
        "status,coast_s,p_xx,p_xy,p_xz,p_yy,p_yz,p_zz");
    for (const CameraSpec& c : rig_->cameras) csv_->print(",weight_%s", c.id.c_str());
    csv_->write("\n");
    std::string cams = "# x,y,z,id: camera positions (camera_to_world T)\n";
    for (const CameraSpec& c : rig_->cameras) {
      const Eigen::Vector3d& t = c.camera_to_world.T;
      cams += fmt::format("{:.6f},{:.6f},{:.6f},{}\n", t.x(), t.y(), t.z(), c.id);
    }
    write_file_atomically(dir_ / "cameras.dat", cams);
  }

  void process(StageIO& io) override {
    const auto f = io.get(fused_in_);
    if (!f) return;
    const double t = f->stamp;
    if (f->valid) {
      tum_line(*fused_tum_, t, f->position, f->orientation);
      covariance_->print("%.9f", t);
      for (const double v : pose_covariance(f->P, orientation_variance_)) covariance_->print(" %.9g", v);
      covariance_->write("\n");
    }
    const bool truth = f->truth && f->truth->valid;
    if (truth) tum_line(*truth_tum_, t, f->truth->position, f->truth->orientation);
    const Eigen::Vector3d nan = Eigen::Vector3d::Constant(std::nan(""));
    const Eigen::Vector3d tp = truth ? f->truth->position : nan;
    const Eigen::Vector3d err = truth && f->valid ? Eigen::Vector3d(f->position - tp) : nan;
    OutputFile& c = *csv_;
    c.print("%llu,%.9f,%.9f,%.9f,%.9f,%d,%.9f,%.9f,%.9f,%.9f,%.9f,%.9f", static_cast<unsigned long long>(f->tick), t,
            f->position.x(), f->position.y(), f->position.z(), f->valid ? 1 : 0, tp.x(), tp.y(), tp.z(), err.x(),
            err.y(), err.z());
    const Eigen::Matrix3d P = f->valid ? f->P : Eigen::Matrix3d::Constant(std::nan(""));
    c.print(",%s,%.6f,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g", to_string(f->status), f->coast_s, P(0, 0), P(0, 1), P(0, 2),
            P(1, 1), P(1, 2), P(2, 2));
    for (std::size_t i = 0; i < rig_->cameras.size(); ++i) {
      c.print(",%.6f", i < f->weights.size() ? f->weights[i] : 0.0);
    }
    c.write("\n");
  }

  void finish() override {
    if (!csv_) return;
    // Every file is closed (and renamed from .partial) even when one of them fails.
    std::string errors;
    for (auto* f : {&fused_tum_, &truth_tum_, &csv_, &covariance_}) {
      if (!*f) continue;  // not opened: configure failed after the files before it
      try {
        (*f)->close();
      } catch (const std::exception& e) {
        errors += (errors.empty() ? "" : "; ") + std::string(e.what());
      }
    }
    csv_.reset();
    if (!errors.empty()) throw std::runtime_error("eval.trajectory: " + errors);
    write_file_atomically(dir_ / "trajectory.gp", kScript);
    if (!plots_) return;
    if (std::system(("command -v " + shell_quote(gnuplot_) + " >/dev/null 2>&1").c_str()) != 0) {
      spdlog::warn("eval.trajectory: '{}' not found; no plots (the data and trajectory.gp are in {})", gnuplot_,
                   dir_.string());
      return;
    }
    const std::string cmd =
        "cd " + shell_quote(dir_.string()) + " && " + shell_quote(gnuplot_) + " trajectory.gp > gnuplot.log 2>&1";
    if (std::system(cmd.c_str()) != 0) {
      spdlog::warn("eval.trajectory: gnuplot failed; see {}", (dir_ / "gnuplot.log").string());
    }
  }

 private:
  Input<FusedEstimate> fused_in_;
  bool plots_ = true;
  std::string gnuplot_;
  double orientation_variance_ = kUnknownOrientationVariance;
  std::filesystem::path dir_;
  std::shared_ptr<const Rig> rig_;
  std::optional<OutputFile> fused_tum_, truth_tum_, csv_, covariance_;
};

}  // namespace rgbdflow::eval

RGBDFLOW_REGISTER_STAGE(rgbdflow::eval::TrajectoryStage);

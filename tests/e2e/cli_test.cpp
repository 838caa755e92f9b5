// End-to-end: the rgbdflow command on the shipped graphs, as a user runs it. Each test checks a
// claim of the README or the issues against ground truth or an independent run.
#include "cli_util.hpp"
#include "sanitizers.hpp"

#include <nlohmann/json.hpp>

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace {

using namespace e2e;
using nlohmann::json;

json accuracy(const fs::path& out, const std::string& label) {
  return json::parse(read_file(out / ("accuracy_" + label + ".json")));
}

// The fused track's consistency recomputed from trajectory.csv, independently of eval.accuracy:
// NEES e' P^-1 e with P inverted by its adjugate; the 95% point of chi-square with 3 degrees of
// freedom is 7.814727903251178. Coasting runs: consecutive coasting ticks, the position sigma (sqrt of
// trace P) of each and the time since the last measurement.
struct Consistency {
  int reported = 0, within_95 = 0, coasting = 0, coasting_beyond_3sigma = 0, lost = 0, lost_with_estimate = 0;
  std::vector<std::vector<std::pair<double, double>>> coast_runs;  // (coast_s, sigma) per tick
};

// The comma-separated fields of a trajectory.csv line.
std::vector<std::string> csv_fields(const std::string& line) {
  std::vector<std::string> f;
  std::stringstream ls(line);
  for (std::string x; std::getline(ls, x, ',');) f.push_back(x);
  return f;
}

Consistency consistency_of(const fs::path& trajectory_csv) {
  std::ifstream in(trajectory_csv);
  std::string line;
  std::getline(in, line);
  const std::vector<std::string> header = csv_fields(line);
  const auto col = [&](const std::string& name) {
    const auto it = std::find(header.begin(), header.end(), name);
    if (it == header.end()) throw std::runtime_error("trajectory.csv has no column " + name);
    return static_cast<std::size_t>(it - header.begin());
  };
  const std::size_t valid = col("fused_valid"), status = col("status"), coast = col("coast_s");
  const std::size_t ec[3] = {col("error_x"), col("error_y"), col("error_z")};
  const std::size_t pc[6] = {col("p_xx"), col("p_xy"), col("p_xz"), col("p_yy"), col("p_yz"), col("p_zz")};
  Consistency c;
  bool in_coast = false;
  while (std::getline(in, line)) {
    const std::vector<std::string> f = csv_fields(line);
    if (f.size() != header.size())
      throw std::runtime_error("trajectory.csv: a row of " + std::to_string(f.size()) + " fields, the header has " +
                               std::to_string(header.size()));
    if (f[status] == "lost") {
      ++c.lost;
      c.lost_with_estimate += f[valid] != "0";
      in_coast = false;
      continue;
    }
    if (f[valid] != "1") continue;
    const double e[3] = {std::stod(f[ec[0]]), std::stod(f[ec[1]]), std::stod(f[ec[2]])};
    const double xx = std::stod(f[pc[0]]), xy = std::stod(f[pc[1]]), xz = std::stod(f[pc[2]]), yy = std::stod(f[pc[3]]),
                 yz = std::stod(f[pc[4]]), zz = std::stod(f[pc[5]]);
    const double adj[3][3] = {{yy * zz - yz * yz, xz * yz - xy * zz, xy * yz - xz * yy},
                              {xz * yz - xy * zz, xx * zz - xz * xz, xy * xz - xx * yz},
                              {xy * yz - xz * yy, xy * xz - xx * yz, xx * yy - xy * xy}};
    const double det = xx * adj[0][0] + xy * adj[0][1] + xz * adj[0][2];
    double nees = 0.0;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) nees += e[i] * adj[i][j] * e[j] / det;
    ++c.reported;
    c.within_95 += nees <= 7.814727903251178;
    if (f[status] == "coasting") {
      ++c.coasting;
      const double diag[3] = {xx, yy, zz};
      bool beyond = false;
      for (int i = 0; i < 3; ++i) beyond = beyond || std::abs(e[i]) > 3.0 * std::sqrt(diag[i]);
      c.coasting_beyond_3sigma += beyond;
      if (!in_coast) c.coast_runs.emplace_back();
      c.coast_runs.back().emplace_back(std::stod(f[coast]), std::sqrt(xx + yy + zz));
      in_coast = true;
    } else {
      in_coast = false;
    }
  }
  return c;
}

// The uncertainty issue's checks on one run: fused RMS over the reported ticks at most 0.02 m,
// the fused NEES within the 95% bound on 90-99% of them (eval.accuracy's share equal to the one
// recomputed here from the CSV's rounded values, to a tick), at least 95% of the ticks some camera sees the markers
// reported; through a gap the reported sigma grows with the time since the last measurement, the track is lost before
// more than 1% of the coasting ticks are beyond three sigma, and a lost tick has no estimate. Returns the recomputed
// numbers.
Consistency expect_honest_uncertainty(const fs::path& out) {
  const json a = accuracy(out, "rf");
  const json& fused = a["results"]["fused"];
  EXPECT_LE(fused["rms_overall"].get<double>(), 0.02);
  const Consistency c = consistency_of(out / "trajectory.csv");
  EXPECT_GT(c.reported, 0);
  const double share = static_cast<double>(c.within_95) / c.reported;
  EXPECT_NEAR(fused["nees_within_95"].get<double>(), share, 1.5 / c.reported);
  EXPECT_GE(share, 0.90);
  EXPECT_LE(share, 0.99);
  EXPECT_GE(fused["tracked_fraction"].get<double>(), 0.95);
  EXPECT_EQ(c.lost_with_estimate, 0);
  EXPECT_LE(c.coasting_beyond_3sigma, 0.01 * c.coasting);
  for (const auto& run : c.coast_runs)
    for (std::size_t i = 1; i < run.size(); ++i) {
      EXPECT_NEAR(run[i].first - run[i - 1].first, 1.0 / 30.0, 1e-6);
      EXPECT_GT(run[i].second, run[i - 1].second) << "coasting at " << run[i].first << " s";
    }
  return c;
}

class E2E : public ::testing::Test {
 protected:
  E2E() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    out_ = fs::temp_directory_path() / ("rgbdflow_e2e_" + std::string(info->name()) + "_" + std::to_string(::getpid()));
    fs::remove_all(out_);
  }
  ~E2E() override { fs::remove_all(out_); }
  // After a run stopped by a signal: stats.json says so, and every file is complete up to the last
  // tick (one ground-truth line of 8 fields per completed tick; the accuracy tables written).
  void expect_complete_outputs_of_a_stopped_run() const {
    const json stats = json::parse(read_file(out_ / "stats.json"));
    EXPECT_TRUE(stats["stopped"].get<bool>());
    const auto ticks = stats["ticks"].get<int>();
    EXPECT_GT(ticks, 0);
    std::ifstream g(out_ / "ground_truth.tum");
    int lines = 0;
    for (std::string line; std::getline(g, line);) {
      if (line.empty() || line[0] == '#') continue;
      EXPECT_EQ(std::count(line.begin(), line.end(), ' '), 7) << line;
      ++lines;
    }
    EXPECT_EQ(lines, ticks);
    EXPECT_TRUE(fs::exists(out_ / "accuracy_rf.json"));
  }
  fs::path out_;
};

// The README's main job, the issue's accuracy claim: the default 900-tick five-camera run tracks
// the robot with fused RF + CI (pkz) RMS <= 0.03 m, and on >= 99% of the ticks where some camera
// sees all three markers; it writes the TUM trajectories with the same timestamps, and the plots.
TEST_F(E2E, FiveKinectDefaultRunMeetsTheAccuracyTarget) {
  const Result r = rgbdflow("run graphs/five_kinect.json -q --out '" + out_.string() + "'");
  ASSERT_EQ(r.code, 0) << r.output;
  // No warning: in particular no robust-filter step falls back to the Kalman step (theta is
  // chosen inside its existence bound at every step, theta_fraction).
  EXPECT_EQ(r.output.find("warning"), std::string::npos) << r.output;
  const json a = accuracy(out_, "rf");
  EXPECT_EQ(a["ticks_with_truth"], 900);
  const json& fused = a["results"]["fused"];
  EXPECT_LE(fused["rms_overall"].get<double>(), 0.03);
  EXPECT_GE(fused["tracked_fraction"].get<double>(), 0.99);
  expect_honest_uncertainty(out_);
  // fused.tum: one line per tick with an estimate; ground_truth.tum: one per tick; same stamps.
  std::ifstream f(out_ / "fused.tum"), g(out_ / "ground_truth.tum");
  std::string lf, lg;
  int nf = 0, ng = 0;
  std::vector<std::string> stamps_f, stamps_g;
  while (std::getline(f, lf))
    if (!lf.empty() && lf[0] != '#') {
      ++nf;
      stamps_f.push_back(lf.substr(0, lf.find(' ')));
    }
  while (std::getline(g, lg))
    if (!lg.empty() && lg[0] != '#') {
      ++ng;
      stamps_g.push_back(lg.substr(0, lg.find(' ')));
    }
  EXPECT_EQ(ng, 900);
  EXPECT_EQ(nf, static_cast<int>(fused["ticks_estimated"].get<double>()));
  std::ifstream cov(out_ / "fused_covariance.txt");
  int nc = 0;
  for (std::string line; std::getline(cov, line);) nc += !line.empty() && line[0] != '#';
  EXPECT_EQ(nc, nf);
  for (const auto& s : stamps_f) EXPECT_NE(std::find(stamps_g.begin(), stamps_g.end(), s), stamps_g.end()) << s;
  EXPECT_TRUE(fs::exists(out_ / "stats.json"));
  EXPECT_TRUE(fs::exists(out_ / "trajectory.csv"));
}

// The flying path (graphs/tuning.json's procedure never saw it) with its full occlusions: the
// same checks, and the occlusions do make the track coast and then lose it.
TEST_F(E2E, LabFailureModesCostAtMostHalfMoreErrorAndNoCameraLatchesOntoADistractor) {
  // The main job renders depth holes, distractors (a marker-sized square of tape a few cm beside
  // the path among them), colour variation and blur; the same seed with them off is the reference.
  const fs::path on = out_ / "on", off = out_ / "off";
  ASSERT_EQ(rgbdflow("run graphs/five_kinect.json -q --set trajectory.plots=false --out '" + on.string() + "'").code, 0);
  ASSERT_EQ(rgbdflow("run graphs/five_kinect.json -q --set trajectory.plots=false --set sim.depth_holes=false --set "
                     "sim.distractors=false --set sim.colour_variation=false --set sim.motion_blur=false --out '" +
                     off.string() + "'")
                .code,
            0);
  const json a = accuracy(on, "rf")["results"], b = accuracy(off, "rf")["results"];
  const double rms_on = a["fused"]["rms_overall"], rms_off = b["fused"]["rms_overall"];
  EXPECT_LE(rms_on, 1.5 * rms_off) << rms_on << " vs " << rms_off;
  EXPECT_GT(rms_on, rms_off);  // the failure modes are rendered: they cost something
  for (const auto& [id, r] : a.items()) {
    EXPECT_LE(r["off_target_longest_run"].get<int>(), 1) << id;
    EXPECT_EQ(r["off_target_ticks"].get<int>(), 0) << id;
  }
}

TEST_F(E2E, FlyingPathCoastsThroughOcclusionsWithAnHonestCovariance) {
  const Result r = rgbdflow(
      "run graphs/five_kinect.json -q --set sim.motion=flying --set sim.seed=2 "
      "--set trajectory.plots=false --out '" +
      out_.string() + "'");
  ASSERT_EQ(r.code, 0) << r.output;
  const Consistency c = expect_honest_uncertainty(out_);
  EXPECT_GT(c.lost, 0);
  std::size_t longest = 0;
  for (const auto& run : c.coast_runs) longest = std::max(longest, run.size());
  EXPECT_GE(longest, 3u);
}

TEST_F(E2E, SameSeedGivesIdenticalOutputs) {
  const fs::path a = out_ / "a", b = out_ / "b";
  ASSERT_EQ(rgbdflow("run graphs/five_kinect.json -q --frames 120 --out '" + a.string() + "'").code, 0);
  ASSERT_EQ(rgbdflow("run graphs/five_kinect.json -q --frames 120 --out '" + b.string() + "'").code, 0);
  for (const char* f :
       {"fused.tum", "ground_truth.tum", "trajectory.csv", "accuracy_rf.json", "accuracy_kf.json", "accuracy_raw.json"})
    EXPECT_EQ(read_file(a / f), read_file(b / f)) << f;
  // A different seed gives a different run.
  ASSERT_EQ(
      rgbdflow("run graphs/five_kinect.json -q --frames 120 --set sim.seed=2 --out '" + (out_ / "c").string() + "'")
          .code,
      0);
  EXPECT_NE(read_file(a / "fused.tum"), read_file(out_ / "c" / "fused.tum"));
}

TEST_F(E2E, SixCameraAndOneCameraRigsRunTheSameGraph) {
  // graphs/six_kinect.json and single_kinect.json only change the rig of five_kinect.json.
  for (const auto& [graph, cameras] :
       std::vector<std::pair<std::string, int>>{{"six_kinect", 6}, {"single_kinect", 1}}) {
    const fs::path o = out_ / graph;
    const Result r = rgbdflow("run graphs/" + graph + ".json -q --frames 150 --out '" + o.string() + "'");
    ASSERT_EQ(r.code, 0) << graph << ": " << r.output;
    const json a = accuracy(o, "rf");
    EXPECT_EQ(static_cast<int>(a["results"].size()), cameras + 1) << graph;  // cameras + fused
    EXPECT_GT(a["results"]["fused"]["ticks_estimated"].get<double>(), 0) << graph;
  }
}

TEST_F(E2E, FusedTrackGoesOnWhileOneCameraStopsFor100Ticks) {
  const Result r = rgbdflow("run graphs/five_kinect_dropout.json -q --frames 700 --out '" + out_.string() + "'");
  ASSERT_EQ(r.code, 0) << r.output;
  const json a = accuracy(out_, "rf");
  EXPECT_GE(a["results"]["fused"]["tracked_fraction"].get<double>(), 0.99);
  EXPECT_LE(a["results"]["fused"]["rms_overall"].get<double>(), 0.03);
  // The stopped camera k1 has no measurement for those 100 ticks: compare with the full run.
  const fs::path full = out_ / "full";
  ASSERT_EQ(rgbdflow("run graphs/five_kinect.json -q --frames 700 --out '" + full.string() + "'").code, 0);
  const double with_drop = a["results"]["k1"]["ticks_estimated"].get<double>();
  const double without = accuracy(full, "rf")["results"]["k1"]["ticks_estimated"].get<double>();
  EXPECT_LT(with_drop, without);
  // During (300-399) and after (400-699) the dropout every tick has a fused estimate, and the
  // error after it is as small as the whole run's target.
  std::ifstream csv(out_ / "trajectory.csv");
  std::string line;
  std::getline(csv, line);
  ASSERT_EQ(
      line.rfind("tick,stamp,fused_x,fused_y,fused_z,fused_valid,truth_x,truth_y,truth_z,error_x,error_y,error_z", 0),
      0u)
      << line;
  double sum_sq = 0;
  int after = 0, valid_during = 0;
  while (std::getline(csv, line)) {
    const std::vector<std::string> f = csv_fields(line);
    const int tick = std::stoi(f[0]);
    if (tick >= 300 && tick < 400 && f[5] == "1") ++valid_during;
    if (tick >= 400) {
      ASSERT_EQ(f[5], "1") << "tick " << tick;
      for (int i = 9; i < 12; ++i)
        sum_sq += std::stod(f[static_cast<std::size_t>(i)]) * std::stod(f[static_cast<std::size_t>(i)]);
      ++after;
    }
  }
  EXPECT_EQ(valid_during, 100);
  ASSERT_EQ(after, 300);
  EXPECT_LE(std::sqrt(sum_sq / after), 0.03);
}

TEST_F(E2E, ValidateReportsEveryMistakeWithItsPointerAndExits2) {
  fs::create_directories(out_);
  std::ofstream(out_ / "bad.json") << R"({
    "extends": ")" + (kSource / "graphs" / "five_kinect.json").string() +
                                          R"(",
    "nodes": [{"id": "fusion", "params": {"rule": "pkzz"}}, {"id": "trajectory", "stage": "eval.trajectorie"}],
    "per_camera": {"nodes": [{"id": "rf_${camera}", "params": {"theta": -1}}]}
  })";
  const Result r = rgbdflow("validate '" + (out_ / "bad.json").string() + "'");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("/nodes/0/params/rule = \"pkzz\". Expected one of"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("/nodes/1/stage: no stage 'eval.trajectorie'; did you mean 'eval.trajectory'?"),
            std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("/per_camera/nodes/0/params/theta = -1. Violated constraint: theta > 0 (stage "
                          "filters.robust_hinf, node rf_k0)."),
            std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("problems"), std::string::npos);
}

TEST_F(E2E, WarningsGoToStderrSoThatDotsOutputStaysAGraph) {
  // A plugin folder with a file that is no library: the registry warns, and `dot`'s stdout is
  // still the graph alone (what `rgbdflow dot g.json | dot -Tpng` reads).
  fs::create_directories(out_ / "plugins");
  std::ofstream(out_ / "plugins" / "librgbdflow-junk.so") << "junk";
  const std::string dir = (out_ / "plugins").string();
  const Result stdout_only = shell("\"$RGBDFLOW\" --plugin-dir '" + dir + "' dot graphs/five_kinect.json 2>/dev/null");
  EXPECT_EQ(stdout_only.code, 0) << stdout_only.output;
  EXPECT_EQ(stdout_only.output.rfind("digraph rgbdflow {", 0), 0u) << stdout_only.output.substr(0, 300);
  EXPECT_EQ(stdout_only.output.find("warning"), std::string::npos);
  const Result stderr_only = shell("\"$RGBDFLOW\" --plugin-dir '" + dir + "' dot graphs/five_kinect.json >/dev/null");
  EXPECT_NE(stderr_only.output.find("librgbdflow-junk.so rejected"), std::string::npos) << stderr_only.output;
}

TEST_F(E2E, ValidateReportsABrokenCrossParameterRuleWithItsPointer) {
  // min_depth < max_depth spans two parameters: declared with depth.pipeline, checked by validate.
  fs::create_directories(out_);
  std::ofstream(out_ / "rule.json") << R"({
    // the depth bounds are swapped: a rule over two parameters
    "extends": ")" + (kSource / "graphs" / "five_kinect.json").string() +
                                           R"(",
    "per_camera": {"nodes": [{"id": "depth_${camera}", "params": {"min_depth": 4.0, "max_depth": 1.0}}]}
  })";
  const Result r = rgbdflow("validate '" + (out_ / "rule.json").string() + "'");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("/per_camera/nodes/0/params/min_depth = 4.0. Violated constraint: min_depth < max_depth "
                          "(stage depth.pipeline, node depth_k0)."),
            std::string::npos)
      << r.output;
  // The same through --set on the command line.
  const Result s =
      rgbdflow("validate graphs/five_kinect.json --set 'depth_${camera}.min_depth=4.8' --set 'depth_${camera}.max_depth=4'");
  EXPECT_EQ(s.code, 2) << s.output;
  EXPECT_NE(s.output.find("Violated constraint: min_depth < max_depth"), std::string::npos) << s.output;
  // With validity off the bounds are not applied, and the rule does not hold them (as before).
  const Result off = rgbdflow("validate graphs/five_kinect.json --set 'depth_${camera}.validity=false' --set "
                              "'depth_${camera}.min_depth=4.8' --set 'depth_${camera}.max_depth=4'");
  EXPECT_EQ(off.code, 0) << off.output;
  // One bound against the other's default (the rig camera's working range, else 4.5 m) is known
  // only with the camera: the run refuses it before the first frame, naming the node.
  const Result t = rgbdflow("run graphs/five_kinect.json --frames 2 --out '" + (out_ / "crossed").string() +
                            "' --set 'depth_${camera}.min_depth=4.8'");
  EXPECT_EQ(t.code, 2) << t.output;
  EXPECT_NE(t.output.find("node 'depth_k0' (stage depth.pipeline) refused its configuration: min_depth = 4.8 m, "
                          "max_depth = 4.5 m"),
            std::string::npos)
      << t.output;
}

TEST_F(E2E, ValidateRefusesMarkerRangesThatRunWouldRefuse) {
  // markers.detect's cross-parameter rules, with where the value came from, at validate (not at run).
  const Result s = rgbdflow(
      "validate graphs/five_kinect.json --set 'markers_${camera}.s_min=200' --set 'markers_${camera}.s_max=100'");
  EXPECT_EQ(s.code, 2) << s.output;
  EXPECT_NE(s.output.find("s_max = 100. Violated constraint: s_min <= s_max and v_min <= v_max (stage markers.detect"),
            std::string::npos)
      << s.output;
  const Result a = rgbdflow(
      "validate graphs/five_kinect.json --set 'markers_${camera}.min_area=500' --set 'markers_${camera}.max_area=100'");
  EXPECT_EQ(a.code, 2) << a.output;
  EXPECT_NE(a.output.find("max_area = 100. Violated constraint: min_area <= max_area"), std::string::npos) << a.output;
}

TEST_F(E2E, SigtermStopsARunLikeCtrlCWithCompleteOutputs) {
  // What timeout, docker stop and systemd send: the run stops, flushes and says it was interrupted.
  const Result r =
      shell("\"$RGBDFLOW\" run graphs/five_kinect.json -q --frames 1000000 --out '" + out_.string() +
            "' & pid=$!; sleep " + std::to_string(3 * test_support::kTimeScale) + "; kill -TERM $pid; wait $pid");
  EXPECT_EQ(r.code, 128 + 15) << r.output;
  EXPECT_NE(r.output.find("stopped after"), std::string::npos) << r.output;
  expect_complete_outputs_of_a_stopped_run();
}

TEST_F(E2E, StatsThatCannotBeWrittenFailTheRunAndNameTheFile) {
  const Result r =
      rgbdflow("run graphs/five_kinect.json -q --frames 3 --out '" + out_.string() + "' --stats /dev/full");
  EXPECT_EQ(r.code, 3) << r.output;
  EXPECT_NE(r.output.find("cannot write /dev/full: it is not a regular file"), std::string::npos) << r.output;
  const Result missing = rgbdflow("run graphs/five_kinect.json -q --frames 3 --out '" + out_.string() +
                                  "' --stats /nonexistent/dir/s.json");
  // A folder that does not exist is bad input, found before the run (issue 15).
  EXPECT_EQ(missing.code, 2) << missing.output;
  EXPECT_NE(missing.output.find("--stats /nonexistent/dir/s.json: the folder /nonexistent/dir does not exist"),
            std::string::npos)
      << missing.output;
}

TEST_F(E2E, NegativeOrHugeFrameCountsAreRejected) {
  for (const char* n : {"-1", "18446744073709551616", "abc"}) {
    const Result r =
        rgbdflow(std::string("run graphs/five_kinect.json --frames ") + n + " --out '" + out_.string() + "'");
    EXPECT_EQ(r.code, 2) << n << ": " << r.output;
    EXPECT_NE(r.output.find("--frames"), std::string::npos) << r.output;
  }
}

TEST_F(E2E, CalibrateDepthRefusesToReplaceASymlinkAndKeepsItsTarget) {
  ASSERT_EQ(rgbdflow("run graphs/five_kinect.json -q --frames 1 --set sim.calibration_csv=calibration.csv --out '" +
                     out_.string() + "'")
                .code,
            0);
  const fs::path rig = out_ / "rig.json";
  fs::copy_file(kSource / "graphs" / "rigs" / "lab5.json", rig);
  const std::string before = read_file(rig);
  fs::create_symlink(rig, out_ / "link.json");
  const std::string args =
      "calibrate-depth --pairs '" + (out_ / "calibration.csv").string() + "' --rig '" + rig.string() + "' --out '";
  const Result r = rgbdflow(args + (out_ / "link.json").string() + "'");
  EXPECT_EQ(r.code, 3) << r.output;
  EXPECT_NE(r.output.find("it is a symbolic link (refusing to replace it)"), std::string::npos) << r.output;
  EXPECT_TRUE(fs::is_symlink(out_ / "link.json"));
  EXPECT_EQ(read_file(rig), before);
  // The same pairs into a regular file work (the refusal was the symlink's, not the input's).
  EXPECT_EQ(rgbdflow(args + (out_ / "fitted.json").string() + "'").code, 0);
}

TEST_F(E2E, AblationSpecsMayCarryComments) {
  // The spec parses with its comments, so validation reaches the runs: an empty list is the error.
  fs::create_directories(out_);
  std::ofstream(out_ / "spec.json") << "{\n  // no runs yet\n  \"runs\": [] /* to be filled */\n}\n";
  const Result r = rgbdflow("ablate '" + (out_ / "spec.json").string() + "'");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("/runs: expected a non-empty array of runs"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("not valid JSON"), std::string::npos) << r.output;
}

// A --set that breaks every run's graph is reported once, with the exit code of bad input, not
// again for each run (perception.json has seven) or each table row that names a run.
TEST_F(E2E, AblationWithABadSetReportsTheCauseOnce) {
  for (const char* spec : {"paper", "perception"}) {
    const Result r = rgbdflow("ablate graphs/ablation/" + std::string(spec) +
                              ".json --set rig=no/such/rig.json --out '" + out_.string() + "'");
    EXPECT_EQ(r.code, 2) << spec << ": " << r.output;
    EXPECT_NE(r.output.find("--set rig: file not found"), std::string::npos) << spec << ": " << r.output;
    EXPECT_EQ(r.output.find("names no run"), std::string::npos) << spec << ": " << r.output;
    EXPECT_EQ(std::count(r.output.begin(), r.output.end(), '\n'), 1) << spec << ": " << r.output;
  }
}

TEST_F(E2E, ExitCodes) {
  EXPECT_EQ(rgbdflow("validate graphs/five_kinect.json").code, 0);
  EXPECT_EQ(rgbdflow("run graphs/nonexistent.json").code, 2);
  EXPECT_EQ(rgbdflow("run graphs/five_kinect.json --set nosuchnode.x=1").code, 2);
  EXPECT_EQ(rgbdflow("frobnicate").code, 2);
  EXPECT_EQ(rgbdflow("--help").code, 0);
  // A stage refusing its configuration (a folder that is no recording) is bad input: exit 2.
  fs::create_directories(out_ / "empty");
  Result r = rgbdflow("run graphs/playback.json -q --set 'play.path=" + (out_ / "empty").string() + "' --out '" +
                      (out_ / "o").string() + "'");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("node 'play' (stage capture.playback)"), std::string::npos) << r.output;
  // A run that fails on the way (a truncated frame of a recording) exits with 3, naming node, stage,
  // tick and file.
  ASSERT_EQ(rgbdflow("run graphs/sim_record.json -q --frames 6 --out '" + (out_ / "rec").string() + "'").code, 0);
  const fs::path png = out_ / "rec" / "recording" / "k0" / "depth" / "3.png";
  ASSERT_TRUE(fs::exists(png));
  fs::resize_file(png, fs::file_size(png) / 2);
  r = rgbdflow("run graphs/playback.json -q --set 'play.path=" + (out_ / "rec" / "recording").string() + "' --out '" +
               (out_ / "o2").string() + "'");
  EXPECT_EQ(r.code, 3) << r.output;
  EXPECT_NE(r.output.find("node 'play' (stage capture.playback) failed at tick 3"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("3.png"), std::string::npos) << r.output;
  // The CSV written before the failure is complete: whole lines, ticks 0, 1, ... in order, none at
  // or after the failing tick (ticks in flight at the failure may be cut, never half-written).
  const std::string csv = read_file(out_ / "o2" / "frames_k1.csv");
  ASSERT_FALSE(csv.empty());
  EXPECT_EQ(csv.back(), '\n');
  std::stringstream lines(csv);
  std::string header, line;
  std::getline(lines, header);
  const auto columns = std::count(header.begin(), header.end(), ',');
  int expected_tick = 0;
  while (std::getline(lines, line)) {
    EXPECT_EQ(std::count(line.begin(), line.end(), ','), columns) << line;
    EXPECT_EQ(std::stoi(line.substr(0, line.find(','))), expected_tick++);
  }
  EXPECT_LE(expected_tick, 3);
}

TEST_F(E2E, PluginsJsonListsEveryShippedStageWithPortsAndSchemas) {
  const Result r = rgbdflow("plugins --json");
  ASSERT_EQ(r.code, 0) << r.output;
  const json j = json::parse(r.output);
  std::set<std::string> names;
  for (const auto& s : j["stages"]) {
    names.insert(s["name"]);
    EXPECT_TRUE(s.contains("inputs") && s.contains("outputs") && s["params"].contains("properties")) << s["name"];
  }
  for (const char* n : {"capture.simulator", "capture.playback", "depth.pipeline", "markers.detect",
                        "filters.robust_hinf", "filters.kalman", "filters.none", "fusion.ci", "fusion.naive",
                        "fusion.nearest_camera", "eval.accuracy", "eval.trajectory", "io.recorder", "io.csv"})
    EXPECT_TRUE(names.count(n)) << n;
  EXPECT_TRUE(j["rejected"].empty()) << j["rejected"].dump();
}

TEST_F(E2E, RecordingPlayedBackGivesTheSameResultsAsTheSimulator) {
  const fs::path rec = out_ / "rec";
  ASSERT_EQ(rgbdflow("run graphs/sim_record.json -q --frames 60 --out '" + rec.string() + "'").code, 0);
  const fs::path direct = out_ / "direct", played = out_ / "played";
  ASSERT_EQ(rgbdflow("run graphs/five_kinect.json -q --frames 60 --out '" + direct.string() + "'").code, 0);
  const Result r = rgbdflow(
      "run graphs/five_kinect.json -q --frames 60 --set sim.stage=capture.playback --set sim.seed=null "
      "--set sim.motion=null --set sim.depth_holes=null --set sim.distractors=null --set sim.colour_variation=null "
      "--set sim.motion_blur=null --set 'sim.path=" +
      (rec / "recording").string() + "' --out '" + played.string() + "'");
  ASSERT_EQ(r.code, 0) << r.output;
  for (const char* f : {"fused.tum", "ground_truth.tum", "accuracy_rf.json", "accuracy_raw.json"})
    EXPECT_EQ(read_file(direct / f), read_file(played / f)) << f;
}

TEST_F(E2E, CtrlCStopsARunWithinASecondWithCompleteOutputs) {
  // SIGINT after 3 s of an endless run (frames 0 = until stopped; times stretched under the
  // sanitizers, tests/support/sanitizers.hpp).
  const double scale = test_support::kTimeScale;
  const auto t0 = std::chrono::steady_clock::now();
  const Result r = shell("\"$RGBDFLOW\" run graphs/five_kinect.json -q --frames 1000000 --out '" + out_.string() +
                         "' & pid=$!; sleep " + std::to_string(3 * scale) + "; kill -INT $pid; wait $pid");
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(r.code, 130) << r.output;  // interrupted: 128 + SIGINT, outputs complete
  EXPECT_LT(secs, (3.0 + 1.0) * scale) << r.output;
  EXPECT_NE(r.output.find("stopped after"), std::string::npos) << r.output;
  expect_complete_outputs_of_a_stopped_run();
}

// The depth calibration workflow: the simulator writes (raw, true depth) pairs of every sensor,
// calibrate-depth fits each one's correction and writes it into a copy of the rig.
TEST_F(E2E, CalibrateDepthFitsEverySensorAndWritesTheRig) {
  ASSERT_EQ(rgbdflow("run graphs/five_kinect.json -q --frames 1 --set sim.calibration_csv=calibration.csv --out '" +
                     out_.string() + "'")
                .code,
            0);
  ASSERT_TRUE(fs::exists(out_ / "calibration.csv"));
  const fs::path rig = out_ / "rig.json";
  const Result r = rgbdflow("calibrate-depth --pairs '" + (out_ / "calibration.csv").string() +
                            "' --degree 8 --rig graphs/rigs/lab5.json --out '" + rig.string() + "'");
  ASSERT_EQ(r.code, 0) << r.output;
  // Table 2: a Before and an After row with one RMS per camera; the drifty k4 improves > 3x.
  auto row = [&](const std::string& name) {
    std::vector<double> v;
    const auto at = r.output.find("| " + name + " |");
    EXPECT_NE(at, std::string::npos) << r.output;
    std::stringstream ls(r.output.substr(at + name.size() + 4, r.output.find('\n', at) - at - name.size() - 4));
    for (std::string cell; std::getline(ls, cell, '|');)
      if (cell.find_first_of("0123456789") != std::string::npos) v.push_back(std::stod(cell));
    return v;
  };
  const auto before = row("Before"), after = row("After");
  ASSERT_EQ(before.size(), 5u) << r.output;
  ASSERT_EQ(after.size(), 5u) << r.output;
  for (std::size_t c = 0; c < 5; ++c) EXPECT_LT(after[c], before[c]) << "camera " << c;
  EXPECT_LE(after[4], 0.3 * before[4]);
  // The written rig is a valid rig whose k4 has a degree-8 correction and a K_n.
  const json doc = json::parse(read_file(rig));
  EXPECT_EQ(doc["cameras"][4]["id"], "k4");
  EXPECT_EQ(doc["cameras"][4]["depth_correction"]["coefficients"].size(), 9u);
  EXPECT_GT(doc["cameras"][4]["depth_correction"]["residual_covariance"][2][2].get<double>(), 0.0);
  fs::create_directories(out_ / "v");
  std::ofstream(out_ / "v" / "g.json") << R"({"extends": ")" + (kSource / "graphs" / "five_kinect.json").string() +
                                              R"(", "rig": ")" + rig.string() + R"("})";
  EXPECT_EQ(rgbdflow("validate '" + (out_ / "v" / "g.json").string() + "'").code, 0);
}

TEST_F(E2E, AblateWritesThePapersTables) {
  const Result r = rgbdflow("ablate graphs/ablation/paper.json --frames 150 --out '" + out_.string() + "'");
  ASSERT_EQ(r.code, 0) << r.output;
  const std::string md = read_file(out_ / "tables.md");
  for (const char* t : {"TABLE 3.", "TABLE 4.", "TABLE 5.", "TABLE 6.", "Table 7.", "Table 8.", "Table 9."})
    EXPECT_NE(md.find(t), std::string::npos) << t;
  const json j = json::parse(read_file(out_ / "tables.json"));
  ASSERT_EQ(j["tables"].size(), 7u);
  // Table 6 rows (raw, RF, KF) have a value for each of the five cameras; Table 9's CI + RF row
  // equals the fused RMS of that run's accuracy file.
  for (const auto& row : j["tables"][3]["rows"]) EXPECT_EQ(row["values"].size(), 5u);
  const json acc = accuracy(out_ / "paper", "ci_pkz_rf");
  EXPECT_DOUBLE_EQ(j["tables"][6]["rows"][0]["values"]["rms_overall"].get<double>(),
                   acc["results"]["fused"]["rms_overall"].get<double>());
}

// graphs/ablation/perception.json: every variant runs; without the depth correction the
// drifty sensor k4 (0.19 m raw bias over its range, docs/algorithms.md §2) is far worse than with it.
TEST_F(E2E, PerceptionAblationRunsEveryVariant) {
  const Result r = rgbdflow("ablate graphs/ablation/perception.json --frames 120 --out '" + out_.string() + "'");
  ASSERT_EQ(r.code, 0) << r.output;
  const json j = json::parse(read_file(out_ / "tables.json"));
  ASSERT_EQ(j["tables"].size(), 2u);
  ASSERT_EQ(j["tables"][0]["rows"].size(), 7u);
  ASSERT_EQ(j["tables"][1]["rows"].size(), 7u);
  EXPECT_EQ(j["tables"][1]["rows"][6]["name"], "blobs cut by the image edge kept");
  for (const auto& row : j["tables"][0]["rows"]) EXPECT_EQ(row["values"].size(), 5u) << row["name"];
  const auto& full = j["tables"][0]["rows"][0];
  const auto& uncorrected = j["tables"][0]["rows"][5];
  ASSERT_EQ(uncorrected["name"], "no depth correction");
  EXPECT_GT(uncorrected["values"]["k4"].get<double>(), 3.0 * full["values"]["k4"].get<double>());
}

TEST_F(E2E, AFullDiskFailsTheRunNamingTheFile) {
  // fused.tum.partial on a full disk (/dev/full): the run fails with exit 3 and names the file.
  fs::create_directories(out_);
  fs::create_symlink("/dev/full", out_ / "fused.tum.partial");
  const Result r =
      rgbdflow("run graphs/five_kinect.json -q --frames 60 --set trajectory.plots=false --out '" + out_.string() + "'");
  EXPECT_EQ(r.code, 3) << r.output;
  EXPECT_NE(r.output.find("cannot write " + (out_ / "fused.tum.partial").string()), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("No space left on device"), std::string::npos) << r.output;
  // The other outputs are complete: the ground truth has a line per tick.
  EXPECT_TRUE(fs::exists(out_ / "ground_truth.tum"));
  EXPECT_FALSE(fs::exists(out_ / "ground_truth.tum.partial"));
}

}  // namespace

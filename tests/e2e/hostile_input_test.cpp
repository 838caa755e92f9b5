// End-to-end: issue 15's hostile but realistic user (broken and absurd files, full or missing
// folders, signals at random moments), replayed with the rgbdflow command. Each case ends with a
// clear error (exit 2 for bad input, naming the file and where in it) or complete outputs, never
// with a crash or an exit 0 over lost data.
#include "cli_util.hpp"

#include <nlohmann/json.hpp>

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

namespace {

using namespace e2e;
using nlohmann::json;

bool contains(const std::string& s, const std::string& what) { return s.find(what) != std::string::npos; }

class Hostile : public ::testing::Test {
 protected:
  Hostile() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() /
           ("rgbdflow_hostile_" + std::string(info->name()) + "_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  ~Hostile() override { fs::remove_all(dir_); }
  fs::path write(const std::string& name, const std::string& text) const {
    const fs::path p = dir_ / name;
    fs::create_directories(p.parent_path());
    std::ofstream(p, std::ios::binary) << text;
    return p;
  }
  std::string q(const fs::path& p) const { return "'" + p.string() + "'"; }
  fs::path dir_;
};

// Every output of a run folder parses completely: TUM lines of 8 numbers, CSV files rectangular
// with a final newline, JSON files whole, no *.partial left behind; returns a description of the
// first problem ("" when none).
std::string check_outputs_complete(const fs::path& out) {
  for (const auto& e : fs::directory_iterator(out)) {
    const fs::path p = e.path();
    const std::string name = p.filename().string();
    if (p.extension() == ".partial") return name + ": a .partial file after a clean stop";
    if (!e.is_regular_file()) continue;
    const std::string text = read_file(p);
    if (p.extension() == ".json") {
      if (!json::accept(text)) return name + ": not complete JSON";
    } else if (p.extension() == ".tum" || p.extension() == ".csv") {
      if (!text.empty() && text.back() != '\n') return name + ": ends in the middle of a line";
      std::stringstream lines(text);
      long fields = -1;
      for (std::string line; std::getline(lines, line);) {
        if (line.empty() || line[0] == '#') continue;
        const char sep = p.extension() == ".tum" ? ' ' : ',';
        const long n = std::count(line.begin(), line.end(), sep) + 1;
        if (p.extension() == ".tum" && n != 8) return name + ": a line without 8 fields: " + line;
        if (fields >= 0 && n != fields) return name + ": a row of " + std::to_string(n) + " fields: " + line;
        fields = n;
      }
    }
  }
  return {};
}

// --- 1. hostile JSON ----------------------------------------------------------------------------

TEST_F(Hostile, JsonNested85000DeepIsAnErrorNamingFileAndDepthNotACrash) {
  const int depth = 85000;
  const fs::path g = write("deep.json", R"({"nodes": [{"id": "sim", "stage": "capture.simulator", "params": {"x": )" +
                                            std::string(depth, '[') + std::string(depth, ']') + "}}]}");
  for (const std::string& cmd : {std::string("validate"), "run --out " + q(dir_ / "out")}) {
    const Result r = rgbdflow(cmd + " " + q(g));
    EXPECT_EQ(r.code, 2) << cmd << ": " << r.output.substr(0, 2000);
    EXPECT_TRUE(contains(r.output, g.string() + ": /nodes/0/params/x/0/0/0")) << r.output.substr(0, 2000);
    EXPECT_TRUE(contains(r.output, "nested deeper than 100 levels")) << r.output.substr(0, 2000);
  }
}

TEST_F(Hostile, OverflowingNumberIsBadInputWithFilePointerAndValue) {
  const fs::path g =
      write("big.json", R"({"nodes": [{"id": "sim", "stage": "capture.simulator", "params": {"fps": 1e400}}]})");
  const Result r = rgbdflow("validate " + q(g));
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_TRUE(
      contains(r.output, g.string() + ": /nodes/0/params/fps = 1e400. Expected a number within the range of a double"))
      << r.output;
  EXPECT_FALSE(contains(r.output, "json.exception")) << r.output;
  // The same in a rig (read by every graph naming it) and in filter-replay's configuration.
  std::string rig = read_file(kSource / "graphs/rigs/lab5.json");
  rig.replace(rig.find("\"fx\": "), 6, "\"fx\": 1e999, \"fx_\": ");
  const fs::path rig_file = write("rig.json", rig);
  const Result v = rgbdflow("validate graphs/five_kinect.json --set rig=" + q(rig_file));
  EXPECT_EQ(v.code, 2) << v.output;
  EXPECT_TRUE(contains(v.output, rig_file.string() + ": /cameras/0/ir/fx = 1e999.")) << v.output;
}

TEST_F(Hostile, DuplicateKeysAreAnErrorWithTheirPointer) {
  const fs::path g = write("dup.json", R"({"nodes": [{"id": "sim", "stage": "capture.simulator",
    "params": {"fps": 30, "fps": 15}}]})");
  const Result r = rgbdflow("validate " + q(g));
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_TRUE(contains(r.output, g.string() + ": /nodes/0/params/fps: duplicate key \"fps\"")) << r.output;
}

TEST_F(Hostile, SetValuesAreCheckedLikeTheGraphFile) {
  const Result e = rgbdflow("validate graphs/five_kinect.json --set fusion.on_error=explode");
  EXPECT_EQ(e.code, 2) << e.output;
  EXPECT_TRUE(contains(e.output, "--set fusion.on_error")) << e.output;
  EXPECT_TRUE(contains(e.output, "Expected \"cancel\" or \"drop_tick\"")) << e.output;
  const Result big = rgbdflow("validate graphs/five_kinect.json --set 'sim.fps=[1e400]'");
  EXPECT_EQ(big.code, 2) << big.output;
  EXPECT_TRUE(contains(big.output, "--set sim.fps")) << big.output;
  EXPECT_TRUE(contains(big.output, "value/0: = 1e400. Expected a number within the range of a double")) << big.output;
}

TEST_F(Hostile, EmptyOrOddCameraIdsAndNegativeDepthScaleAreRejected) {
  json rig = json::parse(read_file(kSource / "graphs/rigs/tum_fr1.json"), nullptr, true, true);
  rig["cameras"][0]["id"] = "";
  rig["cameras"][0]["depth_scale"] = -5000;
  const fs::path f = write("rig.json", rig.dump());
  const Result r = rgbdflow("validate graphs/tum_playback.json --set rig=" + q(f));
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_TRUE(contains(r.output, f.string() + ": /cameras/0/id = \"\". Expected a non-empty camera id")) << r.output;
  EXPECT_TRUE(contains(r.output, f.string() + ": /cameras/0/depth_scale = -5000. Expected a number >= 0")) << r.output;
  rig["cameras"][0]["id"] = "k.0";
  rig["cameras"][0]["depth_scale"] = 5000;
  write("rig.json", rig.dump());
  const Result dot = rgbdflow("validate graphs/tum_playback.json --set rig=" + q(f));
  EXPECT_EQ(dot.code, 2) << dot.output;
  EXPECT_TRUE(contains(dot.output, "/cameras/0/id = \"k.0\". Expected a camera id without '.'")) << dot.output;
}

// --- 2. hostile plugin folders ------------------------------------------------------------------

TEST_F(Hostile, TruncatedPluginAndSymlinkLoopAreSkippedWithAWarning) {
  const fs::path plugins = dir_ / "plugins";
  fs::create_directories(plugins);
  const fs::path real = fs::path(RGBDFLOW_PLUGIN_DIR) / "librgbdflow-filters.so";
  ASSERT_TRUE(fs::exists(real)) << real;
  fs::copy_file(real, plugins / "libcut.so");
  fs::resize_file(plugins / "libcut.so", fs::file_size(real) / 2);
  fs::create_symlink("loop_b.so", plugins / "loop_a.so");
  fs::create_symlink("loop_a.so", plugins / "loop_b.so");
  write("plugins/text.so", "not a library\n");
  fs::create_directories(plugins / "folder.so");
  for (const char* cmd : {"validate graphs/five_kinect.json", "plugins filters.kalman"}) {
    const Result r = rgbdflow("--plugin-dir " + q(plugins) + " " + cmd);
    EXPECT_EQ(r.code, 0) << cmd << ": " << r.output;
    EXPECT_TRUE(contains(r.output, (plugins / "libcut.so").string() + " rejected: truncated")) << r.output;
    EXPECT_TRUE(contains(r.output, (plugins / "loop_a.so").string() + " rejected: cannot be examined")) << r.output;
    EXPECT_TRUE(contains(r.output, (plugins / "text.so").string() + " rejected: not a shared library")) << r.output;
    EXPECT_TRUE(contains(r.output, (plugins / "folder.so").string() + " rejected: not a regular file")) << r.output;
  }
}

// --- 3. output paths ----------------------------------------------------------------------------

TEST_F(Hostile, OutputPathsThatCannotBeWrittenAreBadInputBeforeTheRun) {
  const fs::path file = write("a_file", "x\n");
  const Result out = rgbdflow("run graphs/five_kinect.json -q --frames 2 --out " + q(file));
  EXPECT_EQ(out.code, 2) << out.output;
  EXPECT_TRUE(contains(out.output, "--out " + file.string() + ": exists and is not a folder")) << out.output;
  const Result stats = rgbdflow("run graphs/five_kinect.json -q --frames 2 --out " + q(dir_ / "o") + " --stats " +
                                q(dir_ / "no/s.json"));
  EXPECT_EQ(stats.code, 2) << stats.output;
  EXPECT_TRUE(contains(stats.output, "the folder " + (dir_ / "no").string() + " does not exist")) << stats.output;
  EXPECT_FALSE(fs::exists(dir_ / "o" / "fused.tum")) << "the run should not have started";
}

// --- 4. degenerate numbers ----------------------------------------------------------------------

TEST_F(Hostile, FilterReplayRefusesToWriteNonFiniteValues) {
  const std::string model = R"("F": [[1, 0.1], [0, 1]], "H": [[1, 0]], "R": [[0.01]], "x0": [0, 0],
    "M1": [[1, 0], [0, 1]], "N": [[0.05, 0], [0, 0.05]], "theta": 0.5, "alpha": 0.1)";
  const fs::path y = write("y.csv", "t,y1\n0,0.1\n0.1,0.2\n0.2,0.3\n");
  for (const std::string& bad : {std::string(R"("Q": 1e308, "S1": 1)"), std::string(R"("Q": 1e-4, "S1": 1e308)")}) {
    const fs::path c = write("c.json", "{" + model + ", " + bad + "}");
    const Result r = rgbdflow("filter-replay --filter rf --config " + q(c) + " --measurements " + q(y) + " --out " +
                              q(dir_ / "x.csv"));
    EXPECT_EQ(r.code, 2) << bad << ": " << r.output;
    EXPECT_TRUE(contains(r.output, y.string() + ":2: step 1 (t = 0)")) << r.output;
    EXPECT_TRUE(contains(r.output, "is not finite")) << r.output;
    EXPECT_TRUE(contains(r.output, "conditions failed at this step:")) << r.output;
    EXPECT_FALSE(fs::exists(dir_ / "x.csv")) << bad;
  }
  // The Kalman filter refuses a negative R instead of dropping every measurement.
  const fs::path kc = write("k.json", R"({"F": 1, "H": [[1]], "Q": 0.01, "R": -1})");
  const Result k = rgbdflow("filter-replay --filter kf --config " + q(kc) + " --measurements " + q(y) + " --out " +
                            q(dir_ / "x.csv"));
  EXPECT_EQ(k.code, 2) << k.output;
  EXPECT_TRUE(contains(k.output, "R must be positive definite")) << k.output;
}

TEST_F(Hostile, CalibrateDepthRefusesDegenerateAndAbsurdPairs) {
  std::string same = "z_measured,z_true\n";
  for (int i = 0; i < 50; ++i) same += "2.0,1.95\n";
  const fs::path p = write("same.csv", same);
  const Result r = rgbdflow("calibrate-depth --pairs " + q(p) + " --out " + q(dir_ / "c.json"));
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_TRUE(contains(r.output, "only 1 distinct measured depths; a degree-8 fit needs at least 10")) << r.output;
  EXPECT_FALSE(fs::exists(dir_ / "c.json"));
  std::string huge = "z_measured,z_true\n";
  for (int i = 0; i < 50; ++i) huge += std::to_string(1.0 + 0.05 * i) + "," + (i == 7 ? "1e308" : "1.5") + "\n";
  const fs::path h = write("huge.csv", huge);
  const Result hr = rgbdflow("calibrate-depth --pairs " + q(h) + " --out " + q(dir_ / "c.json"));
  EXPECT_EQ(hr.code, 2) << hr.output;
  EXPECT_TRUE(contains(hr.output, h.string() + ":9: column z_true = 1e308 is not a depth in metres")) << hr.output;
  EXPECT_FALSE(fs::exists(dir_ / "c.json"));
}

// --- 5. empty inputs ----------------------------------------------------------------------------

TEST_F(Hostile, EmptyInputsAreAnErrorUnlessAllowed) {
  // An empty TUM associations.txt.
  fs::create_directories(dir_ / "tum");
  write("tum/associations.txt", "");
  const std::string tum =
      "run graphs/tum_playback.json -q --set 'play.path=" + (dir_ / "tum").string() + "' --out " + q(dir_ / "o1");
  Result r = rgbdflow(tum);
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_TRUE(contains(r.output, (dir_ / "tum" / "associations.txt").string() + ": no frames to play")) << r.output;
  r = rgbdflow(tum + " --set play.allow_empty=true");
  EXPECT_EQ(r.code, 0) << r.output;
  // A recording whose frames.csv holds only its header.
  ASSERT_EQ(rgbdflow("run graphs/sim_record.json -q --frames 2 --out " + q(dir_ / "rec")).code, 0);
  write("rec/recording/frames.csv", "tick,stamp,camera,delivered,depth_file,rgb_file\n");
  r = rgbdflow("run graphs/playback.json -q --set 'play.path=" + (dir_ / "rec" / "recording").string() + "' --out " +
               q(dir_ / "o2"));
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_TRUE(contains(r.output, "frames.csv: no frames to play")) << r.output;
  // An empty filter-replay measurements file.
  const fs::path c = write("k.json", R"({"F": 1, "H": [[1]], "Q": 0.01, "R": 0.1})");
  const fs::path y = write("y.csv", "t,y1\n");
  const std::string replay =
      "filter-replay --filter kf --config " + q(c) + " --measurements " + q(y) + " --out " + q(dir_ / "x.csv");
  r = rgbdflow(replay);
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_TRUE(contains(r.output, y.string() + ": no measurement rows")) << r.output;
  EXPECT_FALSE(fs::exists(dir_ / "x.csv"));
  r = rgbdflow(replay + " --allow-empty");
  EXPECT_EQ(r.code, 0) << r.output;
  EXPECT_EQ(read_file(dir_ / "x.csv"), "t,x1\n");
}

// --- 6. signals ---------------------------------------------------------------------------------

TEST_F(Hostile, RealtimePacingAcrossATimestampGapWakesOnSigterm) {
  // The TUM excerpt with its sixth frame 1000 s after the fifth: the pacing would wait 1000 s.
  const fs::path src = kSource / "data" / "tum_fr1_xyz";
  const fs::path seq = dir_ / "tum";
  fs::create_directories(seq);
  for (const char* f : {"rgb", "depth", "groundtruth.txt"}) fs::create_symlink(src / f, seq / f);
  std::ifstream in(src / "associations.txt");
  std::string assoc, line;
  for (int i = 0; std::getline(in, line); ++i) {
    if (i == 5) {
      std::istringstream ss(line);
      double t_rgb, t_depth;
      std::string rgb, depth;
      ss >> t_rgb >> rgb >> t_depth >> depth;
      line = std::to_string(t_rgb + 1000) + " " + rgb + " " + std::to_string(t_depth + 1000) + " " + depth;
    }
    if (i <= 5) assoc += line + "\n";
  }
  std::ofstream(seq / "associations.txt") << assoc;
  const auto t0 = std::chrono::steady_clock::now();
  const Result r = shell("\"$RGBDFLOW\" run graphs/tum_playback.json -q --realtime --set 'play.path=" + seq.string() +
                         "' --out " + q(dir_ / "out") + " & pid=$!; sleep 2; kill -TERM $pid; wait $pid");
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(r.code, 128 + 15) << r.output;
  EXPECT_LT(secs, 2.0 + 1.5) << r.output;
  EXPECT_EQ(check_outputs_complete(dir_ / "out"), "");
  // The five frames before the gap were played.
  std::stringstream rows(read_file(dir_ / "out" / "frames.csv"));
  int n = -1;  // the header
  while (std::getline(rows, line)) ++n;
  EXPECT_GE(n, 5);
}

TEST_F(Hostile, SigtermAtRandomMomentsLeavesEveryOutputComplete) {
  // Ten runs of the main graph, each stopped by SIGTERM after a random delay (from before the
  // first tick to the middle of the run): every file of every run parses completely, and the run
  // says it was interrupted (143) unless it had already finished (0).
  std::mt19937 rng(15);
  std::uniform_int_distribution<int> delay_ms(50, 2500);
  for (int run = 0; run < 10; ++run) {
    const fs::path out = dir_ / ("run" + std::to_string(run));
    const int ms = delay_ms(rng);
    const Result r = shell("\"$RGBDFLOW\" run graphs/five_kinect.json -q --frames 200 --out " + q(out) +
                           " & pid=$!; sleep " + std::to_string(ms / 1000.0) + "; kill -TERM $pid; wait $pid");
    EXPECT_TRUE(r.code == 143 || r.code == 0) << "after " << ms << " ms: " << r.code << " " << r.output;
    if (!fs::exists(out)) continue;  // stopped before the output folder was made: nothing to tear
    EXPECT_EQ(check_outputs_complete(out), "") << "after " << ms << " ms";
    if (r.code == 143) {
      const json stats = json::parse(read_file(out / "stats.json"));
      EXPECT_TRUE(stats["stopped"].get<bool>());
    }
  }
}

}  // namespace

// Writes the two fakenect recordings the capture.freenect test plays (CTest fixture
// "fakenect_recordings"): 20 simulator ticks of graphs/rigs/single.json (seed 3) and the 50 TUM
// frames, both through io.recorder with format "fakenect", into FAKENECT_OUT_DIR/{sim,tum}.
#include "stage_test_util.hpp"

#include "../../../plugins/capture/src/playback_stage.hpp"
#include "../../../plugins/capture/src/simulator_stage.hpp"
#include "../../../plugins/io/src/recorder_stage.hpp"

namespace rgbdflow::testing {
namespace {

namespace fs = std::filesystem;

class FakenectWrite : public ::testing::Test {
 protected:
  FakenectWrite() {
    registry_.add<capture::SimulatorStage>();
    registry_.add<capture::PlaybackStage>();
    registry_.add<io::RecorderStage>();
  }
  Registry registry_;
  TempFolder dir_;
};

TEST_F(FakenectWrite, SimulatorRecording) {
  const fs::path out = fs::path(FAKENECT_OUT_DIR) / "sim";
  fs::remove_all(out);
  const auto g = dir_.write("g.json", R"({"rig": ")" + source_dir() + R"(/graphs/rigs/single.json", "frames": 20,
    "nodes": [{"id": "sim", "stage": "capture.simulator", "params": {"seed": 3}},
              {"id": "rec", "stage": "io.recorder", "params": {"path": ")" +
                                          out.string() + R"(", "format": "fakenect"}}],
    "edges": ["sim.frames -> rec.frames"]})");
  const RunResult r = run_graph(registry_, g, dir_.path() / "out");
  ASSERT_FALSE(r.failed) << r.error;
  EXPECT_TRUE(fs::exists(out / "k0/INDEX.txt"));
  // 20 frames of depth, colour and accelerometer state.
  std::ifstream index(out / "k0/INDEX.txt");
  int d = 0, rgb = 0, a = 0;
  for (std::string line; std::getline(index, line);) {
    d += line.starts_with("d-") && line.ends_with(".pgm");
    rgb += line.starts_with("r-") && line.ends_with(".ppm");
    a += line.starts_with("a-") && line.ends_with(".dump");
  }
  EXPECT_EQ(d, 20);
  EXPECT_EQ(rgb, 20);
  EXPECT_EQ(a, 20);
}

TEST_F(FakenectWrite, TumRecording) {
  const fs::path out = fs::path(FAKENECT_OUT_DIR) / "tum";
  fs::remove_all(out);
  const auto g = dir_.write("g.json", R"({"rig": ")" + source_dir() + R"(/graphs/rigs/tum_fr1.json",
    "nodes": [{"id": "play", "stage": "capture.playback", "params": {"path": ")" +
                                          std::string(RGBDFLOW_DATA_DIR) + R"(/tum_fr1_xyz"}},
              {"id": "rec", "stage": "io.recorder", "params": {"path": ")" +
                                          out.string() + R"(", "format": "fakenect"}}],
    "edges": ["play.frames -> rec.frames"]})");
  const RunResult r = run_graph(registry_, g, dir_.path() / "out");
  ASSERT_FALSE(r.failed) << r.error;
  EXPECT_EQ(r.ticks, 50u);  // data/tum_fr1_xyz: 50 frames
  EXPECT_TRUE(fs::exists(out / "fr1/INDEX.txt"));
}

}  // namespace
}  // namespace rgbdflow::testing

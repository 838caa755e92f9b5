// capture.simulator, io.recorder and capture.playback: frames against a directly driven
// simulator, pooled buffers that stay immutable, record -> playback bit for bit (pixels and
// truth), TUM RGB-D playback against the files, corrupt frames (error names file and frame;
// skip_corrupt counts), and the plugins load.
#include "stage_test_util.hpp"

#include "../../../plugins/capture/src/playback_stage.hpp"
#include "../../../plugins/capture/src/simulator_stage.hpp"
#include "../../../plugins/io/src/csv_stage.hpp"
#include "../../../plugins/io/src/recorder_stage.hpp"

#include <rgbdflow/capture/sim/lab_layout.hpp>
#include <rgbdflow/capture/sim/simulator.hpp>
#include <rgbdflow/capture/tum.hpp>

#include <opencv2/imgcodecs.hpp>

#include <chrono>
#include <cmath>
#include <sstream>

namespace rgbdflow::testing {
namespace {

namespace fs = std::filesystem;
using capture::PlaybackStage;

// capture.playback, its corrupt_frames() kept when the run destroys it (the executor owns the
// stage; a pointer to it would dangle after the run).
std::optional<std::uint64_t> g_last_corrupt_frames;
class KeepCorruptCount final : public Stage {
 public:
  ~KeepCorruptCount() override { g_last_corrupt_frames = stage_.corrupt_frames(); }
  void configure(const nlohmann::json& params, const StageContext& context) override {
    static_cast<Stage&>(stage_).configure(params, context);  // the JSON entry (StageOf parses it)
  }
  void process(StageIO& io) override { stage_.process(io); }
  void finish() override { stage_.finish(); }
  std::optional<std::uint64_t> frames_available() const override { return stage_.frames_available(); }
  bool more() const override { return stage_.more(); }

 private:
  PlaybackStage stage_;
};

class CaptureStages : public ::testing::Test {
 protected:
  CaptureStages() {
    registry_.add<capture::SimulatorStage>();
    registry_.add([] { return std::unique_ptr<Stage>(std::make_unique<KeepCorruptCount>()); },
                  stage_info_of<PlaybackStage>());
    registry_.add<io::RecorderStage>();
    registry_.add<io::CsvStage>();
    registry_.add<CollectorStage>();
    fs::copy_file(source_dir() + "/graphs/rigs/lab5.json", dir_.path() / "lab5.json");
    fs::copy_file(source_dir() + "/graphs/rigs/tum_fr1.json", dir_.path() / "tum_fr1.json");
    collected().clear();
  }
  RunResult run(const std::string& name, const std::string& text, std::vector<std::string> sets = {}) {
    return run_graph(registry_, dir_.write(name, text), dir_.path() / "out", std::move(sets));
  }
  Registry registry_;
  TempFolder dir_;
};

constexpr const char* kRecord = R"({
  "rig": "lab5.json", "frames": 12, "in_flight": 4,
  "nodes": [{"id": "sim", "stage": "capture.simulator",
             "params": {"seed": 5, "dropouts": [{"camera": "k2", "from_tick": 3, "ticks": 3}]}},
            {"id": "rec", "stage": "io.recorder", "params": {"path": "rec"}},
            {"id": "keep", "stage": "test.collect"}],
  "edges": ["sim.frames -> rec.frames", "sim.truth -> rec.truth", "sim.frames -> keep.frames", "sim.truth -> keep.truth"]
})";

TEST_F(CaptureStages, SimulatorFramesEqualADirectRenderAndStayImmutable) {
  // All 12 ticks' messages are held by the collector while later ticks render: pooled buffers
  // must not be reused under them.
  const RunResult r = run("g.json", kRecord);
  ASSERT_FALSE(r.failed) << r.error;
  const auto& c = collected();
  ASSERT_EQ(c.frames.size(), 12u);
  const Rig rig = load_rig(dir_.path() / "lab5.json");
  capture::sim::SimConfig cfg;
  cfg.seed = 5;
  cfg.dropouts = {{2, 3, 5}};
  capture::sim::MultiKinectSimulator sim(cfg, rig.cameras);
  std::vector<capture::sim::SimFrame> direct;
  for (std::uint64_t t = 0; t < 12; ++t) {
    sim.render(t, direct);
    const auto gt = sim.truth(t);
    ASSERT_NE(c.truth[t], nullptr);
    EXPECT_TRUE(c.truth[t]->valid);
    EXPECT_EQ(c.truth[t]->stamp, t / 30.0);
    EXPECT_EQ(c.truth[t]->position, gt.position);
    EXPECT_EQ(c.truth[t]->markers[0], gt.markers[0]);
    std::uint64_t mask = 0;
    for (int k = 0; k < 5; ++k)
      if (sim.marker_visible(gt, k, 0) && sim.marker_visible(gt, k, 1) && sim.marker_visible(gt, k, 2)) mask |= 1u << k;
    EXPECT_EQ(c.truth[t]->visible_mask, mask) << "tick " << t;
    for (std::size_t k = 0; k < 5; ++k) {
      const auto& f = *c.frames[t][k];
      const bool dropped = k == 2 && t >= 3 && t <= 5;
      EXPECT_EQ(f.delivered, !dropped) << "tick " << t << " camera " << k;
      EXPECT_EQ(f.camera, static_cast<int>(k));
      EXPECT_EQ(f.tick, t);
      EXPECT_EQ(f.stamp, t / 30.0);
      EXPECT_EQ(f.truth, c.truth[t]);
      if (dropped) continue;
      EXPECT_EQ(f.depth_kind, RgbdFrame::DepthKind::kRawDisparity);
      ASSERT_TRUE(same_pixels(f.depth, direct[k].raw_disparity)) << "tick " << t << " camera " << k;
      ASSERT_TRUE(same_pixels(f.bgr, direct[k].bgr)) << "tick " << t << " camera " << k;
    }
  }
}

TEST_F(CaptureStages, SimulatorRendersOnlyItsCamerasBitIdenticalToAllCameras) {
  // An edge host of a distributed rig renders the cameras it owns ("cameras"); they must be the
  // frames of a run rendering all five (same seed and clock), and the others deliver nothing.
  const RunResult r = run("g.json", R"({
    "rig": "lab5.json", "frames": 12, "in_flight": 4, "cameras": ["k1", "k3"],
    "nodes": [{"id": "sim", "stage": "capture.simulator", "params": {"seed": 5, "cameras": "${cameras}"}},
              {"id": "keep", "stage": "test.collect"}],
    "edges": ["sim.frames -> keep.frames", "sim.truth -> keep.truth"]})");
  ASSERT_FALSE(r.failed) << r.error;
  const auto& c = collected();
  ASSERT_EQ(c.frames.size(), 12u);
  const Rig rig = load_rig(dir_.path() / "lab5.json");
  capture::sim::SimConfig cfg;
  cfg.seed = 5;
  capture::sim::MultiKinectSimulator sim(cfg, rig.cameras);
  std::vector<capture::sim::SimFrame> direct;
  for (std::uint64_t t = 0; t < 12; ++t) {
    sim.render(t, direct);
    ASSERT_NE(c.truth[t], nullptr);
    EXPECT_EQ(c.truth[t]->position, sim.truth(t).position);
    for (std::size_t k = 0; k < 5; ++k) {
      const auto& f = c.frames[t][k];
      const bool owned = k == 1 || k == 3;
      if (!owned) {  // not connected downstream of a graph that owns k1 and k3, or not delivered
        if (f) {
          EXPECT_FALSE(f->delivered) << "tick " << t << " camera " << k;
        }
        continue;
      }
      ASSERT_NE(f, nullptr);
      ASSERT_TRUE(f->delivered);
      ASSERT_TRUE(same_pixels(f->depth, direct[k].raw_disparity)) << "tick " << t << " camera " << k;
      ASSERT_TRUE(same_pixels(f->bgr, direct[k].bgr)) << "tick " << t << " camera " << k;
    }
  }
}

TEST_F(CaptureStages, SimulatorOnASharedClockStartsAtTheTickDueNow) {
  // epoch_s 2 s ago at 30 Hz: the first tick captured is tick 60 or a little later (a process
  // joining a distributed rig late, or restarted), rendered as an uninterrupted run renders it.
  const double epoch = std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count() - 2;
  const RunResult r = run("g.json", R"({
    "rig": "lab5.json", "frames": 3, "in_flight": 1,
    "nodes": [{"id": "sim", "stage": "capture.simulator", "params": {"seed": 5, "epoch_s": )" +
                                        std::to_string(epoch) + R"(}},
              {"id": "keep", "stage": "test.collect"}],
    "edges": ["sim.frames -> keep.frames", "sim.truth -> keep.truth"]})");
  const double ended = std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
  ASSERT_FALSE(r.failed) << r.error;
  const auto& c = collected();
  ASSERT_EQ(c.frames.size(), 3u);
  const auto first = static_cast<std::uint64_t>(std::lround(c.truth[0]->stamp * 30));
  // At least the tick due when the run was set up, at most the one due when it ended (slow
  // builds such as the sanitizers' take seconds to configure).
  EXPECT_GE(first, 60u);
  EXPECT_LE(first, static_cast<std::uint64_t>((ended - epoch) * 30) + 1);
  const Rig rig = load_rig(dir_.path() / "lab5.json");
  capture::sim::SimConfig cfg;
  cfg.seed = 5;
  capture::sim::MultiKinectSimulator sim(cfg, rig.cameras);
  std::vector<capture::sim::SimFrame> direct;
  for (std::uint64_t t = 0; t < 3; ++t) {
    EXPECT_EQ(c.truth[t]->stamp, (first + t) / 30.0);
    EXPECT_EQ(c.frames[t][0]->tick, t);  // the graph's tick; the stamp is the capture's
    sim.render(first + t, direct);
    ASSERT_TRUE(same_pixels(c.frames[t][0]->depth, direct[0].raw_disparity)) << "tick " << t;
  }
}

TEST_F(CaptureStages, RecordThenPlayBackIsIdenticalPixelsAndTruth) {
  RunResult r = run("g.json", kRecord);
  ASSERT_FALSE(r.failed) << r.error;
  const Collected recorded = collected();
  collected().clear();
  r = run("p.json", R"({"rig": "lab5.json",
    "nodes": [{"id": "play", "stage": "capture.playback", "params": {"path": "out/rec"}}, {"id": "keep", "stage": "test.collect"}],
    "edges": ["play.frames -> keep.frames", "play.truth -> keep.truth"]})");
  ASSERT_FALSE(r.failed) << r.error;
  EXPECT_EQ(r.ticks, 12u);  // frames_available() ends the run
  const auto& played = collected();
  ASSERT_EQ(played.frames.size(), 12u);
  for (std::size_t t = 0; t < 12; ++t) {
    const GroundTruth& a = *recorded.truth[t];
    const GroundTruth& b = *played.truth[t];
    EXPECT_EQ(b.stamp, a.stamp);
    EXPECT_EQ(b.valid, a.valid);
    EXPECT_EQ(b.position, a.position);
    EXPECT_EQ(b.velocity, a.velocity);
    EXPECT_EQ(b.orientation.coeffs(), a.orientation.coeffs());
    EXPECT_EQ(b.yaw, a.yaw);
    for (int m = 0; m < 3; ++m) EXPECT_EQ(b.markers[m], a.markers[m]);
    EXPECT_EQ(b.visible_mask, a.visible_mask);
    for (std::size_t k = 0; k < 5; ++k) {
      const auto& fa = *recorded.frames[t][k];
      const auto& fb = *played.frames[t][k];
      EXPECT_EQ(fb.delivered, fa.delivered);
      EXPECT_EQ(fb.stamp, fa.stamp);
      EXPECT_EQ(fb.depth_kind, RgbdFrame::DepthKind::kRawDisparity);
      ASSERT_NE(fb.truth, nullptr);
      EXPECT_EQ(fb.truth->position, a.position);
      if (!fa.delivered) continue;
      ASSERT_TRUE(same_pixels(fb.depth, fa.depth)) << "tick " << t << " camera " << k;
      ASSERT_TRUE(same_pixels(fb.bgr, fa.bgr)) << "tick " << t << " camera " << k;
    }
  }
}

TEST_F(CaptureStages, CorruptFrameNamesFileAndFrameAndSkipCorruptCountsIt) {
  ASSERT_FALSE(run("g.json", kRecord).failed);
  // Truncate tick 7 of camera k3 to half its size.
  const fs::path png = dir_.path() / "out/rec/k3/depth/7.png";
  fs::resize_file(png, fs::file_size(png) / 2);
  const std::string play = R"({"rig": "lab5.json",
    "nodes": [{"id": "play", "stage": "capture.playback", "params": {"path": "out/rec"}}, {"id": "keep", "stage": "test.collect"}],
    "edges": ["play.frames -> keep.frames", "play.truth -> keep.truth"]})";
  collected().clear();
  RunResult r = run("p.json", play);
  ASSERT_TRUE(r.failed);
  EXPECT_NE(r.error.find("node 'play' (stage capture.playback) failed at tick 7"), std::string::npos) << r.error;
  EXPECT_NE(r.error.find("frame 7 of camera k3"), std::string::npos) << r.error;
  EXPECT_NE(r.error.find(png.string()), std::string::npos) << r.error;

  collected().clear();
  r = run("p.json", play, {"play.skip_corrupt=true"});
  ASSERT_FALSE(r.failed) << r.error;
  ASSERT_TRUE(g_last_corrupt_frames.has_value());
  EXPECT_EQ(*g_last_corrupt_frames, 1u);
  const auto& c = collected();
  ASSERT_EQ(c.frames.size(), 12u);
  EXPECT_FALSE(c.frames[7][3]->delivered);
  EXPECT_TRUE(c.frames[7][2]->delivered);
  EXPECT_TRUE(c.frames[8][3]->delivered);
}

TEST_F(CaptureStages, PlaybackRefusesARigCameraTheRecordingLacks) {
  ASSERT_FALSE(run("g.json", kRecord).failed);
  dir_.write("other.json", R"({"cameras": [{"id": "k9", "ir": {"fx": 580, "fy": 580, "cx": 320, "cy": 240},
                                "camera_to_world": {"R": [[1,0,0],[0,1,0],[0,0,1]], "T": [0,0,0]}}]})");
  try {
    run("p.json", R"({"rig": "other.json",
      "nodes": [{"id": "play", "stage": "capture.playback", "params": {"path": "out/rec"}}, {"id": "keep", "stage": "test.collect"}],
      "edges": ["play.frames -> keep.frames"]})");
    FAIL() << "expected an error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("camera 'k9' of the rig is not in the recording"), std::string::npos)
        << e.what();
    EXPECT_NE(std::string(e.what()).find("(recorded: k0, k1, k2, k3, k4)"), std::string::npos) << e.what();
  }
}

// ---------------------------------------------------------------------------------------------
// TUM RGB-D

struct TumLine {
  std::string stamp_text;
  std::string file;
};
std::vector<TumLine> read_list(const fs::path& p) {
  std::vector<TumLine> out;
  std::ifstream in(p);
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ss(line);
    TumLine l;
    ss >> l.stamp_text >> l.file;
    out.push_back(l);
  }
  return out;
}

// The excerpt data/tum_fr1_xyz holds 10 associated frames (its README.md, depth.txt).
// rgb.txt and depth.txt matched by stamp at the edges of the lists: an empty rgb list, a depth
// frame before the first rgb frame (the nearest-stamp search looks at the element before the
// first one; found by tests/fuzz/fuzz_tum.cpp as undefined behaviour), one after the last.
TEST_F(CaptureStages, TumListsMatchAtTheEdgesOfTheRgbList) {
  const fs::path seq = dir_.path() / "lists";
  fs::create_directories(seq);
  dir_.write("lists/depth.txt", "# depth\n10.000 depth/a.png\n10.500 depth/b.png\n11.000 depth/c.png\n");
  dir_.write("lists/rgb.txt", "");
  EXPECT_TRUE(capture::TumSequence(seq).frames().empty());
  // 10.005 is nearest to 10.000 (and within 0.02 s); 10.5 has no rgb within 0.02 s; 10.99 is the
  // last rgb stamp, nearest to 11.0.
  dir_.write("lists/rgb.txt", "10.005 rgb/a.png\n10.990 rgb/c.png\n");
  const auto frames = capture::TumSequence(seq).frames();
  ASSERT_EQ(frames.size(), 2u);
  EXPECT_EQ(frames[0].stamp, 10.0);
  EXPECT_EQ(frames[0].rgb_stamp, 10.005);
  EXPECT_EQ(frames[1].stamp, 11.0);
  EXPECT_EQ(frames[1].rgb_stamp, 10.99);
}

TEST_F(CaptureStages, TumSequencePlaysFiftyFramesWithStampsDepthAndTruth) {
  const fs::path seq = fs::path(RGBDFLOW_DATA_DIR) / "tum_fr1_xyz";
  ASSERT_TRUE(fs::exists(seq / "depth.txt")) << seq;
  const RunResult r = run("t.json", R"({"rig": "tum_fr1.json",
    "nodes": [{"id": "play", "stage": "capture.playback", "params": {"path": ")" +
                                        seq.string() + R"(", "format": "tum"}},
              {"id": "keep", "stage": "test.collect"}],
    "edges": ["play.frames -> keep.frames", "play.truth -> keep.truth"]})");
  ASSERT_FALSE(r.failed) << r.error;
  const auto& c = collected();
  ASSERT_EQ(c.frames.size(), 50u);
  const auto depth = read_list(seq / "depth.txt");
  ASSERT_EQ(depth.size(), 50u);
  // groundtruth.txt rows, for interpolation by hand.
  std::vector<std::array<double, 8>> gt;
  {
    std::ifstream in(seq / "groundtruth.txt");
    std::string line;
    while (std::getline(in, line)) {
      if (line.empty() || line[0] == '#') continue;
      std::istringstream ss(line);
      std::array<double, 8> v{};
      for (double& x : v) ss >> x;
      gt.push_back(v);
    }
  }
  for (std::size_t i = 0; i < c.frames.size(); ++i) {
    const RgbdFrame& f = *c.frames[i][0];
    // The stamp is the depth file's name (and the depth.txt stamp).
    EXPECT_EQ(fs::path(depth[i].file).stem().string(), depth[i].stamp_text);
    EXPECT_EQ(f.stamp, std::stod(depth[i].stamp_text));
    ASSERT_TRUE(f.delivered);
    EXPECT_EQ(f.depth_kind, RgbdFrame::DepthKind::kMillimetreLike);
    EXPECT_EQ(f.depth_scale, 5000.0);
    EXPECT_TRUE(f.registered);
    ASSERT_EQ(f.depth.type(), CV_16UC1);
    ASSERT_EQ(f.bgr.type(), CV_8UC3);
    ASSERT_EQ(f.depth.size(), cv::Size(640, 480));
    // Truth: linear interpolation between the bracketing motion-capture rows.
    std::size_t k = 1;
    while (k < gt.size() && gt[k][0] < f.stamp) ++k;
    ASSERT_LT(k, gt.size());
    ASSERT_LE(gt[k - 1][0], f.stamp);  // the excerpt's truth brackets every image
    const double s = (f.stamp - gt[k - 1][0]) / (gt[k][0] - gt[k - 1][0]);
    ASSERT_TRUE(c.truth[i]->valid);
    for (int a = 0; a < 3; ++a)
      EXPECT_NEAR(c.truth[i]->position[a], gt[k - 1][1 + a] + s * (gt[k][1 + a] - gt[k - 1][1 + a]), 1e-12);
    const Eigen::Quaterniond q0(gt[k - 1][7], gt[k - 1][4], gt[k - 1][5], gt[k - 1][6]);
    EXPECT_LT(c.truth[i]->orientation.angularDistance(q0), 0.01);  // rows are 10 ms apart
    // A TUM sequence knows no markers: they are zero, never uninitialised memory.
    for (const Eigen::Vector3d& m : c.truth[i]->markers) EXPECT_EQ(m, Eigen::Vector3d::Zero());
  }
  // Depth in metres on sample pixels, decoded by hand from the first depth PNG: PNG stores
  // 16-bit samples big-endian; value / 5000 = metres.
  {
    const fs::path png = seq / depth[0].file;
    const cv::Mat ref = cv::imread(png.string(), cv::IMREAD_UNCHANGED);
    ASSERT_EQ(ref.type(), CV_16UC1);
    const RgbdFrame& f = *c.frames[0][0];
    int checked = 0;
    for (const cv::Point p : {cv::Point(320, 240), cv::Point(100, 100), cv::Point(500, 400), cv::Point(50, 450)}) {
      const double z = f.depth.at<std::uint16_t>(p) / f.depth_scale;
      EXPECT_DOUBLE_EQ(z, ref.at<std::uint16_t>(p) / 5000.0);
      if (ref.at<std::uint16_t>(p) > 0) {
        EXPECT_GT(z, 0.4);  // an office desk, 0.4 - 4 m away
        EXPECT_LT(z, 4.0);
        ++checked;
      }
    }
    EXPECT_GE(checked, 2);
  }
}

TEST_F(CaptureStages, ShippedGraphsValidateAndTumPlaybackRuns) {
  const fs::path graphs = fs::path(source_dir()) / "graphs";
  const Graph rec = load_graph(graphs / "sim_record.json", {}, registry_);
  EXPECT_EQ(rec.doc.frames.value_or(0), 300u);
  EXPECT_EQ(rec.rig->cameras.size(), 5u);
  const RunResult r = run_graph(registry_, graphs / "tum_playback.json", dir_.path() / "tum");
  ASSERT_FALSE(r.failed) << r.error;
  EXPECT_EQ(r.ticks, 50u);  // data/tum_fr1_xyz: 50 frames
  std::ifstream in(dir_.path() / "tum/frames.csv");
  int rows = 0;
  for (std::string line; std::getline(in, line);) ++rows;
  EXPECT_EQ(rows, 51);  // header + 50 frames
}

TEST(CapturePlugins, BuiltPluginsLoadAndDefineTheStages) {
  Registry r;
  r.load_directory(RGBDFLOW_PLUGIN_BUILD_DIR);
  for (const auto& rej : r.rejections()) ADD_FAILURE() << rej.library << ": " << rej.reason;
  for (const char* s : {"capture.simulator", "capture.playback", "io.recorder", "io.csv"})
    EXPECT_NE(r.find(s), nullptr) << s;
#ifdef RGBDFLOW_HAVE_FREENECT
  EXPECT_NE(r.find("capture.freenect"), nullptr);
#endif
}

}  // namespace
}  // namespace rgbdflow::testing

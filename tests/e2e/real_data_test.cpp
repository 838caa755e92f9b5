// Real Kinect v1 frames (the 50 TUM RGB-D freiburg1_xyz frames in data/tum_fr1_xyz) through the CLI:
// a static object found as one coloured blob by graphs/tum_dispenser.json (capture.playback ->
// depth.pipeline -> markers.detect in single-blob mode -> io.csv) must stay put in the world
// frame (camera poses from the motion-capture ground truth, at each frame's depth stamp) while the
// hand-held camera moves 19 cm. The reference is the obvious OpenCV pipeline, computed here from
// the PNGs with plain OpenCV calls: HSV threshold of the colour image, 5 x 5 opening, the largest
// component, its median depth on the ray through its centroid (cv::undistortPoints with the rig's
// lens).
#include "cli_util.hpp"
#include "tum_truth.hpp"

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <map>
#include <string>
#include <vector>

namespace {

using rgbdflow::tum::GroundTruth;
namespace fs = std::filesystem;

struct Sighting {
  double stamp = 0;
  bool valid = false;
  double area = 0;
  Eigen::Vector3d camera = Eigen::Vector3d::Zero();  // camera frame, m
  Eigen::Vector3d world = Eigen::Vector3d::Zero();   // motion-capture world, m
};

struct Spread {
  double rms = 0;                // RMS distance from the mean, m
  double worst_from_median = 0;  // largest distance from the per-axis median, m
};

Spread spread(const std::vector<Sighting>& s) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& x : s) mean += x.world / static_cast<double>(s.size());
  double ss = 0;
  for (const auto& x : s) ss += (x.world - mean).squaredNorm();
  Eigen::Vector3d median;
  for (int k = 0; k < 3; ++k) {
    std::vector<double> v;
    for (const auto& x : s) v.push_back(x.world[k]);
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
    median[k] = v[v.size() / 2];
  }
  Spread r;
  r.rms = std::sqrt(ss / static_cast<double>(s.size()));
  for (const auto& x : s) r.worst_from_median = std::max(r.worst_from_median, (x.world - median).norm());
  return r;
}

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> f;
  std::stringstream ss(line);
  std::string x;
  while (std::getline(ss, x, ',')) f.push_back(x);
  return f;
}

// An io.csv file of PoseMeasurement rows (one a frame), moved into the world.
std::vector<Sighting> read_sightings(const fs::path& csv, const GroundTruth& gt) {
  std::ifstream in(csv);
  std::string line;
  std::getline(in, line);
  const auto header = split(line);
  std::map<std::string, std::size_t> col;
  for (std::size_t i = 0; i < header.size(); ++i) col[header[i]] = i;
  std::vector<Sighting> out;
  while (std::getline(in, line)) {
    const auto f = split(line);
    EXPECT_EQ(f.size(), header.size()) << line;
    if (f.size() != header.size()) continue;
    Sighting s;
    s.stamp = std::stod(f[col.at("stamp")]);
    s.valid = f[col.at("valid")] == "1";
    s.area = std::stod(f[col.at("m0_area")]);
    s.camera = {std::stod(f[col.at("x")]), std::stod(f[col.at("y")]), std::stod(f[col.at("z")])};
    s.world = gt.at(s.stamp).apply(s.camera);
    out.push_back(s);
  }
  return out;
}

// An object's colour as markers.detect parameters (OpenCV 8-bit HSV; h_min > h_max wraps around 0).
struct Colour {
  std::string name;
  int h_min, h_max, s_min, v_min;
  std::string sets(const std::string& node) const {
    return " --set " + node + ".h_min=" + std::to_string(h_min) + " --set " + node + ".h_max=" + std::to_string(h_max) +
           " --set " + node + ".s_min=" + std::to_string(s_min) + " --set " + node + ".v_min=" + std::to_string(v_min);
  }
};
const Colour kRed{"red dispenser", 170, 8, 120, 60};

// The obvious OpenCV pipeline on every frame (see the file comment), with a kernel x kernel
// opening; intrinsics and lens from the rig file the graph uses.
std::vector<Sighting> obvious_pipeline(const Colour& c, const GroundTruth& gt, int kernel = 5) {
  const auto rig = nlohmann::json::parse(e2e::read_file(e2e::kSource / "graphs/rigs/tum_fr1.json"));
  const auto& k = rig["cameras"][0]["rgb"];
  const cv::Matx33d K(k["fx"], 0, k["cx"], 0, k["fy"], k["cy"], 0, 0, 1);
  const auto& d = k["distortion"];
  const std::vector<double> dist{d["k1"], d["k2"], d["p1"], d["p2"], d["k3"]};
  const double scale = rig["cameras"][0]["depth_scale"];
  std::vector<Sighting> out;
  for (const auto& f : rgbdflow::tum::associations()) {
    const cv::Mat bgr = cv::imread(rgbdflow::tum::kDir + f.rgb, cv::IMREAD_COLOR);
    const cv::Mat depth = cv::imread(rgbdflow::tum::kDir + f.depth, cv::IMREAD_UNCHANGED);
    cv::Mat hsv, lo, hi, mask;
    cv::cvtColor(bgr, hsv, cv::COLOR_BGR2HSV);
    if (c.h_min <= c.h_max) {
      cv::inRange(hsv, cv::Scalar(c.h_min, c.s_min, c.v_min), cv::Scalar(c.h_max, 255, 255), mask);
    } else {
      cv::inRange(hsv, cv::Scalar(c.h_min, c.s_min, c.v_min), cv::Scalar(179, 255, 255), lo);
      cv::inRange(hsv, cv::Scalar(0, c.s_min, c.v_min), cv::Scalar(c.h_max, 255, 255), hi);
      mask = lo | hi;
    }
    cv::morphologyEx(mask, mask, cv::MORPH_OPEN, cv::getStructuringElement(cv::MORPH_RECT, {kernel, kernel}));
    cv::Mat labels, stats, centroids;
    const int n = cv::connectedComponentsWithStats(mask, labels, stats, centroids);
    Sighting s;
    s.stamp = f.t_depth;
    int best = 0;
    for (int l = 1; l < n; ++l)
      if (best == 0 || stats.at<int>(l, cv::CC_STAT_AREA) > stats.at<int>(best, cv::CC_STAT_AREA)) best = l;
    if (best > 0) {
      std::vector<double> z;
      for (int v = 0; v < labels.rows; ++v)
        for (int u = 0; u < labels.cols; ++u)
          if (labels.at<int>(v, u) == best && depth.at<std::uint16_t>(v, u) > 0)
            z.push_back(depth.at<std::uint16_t>(v, u) / scale);
      if (!z.empty()) {
        std::nth_element(z.begin(), z.begin() + static_cast<std::ptrdiff_t>(z.size() / 2), z.end());
        std::vector<cv::Point2d> px{{centroids.at<double>(best, 0), centroids.at<double>(best, 1)}}, ray;
        cv::undistortPoints(px, ray, K, dist);
        const double zm = z[z.size() / 2];
        s.valid = true;
        s.area = stats.at<int>(best, cv::CC_STAT_AREA);
        s.camera = {ray[0].x * zm, ray[0].y * zm, zm};
        s.world = gt.at(s.stamp).apply(s.camera);
      }
    }
    out.push_back(s);
  }
  return out;
}

class RealData : public ::testing::Test {
 protected:
  // Runs a graph on the TUM frames (extra CLI arguments appended) and reads `csv` of its output.
  std::vector<Sighting> run(const std::string& graph, const std::string& name, const std::string& extra = "",
                            const std::string& csv = "dispenser.csv") {
    const fs::path out = fs::temp_directory_path() / ("rgbdflow_real_" + name + "_" + std::to_string(::getpid()));
    fs::remove_all(out);
    const e2e::Result r = e2e::rgbdflow("run " + graph + " --out '" + out.string() + "'" + extra);
    EXPECT_EQ(r.code, 0) << r.output;
    auto s = read_sightings(out / csv, gt_);
    fs::remove_all(out);
    return s;
  }
  GroundTruth gt_;
};

TEST_F(RealData, TheRedDispenserStaysPutInTheWorldOnAllFiftyFrames) {
  const auto ours = run("graphs/tum_dispenser.json", "red");
  const auto obvious = obvious_pipeline(kRed, gt_);
  ASSERT_EQ(ours.size(), 50u);
  ASSERT_EQ(obvious.size(), 50u);
  for (const auto& s : ours) ASSERT_TRUE(s.valid) << "frame at " << s.stamp;
  for (const auto& s : obvious) ASSERT_TRUE(s.valid) << "frame at " << s.stamp;
  const Spread a = spread(ours), b = spread(obvious);
  std::cout << "world spread (RMS from the mean): markers.detect " << a.rms * 1e3 << " mm, obvious pipeline "
            << b.rms * 1e3 << " mm; largest distance from the median " << a.worst_from_median * 1e3 << " / "
            << b.worst_from_median * 1e3 << " mm\n";
  EXPECT_LE(a.rms, 0.008);
  EXPECT_LE(a.worst_from_median, 0.02);
  // The blob is the dispenser in every frame: its area changes little from frame to frame (the
  // camera moves 4 mm a frame), within a factor 2 of each neighbour's, and it is the obvious
  // pipeline's blob (centroids within 10 px, areas within a factor 2).
  for (std::size_t i = 0; i < ours.size(); ++i) {
    for (const std::size_t j : {i - 1, i + 1}) {
      if (j >= ours.size()) continue;
      EXPECT_LE(ours[i].area, 2.0 * ours[j].area) << "frames " << i << ", " << j;
    }
    EXPECT_LE(ours[i].area, 2.0 * obvious[i].area) << "frame " << i;
    EXPECT_LE(obvious[i].area, 2.0 * ours[i].area) << "frame " << i;
    EXPECT_LT((ours[i].world - obvious[i].world).norm(), 0.03) << "frame " << i;
  }
}

TEST_F(RealData, TheGraphWithEveryDefaultIsAsGoodAsTheObviousPipelineWithTheSameOpening) {
  // The graph as a new user writes it, every parameter that is not the colour left at its default:
  // the depth's validity bounds from the rig (tum_fr1.json's working range, 0.5-4.5 m: the
  // dispenser is 0.70-0.80 m away on 30 frames, below the paper's 0.8 m), markers.detect's
  // 3 x 3 opening.
  const fs::path dir = fs::temp_directory_path() / ("rgbdflow_real_graph_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const nlohmann::json g = {
      {"rig", (e2e::kSource / "graphs/rigs/tum_fr1.json").string()},
      {"nodes",
       {{{"id", "play"},
         {"stage", "capture.playback"},
         {"params", {{"path", (e2e::kSource / "data/tum_fr1_xyz").string()}, {"format", "tum"}}}},
        {{"id", "depth"}, {"stage", "depth.pipeline"}},
        {{"id", "blob"},
         {"stage", "markers.detect"},
         {"params", {{"single_blob", true}, {"h_min", 170}, {"h_max", 8}, {"s_min", 120}, {"v_min", 60}}}},
        {{"id", "csv"}, {"stage", "io.csv"}, {"params", {{"path", "dispenser.csv"}}}}}},
      {"edges", {"play.frames[fr1] -> depth.frame", "depth.depth -> blob.depth", "blob.pose -> csv.in"}}};
  std::ofstream(dir / "defaults.json") << g.dump(2);
  const auto ours = run("'" + (dir / "defaults.json").string() + "'", "defaults");
  fs::remove_all(dir);
  const auto obvious = obvious_pipeline(kRed, gt_, 3);
  ASSERT_EQ(ours.size(), 50u);
  for (const auto& s : ours) ASSERT_TRUE(s.valid) << "frame at " << s.stamp;
  const Spread a = spread(ours), b = spread(obvious);
  std::cout << "every default: markers.detect " << a.rms * 1e3 << " mm, obvious pipeline with a 3 x 3 opening "
            << b.rms * 1e3 << " mm; largest distance from the median " << a.worst_from_median * 1e3 << " / "
            << b.worst_from_median * 1e3 << " mm\n";
  EXPECT_LE(a.rms, b.rms);
  EXPECT_LE(a.worst_from_median, 0.02);
  for (std::size_t i = 0; i < ours.size(); ++i)
    EXPECT_LT((ours[i].world - obvious[i].world).norm(), 0.03) << "frame " << i;
}

TEST_F(RealData, AnotherObjectOfTheDeskIsFoundAtLeastAsWellAsByTheObviousPipeline) {
  // Another static object, partly hidden by the monitor's foot as the camera moves
  // (docs/results.md): the blue dispenser. The obvious pipeline's median depth is the monitor
  // stand's on three frames; the foreground depth is not fooled.
  const Colour c{"blue dispenser", 115, 125, 120, 60};
  const auto ours = run("graphs/tum_dispenser.json", "other", c.sets("blob"));
  const auto obvious = obvious_pipeline(c, gt_);
  ASSERT_EQ(ours.size(), 50u) << c.name;
  std::vector<Sighting> a, b;
  for (std::size_t i = 0; i < ours.size(); ++i) {
    EXPECT_EQ(ours[i].valid, obvious[i].valid) << c.name << ", frame " << i;
    if (ours[i].valid) a.push_back(ours[i]);
    if (obvious[i].valid) b.push_back(obvious[i]);
  }
  ASSERT_EQ(a.size(), 50u) << c.name;
  const Spread sa = spread(a), sb = spread(b);
  std::cout << c.name << ": markers.detect " << sa.rms * 1e3 << " mm (worst " << sa.worst_from_median * 1e3
            << "), obvious pipeline " << sb.rms * 1e3 << " mm (worst " << sb.worst_from_median * 1e3 << ")\n";
  EXPECT_LE(sa.rms, sb.rms + 0.0002) << c.name;
  EXPECT_LE(sa.worst_from_median, 0.025) << c.name;
}

TEST_F(RealData, OneCameraGraphWrittenPerCameraAndAsSingleNodesGivesTheSamePoses) {
  const auto single = run("graphs/tum_dispenser.json", "single");
  const auto per_camera = run("graphs/tum_dispenser_per_camera.json", "per_camera");
  ASSERT_EQ(single.size(), 50u);
  ASSERT_EQ(per_camera.size(), single.size());
  for (std::size_t i = 0; i < single.size(); ++i) {
    EXPECT_EQ(single[i].valid, per_camera[i].valid) << i;
    EXPECT_EQ(single[i].area, per_camera[i].area) << i;
    EXPECT_EQ(single[i].camera, per_camera[i].camera) << i;
  }
}

TEST_F(RealData, TheSingleNodesUseTheRigsOnlyCamera) {
  // The rig's intrinsics reach the nodes outside per_camera: another focal length moves the
  // back-projected point (x = (u - cx) z / fx), the same pixel at fx 600 lands at 517.3 / 600 of x.
  const auto rig = nlohmann::json::parse(e2e::read_file(e2e::kSource / "graphs/rigs/tum_fr1.json"));
  auto other = rig;
  other["cameras"][0]["rgb"]["fx"] = 600.0;
  other["cameras"][0]["rgb"]["distortion"] = nlohmann::json::object();
  other["cameras"][0]["ir"] = other["cameras"][0]["rgb"];
  auto pinhole = rig;
  pinhole["cameras"][0]["rgb"]["distortion"] = nlohmann::json::object();
  pinhole["cameras"][0]["ir"] = pinhole["cameras"][0]["rgb"];
  const fs::path dir = fs::temp_directory_path() / ("rgbdflow_real_rig_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  std::ofstream(dir / "fx600.json") << other.dump(2);
  std::ofstream(dir / "pinhole.json") << pinhole.dump(2);
  const auto base = run("graphs/tum_dispenser.json", "pinhole", " --set rig='" + (dir / "pinhole.json").string() + "'");
  const auto wide = run("graphs/tum_dispenser.json", "fx600", " --set rig='" + (dir / "fx600.json").string() + "'");
  fs::remove_all(dir);
  ASSERT_EQ(base.size(), 50u);
  ASSERT_EQ(wide.size(), base.size());
  const double fx = rig["cameras"][0]["rgb"]["fx"];
  for (std::size_t i = 0; i < base.size(); ++i) {
    ASSERT_TRUE(base[i].valid && wide[i].valid) << i;
    EXPECT_NEAR(wide[i].camera.x(), base[i].camera.x() * fx / 600.0, 1e-4) << i;
    EXPECT_NEAR(wide[i].camera.z(), base[i].camera.z(), 1e-6) << i;
  }
}

TEST_F(RealData, ValidateRefusesADepthNodeOutsidePerCameraOnARigOfSeveralCameras) {
  const e2e::Result r = e2e::rgbdflow("validate graphs/tum_dispenser.json --set rig=graphs/rigs/lab5.json");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("/nodes/1/camera"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("node 'depth' (depth.pipeline) works on one camera, and the rig has 5"), std::string::npos)
      << r.output;
  // Naming a camera of the rig is the fix; a name the rig lacks is refused with its pointer.
  const fs::path dir = fs::temp_directory_path() / ("rgbdflow_real_named_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  auto g = nlohmann::json::parse(e2e::read_file(e2e::kSource / "graphs/tum_dispenser.json"), nullptr, true, true);
  g["rig"] = (e2e::kSource / "graphs/rigs/lab5.json").string();
  g["nodes"][0]["params"]["path"] = (e2e::kSource / "data/tum_fr1_xyz").string();
  g["nodes"][1]["camera"] = "k2";
  g["edges"][0] = "play.frames[k2] -> depth.frame";
  std::ofstream(dir / "named.json") << g.dump(2);
  g["nodes"][1]["camera"] = "k9";
  std::ofstream(dir / "unknown.json") << g.dump(2);
  const e2e::Result named = e2e::rgbdflow("validate '" + (dir / "named.json").string() + "'");
  const e2e::Result unknown = e2e::rgbdflow("validate '" + (dir / "unknown.json").string() + "'");
  fs::remove_all(dir);
  EXPECT_EQ(named.code, 0) << named.output;
  EXPECT_EQ(unknown.code, 2) << unknown.output;
  EXPECT_NE(unknown.output.find("/nodes/1/camera"), std::string::npos) << unknown.output;
  EXPECT_NE(unknown.output.find("names camera 'k9', which the rig does not have"), std::string::npos) << unknown.output;
}

}  // namespace

// eval.trajectory: the TUM files parse back with the right stamps and values, the CSV has a row
// per tick, fused_covariance.txt a ROS 6x6 per fused line, and the PNGs are valid PNG files when gnuplot is installed.
#include "plugin_registry.hpp"

#include <rgbdflow/testing/stage_runner.hpp>
#include "test_util.hpp"

#include <rgbdflow/messages.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>

namespace rgbdflow::testing {
namespace {

constexpr const char* kLib = "librgbdflow-eval.so";

std::vector<std::vector<double>> read_rows(const std::filesystem::path& p) {
  std::ifstream in(p);
  std::vector<std::vector<double>> rows;
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream s(line);
    std::vector<double> v;
    double x;
    while (s >> x) v.push_back(x);
    rows.push_back(v);
  }
  return rows;
}

bool is_png(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  char sig[8] = {};
  in.read(sig, 8);
  return in.gcount() == 8 && std::string(sig, 8) == std::string("\x89PNG\r\n\x1a\n", 8);
}

TEST(EvalTrajectoryStage, WritesTumCsvAndPlots) {
  TempDir dir;
  auto rig =
      make_rig(R"({"name": "t", "cameras": [)" + camera_json("k0", "[[1,0,0],[0,1,0],[0,0,1]]", "[0.1,0.2,2.5]") + "," +
               camera_json("k1", "[[0,-1,0],[1,0,0],[0,0,1]]", "[3.9,2,2.5]") + "]}");
  StageRunner r(plugin_registry(kLib), "eval.trajectory", nlohmann::json::object(), rig, -1, dir.path());
  const int n = 300;
  int valid = 0;
  for (int k = 0; k < n; ++k) {
    const double t = 100.0 + k / 30.0, a = 2 * M_PI * k / n;
    auto truth = std::make_shared<GroundTruth>();
    truth->valid = true;
    truth->position = {2 + std::cos(a), 2 + 0.7 * std::sin(a), 0.12};
    truth->orientation = Eigen::Quaterniond(Eigen::AngleAxisd(a + M_PI / 2, Eigen::Vector3d::UnitZ()));
    auto f = std::make_shared<FusedEstimate>();
    f->stamp = t;
    f->truth = truth;
    f->valid = k % 50 < 40;  // gaps
    f->status = !f->valid ? TrackStatus::kLost : k % 50 < 30 ? TrackStatus::kMeasured : TrackStatus::kCoasting;
    f->coast_s = f->status == TrackStatus::kCoasting ? (k % 50 - 29) / 30.0 : 0.0;
    f->P << 1e-4, 2e-6, 3e-6, 2e-6, 4e-4, 5e-6, 3e-6, 5e-6, 9e-4;
    f->position = truth->position + Eigen::Vector3d(0.03 * std::sin(7 * a), 0.02 * std::cos(5 * a), 0.01);
    f->orientation = truth->orientation;
    f->weights = {0.25, 0.75};
    valid += f->valid;
    r.tick(k, {{f}});
  }
  r.finish();

  const auto fused = read_rows(dir.path() / "fused.tum");
  const auto gt = read_rows(dir.path() / "ground_truth.tum");
  ASSERT_EQ(static_cast<int>(fused.size()), valid);
  ASSERT_EQ(static_cast<int>(gt.size()), n);
  // Row of tick 1 (valid): t, position, quaternion (x y z w).
  const double a1 = 2 * M_PI / n;
  const Eigen::Quaterniond q1(Eigen::AngleAxisd(a1 + M_PI / 2, Eigen::Vector3d::UnitZ()));
  ASSERT_EQ(fused[1].size(), 8u);
  EXPECT_NEAR(fused[1][0], 100.0 + 1 / 30.0, 1e-9);
  EXPECT_NEAR(fused[1][1], 2 + std::cos(a1) + 0.03 * std::sin(7 * a1), 1e-9);
  EXPECT_NEAR(fused[1][3], 0.13, 1e-9);
  EXPECT_NEAR(fused[1][6], q1.z(), 1e-9);
  EXPECT_NEAR(fused[1][7], q1.w(), 1e-9);
  EXPECT_NEAR(gt[1][2], 2 + 0.7 * std::sin(a1), 1e-9);
  // Tick 40 is the first invalid one: the 41st fused line is tick 50.
  EXPECT_NEAR(fused[40][0], 100.0 + 50 / 30.0, 1e-9);
  EXPECT_NEAR(gt[40][0], 100.0 + 40 / 30.0, 1e-9);

  // fused_covariance.txt: a line per fused.tum line with its stamp and the ROS 6x6 (row-major over
  // x y z rx ry rz): P in the position block, 1e6 rad^2 on the orientation diagonal, zeros elsewhere.
  std::vector<std::vector<double>> cov;
  for (auto& row : read_rows(dir.path() / "fused_covariance.txt"))
    if (!row.empty()) cov.push_back(row);
  ASSERT_EQ(cov.size(), fused.size());
  const double P[3][3] = {{1e-4, 2e-6, 3e-6}, {2e-6, 4e-4, 5e-6}, {3e-6, 5e-6, 9e-4}};
  for (std::size_t i = 0; i < cov.size(); ++i) {
    ASSERT_EQ(cov[i].size(), 37u);
    EXPECT_EQ(cov[i][0], fused[i][0]);
    for (int r = 0; r < 6; ++r)
      for (int c = 0; c < 6; ++c) {
        const double want = r < 3 && c < 3 ? P[r][c] : r == c ? 1e6 : 0.0;
        EXPECT_DOUBLE_EQ(cov[i][1 + 6 * r + c], want) << "line " << i << " (" << r << ", " << c << ")";
      }
  }

  std::ifstream csv(dir.path() / "trajectory.csv");
  std::string header, line;
  std::getline(csv, header);
  EXPECT_EQ(header,
            "tick,stamp,fused_x,fused_y,fused_z,fused_valid,truth_x,truth_y,truth_z,error_x,error_y,error_z,"
            "status,coast_s,p_xx,p_xy,p_xz,p_yy,p_yz,p_zz,weight_k0,weight_k1");
  int rows = 0;
  while (std::getline(csv, line)) {
    std::vector<std::string> f;
    std::stringstream ss(line);
    for (std::string x; std::getline(ss, x, ',');) f.push_back(x);
    ASSERT_EQ(f.size(), 22u) << line;
    const int k = rows % 50;
    const char* status = k >= 40 ? "lost" : k < 30 ? "measured" : "coasting";
    EXPECT_EQ(f[12], status) << line;
    if (k == 35) {
      EXPECT_NEAR(std::stod(f[13]), 6 / 30.0, 1e-6);
    }
    if (k < 40) {
      EXPECT_DOUBLE_EQ(std::stod(f[14]), 1e-4);
      EXPECT_DOUBLE_EQ(std::stod(f[15]), 2e-6);
      EXPECT_DOUBLE_EQ(std::stod(f[16]), 3e-6);
      EXPECT_DOUBLE_EQ(std::stod(f[17]), 4e-4);
      EXPECT_DOUBLE_EQ(std::stod(f[18]), 5e-6);
      EXPECT_DOUBLE_EQ(std::stod(f[19]), 9e-4);
    } else {
      EXPECT_EQ(f[14], "nan") << line;
    }
    ++rows;
  }
  EXPECT_EQ(rows, n);
  EXPECT_TRUE(std::filesystem::exists(dir.path() / "trajectory.gp"));

  if (std::system("command -v gnuplot >/dev/null 2>&1") != 0) {
    GTEST_SKIP() << "gnuplot not installed: PNG checks skipped";
  }
  EXPECT_TRUE(is_png(dir.path() / "trajectory_top.png"));
  EXPECT_TRUE(is_png(dir.path() / "error_per_axis.png"));
  if (const char* keep = std::getenv("RGBDFLOW_TEST_KEEP")) {
    for (const char* f : {"trajectory_top.png", "error_per_axis.png", "gnuplot.log"}) {
      std::filesystem::copy_file(dir.path() / f, std::filesystem::path(keep) / f,
                                 std::filesystem::copy_options::overwrite_existing);
    }
  }
}

TEST(EvalTrajectoryStage, MissingGnuplotIsAWarningNotAFailure) {
  TempDir dir;
  StageRunner r(
      plugin_registry(kLib), "eval.trajectory", {{"gnuplot", "no-such-gnuplot-program"}},
      make_rig(R"({"name": "t", "cameras": [)" + camera_json("k0", "[[1,0,0],[0,1,0],[0,0,1]]", "[0,0,0]") + "]}"), -1,
      dir.path());
  auto f = std::make_shared<FusedEstimate>();
  f->valid = true;
  r.tick(0, {{f}});
  EXPECT_NO_THROW(r.finish());
  EXPECT_FALSE(std::filesystem::exists(dir.path() / "trajectory_top.png"));
  EXPECT_TRUE(std::filesystem::exists(dir.path() / "fused.tum"));
}

}  // namespace
}  // namespace rgbdflow::testing

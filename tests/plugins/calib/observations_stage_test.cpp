// calib.observations through the public StageRunner: what it writes is read back with the
// library's reader and compared with the messages given.
#include <rgbdflow/calib/observations.hpp>
#include <rgbdflow/messages.hpp>
#include <rgbdflow/testing/stage_runner.hpp>

#include <plugin_registry.hpp>

#include <gtest/gtest.h>

namespace rgbdflow::calib {
namespace {

namespace fs = std::filesystem;

std::vector<CameraSpec> cameras(std::initializer_list<const char*> ids) {
  std::vector<CameraSpec> c;
  for (const char* id : ids) c.emplace_back().id = id;
  return c;
}

std::shared_ptr<PoseMeasurement> pose(bool valid, double x, std::shared_ptr<const GroundTruth> truth) {
  auto p = std::make_shared<PoseMeasurement>();
  p->valid = valid;
  p->truth = std::move(truth);
  for (int m = 0; m < 3; ++m) {
    Marker mk;
    mk.valid = true;
    mk.point = Eigen::Vector3d(x + m, 0.5 * m, 2.0 + 0.1 * m);
    p->markers.push_back(mk);
  }
  return p;
}

TEST(ObservationsStage, WritesOneRowPerCameraWithATriangleAndRenamesAtTheEnd) {
  Registry& registry = testing::plugin_registry("librgbdflow-calib.so");
  const auto rig = testing::make_rig(cameras({"k0", "k1"}));
  const fs::path dir = fs::path(::testing::TempDir()) / "calib_obs_stage";
  fs::remove_all(dir);
  auto truth = std::make_shared<GroundTruth>();
  truth->valid = true;
  truth->markers = {Eigen::Vector3d(1, 2, 0.3), Eigen::Vector3d(0.9, 2.1, 0.3), Eigen::Vector3d(0.9, 1.9, 0.3)};
  {
    testing::StageRunner r(registry, "calib.observations", {{"path", "sub/obs.csv"}}, rig, -1, dir);
    r.input("poses", 0, pose(true, 0.25, truth)).input("poses", 1, pose(false, 9, truth)).run(0);
    r.input("poses", 0, pose(true, 1.0 / 3.0, nullptr)).input("poses", 1, pose(true, -1, truth)).run(1);
    EXPECT_TRUE(fs::exists(dir / "sub/obs.csv.partial"));
    EXPECT_FALSE(fs::exists(dir / "sub/obs.csv"));
    r.finish();
  }
  EXPECT_FALSE(fs::exists(dir / "sub/obs.csv.partial"));
  const auto rows = read_observations(dir / "sub/obs.csv");
  ASSERT_EQ(rows.size(), 3u);  // k1's invalid pose at tick 0 is not written
  EXPECT_EQ(rows[0].tick, 0u);
  EXPECT_EQ(rows[0].camera, "k0");
  EXPECT_EQ(rows[0].markers[2], Eigen::Vector3d(2.25, 1.0, 2.2));
  ASSERT_TRUE(rows[0].reference.has_value());
  EXPECT_EQ((*rows[0].reference)[1], truth->markers[1]);
  EXPECT_EQ(rows[1].camera, "k0");
  EXPECT_EQ(rows[1].markers[0].x(), 1.0 / 3.0);
  EXPECT_FALSE(rows[1].reference.has_value());  // no truth with the message
  EXPECT_EQ(rows[2].camera, "k1");
  EXPECT_EQ(rows[2].tick, 1u);
}

TEST(ObservationsStage, AnOutputThatCannotBeWrittenFailsTheRun) {
  Registry& registry = testing::plugin_registry("librgbdflow-calib.so");
  const auto rig = testing::make_rig(cameras({"k0"}));
  EXPECT_THROW(
      testing::StageRunner(registry, "calib.observations", {{"path", "obs.csv"}}, rig, -1, "/proc/no_such_folder"),
      std::exception);
}

}  // namespace
}  // namespace rgbdflow::calib

#include <rgbdflow/capture/sim/lab_layout.hpp>
#include <rgbdflow/capture/sim/simulator.hpp>

#include <gtest/gtest.h>

#include <cmath>

namespace rgbdflow::capture::sim {
namespace {

TEST(LabLayout, CamerasOnTheWallsLookingAtTheFloorCentre) {
  const auto cams = default_lab_cameras();
  ASSERT_EQ(cams.size(), 5u);
  for (const CameraSpec& c : cams) {
    const RigidTransform& T = c.sim.true_camera_to_world;
    EXPECT_GE(T.T.z(), 2.3);
    EXPECT_LE(T.T.z(), 2.6);
    // On a wall or in a corner: within 0.35 m of x = 0 / 4 or y = 0 / 4.
    const double wall = std::min({T.T.x(), 4 - T.T.x(), T.T.y(), 4 - T.T.y()});
    EXPECT_LE(wall, 0.35) << c.id;
    EXPECT_NEAR((T.R.transpose() * T.R - Eigen::Matrix3d::Identity()).norm(), 0.0, 1e-12);
    // The floor at the room centre is in view.
    const Eigen::Vector3d p = T.inverse().apply({2.0, 2.0, 0.0});
    ASSERT_GT(p.z(), 0);
    const Eigen::Vector2d uv = c.ir.project(p);
    EXPECT_GT(uv.x(), 0);
    EXPECT_LT(uv.x(), 640);
    EXPECT_GT(uv.y(), 0);
    EXPECT_LT(uv.y(), 480);
    EXPECT_LT(T.R.col(2).z(), -0.5) << "looks down";
  }
}

TEST(LabLayout, CalibrationErrorHasTheConfiguredSize) {
  LabLayoutOptions o;
  o.calibration_error_m = 0.01;
  o.calibration_error_deg = 0.3;
  for (const CameraSpec& c : default_lab_cameras(o)) {
    EXPECT_NEAR((c.camera_to_world.T - c.sim.true_camera_to_world.T).norm(), 0.01, 1e-12);
    const Eigen::AngleAxisd d(c.sim.true_camera_to_world.R.transpose() * c.camera_to_world.R);
    EXPECT_NEAR(d.angle() * 180 / M_PI, 0.3, 1e-9);
  }
}

TEST(LabLayout, DriftyAndGoodSensorBiases) {
  const auto cams = default_lab_cameras();
  // Drifty: b(z) = 0.02 z^2 - 0.005 z; RMS over [0.8, 4.5] by hand:
  // mean(b^2) = (0.0004 (4.5^5 - 0.8^5) / 5 - 0.0002 (4.5^4 - 0.8^4) / 4 + 0.000025 (4.5^3 - 0.8^3) / 3) / 3.7
  const double hi = 4.5, lo = 0.8;
  const double mean_b2 =
      (0.0004 * (std::pow(hi, 5) - std::pow(lo, 5)) / 5 - 0.0002 * (std::pow(hi, 4) - std::pow(lo, 4)) / 4 +
       0.000025 * (std::pow(hi, 3) - std::pow(lo, 3)) / 3) /
      (hi - lo);
  EXPECT_NEAR(bias_rms(cams[4].sim), std::sqrt(mean_b2), 1e-3);
  EXPECT_NEAR(bias_rms(cams[4].sim), 0.19, 0.03);
  for (double z = 0.8; z <= 4.5; z += 0.1) EXPECT_GT(cams[4].sim.bias_at(z), 0.0) << "over-estimates range";
  for (int i = 0; i < 4; ++i) {
    EXPECT_GT(bias_rms(cams[i].sim), 0.02);
    EXPECT_LT(bias_rms(cams[i].sim), 0.1);
    EXPECT_GE(cams[i].sim.interference_rate, 0.05);
    EXPECT_LE(cams[i].sim.interference_rate, 0.15);
  }
}

TEST(LabLayout, RigJsonHasTheRigFormat) {
  const auto cams = default_lab_cameras();
  const nlohmann::json j = rig_json(cams);
  EXPECT_EQ(j["name"], "lab5");
  EXPECT_EQ(j["room"]["size"], nlohmann::json({4.0, 4.0, 3.0}));
  ASSERT_EQ(j["cameras"].size(), 5u);
  const auto& c = j["cameras"][2];
  EXPECT_EQ(c["id"], "k2");
  EXPECT_EQ(c["ir"]["width"], 640);
  EXPECT_DOUBLE_EQ(c["ir"]["fx"].get<double>(), 594.21);
  EXPECT_DOUBLE_EQ(c["rgb"]["cy"].get<double>(), 267.48);
  EXPECT_DOUBLE_EQ(c["ir_to_rgb"]["T"][0].get<double>(), 0.020);
  EXPECT_DOUBLE_EQ(c["disparity"]["baseline"].get<double>(), 0.075);
  EXPECT_DOUBLE_EQ(c["disparity"]["focal"].get<double>(), 580.0);
  EXPECT_DOUBLE_EQ(c["disparity"]["doff"].get<double>(), 1090.0);
  EXPECT_TRUE(c["depth_correction"]["coefficients"].empty());
  EXPECT_EQ(c["depth_correction"]["residual_covariance"].size(), 3u);
  // Row-major R: R[r][k] of the true pose.
  const auto& R = c["simulation"]["true_camera_to_world"]["R"];
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 3; ++k) EXPECT_DOUBLE_EQ(R[r][k].get<double>(), cams[2].sim.true_camera_to_world.R(r, k));
  EXPECT_EQ(c["simulation"]["depth_bias"].size(), cams[2].sim.depth_bias.size());
  EXPECT_EQ(c["simulation"]["seed_offset"], cams[2].sim.seed_offset);
  // A working range is written only when the camera states one.
  EXPECT_FALSE(c.contains("working_range"));
  auto ranged = cams;
  ranged[1].min_depth = 0.5;
  ranged[1].max_depth = 4.0;
  EXPECT_EQ(rig_json(ranged)["cameras"][1]["working_range"], nlohmann::json({0.5, 4.0}));
}

TEST(LabLayout, PathIsAlwaysSeenByTwoCamerasAndEveryObstacleHidesItSometimes) {
  const auto cams = default_lab_cameras();
  SimConfig cfg;
  MultiKinectSimulator sim(cfg, cams);
  const int n_obstacles = static_cast<int>(cfg.scene.obstacles.size());
  ASSERT_GE(n_obstacles, 2);
  std::vector<int> hides(n_obstacles, 0);
  std::vector<MultiKinectSimulator> without;
  for (int o = 0; o < n_obstacles; ++o) {
    SimConfig c = cfg;
    c.scene.obstacles.erase(c.scene.obstacles.begin() + o);
    without.emplace_back(c, cams);
  }
  int near = 0, far = 0;
  for (std::uint64_t t = 0; t < 60 * 30; t += 10) {
    const GroundTruth g = sim.truth(t);
    int seeing = 0;
    for (int c = 0; c < 5; ++c) {
      const bool all = sim.marker_visible(g, c, 0) && sim.marker_visible(g, c, 1) && sim.marker_visible(g, c, 2);
      seeing += all;
      const double dist = (g.position - cams[c].sim.true_camera_to_world.T).norm();
      if (all) {
        near += dist < 2.6;
        far += dist > 3.9;
      }
      for (int o = 0; o < n_obstacles; ++o) {
        const bool all_without = without[o].marker_visible(g, c, 0) && without[o].marker_visible(g, c, 1) &&
                                 without[o].marker_visible(g, c, 2);
        hides[o] += all_without && !all;
      }
    }
    EXPECT_GE(seeing, 2) << "t = " << t;
  }
  for (int o = 0; o < n_obstacles; ++o) EXPECT_GT(hides[o], 0) << "obstacle " << o;
  EXPECT_GT(near, 0);
  EXPECT_GT(far, 0);
}

}  // namespace
}  // namespace rgbdflow::capture::sim

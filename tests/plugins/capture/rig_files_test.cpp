// graphs/rigs/*.json are what the layout functions produce (so they cannot drift), and parse;
// lab5_calibrated.json and lab6_calibrated.json are what calibrate-rig made of lab5 and lab6.
#include <rgbdflow/capture/rig_files.hpp>
#include <rgbdflow/capture/sim/lab_layout.hpp>

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>

#include <cmath>
#include <filesystem>
#include <fstream>

namespace rgbdflow::capture {
namespace {

const std::filesystem::path kRigs = std::filesystem::path(RGBDFLOW_SOURCE_DIR) / "graphs/rigs";

nlohmann::json read(const std::string& name) {
  std::ifstream in(kRigs / (name + ".json"));
  return nlohmann::json::parse(in);
}

TEST(RigFiles, Lab5IsTheDefaultLabLayout) {
  EXPECT_EQ(read("lab5"), sim::rig_json(with_fitted_corrections(sim::default_lab_cameras()), "lab5"))
      << "graphs/rigs/lab5.json is stale: run rgbdflow_write_rigs graphs/rigs";
}

TEST(RigFiles, CommittedFilesEqualTheGenerator) {
  for (const auto& [name, doc] : shipped_rigs())
    EXPECT_EQ(read(name), doc) << "graphs/rigs/" << name << ".json is stale: run rgbdflow_write_rigs graphs/rigs";
}

// graphs/rigs/lab5_calibrated.json and lab6_calibrated.json, the rigs of five_kinect.json and
// six_kinect.json, are lab5.json and lab6.json with the extrinsics that calibrate-rig estimated
// from the markers (graphs/calibrate_rig.json): every other field is the hand-measured rig's
// (else that rig changed and the calibration is stale), and each camera is within a few
// millimetres of the simulator's true pose (the generator's, in the hand-measured rig's
// `simulation` block), which the hand-measured rig misses by 1 cm.
TEST(RigFiles, CalibratedLabRigsAreTheLabRigsWithExtrinsicsNearTheTruth) {
  for (const std::string name : {"lab5", "lab6"}) {
    SCOPED_TRACE(name);
    nlohmann::json calibrated = read(name + "_calibrated"), hand = read(name);
    ASSERT_TRUE(calibrated.contains("calibration"));
    EXPECT_EQ(calibrated["calibration"]["by"], "rgbdflow calibrate-rig");
    EXPECT_EQ(calibrated["calibration"]["rig"], "graphs/rigs/" + name + ".json");
    EXPECT_EQ(calibrated["calibration"]["graph"], "graphs/calibrate_rig.json");
    EXPECT_EQ(calibrated["calibration"]["world"], "reference");
    calibrated.erase("calibration");
    for (auto* doc : {&calibrated, &hand})
      for (auto& cam : (*doc)["cameras"]) {
        cam.erase("camera_to_world");
        cam.erase("camera_to_world_uncertainty");
      }
    EXPECT_EQ(calibrated, hand) << "graphs/rigs/" << name
                                << "_calibrated.json is stale: rgbdflow calibrate-rig --graph graphs/calibrate_rig.json "
                                   "--rig graphs/rigs/"
                                << name << ".json --world reference --out graphs/rigs/" << name << "_calibrated.json";

    const Rig rig = load_rig(kRigs / (name + "_calibrated.json"));
    const Rig truth = load_rig(kRigs / (name + ".json"));
    ASSERT_EQ(rig.cameras.size(), truth.cameras.size());
    for (std::size_t c = 0; c < truth.cameras.size(); ++c) {
      const std::string& id = rig.cameras[c].id;
      const RigidTransform& t = truth.cameras[c].sim.true_camera_to_world;
      const RigidTransform& x = rig.cameras[c].camera_to_world;
      EXPECT_NEAR((truth.cameras[c].camera_to_world.T - t.T).norm(), 0.01, 1e-9) << id;
      EXPECT_LT((x.T - t.T).norm(), 0.003) << id;
      EXPECT_LT(Eigen::AngleAxisd(t.R.transpose() * x.R).angle() * 180.0 / M_PI, 0.06) << id;
      // The solve's covariance: symmetric, positive semi-definite, sub-millimetre.
      const Eigen::Matrix<double, 6, 6>& cov = rig.cameras[c].camera_to_world_covariance;
      EXPECT_LT((cov - cov.transpose()).norm(), 1e-15) << id;
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> eig(cov);
      EXPECT_GE(eig.eigenvalues().minCoeff(), -1e-15) << id;
      EXPECT_LT(std::sqrt(cov.bottomRightCorner<3, 3>().trace()), 0.002) << id;
    }
  }
}

TEST(RigFiles, AllParseWithTheExpectedCameras) {
  const Rig lab5 = load_rig(kRigs / "lab5.json");
  const Rig lab6 = load_rig(kRigs / "lab6.json");
  const Rig single = load_rig(kRigs / "single.json");
  const Rig tum = load_rig(kRigs / "tum_fr1.json");
  EXPECT_EQ(lab5.cameras.size(), 5u);
  ASSERT_EQ(lab6.cameras.size(), 6u);
  EXPECT_EQ(lab6.cameras[5].id, "k5");
  // k5 sits in the north-east corner looking down towards the centre.
  EXPECT_NEAR(lab6.cameras[5].sim.true_camera_to_world.T.x(), 3.7, 1e-12);
  EXPECT_LT(lab6.cameras[5].sim.true_camera_to_world.R.col(2).z(), 0.0);
  // Calibration error of 1 cm.
  EXPECT_NEAR((lab6.cameras[5].camera_to_world.T - lab6.cameras[5].sim.true_camera_to_world.T).norm(), 0.01, 1e-12);
  ASSERT_EQ(single.cameras.size(), 1u);
  EXPECT_EQ(single.cameras[0].id, "k0");
  ASSERT_EQ(tum.cameras.size(), 1u);
  const CameraSpec& t = tum.cameras[0];
  EXPECT_TRUE(t.depth_registered);
  EXPECT_EQ(t.depth_scale, 5000.0);
  for (const Intrinsics* k : {&t.ir, &t.rgb}) {
    EXPECT_EQ(k->fx, 517.306408);
    EXPECT_EQ(k->fy, 516.469215);
    EXPECT_EQ(k->cx, 318.643040);
    EXPECT_EQ(k->cy, 255.313989);
    // TUM's published fr1 lens (d0..d4), on the RGB grid the depth is registered to.
    EXPECT_EQ(k->distortion, (Distortion{0.262383, -0.953104, -0.005358, 0.002628, 1.163314}));
  }
  // The simulated Kinects are pinhole cameras: their rigs carry no distortion field at all.
  for (const Rig* r : {&lab5, &lab6, &single})
    for (const CameraSpec& c : r->cameras) {
      EXPECT_FALSE(c.ir.distorted()) << c.id;
      EXPECT_FALSE(c.rgb.distorted()) << c.id;
      EXPECT_FALSE(c.sim.ir_distortion || c.sim.rgb_distortion) << c.id;
    }
  for (const char* name : {"lab5", "lab6", "single"})
    EXPECT_EQ(read(name).dump().find("distortion"), std::string::npos) << name;
  EXPECT_EQ(t.ir_to_rgb.R, Eigen::Matrix3d::Identity());
  EXPECT_EQ(t.camera_to_world.T, Eigen::Vector3d::Zero());
}

TEST(RigFiles, RigJsonWritesLensesOnlyWhereThereAreAndTheyReadBack) {
  auto cams = sim::default_lab_cameras();
  EXPECT_FALSE(sim::rig_json(cams)["cameras"][0]["ir"].contains("distortion"));
  EXPECT_FALSE(sim::rig_json(cams)["cameras"][0]["simulation"].contains("ir_distortion"));
  cams[1].rgb.distortion = {0.1, -0.2, 0.001, -0.002, 0.05};
  cams[3].sim.ir_distortion = Distortion{0.2, 0.0, 0.0, 0.0, 0.0};
  cams[3].sim.rgb_distortion = Distortion{};
  const nlohmann::json j = sim::rig_json(cams);
  EXPECT_EQ(j["cameras"][1]["rgb"]["distortion"],
            nlohmann::json({{"k1", 0.1}, {"k2", -0.2}, {"p1", 0.001}, {"p2", -0.002}, {"k3", 0.05}}));
  EXPECT_FALSE(j["cameras"][1]["ir"].contains("distortion"));
  const Rig rig = parse_rig(j, "lab.json");
  EXPECT_EQ(rig.cameras[1].rgb.distortion, cams[1].rgb.distortion);
  EXPECT_TRUE(rig.cameras[1].ir.distortion.none());
  ASSERT_TRUE(rig.cameras[3].sim.ir_distortion && rig.cameras[3].sim.rgb_distortion);
  EXPECT_EQ(*rig.cameras[3].sim.ir_distortion, (Distortion{0.2, 0.0, 0.0, 0.0, 0.0}));
  EXPECT_TRUE(rig.cameras[3].sim.rgb_distortion->none());  // rendered pinhole, written anyway
  EXPECT_FALSE(rig.cameras[0].sim.ir_distortion);
}

}  // namespace
}  // namespace rgbdflow::capture

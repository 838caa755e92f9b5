// Rigs: parsing, the look_at pose convention, the Chebyshev correction, and error messages.
#include "test_util.hpp"

#include <rgbdflow/rig.hpp>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <limits>

namespace rgbdflow {
namespace {

using nlohmann::json;

TEST(Rig, LookAtGivesOpenCvAxes) {
  // A camera at (0, 2, 2) looking along +x (level): forward = +x, right = -y, down = -z.
  const json doc = json::parse(R"({"cameras": [{"id": "k0", "ir": {"fx": 580, "fy": 580, "cx": 320, "cy": 240},
    "camera_to_world": {"position": [0, 2, 2], "look_at": [1, 2, 2]}}]})");
  const Rig rig = parse_rig(doc, "rig.json");
  const auto& T = rig.cameras[0].camera_to_world;
  EXPECT_TRUE(T.R.col(2).isApprox(Eigen::Vector3d(1, 0, 0)));
  EXPECT_TRUE(T.R.col(0).isApprox(Eigen::Vector3d(0, -1, 0)));
  EXPECT_TRUE(T.R.col(1).isApprox(Eigen::Vector3d(0, 0, -1)));
  // A point 1 m in front of the camera is at (1, 2, 2) in the world.
  EXPECT_TRUE(T.apply({0, 0, 1}).isApprox(Eigen::Vector3d(1, 2, 2)));
  // Without "rgb" the RGB intrinsics equal the IR ones; ir_to_rgb defaults to identity.
  EXPECT_EQ(rig.cameras[0].rgb.fx, 580);
  EXPECT_TRUE(rig.cameras[0].ir_to_rgb.R.isIdentity());
}

TEST(Rig, ChebyshevCorrectionMatchesHandEvaluation) {
  DepthCorrection c;
  c.coefficients = {0.1, 0.02, -0.01};
  c.domain_lo = 1.0;
  c.domain_hi = 3.0;
  // z = 2.5 -> t = (5 - 4) / 2 = 0.5; T0 = 1, T1 = 0.5, T2 = 2 t^2 - 1 = -0.5.
  EXPECT_NEAR(c.error_at(2.5), 0.1 + 0.02 * 0.5 - 0.01 * -0.5, 1e-15);
  EXPECT_NEAR(c.corrected(2.5), 2.5 - 0.115, 1e-15);
  EXPECT_EQ(DepthCorrection{}.error_at(2.0), 0.0);
}

TEST(Rig, ProblemsAreReportedWithPointers) {
  const json doc = json::parse(R"({"cameras": [
    {"id": "k0", "ir": {"fx": -1, "fy": 580, "cx": 320, "cy": 240}, "camera_to_world": {"R": [[1,0],[0,1]], "T": [0,0,0]}},
    {"id": "k0", "ir": {"fx": 580, "fy": 580, "cx": 320}, "camera_to_world": {"R": [[2,0,0],[0,1,0],[0,0,1]], "T": [0,0,0]},
     "simulation": {"interference_rate": 1.5, "depth_bias": [0, 0, 0, 0, 1e-4]}}]})");
  const auto p = testing::problems_of([&] { parse_rig(doc, "rig.json"); });
  EXPECT_THAT(
      p, ::testing::ElementsAre(
             "rig.json: /cameras/0/ir/fx = -1. Expected a number > 0",
             "rig.json: /cameras/0/camera_to_world/R: expected a 3x3 matrix (3 rows of 3 numbers), got [[1,0],[0,1]]",
             "rig.json: /cameras/1/ir: missing required field 'cy'",
             "rig.json: /cameras/1/camera_to_world/R: is not a rotation matrix (R R^T != I)",
             "rig.json: /cameras/1/simulation/depth_bias: has 5 coefficients. Expected at most 4 (b0 .. b3 of sum "
             "b_i z^i)",
             "rig.json: /cameras/1/simulation/interference_rate = 1.5. Expected a number in [0, 1]",
             "rig.json: /cameras/1/id: duplicate camera id 'k0' (also /cameras/0)"));
}

TEST(Rig, DistortionIsOptionalAndZeroByDefault) {
  const json doc = json::parse(R"({"cameras": [
    {"id": "a", "ir": {"fx": 580, "fy": 580, "cx": 320, "cy": 240}, "camera_to_world": {"R": [[1,0,0],[0,1,0],[0,0,1]], "T": [0,0,0]}},
    {"id": "b", "ir": {"fx": 517.3, "fy": 516.5, "cx": 318.6, "cy": 255.3,
                       "distortion": {"k1": 0.262383, "k2": -0.953104, "p1": -0.005358, "p2": 0.002628, "k3": 1.163314}},
     "camera_to_world": {"R": [[1,0,0],[0,1,0],[0,0,1]], "T": [0,0,0]}},
    {"id": "c", "ir": {"fx": 580, "fy": 580, "cx": 320, "cy": 240},
     "rgb": {"fx": 525, "fy": 525, "cx": 320, "cy": 240, "distortion": {"k1": 0.05}},
     "camera_to_world": {"R": [[1,0,0],[0,1,0],[0,0,1]], "T": [0,0,0]},
     "simulation": {"ir_distortion": {"k1": -0.1, "p2": 0.001}, "rgb_distortion": {}}}]})");
  const Rig rig = parse_rig(doc, "rig.json");
  const CameraSpec& a = rig.cameras[0];
  EXPECT_TRUE(a.ir.distortion.none());
  EXPECT_TRUE(a.rgb.distortion.none());
  EXPECT_FALSE(a.sim.ir_distortion.has_value());  // the simulator renders the rig's lens
  EXPECT_FALSE(a.sim.rgb_distortion.has_value());
  // All five coefficients, in OpenCV's order; rgb defaults to ir, lens included.
  const CameraSpec& b = rig.cameras[1];
  for (const Intrinsics* k : {&b.ir, &b.rgb}) {
    EXPECT_EQ(k->distortion.k1, 0.262383);
    EXPECT_EQ(k->distortion.k2, -0.953104);
    EXPECT_EQ(k->distortion.p1, -0.005358);
    EXPECT_EQ(k->distortion.p2, 0.002628);
    EXPECT_EQ(k->distortion.k3, 1.163314);
  }
  // Missing coefficients are 0; the simulation's true lenses are read apart from the rig's.
  const CameraSpec& c = rig.cameras[2];
  EXPECT_TRUE(c.ir.distortion.none());
  EXPECT_EQ(c.rgb.distortion, (Distortion{0.05, 0, 0, 0, 0}));
  ASSERT_TRUE(c.sim.ir_distortion.has_value());
  EXPECT_EQ(*c.sim.ir_distortion, (Distortion{-0.1, 0, 0, 0.001, 0}));
  ASSERT_TRUE(c.sim.rgb_distortion.has_value());
  EXPECT_TRUE(c.sim.rgb_distortion->none());  // rendered without the lens the rig gives
}

TEST(Rig, DistortionProblemsAreReportedWithPointers) {
  json doc = json::parse(R"({"cameras": [
    {"id": "a", "ir": {"fx": 580, "fy": 580, "cx": 320, "cy": 240, "distortion": {"k1": "big", "k4": 0.1}},
     "rgb": {"fx": 580, "fy": 580, "cx": 320, "cy": 240, "distortion": [0.1, 0, 0, 0, 0]},
     "camera_to_world": {"R": [[1,0,0],[0,1,0],[0,0,1]], "T": [0,0,0]}},
    {"id": "b", "ir": {"fx": 580, "fy": 580, "cx": 320, "cy": 240, "distortion": {"k1": -1}},
     "camera_to_world": {"R": [[1,0,0],[0,1,0],[0,0,1]], "T": [0,0,0]},
     "simulation": {"rgb_distortion": {"k1": 0.1}}}]})");
  // JSON text has no infinities or NaN, but documents built in code (or parsed from 1e999) can.
  doc["cameras"][1]["simulation"]["rgb_distortion"]["k2"] = std::numeric_limits<double>::infinity();
  doc["cameras"][1]["simulation"]["ir_distortion"] = {{"p1", std::numeric_limits<double>::quiet_NaN()}};
  const auto p = testing::problems_of([&] { parse_rig(doc, "rig.json"); });
  // k1 = -1 folds at r = 0.58 (r (1 - r^2) peaks at 0.385), and the corner (0, 0) is at
  // r_d = 0.69: its only preimage is beyond the fold.
  EXPECT_THAT(p, ::testing::ElementsAre(
                     "rig.json: /cameras/0/ir/distortion/k4: unknown distortion coefficient; expected k1, k2, p1, "
                     "p2, k3 (OpenCV's 5-coefficient model)",
                     "rig.json: /cameras/0/ir/distortion/k1: expected a number, got \"big\"",
                     "rig.json: /cameras/0/rgb/distortion: expected an object, got [0.1,0,0,0,0]",
                     "rig.json: /cameras/1/ir/distortion: cannot be inverted at pixel (0, 0) of the 640 x 480 image "
                     "(no undistorted ray there, or the model folds before it)",
                     "rig.json: /cameras/1/simulation/ir_distortion/p1 = nan. Expected a finite number",
                     "rig.json: /cameras/1/simulation/rgb_distortion/k2 = inf. Expected a finite number"));
}

TEST(Rig, ExtrinsicUncertaintyFromSigmasOrACovariance) {
  json doc = json::parse(R"({"cameras": [
    {"id": "a", "ir": {"fx": 580, "fy": 580, "cx": 320, "cy": 240}, "camera_to_world": {"R": [[1,0,0],[0,1,0],[0,0,1]], "T": [0,0,0]}},
    {"id": "b", "ir": {"fx": 580, "fy": 580, "cx": 320, "cy": 240}, "camera_to_world": {"R": [[1,0,0],[0,1,0],[0,0,1]], "T": [1,2,3]},
     "camera_to_world_uncertainty": {"sigma_rotation_deg": 0.5, "sigma_translation_m": 0.01}},
    {"id": "c", "ir": {"fx": 580, "fy": 580, "cx": 320, "cy": 240}, "camera_to_world": {"R": [[1,0,0],[0,1,0],[0,0,1]], "T": [0,0,0]},
     "camera_to_world_uncertainty": {"covariance": [[1e-4,0,0,0,0,0],[0,1e-4,0,0,0,0],[0,0,1e-4,0,0,0],
                                                    [0,0,0,4e-6,1e-6,0],[0,0,0,1e-6,4e-6,0],[0,0,0,0,0,4e-6]]}}]})");
  const Rig rig = parse_rig(doc, "rig.json");
  EXPECT_TRUE(rig.cameras[0].camera_to_world_covariance.isZero());  // exact unless stated
  const auto& b = rig.cameras[1].camera_to_world_covariance;
  const double sr = 0.5 * M_PI / 180.0;
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(b(i, i), sr * sr, 1e-18);
    EXPECT_NEAR(b(i + 3, i + 3), 1e-4, 1e-18);
  }
  EXPECT_EQ((b.array() != 0.0).count(), 6);
  EXPECT_EQ(rig.cameras[2].camera_to_world_covariance(3, 4), 1e-6);

  // A point 2 m along x from camera b: a rotation about z by theta moves it by 2 theta along y,
  // about y by -2 theta along z, about x not at all; translation adds its variance everywhere.
  const Eigen::Matrix3d E = extrinsic_point_covariance(rig.cameras[1], Eigen::Vector3d(3, 2, 3));
  EXPECT_NEAR(E(0, 0), 1e-4, 1e-15);
  EXPECT_NEAR(E(1, 1), 1e-4 + 4 * sr * sr, 1e-15);
  EXPECT_NEAR(E(2, 2), 1e-4 + 4 * sr * sr, 1e-15);
  EXPECT_NEAR(E(0, 1), 0.0, 1e-18);
  EXPECT_NEAR(E(1, 2), 0.0, 1e-18);
  // Camera c (at the origin), point (0, 0, 1): translation block as given, plus sr_c^2 = 1e-4 on x, y.
  const Eigen::Matrix3d Ec = extrinsic_point_covariance(rig.cameras[2], Eigen::Vector3d(0, 0, 1));
  EXPECT_NEAR(Ec(0, 0), 4e-6 + 1e-4, 1e-15);
  EXPECT_NEAR(Ec(0, 1), 1e-6, 1e-15);
  EXPECT_NEAR(Ec(2, 2), 4e-6, 1e-15);

  json bad = doc;
  bad["cameras"][1]["camera_to_world_uncertainty"] = {{"sigma_rotation_deg", -1}, {"sigma_m", 0.1}};
  bad["cameras"][2]["camera_to_world_uncertainty"]["covariance"][3][3] = -1e-3;
  bad["cameras"][0]["camera_to_world_uncertainty"] = {{"covariance", {{1, 2}, {3, 4}}}};
  const auto p = testing::problems_of([&] { parse_rig(bad, "rig.json"); });
  EXPECT_THAT(p, ::testing::ElementsAre(
                     "rig.json: /cameras/0/camera_to_world_uncertainty/covariance: expected a 6x6 matrix (6 rows of "
                     "6 numbers), got [[1,2],[3,4]]",
                     "rig.json: /cameras/1/camera_to_world_uncertainty/sigma_m: unknown field; expected covariance, "
                     "or sigma_rotation_deg and sigma_translation_m",
                     "rig.json: /cameras/1/camera_to_world_uncertainty/sigma_rotation_deg = -1. Expected a number in "
                     "[0, 10]",
                     "rig.json: /cameras/2/camera_to_world_uncertainty/covariance: is not positive semi-definite (a "
                     "variance cannot be negative)"));
}

TEST(Rig, AWorkingRangeIsTwoIncreasingDepths) {
  json doc = json::parse(R"({"cameras": [
    {"id": "a", "ir": {"fx": 580, "fy": 580, "cx": 320, "cy": 240}, "camera_to_world": {"R": [[1,0,0],[0,1,0],[0,0,1]], "T": [0,0,0]}},
    {"id": "b", "ir": {"fx": 580, "fy": 580, "cx": 320, "cy": 240}, "camera_to_world": {"R": [[1,0,0],[0,1,0],[0,0,1]], "T": [0,0,0]},
     "working_range": [0.5, 4.5]}]})");
  const Rig rig = parse_rig(doc, "rig.json");
  EXPECT_EQ(rig.cameras[0].min_depth, 0.0);  // not stated: the stages' own bounds
  EXPECT_EQ(rig.cameras[0].max_depth, 0.0);
  EXPECT_EQ(rig.cameras[1].min_depth, 0.5);
  EXPECT_EQ(rig.cameras[1].max_depth, 4.5);
  json bad = doc;
  bad["cameras"][0]["working_range"] = {0.9, 0.5};
  bad["cameras"][1]["working_range"] = "0.5-4.5";
  json one = doc;
  one["cameras"][0]["working_range"] = {-1.0};  // one number, not two
  EXPECT_THAT(testing::problems_of([&] { parse_rig(one, "rig.json"); }),
              ::testing::ElementsAre("rig.json: /cameras/0/working_range = [-1]. Expected [min, max] in metres with 0 "
                                     "< min < max <= 20"));
  const auto p = testing::problems_of([&] { parse_rig(bad, "rig.json"); });
  EXPECT_THAT(p, ::testing::ElementsAre(
                     "rig.json: /cameras/0/working_range = [0.9, 0.5]. Expected [min, max] in metres with 0 < min < "
                     "max <= 20",
                     "rig.json: /cameras/1/working_range: expected an array of numbers, got \"0.5-4.5\""));
}

}  // namespace
}  // namespace rgbdflow

// eval.accuracy on hand-made estimates and truth whose RMS values are computed by hand.
#include "plugin_registry.hpp"

#include <rgbdflow/testing/stage_runner.hpp>
#include "test_util.hpp"

#include <rgbdflow/messages.hpp>

#include <rgbdflow/chi_square.hpp>

#include <gtest/gtest.h>

#include <random>

#include <cmath>
#include <fstream>
#include <sstream>

namespace rgbdflow::testing {
namespace {

constexpr const char* kLib = "librgbdflow-eval.so";

// k0 at the origin with the world axes; k1 at (4, 0, 0) turned 90 degrees about z.
std::shared_ptr<const Rig> rig2() {
  return make_rig(R"({"name": "t", "cameras": [)" + camera_json("k0", "[[1,0,0],[0,1,0],[0,0,1]]", "[0,0,0]") + "," +
                  camera_json("k1", "[[0,-1,0],[1,0,0],[0,0,1]]", "[4,0,0]") + "]}");
}

std::shared_ptr<GroundTruth> truth(const Eigen::Vector3d& p, std::uint64_t mask) {
  auto t = std::make_shared<GroundTruth>();
  t->valid = true;
  t->position = p;
  t->visible_mask = mask;
  return t;
}

MessagePtr est(bool valid, const Eigen::Vector3d& camera_frame_x, std::shared_ptr<const GroundTruth> t,
               bool measured = true) {
  auto e = std::make_shared<TrackEstimate>();
  e->valid = valid;
  e->measured = valid && measured;
  e->x.head<3>() = camera_frame_x;
  e->truth = std::move(t);
  return e;
}

MessagePtr fused(bool valid, const Eigen::Vector3d& p, std::shared_ptr<const GroundTruth> t) {
  auto f = std::make_shared<FusedEstimate>();
  f->valid = valid;
  f->position = p;
  f->truth = std::move(t);
  return f;
}

TEST(EvalAccuracyStage, RmsAndTrackedFractionByHand) {
  TempDir dir;
  StageRunner r(plugin_registry(kLib), "eval.accuracy", {{"label", "rf"}, {"camera_ticks", "estimated"}}, rig2(), -1,
                dir.path());
  const Eigen::Vector3d z = Eigen::Vector3d::Zero();
  // tick 0: truth (1,1,0), k0 sees. k0 error (0.1,0,0); k1 none; fused error (0,0.2,0).
  auto t0 = truth({1, 1, 0}, 0b01);
  r.tick(0, {{fused(true, {1, 1.2, 0}, t0)}, {est(true, {1.1, 1, 0}, t0), est(false, z, t0)}});
  // tick 1: truth (2,1,0), both see. k0 error (0,-0.1,0.05); k1 world (2.2,1,0), i.e. camera frame
  // R^T (world - T) = (1, 1.8, 0): error (0.2,0,0); fused error (0,0,0.1).
  auto t1 = truth({2, 1, 0}, 0b11);
  r.tick(1, {{fused(true, {2, 1, 0.1}, t1)}, {est(true, {2, 0.9, 0.05}, t1), est(true, {1, 1.8, 0}, t1)}});
  // tick 2: truth (3,1,0), nobody sees; k0 still predicts: error (0,0,0.3); fused invalid.
  auto t2 = truth({3, 1, 0}, 0);
  r.tick(2, {{fused(false, z, t2)}, {est(true, {3, 1, 0.3}, t2), est(false, z, t2)}});
  // tick 3: no truth: ignored.
  r.tick(3, {{fused(true, {9, 9, 9}, nullptr)}, {est(true, {9, 9, 9}, nullptr), est(true, {9, 9, 9}, nullptr)}});
  // tick 4: truth, k1 sees, nobody estimates.
  auto t4 = truth({3, 2, 0}, 0b10);
  r.tick(4, {{fused(false, z, t4)}, {est(false, z, t4), est(false, z, t4)}});
  r.finish();

  std::ifstream in(dir.path() / "accuracy_rf.json");
  ASSERT_TRUE(in.good());
  const auto j = nlohmann::json::parse(in);
  EXPECT_EQ(j.at("ticks_with_truth"), 4);
  EXPECT_EQ(j.at("ticks_visible"), 3);
  const auto& k0 = j.at("results").at("k0");
  EXPECT_EQ(k0.at("ticks_estimated"), 3);
  EXPECT_NEAR(k0.at("rms_x").get<double>(), std::sqrt(0.01 / 3), 1e-12);
  EXPECT_NEAR(k0.at("rms_y").get<double>(), std::sqrt(0.01 / 3), 1e-12);
  EXPECT_NEAR(k0.at("rms_z").get<double>(), std::sqrt((0.0025 + 0.09) / 3), 1e-12);
  EXPECT_NEAR(k0.at("rms_overall").get<double>(), std::sqrt((0.01 + 0.01 + 0.0925) / 3), 1e-12);
  EXPECT_NEAR(k0.at("tracked_fraction").get<double>(), 2.0 / 3, 1e-12);
  EXPECT_NEAR(k0.at("tracked_fraction_own_view").get<double>(), 1.0, 1e-12);
  const auto& k1 = j.at("results").at("k1");
  EXPECT_EQ(k1.at("ticks_estimated"), 1);
  EXPECT_NEAR(k1.at("rms_x").get<double>(), 0.2, 1e-12);
  EXPECT_NEAR(k1.at("rms_y").get<double>(), 0.0, 1e-12);
  EXPECT_NEAR(k1.at("rms_overall").get<double>(), 0.2, 1e-12);
  EXPECT_NEAR(k1.at("tracked_fraction").get<double>(), 1.0 / 3, 1e-12);
  EXPECT_NEAR(k1.at("tracked_fraction_own_view").get<double>(), 0.5, 1e-12);
  const auto& f = j.at("results").at("fused");
  EXPECT_EQ(f.at("ticks_estimated"), 2);
  EXPECT_NEAR(f.at("rms_x").get<double>(), 0.0, 1e-12);
  EXPECT_NEAR(f.at("rms_y").get<double>(), std::sqrt(0.04 / 2), 1e-12);
  EXPECT_NEAR(f.at("rms_z").get<double>(), std::sqrt(0.01 / 2), 1e-12);
  EXPECT_NEAR(f.at("rms_overall").get<double>(), std::sqrt(0.05 / 2), 1e-12);
  EXPECT_NEAR(f.at("tracked_fraction").get<double>(), 2.0 / 3, 1e-12);
  EXPECT_NEAR(f.at("tracked_fraction_all").get<double>(), 0.5, 1e-12);

  std::ifstream md_in(dir.path() / "accuracy_rf.md");
  std::stringstream md;
  md << md_in.rdbuf();
  EXPECT_NE(md.str().find("| rf RMS (m) | k0 | k1 | fused |\n|---|---|---|---|\n"), std::string::npos) << md.str();
  EXPECT_NE(md.str().find("| X | 0.0577 | 0.2000 | 0.0000 |"), std::string::npos) << md.str();
  EXPECT_NE(md.str().find("| Overall (X,Y,Z) | 0.193649 | 0.200000 | 0.158114 |"), std::string::npos) << md.str();
}

TEST(EvalAccuracyStage, OffTargetTicksAndTheirLongestRunByHand) {
  // k0 measures at each tick; its measurements are 0.02, 0.5, 0.3, 0.02, 0.4 m from the truth:
  // three beyond 0.1 m, the longest run two. The fused estimate is "measured" 0.2 m off once,
  // and coasting 1 m off once (not a measurement: not counted).
  TempDir dir;
  StageRunner r(plugin_registry(kLib), "eval.accuracy", {{"label", "rf"}}, rig2(), -1, dir.path());
  const double miss[] = {0.02, 0.5, 0.3, 0.02, 0.4};
  for (int k = 0; k < 5; ++k) {
    auto t = truth({1, 1, 0}, 0b01);
    auto e = std::make_shared<TrackEstimate>();
    e->valid = e->measured = true;
    e->x.head<3>() = Eigen::Vector3d(1, 1, 0);
    e->measurement = Eigen::Vector3d(1 + miss[k], 1, 0);  // k0's frame is the world's
    e->truth = t;
    auto f = std::make_shared<FusedEstimate>();
    f->valid = true;
    f->status = k == 3 ? TrackStatus::kCoasting : TrackStatus::kMeasured;
    f->position = Eigen::Vector3d(1, 1, k == 1 ? 0.2 : (k == 3 ? 1.0 : 0.0));
    f->truth = t;
    r.tick(static_cast<std::uint64_t>(k), {{f}, {e, est(false, Eigen::Vector3d::Zero(), t)}});
  }
  r.finish();
  std::ifstream in(dir.path() / "accuracy_rf.json");
  const auto j = nlohmann::json::parse(in);
  const auto& k0 = j.at("results").at("k0");
  EXPECT_EQ(k0.at("off_target_ticks"), 3);
  EXPECT_EQ(k0.at("off_target_longest_run"), 2);
  EXPECT_EQ(j.at("results").at("k1").at("off_target_ticks"), 0);
  const auto& fu = j.at("results").at("fused");
  EXPECT_EQ(fu.at("off_target_ticks"), 1);
  EXPECT_EQ(fu.at("off_target_longest_run"), 1);
}

TEST(EvalAccuracyStage, NeesAndMeasuredAndCoastingTicksByHand) {
  TempDir dir;
  StageRunner r(plugin_registry(kLib), "eval.accuracy", {{"label", "u"}}, rig2(), -1, dir.path());
  // Fused: error 0.01 m along x on every tick. P = s^2 I gives NEES = 1e-4 / s^2:
  //   ticks 0-5 measured, s = 0.01 -> NEES 1 (within 7.8147);
  //   ticks 6-7 coasting, s = 0.003 -> NEES 11.11 (outside); error 0.02 on tick 7 -> NEES 44.4;
  //   tick 8 coasting, P not positive definite -> counted outside.
  // k1 (camera frame = world rotated): measured ticks 0-7, error (0, 0.03, 0) in the world,
  // camera P = diag(1e-4, 4e-4, 1e-4): in the world R P R^T = diag(4e-4, 1e-4, 1e-4), so NEES =
  // 9e-4 / 1e-4 = 9 (outside); tick 8 not measured (coasting), error 0.05.
  const auto fused_at = [](double err, double s, TrackStatus status, std::shared_ptr<const GroundTruth> t) {
    auto f = std::make_shared<FusedEstimate>();
    f->valid = true;
    f->status = status;
    f->position = t->position + Eigen::Vector3d(err, 0, 0);
    f->P = s * s * Eigen::Matrix3d::Identity();
    f->truth = std::move(t);
    return f;
  };
  for (int k = 0; k < 9; ++k) {
    auto t = truth({2, 1, 0}, 0b10);
    std::shared_ptr<FusedEstimate> f;
    if (k < 6)
      f = fused_at(0.01, 0.01, TrackStatus::kMeasured, t);
    else if (k < 8)
      f = fused_at(k == 7 ? 0.02 : 0.01, 0.003, TrackStatus::kCoasting, t);
    else {
      f = fused_at(0.01, 0.01, TrackStatus::kCoasting, t);
      f->P(2, 2) = -1.0;
    }
    // k1 at (4,0,0) turned 90 degrees: world (2, 1 + e, 0) is camera R^T (w - T) = (1 + e, 2, 0).
    const double e1 = k < 8 ? 0.03 : 0.05;
    auto c1 = std::make_shared<TrackEstimate>();
    c1->valid = true;
    c1->measured = k < 8;
    c1->x.head<3>() = Eigen::Vector3d(1 + e1, 2, 0);
    c1->P.topLeftCorner<3, 3>() = Eigen::Vector3d(1e-4, 4e-4, 1e-4).asDiagonal();
    c1->truth = t;
    r.tick(static_cast<std::uint64_t>(k), {{f}, {est(false, Eigen::Vector3d::Zero(), t), c1}});
  }
  r.finish();
  std::ifstream in(dir.path() / "accuracy_u.json");
  const auto j = nlohmann::json::parse(in);
  const auto& f = j.at("results").at("fused");
  EXPECT_NEAR(f.at("nees_within_95").get<double>(), 6.0 / 9.0, 1e-12);
  EXPECT_NEAR(f.at("nees_mean").get<double>(), (6 * 1.0 + 1e-4 / 9e-6 + 4e-4 / 9e-6) / 8.0, 1e-9);  // 8 with a P
  EXPECT_EQ(f.at("ticks_measured"), 6);
  EXPECT_EQ(f.at("ticks_coasting"), 3);
  EXPECT_NEAR(f.at("rms_measured").get<double>(), 0.01, 1e-12);
  EXPECT_NEAR(f.at("rms_coasting").get<double>(), std::sqrt((1e-4 + 4e-4 + 1e-4) / 3), 1e-12);
  EXPECT_NEAR(f.at("tracked_fraction_consistent").get<double>(), 6.0 / 9.0, 1e-12);
  // Beyond 3 sigma on an axis: ticks 6-7 (0.01 and 0.02 > 3 x 0.003) and tick 8 (a negative
  // variance), all three of them coasting.
  EXPECT_NEAR(f.at("beyond_3sigma").get<double>(), 3.0 / 9.0, 1e-12);
  EXPECT_NEAR(f.at("beyond_3sigma_coasting").get<double>(), 1.0, 1e-12);
  const auto& k1 = j.at("results").at("k1");
  EXPECT_TRUE(k1.at("beyond_3sigma_coasting").is_null());  // its coasting tick is not compared
  EXPECT_EQ(k1.at("ticks_estimated"), 8);  // measured ticks only (the default)
  EXPECT_NEAR(k1.at("nees_within_95").get<double>(), 0.0, 1e-12);
  EXPECT_NEAR(k1.at("nees_mean").get<double>(), 9.0, 1e-9);
  EXPECT_EQ(k1.at("ticks_coasting"), 1);
  EXPECT_NEAR(k1.at("rms_coasting").get<double>(), 0.05, 1e-12);
  EXPECT_NEAR(k1.at("rms_measured").get<double>(), 0.03, 1e-12);
  std::ifstream md_in(dir.path() / "accuracy_u.md");
  std::stringstream md;
  md << md_in.rdbuf();
  EXPECT_NE(md.str().find("| NEES within 95% bound | - | 0.000 | 0.667 |"), std::string::npos) << md.str();
  EXPECT_NE(md.str().find("| beyond 3 sigma on an axis | - |"), std::string::npos) << md.str();
}

// The three-sigma test of rgbdflow/chi_square.hpp by hand, and its rate for a consistent
// covariance: per axis the two-sided 3-sigma tail is erfc(3 / sqrt 2) = 0.27%, so at most 0.81%.
TEST(ThreeSigma, PerAxisByHandAndTheGaussianRate) {
  const Eigen::Matrix3d P = Eigen::Vector3d(1e-4, 4e-4, 9e-4).asDiagonal();  // sigmas 1, 2, 3 cm
  EXPECT_FALSE(beyond_three_sigma({0.029, 0.059, 0.089}, P));
  EXPECT_TRUE(beyond_three_sigma({0.031, 0, 0}, P));
  EXPECT_TRUE(beyond_three_sigma({0, -0.061, 0}, P));
  EXPECT_TRUE(beyond_three_sigma({0, 0, 0.091}, P));
  Eigen::Matrix3d bad = P;
  bad(1, 1) = 0;
  EXPECT_TRUE(beyond_three_sigma(Eigen::Vector3d::Zero(), bad));
  bad(1, 1) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_TRUE(beyond_three_sigma(Eigen::Vector3d::Zero(), bad));
  std::mt19937 rng(3);
  std::normal_distribution<double> n01;
  const Eigen::Matrix3d L = (Eigen::Matrix3d() << 0.01, 0, 0, 0.004, 0.02, 0, -0.01, 0.005, 0.03).finished();
  const Eigen::Matrix3d C = L * L.transpose();
  int beyond = 0;
  const int n = 400000;
  for (int i = 0; i < n; ++i) beyond += beyond_three_sigma(L * Eigen::Vector3d(n01(rng), n01(rng), n01(rng)), C);
  const double per_axis = std::erfc(3.0 / std::sqrt(2.0));
  // Correlated axes: between one axis' tail and the sum of the three (the union bound).
  EXPECT_GT(static_cast<double>(beyond) / n, per_axis);
  EXPECT_LT(static_cast<double>(beyond) / n, 3 * per_axis);
}

TEST(EvalAccuracyStage, MeasuredTicksOnlyByDefaultForCameras) {
  // The same k0 track as above, but its tick-2 estimate is a prediction (no measurement): by
  // default per-camera errors count measured ticks only, so raw and filtered rows compare alike.
  TempDir dir;
  StageRunner r(plugin_registry(kLib), "eval.accuracy", {{"label", "m"}}, rig2(), -1, dir.path());
  const Eigen::Vector3d z = Eigen::Vector3d::Zero();
  auto t0 = truth({1, 1, 0}, 0b01);
  r.tick(0, {{fused(true, {1, 1.2, 0}, t0)}, {est(true, {1.1, 1, 0}, t0), est(false, z, t0)}});
  auto t1 = truth({2, 1, 0}, 0b11);
  r.tick(1, {{fused(true, {2, 1, 0.1}, t1)}, {est(true, {2, 0.9, 0.05}, t1), est(true, {1, 1.8, 0}, t1)}});
  auto t2 = truth({3, 1, 0}, 0);
  r.tick(2, {{fused(false, z, t2)}, {est(true, {3, 1, 0.3}, t2, /*measured=*/false), est(false, z, t2)}});
  r.finish();
  std::ifstream in(dir.path() / "accuracy_m.json");
  const auto j = nlohmann::json::parse(in);
  const auto& k0 = j.at("results").at("k0");
  EXPECT_EQ(k0.at("ticks_estimated"), 2);
  EXPECT_NEAR(k0.at("rms_x").get<double>(), std::sqrt(0.01 / 2), 1e-12);
  EXPECT_NEAR(k0.at("rms_z").get<double>(), std::sqrt(0.0025 / 2), 1e-12);
  // Tracked fractions still count the predicted tick (k0 valid on both visible ticks).
  EXPECT_NEAR(k0.at("tracked_fraction").get<double>(), 1.0, 1e-12);
}

TEST(EvalAccuracyStage, NoTruthGivesNulls) {
  TempDir dir;
  StageRunner r(plugin_registry(kLib), "eval.accuracy", nlohmann::json::object(), rig2(), -1, dir.path());
  r.tick(0, {{}, {est(true, {1, 1, 1}, nullptr), est(false, {}, nullptr)}});
  r.finish();
  const auto j = nlohmann::json::parse(std::ifstream(dir.path() / "accuracy_run.json"));
  EXPECT_TRUE(j.at("results").at("k0").at("rms_x").is_null());
  EXPECT_TRUE(j.at("results").at("k0").at("tracked_fraction").is_null());
  EXPECT_FALSE(j.at("results").contains("fused"));  // fused port unconnected
}

}  // namespace
}  // namespace rgbdflow::testing

// Stage tests of fusion.ci, fusion.naive and fusion.nearest_camera (plugin library as built):
// two cameras with known world poses, estimates in their camera frames, fused world positions
// computed by hand; a third camera without estimate.
#include "plugin_registry.hpp"

#include <rgbdflow/testing/stage_runner.hpp>

#include <rgbdflow/messages.hpp>

#include <gtest/gtest.h>

namespace rgbdflow::testing {
namespace {

constexpr const char* kLib = "librgbdflow-fusion.so";

// k0 at the origin with the world axes; k1 at (4, 0, 0) turned 90 degrees about z (world z up);
// k2 anywhere (never has an estimate).
std::shared_ptr<const Rig> rig3() {
  return make_rig(R"({"name": "t", "cameras": [)" + camera_json("k0", "[[1,0,0],[0,1,0],[0,0,1]]", "[0,0,0]") + "," +
                  camera_json("k1", "[[0,-1,0],[1,0,0],[0,0,1]]", "[4,0,0]") + "," +
                  camera_json("k2", "[[1,0,0],[0,1,0],[0,0,1]]", "[0,4,0]") + "]}");
}

std::shared_ptr<TrackEstimate> estimate(const Eigen::Vector3d& x, const Eigen::Vector3d& pdiag, double distance,
                                        std::shared_ptr<const GroundTruth> truth = nullptr) {
  auto e = std::make_shared<TrackEstimate>();
  e->valid = true;
  e->measured = true;  // a filter's output on a tick it measured
  e->x.head<3>() = x;
  e->P.setIdentity();
  e->P.topLeftCorner<3, 3>() = pdiag.asDiagonal();
  e->distance = distance;
  e->truth = std::move(truth);
  e->stamp = 1.5;
  return e;
}

// World estimates x1 = (1,2,3), P1 = diag(4,5,6) (from k0) and x2 = (4,5,6), P2 = diag(7,8,9):
// in k1's frame x2 = R^T (x2 - T) = (5, 0, 6) and P2 = R^T diag(7,8,9) R = diag(8,7,9).
std::vector<std::vector<MessagePtr>> two_estimates(double z1, double z2, std::shared_ptr<const GroundTruth> truth) {
  auto invalid = std::make_shared<TrackEstimate>();
  return {{estimate({1, 2, 3}, {4, 5, 6}, z1, truth), estimate({5, 0, 6}, {8, 7, 9}, z2), invalid}};
}

std::shared_ptr<const FusedEstimate> fused(const std::vector<MessagePtr>& out) {
  return std::static_pointer_cast<const FusedEstimate>(out.at(0));
}

TEST(FusionCiStage, ImprovedFastGivesTheReferenceWorldPosition) {
  StageRunner r(plugin_registry(kLib), "fusion.ci", {{"rule", "improved_fast"}, {"covariance", "intersection"}},
                rig3());
  auto truth = std::make_shared<GroundTruth>();
  auto f = fused(r.tick(0, two_estimates(3, 4, truth)));
  ASSERT_TRUE(f->valid);
  EXPECT_EQ(f->truth, truth);
  EXPECT_DOUBLE_EQ(f->stamp, 1.5);
  EXPECT_EQ(f->cameras_used, 2);
  ASSERT_EQ(f->weights.size(), 3u);
  // docs/algorithms.md §6 reference values.
  EXPECT_NEAR(f->weights[0], 0.5895104895104895, 1e-12);
  EXPECT_NEAR(f->weights[0] + f->weights[1], 1.0, 1e-12);
  EXPECT_EQ(f->weights[2], 0.0);
  EXPECT_NEAR(f->position.x(), 1.85392169, 1e-8);
  EXPECT_NEAR(f->position.y(), 2.90970142, 1e-8);
  EXPECT_NEAR(f->position.z(), 3.95112071, 1e-8);
  EXPECT_NEAR(f->P(0, 0), 4.85392169, 1e-8);
  EXPECT_NEAR(f->P(1, 1), 5.90970142, 1e-8);
  EXPECT_NEAR(f->P(2, 2), 6.95112071, 1e-8);
  // Orientation of the heaviest camera (k0, identity rotation): identity.
  EXPECT_NEAR(f->orientation.angularDistance(Eigen::Quaterniond::Identity()), 0.0, 1e-12);
}

TEST(FusionCiStage, PkzWeightsByHand) {
  StageRunner r(plugin_registry(kLib), "fusion.ci", nlohmann::json::object(), rig3());  // default rule pkz
  StageRunner ri(plugin_registry(kLib), "fusion.ci", {{"covariance", "intersection"}}, rig3());
  auto f = fused(r.tick(0, two_estimates(1, 2, nullptr)));
  auto fi = fused(ri.tick(0, two_estimates(1, 2, nullptr)));
  // s1 = tr(P1) + tr(K1) + Z1 = 15 + 0 + 1, s2 = 24 + 0 + 2, S = 42, N = 2:
  // w_n = (S - s_n) / ((N - 1) S): w1 = 26/42, w2 = 16/42.
  const double w1 = 26.0 / 42, w2 = 16.0 / 42;
  EXPECT_NEAR(f->weights[0], w1, 1e-12);
  EXPECT_NEAR(f->weights[1], w2, 1e-12);
  const double a[] = {4, 5, 6}, b[] = {7, 8, 9}, x1[] = {1, 2, 3}, x2[] = {4, 5, 6};
  for (int i = 0; i < 3; ++i) {
    const double p = 1.0 / (w1 / a[i] + w2 / b[i]);  // diagonal CI per axis
    EXPECT_NEAR(f->position(i), p * (w1 * x1[i] / a[i] + w2 * x2[i] / b[i]), 1e-12) << i;
    EXPECT_NEAR(fi->position(i), f->position(i), 1e-12) << i;
    EXPECT_NEAR(fi->P(i, i), p, 1e-12) << i;  // CI's own
    // The default (split) with every estimate's measurement_share 1, all its own: independent
    // errors, x = g1 x1 + g2 x2 with g_n = p w_n / P_n, so var = g1^2 a + g2^2 b.
    const double g1 = p * w1 / a[i], g2 = p * w2 / b[i];
    EXPECT_NEAR(f->P(i, i), g1 * g1 * a[i] + g2 * g2 * b[i], 1e-12) << i;
  }
}

TEST(FusionCiStage, TheMotionsShareOfEachTrackIsFusedAsShared) {
  // measurement_share 0.5 (k0) and 0.25 (k1): shared parts S1 = 0.5 a, S2 = 0.75 b per world axis
  // (k1's diag(8, 7, 9) is diag(7, 8, 9) in the world), the rest the camera's own, so per axis
  // var = g1^2 (S1 / w1 + a - S1) + g2^2 (S2 / w2 + b - S2); "independent" ignores the shares.
  StageRunner r(plugin_registry(kLib), "fusion.ci", nlohmann::json::object(), rig3());
  StageRunner rind(plugin_registry(kLib), "fusion.ci", {{"covariance", "independent"}}, rig3());
  auto in = two_estimates(1, 2, nullptr);
  std::const_pointer_cast<TrackEstimate>(std::static_pointer_cast<const TrackEstimate>(in[0][0]))->measurement_share =
      0.5;
  std::const_pointer_cast<TrackEstimate>(std::static_pointer_cast<const TrackEstimate>(in[0][1]))->measurement_share =
      0.25;
  const auto f = fused(r.tick(0, in)), find = fused(rind.tick(0, in));
  const double w1 = 26.0 / 42, w2 = 16.0 / 42;
  const double a[] = {4, 5, 6}, b[] = {7, 8, 9};
  for (int i = 0; i < 3; ++i) {
    const double p = 1.0 / (w1 / a[i] + w2 / b[i]);
    const double g1 = p * w1 / a[i], g2 = p * w2 / b[i];
    const double s1 = 0.5 * a[i], s2 = 0.75 * b[i];
    EXPECT_NEAR(f->P(i, i), g1 * g1 * (s1 / w1 + a[i] - s1) + g2 * g2 * (s2 / w2 + b[i] - s2), 1e-12) << i;
    EXPECT_NEAR(find->P(i, i), g1 * g1 * a[i] + g2 * g2 * b[i], 1e-12) << i;
    EXPECT_NEAR(f->position(i), find->position(i), 1e-15) << i;  // the mean does not change
  }
}

TEST(FusionCiStage, PredictionOnlyTicksReportTheIntersectionBound) {
  // Coasting tracks extrapolate the same motion, so their errors are shared: CI's own P.
  StageRunner r(plugin_registry(kLib), "fusion.ci", {{"max_sigma_m", 10.0}}, rig3());
  StageRunner ri(plugin_registry(kLib), "fusion.ci", {{"covariance", "intersection"}, {"max_sigma_m", 10.0}}, rig3());
  auto coasting = two_estimates(1, 2, nullptr);
  for (auto& m : coasting[0])
    std::const_pointer_cast<TrackEstimate>(std::static_pointer_cast<const TrackEstimate>(m))->measured = false;
  r.tick(0, two_estimates(1, 2, nullptr));  // measured first: the track starts
  ri.tick(0, two_estimates(1, 2, nullptr));
  const auto f = fused(r.tick(1, coasting)), fi = fused(ri.tick(1, coasting));
  ASSERT_EQ(f->status, TrackStatus::kCoasting);
  EXPECT_TRUE(f->P.isApprox(fi->P, 1e-12));
  // On a measured tick the two differ: the independent one is smaller.
  const auto m = fused(r.tick(2, two_estimates(1, 2, nullptr))), mi = fused(ri.tick(2, two_estimates(1, 2, nullptr)));
  EXPECT_LT(m->P.trace(), mi->P.trace());
}

TEST(FusionCiStage, TheRigsExtrinsicUncertaintyWidensEachCamera) {
  // One camera at the origin, known to 1 cm per axis and 1 degree per axis; a point 2 m ahead
  // along z: translation adds 1e-4 on every axis, rotation (2 m lever arm) 4 r^2 on x and y.
  const auto rig =
      make_rig(R"({"name": "t", "cameras": [)" + camera_json("k0", "[[1,0,0],[0,1,0],[0,0,1]]", "[0,0,0]") + "]}");
  nlohmann::json doc = rig->raw;
  doc["cameras"][0]["camera_to_world_uncertainty"] = {{"sigma_rotation_deg", 1.0}, {"sigma_translation_m", 0.01}};
  const auto uncertain = std::make_shared<const Rig>(parse_rig(doc, "t.json"));
  StageRunner r(plugin_registry(kLib), "fusion.ci", nlohmann::json::object(), uncertain);
  const auto f = fused(r.tick(0, {{estimate({0, 0, 2}, {1e-6, 1e-6, 1e-6}, 2.0)}}));
  ASSERT_TRUE(f->valid);
  const double rad = M_PI / 180.0;
  EXPECT_NEAR(f->P(0, 0), 1e-6 + 1e-4 + 4 * rad * rad, 1e-12);
  EXPECT_NEAR(f->P(1, 1), 1e-6 + 1e-4 + 4 * rad * rad, 1e-12);
  EXPECT_NEAR(f->P(2, 2), 1e-6 + 1e-4, 1e-12);
}

TEST(FusionNaiveStage, SumsInformation) {
  StageRunner r(plugin_registry(kLib), "fusion.naive", nlohmann::json::object(), rig3());
  auto f = fused(r.tick(0, two_estimates(1, 2, nullptr)));
  const double a[] = {4, 5, 6}, b[] = {7, 8, 9}, x1[] = {1, 2, 3}, x2[] = {4, 5, 6};
  for (int i = 0; i < 3; ++i) {
    const double p = 1.0 / (1 / a[i] + 1 / b[i]);
    EXPECT_NEAR(f->position(i), p * (x1[i] / a[i] + x2[i] / b[i]), 1e-12);
    EXPECT_NEAR(f->P(i, i), p, 1e-12);
  }
  EXPECT_EQ(f->weights, (std::vector<double>{1, 1, 0}));
}

TEST(FusionNearestCameraStage, TakesTheNearestCameraInTheWorldFrame) {
  StageRunner r(plugin_registry(kLib), "fusion.nearest_camera", nlohmann::json::object(), rig3());
  auto f = fused(r.tick(0, two_estimates(3, 1, nullptr)));
  EXPECT_TRUE(f->position.isApprox(Eigen::Vector3d(4, 5, 6), 1e-12));
  EXPECT_TRUE(f->P.isApprox(Eigen::Vector3d(7, 8, 9).asDiagonal().toDenseMatrix(), 1e-12));
  EXPECT_EQ(f->weights, (std::vector<double>{0, 1, 0}));
  // k1's (identity) camera-frame orientation moved into the world: 90 degrees about z.
  const Eigen::Quaterniond expected(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()));
  EXPECT_NEAR(f->orientation.angularDistance(expected), 0.0, 1e-12);
}

TEST(FusionCiStage, NoCameraGivesInvalidAndHoldLastCarriesThePosition) {
  auto none = [] {
    std::vector<MessagePtr> v;
    for (int c = 0; c < 3; ++c) v.push_back(std::make_shared<TrackEstimate>());
    return std::vector<std::vector<MessagePtr>>{v};
  };
  StageRunner plain(plugin_registry(kLib), "fusion.ci", nlohmann::json::object(), rig3());
  auto f = fused(plain.tick(0, none()));
  EXPECT_FALSE(f->valid);
  EXPECT_EQ(f->weights, (std::vector<double>{0, 0, 0}));
  EXPECT_EQ(f->cameras_used, 0);

  StageRunner hold(plugin_registry(kLib), "fusion.ci", {{"rule", "improved_fast"}, {"hold_last", true}}, rig3());
  const Eigen::Vector3d first = fused(hold.tick(0, two_estimates(1, 2, nullptr)))->position;
  f = fused(hold.tick(1, none()));
  EXPECT_FALSE(f->valid);
  EXPECT_TRUE(f->position.isApprox(first));
  EXPECT_NEAR(f->position.x(), 1.85392169, 1e-8);
}

// One estimate from k0 (the others have none) at `stamp`, measured or not, position sigma s.
std::vector<std::vector<MessagePtr>> one_estimate(double stamp, bool measured, double s) {
  auto e = estimate({1, 2, 3}, Eigen::Vector3d::Constant(s * s), 3.7);
  e->stamp = stamp;
  e->measured = measured;
  return {{e, std::make_shared<TrackEstimate>(), std::make_shared<TrackEstimate>()}};
}

TEST(FusionCiStage, CoastingIsReportedUntilMaxCoastThenLostUntilAMeasurement) {
  StageRunner r(plugin_registry(kLib), "fusion.ci", {{"max_coast_s", 0.5}, {"max_sigma_m", 1.0}}, rig3());
  auto f = fused(r.tick(0, one_estimate(10.0, true, 0.01)));
  EXPECT_TRUE(f->valid);
  EXPECT_EQ(f->status, TrackStatus::kMeasured);
  EXPECT_EQ(f->coast_s, 0.0);
  for (const auto& [tick, stamp] : std::vector<std::pair<int, double>>{{1, 10.2}, {2, 10.5}}) {
    f = fused(r.tick(static_cast<std::uint64_t>(tick), one_estimate(stamp, false, 0.01)));
    EXPECT_TRUE(f->valid) << tick;
    EXPECT_EQ(f->status, TrackStatus::kCoasting);
    EXPECT_NEAR(f->coast_s, stamp - 10.0, 1e-12);
  }
  f = fused(r.tick(3, one_estimate(10.6, false, 0.01)));  // 0.6 s > max_coast_s
  EXPECT_FALSE(f->valid);
  EXPECT_EQ(f->status, TrackStatus::kLost);
  f = fused(r.tick(4, one_estimate(10.7, false, 0.01)));  // still predicted: stays lost
  EXPECT_FALSE(f->valid);
  f = fused(r.tick(5, one_estimate(10.8, true, 0.01)));  // a camera measures again
  EXPECT_TRUE(f->valid);
  EXPECT_EQ(f->status, TrackStatus::kMeasured);
}

TEST(FusionCiStage, LostWhenThePositionSigmaPassesMaxSigma) {
  StageRunner r(plugin_registry(kLib), "fusion.ci", {{"max_coast_s", 10.0}, {"max_sigma_m", 0.05}}, rig3());
  EXPECT_TRUE(fused(r.tick(0, one_estimate(1.0, true, 0.01)))->valid);
  auto f = fused(r.tick(1, one_estimate(1.1, false, 0.049)));
  EXPECT_EQ(f->status, TrackStatus::kCoasting);
  f = fused(r.tick(2, one_estimate(1.2, false, 0.051)));
  EXPECT_EQ(f->status, TrackStatus::kLost);
  EXPECT_FALSE(f->valid);
}

TEST(FusionCiStage, UnknownRuleIsRejected) {
  try {
    StageRunner r(plugin_registry(kLib), "fusion.ci", {{"rule", "pkzz"}}, rig3());
    FAIL() << "no error";
  } catch (const InputError& e) {
    ASSERT_FALSE(e.problems().empty());
    EXPECT_NE(e.problems()[0].to_string().find("/nodes/0/params/rule"), std::string::npos);
  }
}

}  // namespace
}  // namespace rgbdflow::testing

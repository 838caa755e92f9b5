// Stage tests of filters.robust_hinf, filters.kalman and filters.none (plugin library as built),
// against hand-derived numbers, a KF written directly from the equations, and ground truth.
#include "plugin_registry.hpp"

#include <rgbdflow/testing/stage_runner.hpp>

#include <rgbdflow/messages.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace rgbdflow::testing {
namespace {

constexpr const char* kLib = "librgbdflow-filters.so";
constexpr double kDt = 1.0 / 30.0;

std::shared_ptr<const Rig> one_camera_rig() {
  return make_rig(R"({"name": "t", "cameras": [{"id": "k0", "ir": {"fx": 580, "fy": 580, "cx": 320, "cy": 240},
      "camera_to_world": {"R": [[1,0,0],[0,1,0],[0,0,1]], "T": [0,0,0]},
      "depth_correction": {"coefficients": [], "residual_covariance": [[1e-4,0,0],[0,2e-4,0],[0,0,3e-4]]}}]})");
}

std::shared_ptr<PoseMeasurement> pose(const Eigen::Vector3d* p, double stamp = 0) {
  auto m = std::make_shared<PoseMeasurement>();
  m->stamp = stamp;
  if (p) {
    m->valid = true;
    m->position = *p;
  }
  return m;
}

std::shared_ptr<const TrackEstimate> run1(StageRunner& r, std::uint64_t t, const Eigen::Vector3d* p) {
  auto out = r.tick(t, {{pose(p, t * kDt)}});
  return std::static_pointer_cast<const TrackEstimate>(out.at(0));
}

TEST(FilterNoneStage, PassesTheMeasurementWithTheDepthModelCovariance) {
  StageRunner r(plugin_registry(kLib), "filters.none", nlohmann::json::object(), one_camera_rig(), 0);
  auto truth = std::make_shared<GroundTruth>();
  auto m = std::make_shared<PoseMeasurement>();
  m->valid = true;
  m->position = {0, 0, 2};
  m->rotation = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitY()).toRotationMatrix();
  m->truth = truth;
  auto e = std::static_pointer_cast<const TrackEstimate>(r.tick(0, {{m}}).at(0));
  ASSERT_TRUE(e->valid);
  EXPECT_TRUE(e->measured);
  EXPECT_EQ(e->truth, truth);
  EXPECT_TRUE(e->x.head<3>().isApprox(Eigen::Vector3d(0, 0, 2)));
  EXPECT_TRUE(e->x.tail<3>().isZero());
  EXPECT_TRUE(e->rotation.isApprox(m->rotation));
  EXPECT_DOUBLE_EQ(e->distance, 2.0);
  EXPECT_DOUBLE_EQ(e->K(1, 1), 2e-4);
  // Depth model at z = 2 m on the axis: axial 1.425e-3 * 4 = 5.7 mm; lateral 2 * 0.5 / 580 =
  // 1.72 mm, raised to the 2 mm floor.
  EXPECT_NEAR(e->P(2, 2), 0.0057 * 0.0057, 1e-12);
  EXPECT_NEAR(e->P(0, 0), 0.002 * 0.002, 1e-12);
  EXPECT_NEAR(e->P(1, 1), 0.002 * 0.002, 1e-12);
  EXPECT_NEAR(e->P(0, 2), 0.0, 1e-15);
  EXPECT_NEAR(e->P(3, 3), 0.25, 1e-12);  // init_velocity_sigma 0.5 m/s
  auto none = run1(r, 1, nullptr);
  EXPECT_FALSE(none->valid);
  EXPECT_FALSE(none->measured);
}

TEST(FilterNoneStage, DepthModelAlongAnOffAxisRay) {
  StageRunner r(plugin_registry(kLib), "filters.none", {{"sigma_floor", 0.0}}, one_camera_rig(), 0);
  const Eigen::Vector3d p(1, 0, 2);
  auto e = run1(r, 0, &p);
  const Eigen::Vector3d u = p.normalized();
  const double sa = 1.425e-3 * 4, sl = 2 * 0.5 / 580;
  // Variance along the ray is sa^2, across it sl^2.
  const Eigen::Matrix3d P = e->P.topLeftCorner<3, 3>();
  EXPECT_NEAR(u.dot(P * u), sa * sa, 1e-12);
  EXPECT_NEAR(Eigen::Vector3d::UnitY().dot(P * Eigen::Vector3d::UnitY()), sl * sl, 1e-12);
}

// The incidence factor (track_filter.hpp): a camera looking level (its y axis the world's down),
// so the world's vertical in the camera frame is (0, -1, 0). A point 30 degrees above the optical
// axis is seen at cos i = 0.5: sigma_axial = 1.425e-3 z^2 / 0.5^k; one on the axis at cos i = 0,
// floored at 0.1. k = 0 leaves the depth model as it was.
TEST(FilterNoneStage, AxialSigmaGrowsWithTheMarkersIncidence) {
  const auto level =
      make_rig(R"({"name": "t", "cameras": [{"id": "k0", "ir": {"fx": 580, "fy": 580, "cx": 320, "cy": 240},
      "camera_to_world": {"R": [[1,0,0],[0,0,1],[0,-1,0]], "T": [0,0,1]}}]})");
  for (double k : {0.0, 1.0, 2.0}) {
    StageRunner r(plugin_registry(kLib), "filters.none", {{"sigma_floor", 0.0}, {"incidence_exponent", k}}, level, 0);
    const double z = 1.5 * std::sqrt(3.0);  // the point at 3 m, 30 degrees above the axis
    const Eigen::Vector3d p(0, -1.5, z);
    auto e = run1(r, 0, &p);
    const Eigen::Vector3d u = p.normalized();
    const double sa = 1.425e-3 * z * z * std::pow(0.5, -k);
    EXPECT_NEAR(u.dot(e->P.topLeftCorner<3, 3>() * u), sa * sa, 1e-12 * (1 + sa * sa)) << k;
    const Eigen::Vector3d q(0, 0, 3);
    auto f = run1(r, 1, &q);
    const double sq = 1.425e-3 * 9 * std::pow(0.1, -k);
    EXPECT_NEAR(f->P(2, 2), sq * sq, 1e-12 * (1 + sq * sq)) << k;
  }
}

// A KF written directly from the textbook equations (not the library's Joseph form).
struct ReferenceKf {
  Eigen::Matrix<double, 6, 6> F, Q, P;
  Eigen::Matrix<double, 6, 1> x;
  Eigen::Matrix3d R;
  ReferenceKf(double q, double sigma, const Eigen::Vector3d& p0, double sp, double sv) {
    F.setIdentity();
    F.block<3, 3>(0, 3) = kDt * Eigen::Matrix3d::Identity();
    Q.setZero();
    for (int i = 0; i < 3; ++i) {
      Q(i, i) = q * kDt * kDt * kDt / 3;
      Q(i, i + 3) = Q(i + 3, i) = q * kDt * kDt / 2;
      Q(i + 3, i + 3) = q * kDt;
    }
    R = sigma * sigma * Eigen::Matrix3d::Identity();
    x << p0, 0, 0, 0;
    P.setZero();
    P.diagonal() << sp * sp, sp * sp, sp * sp, sv * sv, sv * sv, sv * sv;
  }
  void step(const Eigen::Vector3d* y) {
    x = F * x;
    P = F * P * F.transpose() + Q;
    if (!y) return;
    const Eigen::Matrix3d S = P.topLeftCorner<3, 3>() + R;
    const Eigen::Matrix<double, 6, 3> K = P.leftCols<3>() * S.inverse();
    x += K * (*y - x.head<3>());
    P = P - K * P.topRows<3>();
  }
};

TEST(FilterKalmanStage, MatchesAKalmanFilterWrittenFromTheEquations) {
  const double q = 0.3, sigma = 0.01;
  StageRunner r(plugin_registry(kLib), "filters.kalman",
                {{"noise", "fixed"}, {"measurement_sigma", sigma}, {"accel_psd", q}, {"gate", 0}}, one_camera_rig(), 0);
  std::mt19937 rng(3);
  std::normal_distribution<double> n01;
  auto y_at = [&](int k) -> Eigen::Vector3d {  // a value: the expression would refer to dead temporaries
    return Eigen::Vector3d(1 + 0.5 * std::sin(0.05 * k), 0.3 * std::cos(0.03 * k), 2.5) +
           sigma * Eigen::Vector3d(n01(rng), n01(rng), n01(rng));
  };
  Eigen::Vector3d y = y_at(0);
  auto e = run1(r, 0, &y);
  ReferenceKf ref(q, sigma, y, 0.05, 0.5);
  ASSERT_TRUE(e->valid);
  EXPECT_TRUE(e->x.isApprox(ref.x));
  for (int k = 1; k < 300; ++k) {
    const bool gap = k % 40 >= 30;  // 10 ticks without measurement every 40
    y = y_at(k);
    e = run1(r, k, gap ? nullptr : &y);
    ref.step(gap ? nullptr : &y);
    ASSERT_TRUE(e->valid) << k;
    EXPECT_EQ(e->measured, !gap);
    ASSERT_LT((e->x - ref.x).cwiseAbs().maxCoeff(), 1e-9) << "tick " << k;
    ASSERT_LT((e->P - ref.P).cwiseAbs().maxCoeff(), 1e-9) << "tick " << k;
  }
}

// A 9-state constant-acceleration KF written from the textbook equations, F and Q per axis by hand
// (white jerk of density q).
struct ReferenceKfCa {
  Eigen::Matrix<double, 9, 9> F, Q, P;
  Eigen::Matrix<double, 9, 1> x;
  Eigen::Matrix3d R;
  ReferenceKfCa(double q, double sigma, const Eigen::Vector3d& p0, double sp, double sv, double sa) {
    const double T = kDt;
    F.setIdentity();
    Q.setZero();
    for (int i = 0; i < 3; ++i) {
      F(i, i + 3) = T;
      F(i, i + 6) = T * T / 2;
      F(i + 3, i + 6) = T;
      Q(i, i) = q * std::pow(T, 5) / 20;
      Q(i, i + 3) = Q(i + 3, i) = q * std::pow(T, 4) / 8;
      Q(i, i + 6) = Q(i + 6, i) = q * std::pow(T, 3) / 6;
      Q(i + 3, i + 3) = q * std::pow(T, 3) / 3;
      Q(i + 3, i + 6) = Q(i + 6, i + 3) = q * T * T / 2;
      Q(i + 6, i + 6) = q * T;
    }
    R = sigma * sigma * Eigen::Matrix3d::Identity();
    x.setZero();
    x.head<3>() = p0;
    P.setZero();
    P.diagonal() << sp * sp, sp * sp, sp * sp, sv * sv, sv * sv, sv * sv, sa * sa, sa * sa, sa * sa;
  }
  void step(const Eigen::Vector3d* y) {
    x = F * x;
    P = F * P * F.transpose() + Q;
    if (!y) return;
    const Eigen::Matrix3d S = P.topLeftCorner<3, 3>() + R;
    const Eigen::Matrix<double, 9, 3> K = P.leftCols<3>() * S.inverse();
    x += K * (*y - x.head<3>());
    P = P - K * P.topRows<3>();
  }
};

TEST(FilterKalmanStage, ConstantAccelerationMatchesAKalmanFilterWrittenFromTheEquations) {
  const double q = 2.0, sigma = 0.01;
  StageRunner r(plugin_registry(kLib), "filters.kalman",
                {{"motion_model", "constant_acceleration"},
                 {"noise", "fixed"},
                 {"measurement_sigma", sigma},
                 {"jerk_psd", q},
                 {"accel_psd", 55.0},  // not used by this model
                 {"init_acceleration_sigma", 0.7},
                 {"gate", 0}},
                one_camera_rig(), 0);
  std::mt19937 rng(5);
  std::normal_distribution<double> n01;
  auto y_at = [&](int k) -> Eigen::Vector3d {  // a value: the expression would refer to dead temporaries
    return Eigen::Vector3d(1 + 0.5 * std::sin(0.05 * k), 0.3 * std::cos(0.03 * k), 2.5) +
           sigma * Eigen::Vector3d(n01(rng), n01(rng), n01(rng));
  };
  Eigen::Vector3d y = y_at(0);
  auto e = run1(r, 0, &y);
  ReferenceKfCa ref(q, sigma, y, 0.05, 0.5, 0.7);
  ASSERT_TRUE(e->valid);
  EXPECT_TRUE(e->x.isApprox(ref.x.head<6>()));
  for (int k = 1; k < 300; ++k) {
    const bool gap = k % 40 >= 30;  // 10 ticks without measurement every 40
    y = y_at(k);
    e = run1(r, k, gap ? nullptr : &y);
    ref.step(gap ? nullptr : &y);
    ASSERT_TRUE(e->valid) << k;
    EXPECT_EQ(e->measured, !gap);
    // The estimate is the [p v] part of the state and its covariance block.
    ASSERT_LT((e->x - ref.x.head<6>()).cwiseAbs().maxCoeff(), 1e-9) << "tick " << k;
    ASSERT_LT((e->P - ref.P.topLeftCorner<6, 6>()).cwiseAbs().maxCoeff(), 1e-9) << "tick " << k;
  }
}

TEST(FilterRobustHinfStage, ConstantAccelerationFollowsAParabolaOnTheRightTick) {
  // Noise-free x = x0 + v0 t + a t^2 / 2: "current" estimates the position at the tick,
  // "predicted" the one at the next tick, both within 0.2 mm after 10 s.
  const Eigen::Vector3d p0(-0.5, 0.1, 2.0), v0(-0.3, 0.1, 0.0), a(0.06, 0.0, 0.02);
  auto truth = [&](int k) { return Eigen::Vector3d(p0 + v0 * (k * kDt) + 0.5 * a * (k * kDt) * (k * kDt)); };
  const nlohmann::json params = {
      {"motion_model", "constant_acceleration"}, {"noise", "fixed"}, {"measurement_sigma", 0.005}, {"jerk_psd", 1.0}};
  nlohmann::json pparams = params;
  pparams["output"] = "predicted";
  StageRunner cur(plugin_registry(kLib), "filters.robust_hinf", params, one_camera_rig(), 0);
  StageRunner pred(plugin_registry(kLib), "filters.robust_hinf", pparams, one_camera_rig(), 0);
  for (int k = 0; k < 400; ++k) {
    const Eigen::Vector3d y = truth(k);
    auto c = run1(cur, k, &y);
    auto p = run1(pred, k, &y);
    ASSERT_TRUE(c->valid && p->valid);
    if (k < 300) continue;
    EXPECT_LT((c->x.head<3>() - y).norm(), 2e-4) << "tick " << k;
    EXPECT_LT((p->x.head<3>() - truth(k + 1)).norm(), 2e-4) << "tick " << k;
    EXPECT_LT((c->x.tail<3>() - (v0 + a * (k * kDt))).norm(), 5e-3) << "tick " << k;
  }
}

// Noise-free constant velocity: "current" must estimate the position AT the tick, "predicted"
// the position at the next tick (the robust filter is a one-step predictor inside).
TEST(FilterRobustHinfStage, CurrentAndPredictedOutputsEstimateTheRightTick) {
  for (const char* stage : {"filters.robust_hinf", "filters.kalman"}) {
    StageRunner cur(plugin_registry(kLib), stage, {{"noise", "fixed"}, {"measurement_sigma", 0.005}}, one_camera_rig(),
                    0);
    StageRunner pred(plugin_registry(kLib), stage,
                     {{"noise", "fixed"}, {"measurement_sigma", 0.005}, {"output", "predicted"}}, one_camera_rig(), 0);
    const Eigen::Vector3d p0(0.5, -0.2, 2.0), v(0.6, 0.3, -0.1);  // m, m/s
    for (int k = 0; k < 400; ++k) {
      const Eigen::Vector3d y = p0 + v * (k * kDt);
      auto c = run1(cur, k, &y);
      auto p = run1(pred, k, &y);
      if (k < 300) continue;
      EXPECT_LT((c->x.head<3>() - y).norm(), 1e-3) << stage << " tick " << k;
      EXPECT_LT((p->x.head<3>() - (y + v * kDt)).norm(), 1e-3) << stage << " tick " << k;
      EXPECT_LT((c->x.tail<3>() - v).norm(), 1e-2) << stage;
    }
  }
}

TEST(FilterRobustHinfStage, CoastsThenDropsTheTrackAndRestartsAtTheNextMeasurement) {
  StageRunner r(plugin_registry(kLib), "filters.robust_hinf", {{"max_coast", 5}}, one_camera_rig(), 0);
  const Eigen::Vector3d v(0.3, 0, 0);
  Eigen::Vector3d y(0, 0, 2);
  for (int k = 0; k < 100; ++k) {
    y = Eigen::Vector3d(0, 0, 2) + v * (k * kDt);
    ASSERT_TRUE(run1(r, k, &y)->valid);
  }
  for (int k = 100; k < 105; ++k) {
    auto e = run1(r, k, nullptr);
    ASSERT_TRUE(e->valid) << k;
    EXPECT_FALSE(e->measured);
    // Prediction keeps moving with the velocity.
    EXPECT_NEAR(e->x(0), v.x() * (k * kDt), 2e-3) << k;
  }
  EXPECT_FALSE(run1(r, 105, nullptr)->valid);
  EXPECT_FALSE(run1(r, 106, nullptr)->valid);
  const Eigen::Vector3d again(1, 1, 3);
  auto e = run1(r, 107, &again);
  ASSERT_TRUE(e->valid);
  EXPECT_TRUE(e->measured);
  EXPECT_TRUE(e->x.head<3>().isApprox(again));
  EXPECT_TRUE(e->x.tail<3>().isZero());
  EXPECT_NEAR(e->P(0, 0), 0.05 * 0.05, 1e-12);  // init_position_sigma
  EXPECT_NEAR(e->distance, again.norm(), 1e-12);
}

TEST(FilterRobustHinfStage, AMeasurementOutsideTheGateRestartsTheTrack) {
  for (const char* stage : {"filters.robust_hinf", "filters.kalman"}) {
    StageRunner r(plugin_registry(kLib), stage, {{"gate", 5.0}}, one_camera_rig(), 0);
    const Eigen::Vector3d y(0.2, 0.1, 2.0);
    for (int k = 0; k < 50; ++k) run1(r, k, &y);
    const Eigen::Vector3d jump(1.2, 0.1, 2.0);  // 1 m away: thousands of sigmas
    auto e = run1(r, 50, &jump);
    EXPECT_TRUE(e->x.head<3>().isApprox(jump)) << stage;
    EXPECT_TRUE(e->x.tail<3>().isZero()) << stage;
    // A small step stays inside the gate and is filtered, not copied.
    const Eigen::Vector3d small(1.203, 0.1, 2.0);
    e = run1(r, 51, &small);
    EXPECT_FALSE(e->x.head<3>().isApprox(small, 1e-6)) << stage;
  }
}

// A long noisy run (20,000 ticks, 1 s occlusion every 20 s): the robust filter beats the raw
// measurements against ground truth and stays valid and finite.
TEST(FilterRobustHinfStage, LongNoisyRunIsBetterThanRawAndFinite) {
  StageRunner rf(plugin_registry(kLib), "filters.robust_hinf", nlohmann::json::object(), one_camera_rig(), 0);
  std::mt19937 rng(11);
  std::normal_distribution<double> n01;
  double se_raw = 0, se_rf = 0;
  int n = 0;
  for (int k = 0; k < 20000; ++k) {
    const double t = k * kDt, w = 2 * M_PI / 20;  // a 20 s circle of radius 0.8 m
    const Eigen::Vector3d truth(0.8 * std::cos(w * t), 0.3, 2.5 + 0.8 * std::sin(w * t));
    const double sz = 1.425e-3 * truth.z() * truth.z();
    const Eigen::Vector3d y = truth + Eigen::Vector3d(0.003 * n01(rng), 0.003 * n01(rng), sz * n01(rng));
    const bool gap = (k % 600) >= 570;
    auto e = run1(rf, k, gap ? nullptr : &y);
    ASSERT_TRUE(e->valid) << k;
    ASSERT_TRUE(e->x.allFinite() && e->P.allFinite()) << k;
    if (!gap && k > 100) {
      se_raw += (y - truth).squaredNorm();
      se_rf += (e->x.head<3>() - truth).squaredNorm();
      ++n;
    }
  }
  EXPECT_LT(std::sqrt(se_rf / n), 0.8 * std::sqrt(se_raw / n));
}

TEST(FilterStages, ParameterErrorsNameTheField) {
  try {
    StageRunner r(plugin_registry(kLib), "filters.robust_hinf", {{"theta", -1}}, one_camera_rig(), 0);
    FAIL() << "no error";
  } catch (const InputError& e) {
    ASSERT_EQ(e.problems().size(), 1u);
    EXPECT_EQ(e.problems()[0].to_string(),
              "test.json: /nodes/0/params/theta = -1. Violated constraint: theta > 0 (stage filters.robust_hinf, node "
              "test).");
  }
  // A rule over the values (declared with the stage) is checked with the schema, with its pointer.
  try {
    StageRunner r(plugin_registry(kLib), "filters.kalman", {{"noise_update_ratio", 0.5}}, one_camera_rig(), 0);
    FAIL() << "no error";
  } catch (const InputError& e) {
    ASSERT_EQ(e.problems().size(), 1u);
    EXPECT_EQ(e.problems()[0].to_string(),
              "test.json: /nodes/0/params/noise_update_ratio = 0.5. Violated constraint: noise_update_ratio = 0 or > 1 "
              "(stage filters.kalman, node test).");
  }
  // The motion model is a choice; filters.none has none.
  EXPECT_THROW(StageRunner(plugin_registry(kLib), "filters.kalman", {{"motion_model", "singer"}}, one_camera_rig(), 0),
               InputError);
  EXPECT_THROW(StageRunner(plugin_registry(kLib), "filters.robust_hinf", {{"jerk_psd", -1.0}}, one_camera_rig(), 0),
               InputError);
  EXPECT_THROW(StageRunner(plugin_registry(kLib), "filters.none", {{"motion_model", "constant_acceleration"}},
                           one_camera_rig(), 0),
               InputError);
  // filters.none has no motion model, hence neither the parameter nor its rule.
  EXPECT_THROW(StageRunner(plugin_registry(kLib), "filters.none", {{"noise_update_ratio", 2.0}}, one_camera_rig(), 0),
               InputError);
}

}  // namespace
}  // namespace rgbdflow::testing

// One robust Kalman/H-infinity step and one Kalman predict+update on the 6-state constant-
// velocity model at 30 Hz; covariance intersection of five 3-D estimates per weight rule.
#include <rgbdflow/filters/kalman_filter.hpp>
#include <rgbdflow/filters/motion_model.hpp>
#include <rgbdflow/filters/robust_hinf_filter.hpp>
#include <rgbdflow/fusion/covariance_intersection.hpp>

#include <benchmark/benchmark.h>

#include <cmath>
#include <random>
#include <vector>

namespace {

using namespace rgbdflow;

void BM_RobustHinfStep(benchmark::State& state) {
  const auto model = filters::make_constant_velocity_model(1.0 / 30.0, 0.5, 0.01);
  filters::RobustHinfFilter f(filters::make_robust_hinf_params(model));
  Eigen::VectorXd y(3);
  int k = 0;
  for (auto _ : state) {
    const double t = ++k / 30.0;
    y << std::cos(0.3 * t), std::sin(0.3 * t), 0.2;
    benchmark::DoNotOptimize(f.step(y));
  }
  state.counters["pt_bounded_steps"] = static_cast<double>(f.report().pt_bounded_steps);
  state.counters["failed_steps"] = static_cast<double>(f.report().failed_steps);
}
BENCHMARK(BM_RobustHinfStep);

void BM_KalmanPredictUpdate(benchmark::State& state) {
  const auto model = filters::make_constant_velocity_model(1.0 / 30.0, 0.5, 0.01);
  filters::KalmanFilter f(filters::make_kalman_params(model));
  Eigen::VectorXd y(3);
  int k = 0;
  for (auto _ : state) {
    const double t = ++k / 30.0;
    y << std::cos(0.3 * t), std::sin(0.3 * t), 0.2;
    f.predict();
    benchmark::DoNotOptimize(f.update(y));
  }
}
BENCHMARK(BM_KalmanPredictUpdate);

void BM_CovarianceIntersection5(benchmark::State& state) {
  const auto rule = static_cast<fusion::WeightRule>(state.range(0));
  std::mt19937 rng(1);
  std::normal_distribution<double> g(0.0, 1.0);
  std::vector<fusion::CameraEstimate> in(5);
  for (int i = 0; i < 5; ++i) {
    Eigen::Matrix3d a;
    for (int j = 0; j < 9; ++j) a(j / 3, j % 3) = 0.1 * g(rng);
    in[i].valid = true;
    in[i].mean = Eigen::Vector3d(g(rng), g(rng), g(rng));
    in[i].covariance = a * a.transpose() + 1e-3 * Eigen::Matrix3d::Identity();
    in[i].distance = 1.0 + i;
  }
  fusion::CovarianceIntersection ci(rule);
  fusion::FusionOutput out;
  for (auto _ : state) {
    ci.fuse(in, out);
    benchmark::DoNotOptimize(out.mean.data());
  }
  state.SetLabel(std::string(fusion::to_string(rule)));
}
BENCHMARK(BM_CovarianceIntersection5)->DenseRange(0, 7);

}  // namespace

BENCHMARK_MAIN();

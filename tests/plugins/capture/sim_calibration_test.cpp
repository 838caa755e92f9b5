#include <rgbdflow/capture/sim/calibration.hpp>
#include <rgbdflow/capture/sim/lab_layout.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <sstream>

namespace rgbdflow::capture::sim {
namespace {

TEST(Calibration, DriftySensorErrorMatchesItsBias) {
  const CameraSpec drifty = default_lab_cameras()[4];
  CalibrationOptions o;
  const auto samples = calibration_samples(drifty, o);
  const int distances = static_cast<int>(std::round((o.z_last - o.z_first) / o.z_step)) + 1;
  EXPECT_EQ(samples.size(), static_cast<std::size_t>(distances * o.samples_per_distance));
  double err2 = 0, err = 0, bias2 = 0;
  for (const auto& s : samples) {
    EXPECT_NEAR(s.z_measured, drifty.disparity.depth(s.raw), 1e-12);
    err += s.z_measured - s.z_true;
    err2 += (s.z_measured - s.z_true) * (s.z_measured - s.z_true);
    bias2 += drifty.sim.bias_at(s.z_true) * drifty.sim.bias_at(s.z_true);
  }
  const double rms = std::sqrt(err2 / samples.size()), rms_bias = std::sqrt(bias2 / samples.size());
  EXPECT_NEAR(rms, rms_bias, 0.05 * rms_bias);
  EXPECT_GT(rms, 0.17);
  EXPECT_GT(err / samples.size(), 0.1);  // over-estimates range
  // Samples at one distance spread over a few raw levels around the biased level.
  const double L = drifty.disparity.raw_level(2.0 + drifty.sim.bias_at(2.0));
  for (const auto& s : samples)
    if (std::abs(s.z_true - 2.0) < 1e-9) {
      EXPECT_LE(std::abs(s.raw - L), 3.0);
    }
}

TEST(Calibration, GoodSensorWithoutBiasIsUnbiasedToQuantisation) {
  CameraSpec c = default_lab_cameras()[0];
  c.sim.depth_bias = {0.0};
  const auto samples = calibration_samples(c);
  double err = 0;
  for (const auto& s : samples) err += s.z_measured - s.z_true;
  EXPECT_NEAR(err / samples.size(), 0.0, 0.005);
}

TEST(Calibration, CsvColumns) {
  std::ostringstream os;
  write_calibration_csv(os, "k4", {{900, 2.001234, 2.0}, {600, 0.9, 0.85}});
  EXPECT_EQ(os.str(), "camera,raw,z_measured,z_true\nk4,900,2.001234,2.000000\nk4,600,0.900000,0.850000\n");
}

}  // namespace
}  // namespace rgbdflow::capture::sim

// The depth calibration fit on synthetic pairs with a known bias.
#include <rgbdflow/depth/depth_calibration.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <sstream>

namespace rgbdflow::depth {
namespace {

// The paper's "drifty" sensor, as a bias of the true depth: z_measured = z + 0.05 + 0.04 z^2;
// the noise (std `noise`) is on the reference depth, so it is exactly what the fit leaves.
std::vector<DepthPair> drifty_pairs(double noise, int n, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> z(0.7, 3.9);
  std::normal_distribution<double> e(0.0, noise);
  std::vector<DepthPair> pairs;
  for (int i = 0; i < n; ++i) {
    const double zt = z(rng);
    pairs.push_back({"", zt + 0.05 + 0.04 * zt * zt, zt + (noise > 0 ? e(rng) : 0.0), -1});
  }
  return pairs;
}

TEST(DepthCalibration, RecoversAnExactPolynomialError) {
  // f(z_measured) = 0.05 + 0.04 z^2 exactly: z_true = z - f(z). A degree-2 fit reproduces f.
  std::vector<DepthPair> pairs;
  for (int i = 0; i <= 50; ++i) {
    const double z = 0.8 + 3.7 * i / 50.0;
    pairs.push_back({"", z, z - (0.05 + 0.04 * z * z), -1});
  }
  DepthFitOptions o;
  o.degree = 2;
  const DepthFitResult r = fit_depth_correction(pairs, o);
  for (double z : {0.9, 1.7, 3.3, 4.4}) EXPECT_NEAR(r.correction.error_at(z), 0.05 + 0.04 * z * z, 1e-9);
  EXPECT_LT(r.rms_after, 1e-9);
  // RMS before = sqrt(mean f^2) over the samples, computed directly.
  double s = 0;
  for (const auto& p : pairs) s += std::pow(p.z_measured - p.z_true, 2);
  EXPECT_NEAR(r.rms_before, std::sqrt(s / pairs.size()), 1e-12);
}

TEST(DepthCalibration, Degree8FitOfTheDriftyBiasIsSane) {
  const double noise = 0.01;
  const auto pairs = drifty_pairs(noise, 4000, 1);
  const DepthFitResult r = fit_depth_correction(pairs, {});
  ASSERT_EQ(r.correction.coefficients.size(), 9u);
  for (double c : r.correction.coefficients) EXPECT_TRUE(std::isfinite(c));
  EXPECT_LE(r.rms_after, 0.3 * r.rms_before);
  EXPECT_GT(r.rms_before, 0.15);                 // bias 0.07..0.66 m
  EXPECT_NEAR(r.rms_after, noise, 0.1 * noise);  // what is left is the noise
  EXPECT_GT(r.left_out, 0u);                     // z_measured above 4.5 m is outside the domain
  // K_n: zz is the residual variance; xx, yy from the Kinect's ray spread (about 0.10, 0.055).
  const Eigen::Matrix3d& K = r.correction.residual_covariance;
  EXPECT_NEAR(K(2, 2), noise * noise, 0.2 * noise * noise);
  EXPECT_NEAR(K(0, 0) / K(2, 2),
              (640.0 * 640 - 1) / 12.0 / (594.21 * 594.21) + std::pow(319.5 - 339.31, 2) / (594.21 * 594.21), 1e-9);
  EXPECT_NEAR(K(1, 1) / K(2, 2), 0.0553, 0.001);
  EXPECT_TRUE(K.isApprox(K.transpose()));
}

TEST(DepthCalibration, ReadsCsvPerCameraAndFormatsTable2) {
  std::ostringstream csv;
  csv << "# pairs\ncamera,raw,z_measured,z_true\n";
  for (const auto& p : drifty_pairs(0.0, 300, 2)) csv << "k0,-1," << p.z_measured << ',' << p.z_true << '\n';
  for (int i = 0; i < 300; ++i) {
    const double z = 1.0 + 3.0 * i / 300.0;
    csv << "k1, 700, " << z + 0.02 << ", " << z << "\n";
  }
  std::istringstream in(csv.str());
  const auto pairs = read_depth_pairs(in, "pairs.csv");
  ASSERT_EQ(pairs.size(), 600u);
  EXPECT_EQ(pairs.back().camera, "k1");
  EXPECT_EQ(pairs.back().raw, 700);
  const auto fits = fit_depth_corrections(pairs, {});
  ASSERT_EQ(fits.size(), 2u);
  EXPECT_EQ(fits[0].camera, "k0");
  EXPECT_NEAR(fits[1].rms_before, 0.02, 1e-9);
  EXPECT_LT(fits[1].rms_after, 1e-6);

  std::vector<DepthFitResult> table(2);
  table[0].camera = "Kinect_0";
  table[0].rms_before = 0.1114;
  table[0].rms_after = 0.049;
  table[1].camera = "Kinect_3";
  table[1].rms_before = 0.21894;
  table[1].rms_after = 0.0633;
  EXPECT_EQ(format_table2(table),
            "|  | Kinect_0 | Kinect_3 |\n|---|---|---|\n| Before | 0.1114 | 0.2189 |\n"
            "| After | 0.0490 | 0.0633 |\n");
}

TEST(DepthCalibration, ErrorsNameTheFileLineAndColumn) {
  std::istringstream no_col("camera,z_meas,z_true\nk0,1,1\n");
  try {
    read_depth_pairs(no_col, "p.csv");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()),
              "p.csv:1: header must name the columns z_measured and z_true (got 'camera,z_meas,z_true')");
  }
  std::istringstream bad_num("z_measured,z_true\n1.0,1.1\n1.2,abc\n");
  try {
    read_depth_pairs(bad_num, "p.csv");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()), "p.csv:3: column z_true = 'abc' is not a finite number");
  }
  std::vector<DepthPair> few(5, DepthPair{"", 1.0, 1.0, -1});
  EXPECT_THROW(fit_depth_correction(few, {}), std::invalid_argument);
}

// Issue 15: fifty identical pairs fit any polynomial through their one point ("After 0.0000",
// residual covariance 0); depths of 1e308 overflow the fit. Both are errors, not rigs.
TEST(DepthCalibration, DegenerateDataIsAnErrorNotAFit) {
  DepthFitOptions o;
  o.degree = 8;
  const std::vector<DepthPair> same(50, DepthPair{"", 2.0, 1.95, -1});
  try {
    fit_depth_correction(same, o);
    ADD_FAILURE() << "a fit of one depth";
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(),
                 "depth fit: degenerate data: the 50 pairs in the domain have only 1 distinct measured depths; a "
                 "degree-8 fit needs at least 10 (spread the pairs over the depth range or lower --degree)");
  }
  // Nine distinct depths are one too few for degree 8, ten are enough.
  std::vector<DepthPair> nine, ten;
  for (int i = 0; i < 50; ++i) nine.push_back({"", 1.0 + 0.25 * (i % 9), 1.0 + 0.25 * (i % 9) - 0.01 * (i % 2), -1});
  for (int i = 0; i < 50; ++i) ten.push_back({"", 1.0 + 0.25 * (i % 10), 1.0 + 0.25 * (i % 10) - 0.01 * (i % 2), -1});
  EXPECT_THROW(fit_depth_correction(nine, o), std::invalid_argument);
  const DepthFitResult r = fit_depth_correction(ten, o);
  EXPECT_GT(r.correction.residual_covariance(2, 2), 0.0);
}

TEST(DepthCalibration, DepthsThatAreNotMetresAreRefusedWithTheirLine) {
  const auto error = [](const std::string& csv) {
    std::istringstream in(csv);
    try {
      read_depth_pairs(in, "p.csv");
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_EQ(error("z_measured,z_true\n1,1\n2,1e308\n"),
            "p.csv:3: column z_true = 1e308 is not a depth in metres (expected 0 to 1000)");
  EXPECT_EQ(error("z_measured,z_true\n-2,1\n"),
            "p.csv:2: column z_measured = -2 is not a depth in metres (expected 0 to 1000)");
  EXPECT_EQ(error("z_measured,z_true,raw\n1,1,1e12\n"),
            "p.csv:2: column raw = 1e12 is not a raw level (an integer 0 to 65535, -1: none)");
  EXPECT_EQ(error("z_measured,z_true,raw\n1,1,700\n"), "accepted");
}

}  // namespace
}  // namespace rgbdflow::depth

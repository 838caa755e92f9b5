// Tests of run_filter_replay through temporary files.
#include <rgbdflow/filters/filter_replay.hpp>
#include <rgbdflow/filters/robust_hinf_filter.hpp>

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <unistd.h>

namespace rgbdflow::filters {
namespace {

namespace fs = std::filesystem;

class FilterReplay : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("rgbdflow_filter_replay_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  fs::path write(const std::string& name, const std::string& text) {
    const fs::path p = dir_ / name;
    std::ofstream(p) << text;
    return p;
  }
  std::vector<std::vector<std::string>> read_csv(const fs::path& p) {
    std::ifstream in(p);
    std::vector<std::vector<std::string>> rows;
    std::string line;
    while (std::getline(in, line)) {
      std::vector<std::string> f;
      std::stringstream ss(line);
      std::string cell;
      while (std::getline(ss, cell, ',')) f.push_back(cell);
      rows.push_back(f);
    }
    return rows;
  }
  std::string error_of(const std::string& filter, const fs::path& c, const fs::path& m) {
    try {
      run_filter_replay(filter, c, m, dir_ / "out.csv");
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
    return "no error";
  }
  fs::path dir_;
};

const char* kDcMotorConfig = R"({
  "F": [[1, 0.0998002664002132], [0, 0.9960079893439915]],
  "H": [[1, 0]],
  "Q": [[1.931605029083765e-07, 3.6223608655939544e-06],
        [3.6223608655939544e-06, 6.793054502871438e-05]],
  "R": [[1]],
  "M1": [[1, 0], [0, 1]], "M2": [[0, 0]], "N": [[1e-5, 0], [0, 1e-5]],
  "L": [[1e-3, 0], [0, 1e-3]], "theta": 0.6, "alpha": 0.1, "eps": 1e-8,
  "S1": 1e4, "S2": [[1e4, 0], [0, 1e4]], "x0": [0, 0], "pt_bound_fraction": 0
})";

TEST_F(FilterReplay, RobustFilterRoundTripWithMissingMeasurement) {
  const auto config = write("rf.json", kDcMotorConfig);
  const auto meas = write("m.csv", "t,y1\n0.0,0.5\n0.1,0.7\n0.2,\n0.3,1.1\n");
  const auto out = dir_ / "out.csv";
  run_filter_replay("rf", config, meas, out);
  const auto rows = read_csv(out);
  ASSERT_EQ(rows.size(), 5u);
  std::string header;
  for (const auto& h : rows[0]) header += (header.empty() ? "" : ",") + h;
  EXPECT_EQ(header, "t,x1,x2,g1_1,g2_1,p1,p2");

  // Step 1 gains and diag P: the docs/algorithms.md §4 reference.
  EXPECT_NEAR(std::stod(rows[1][3]), 0.9999103688, 1e-9);
  EXPECT_NEAR(std::stod(rows[1][4]) / -1.002211216e-06, 1.0, 1e-9);
  EXPECT_NEAR(std::stod(rows[1][5]) / 101.0607129, 1.0, 1e-9);
  EXPECT_NEAR(std::stod(rows[1][6]) / 9956.462256, 1.0, 1e-9);

  // The same filter run directly, with predict_only() for the empty row; the output carries
  // every bit (%.17g).
  RobustHinfParams p;
  p.F.resize(2, 2);
  p.F << 1, 0.0998002664002132, 0, 0.9960079893439915;
  p.H.resize(1, 2);
  p.H << 1, 0;
  p.Q.resize(2, 2);
  p.Q << 1.931605029083765e-07, 3.6223608655939544e-06, 3.6223608655939544e-06, 6.793054502871438e-05;
  p.R = Eigen::MatrixXd::Ones(1, 1);
  p.M1 = Eigen::MatrixXd::Identity(2, 2);
  p.M2 = Eigen::MatrixXd::Zero(1, 2);
  p.N = 1e-5 * Eigen::MatrixXd::Identity(2, 2);
  p.L = 1e-3 * Eigen::MatrixXd::Identity(2, 2);
  p.S1 = p.S2 = 1e4 * Eigen::MatrixXd::Identity(2, 2);
  p.theta = 0.6;  // the DC motor reference (docs/algorithms.md §4)
  p.alpha = 0.1;
  p.pt_bound_fraction = 0;
  RobustHinfFilter f(p);
  const double ys[] = {0.5, 0.7, 0.0, 1.1};
  const char* kTimes[] = {"0", "0.10000000000000001", "0.20000000000000001", "0.29999999999999999"};
  for (int k = 0; k < 4; ++k) {
    if (k == 2) {
      f.predict_only();
    } else {
      f.step(Eigen::VectorXd::Constant(1, ys[k]));
    }
    const auto& r = rows[static_cast<std::size_t>(k + 1)];
    ASSERT_EQ(r.size(), 7u);
    EXPECT_EQ(r[0], kTimes[k]);
    EXPECT_EQ(std::stod(r[1]), f.state()(0)) << k;
    EXPECT_EQ(std::stod(r[2]), f.state()(1)) << k;
    EXPECT_EQ(std::stod(r[3]), f.gain()(0, 0)) << k;
    EXPECT_EQ(std::stod(r[6]), f.covariance()(1, 1)) << k;
  }
  EXPECT_EQ(std::stod(rows[3][3]), 0.0);  // no gain without a measurement
  EXPECT_EQ(std::stod(rows[3][4]), 0.0);
}

TEST_F(FilterReplay, KalmanRoundTripByHand) {
  // Scalar: P0 = S1 = 4, Q = 0.1, R = 1, x0 = 0.
  // step 1: no predict, K = 0.8, x = 1.6, P = 0.8; step 2: predict P = 0.9, no measurement,
  // x = 1.6; step 3: predict P = 1.0, K = 0.5, x = 1.6 + 0.5 (3 - 1.6) = 2.3.
  const auto config = write("kf.json", R"({"F": 1, "H": [[1]], "Q": 0.1, "R": [[1]],
                                          "S1": 4, "x0": [0]})");
  const auto meas = write("m.csv", "0,2\n1,\n2,3\n");
  const auto out = dir_ / "out.csv";
  run_filter_replay("kf", config, meas, out);
  const auto rows = read_csv(out);
  ASSERT_EQ(rows.size(), 4u);
  EXPECT_EQ(rows[0], (std::vector<std::string>{"t", "x1"}));
  const double expected[] = {1.6, 1.6, 2.3};
  for (int k = 0; k < 3; ++k) {
    const auto& r = rows[static_cast<std::size_t>(k + 1)];
    ASSERT_EQ(r.size(), 2u);
    EXPECT_EQ(std::stod(r[0]), k);
    EXPECT_NEAR(std::stod(r[1]), expected[k], 1e-15) << k;
    EXPECT_GE(r[1].size(), 17u) << "full precision (%.17g)";
  }
}

TEST_F(FilterReplay, DimensionErrorNamesThePointer) {
  std::string q5 = "[";
  for (int r = 0; r < 5; ++r) q5 += std::string(r ? "," : "") + "[0,0,0,0,0,0]";
  q5 += "]";
  const std::string f6 = "[[1,0,0,0,0,0],[0,1,0,0,0,0],[0,0,1,0,0,0],[0,0,0,1,0,0],[0,0,0,0,1,0],[0,0,0,0,0,1]]";
  const auto config2 = write("bad2.json", R"({"F": )" + f6 + R"(, "H": [[1,0,0,0,0,0]], "Q": )" + q5 + "}");
  EXPECT_EQ(error_of("kf", config2, dir_ / "none.csv"),
            config2.string() + ": /Q: expected a 6x6 matrix (array of 6 rows of 6 numbers), got 5 rows");
}

TEST_F(FilterReplay, ConfigErrorsArePinned) {
  const auto meas = write("m.csv", "0,1\n");
  const auto missing = write("a.json", R"({"F": 1, "H": [[1]], "Q": 1, "R": 1, "N": [[0]],
                                          "theta": 1, "alpha": 1})");
  EXPECT_EQ(error_of("rf", missing, meas), missing.string() + ": /M1: missing (required for filter 'rf')");
  const auto row = write("b.json", R"({"F": [[1, 0], [0]], "H": [[1]], "Q": 1, "R": 1})");
  EXPECT_EQ(error_of("kf", row, meas), row.string() + ": /F/1: expected a row of 2 numbers, got 1");
  const auto neg = write("c.json", R"({"F": 1, "H": [[1]], "Q": 1, "R": 1, "M1": [[1]],
                                      "N": [[0]], "theta": -1, "alpha": 1})");
  EXPECT_EQ(error_of("rf", neg, meas), neg.string() + ": /theta: = -1. Violated constraint: theta > 0");
  const auto unknown = write("d.json", R"({"F": 1, "H": [[1]], "Q": 1, "R": 1, "Qq": 2})");
  EXPECT_EQ(error_of("kf", unknown, meas), unknown.string() +
                                               ": /Qq: unknown key; known keys: F, H, Q, R, x0, M1, M2, N, L, "
                                               "theta, theta_fraction, alpha, eps, S1, S2, pt_bound_fraction, P0");
  const auto elem = write("e.json", R"({"F": 1, "H": [["x"]], "Q": 1, "R": 1})");
  EXPECT_EQ(error_of("kf", elem, meas), elem.string() + ": /H/0/0: expected a number, got a string");
  EXPECT_EQ(error_of("ukf", elem, meas), "unknown filter 'ukf'; expected 'rf' or 'kf'");
}

TEST_F(FilterReplay, CsvErrorsNameTheLine) {
  const auto config = write("kf.json", R"({"F": 1, "H": [[1], [1]], "Q": 1, "R": 1})");
  const auto fields = write("m1.csv", "t,y1,y2\n0,1,2\n1,2\n");
  EXPECT_EQ(error_of("kf", config, fields), fields.string() + ":3: expected 3 fields (t, y1..y2), got 2");
  const auto partial = write("m2.csv", "0,1,2\n\n1,,2\n");
  EXPECT_EQ(error_of("kf", config, partial),
            partial.string() + ":3: 1 of 2 measurement fields are empty; a row has all of y1..y2 or none");
  const auto word = write("m3.csv", "0,1,2\n1,abc,2\n");
  EXPECT_EQ(error_of("kf", config, word), word.string() + ":2: field 2 (y1): expected a number, got 'abc'");
  EXPECT_FALSE(fs::exists(dir_ / "out.csv"));  // input is checked before the output is opened
}

// Issue 15: magnitudes that overflow doubles (Q or S1 of 1e308) make even the fallback
// non-finite; the replay names the line, the step and the failed conditions and writes nothing.
TEST_F(FilterReplay, NonFiniteStepsAreAnErrorAndNothingIsWritten) {
  const std::string model = R"("F": [[1, 0.1], [0, 1]], "H": [[1, 0]], "R": [[0.01]], "x0": [0, 0],
    "M1": [[1, 0], [0, 1]], "N": [[0.05, 0], [0, 0.05]], "theta": 0.5, "alpha": 0.1)";
  const auto meas = write("m.csv", "t,y1\n0,0.1\n0.1,0.2\n");
  for (const std::string& bad : {std::string(R"("Q": 1e308, "S1": 1)"), std::string(R"("Q": 1e-4, "S1": 1e308)")}) {
    const auto config = write("c.json", "{" + model + ", " + bad + "}");
    const std::string e = error_of("rf", config, meas);
    EXPECT_EQ(e.rfind(meas.string() + ":2: step 1 (t = 0): the robust filter's ", 0), 0u) << e;
    EXPECT_NE(e.find("is not finite"), std::string::npos) << e;
    EXPECT_NE(e.find("conditions failed at this step: "), std::string::npos) << e;
    EXPECT_FALSE(fs::exists(dir_ / "out.csv")) << bad;
  }
  const auto kf = write("k.json", R"({"F": 1e200, "H": [[1]], "Q": 1, "R": 1, "P0": [[1]]})");  // F P F^T = 1e400
  const std::string e = error_of("kf", kf, meas);
  EXPECT_NE(e.find(":3: step 2 (t = 0.10000000000000001): the Kalman filter's"), std::string::npos) << e;
  EXPECT_FALSE(fs::exists(dir_ / "out.csv"));
}

TEST_F(FilterReplay, FailedRobustConditionsAreReportedWithTheirFirstStep) {
  // theta = 50 with L = I: P^-1 - theta^2 L^T L > 0 fails from the first step (P = S1 = 1).
  const auto config = write("c.json", R"({"F": [[1, 0.1], [0, 1]], "H": [[1, 0]], "R": [[0.01]], "Q": 1e-4,
    "M1": [[1, 0], [0, 1]], "N": [[0.05, 0], [0, 0.05]], "theta": 50, "alpha": 0.1, "S1": 1, "S2": 1})");
  const auto meas = write("m.csv", "t,y1\n0,0.1\n0.1,0.2\n0.2,0.3\n");
  const std::string warning = run_filter_replay("rf", config, meas, dir_ / "out.csv");
  EXPECT_EQ(
      warning.rfind(
          "robust filter conditions failed at 3 of 3 steps, first at " + meas.string() + ":2: step 1 (t = 0) (", 0),
      0u)
      << warning;
  EXPECT_NE(warning.find("those steps used the Kalman fallback"), std::string::npos) << warning;
  EXPECT_EQ(read_csv(dir_ / "out.csv").size(), 4u);  // the fallback's output is finite and written
}

TEST_F(FilterReplay, EmptyMeasurementsAreAnErrorUnlessAllowed) {
  const auto config = write("k.json", R"({"F": 1, "H": [[1]], "Q": 0.01, "R": 0.1})");
  for (const char* text : {"", "t,y1\n", "\n\n"}) {
    const auto meas = write("m.csv", text);
    EXPECT_EQ(error_of("kf", config, meas),
              meas.string() +
                  ": no measurement rows (the file is empty or holds only a header); pass --allow-empty if "
                  "an empty output is what you want");
    EXPECT_FALSE(fs::exists(dir_ / "out.csv"));
  }
  run_filter_replay("kf", config, dir_ / "m.csv", dir_ / "out.csv", /*allow_empty=*/true);
  EXPECT_EQ(read_csv(dir_ / "out.csv"), (std::vector<std::vector<std::string>>{{"t", "x1"}}));
}

TEST_F(FilterReplay, ConfigIsReadWithTheLimitsOfEveryRgbdflowJsonFile) {
  const auto meas = write("m.csv", "0,1\n");
  const auto dup = write("d.json", R"({"F": 1, "H": [[1]], "Q": 1, "R": 1, "R": -1})");
  EXPECT_EQ(error_of("kf", dup, meas),
            dup.string() + ": /R: duplicate key \"R\": the object already has this field (remove one of them)");
  const auto big = write("b.json", R"({"F": 1, "H": [[1]], "Q": 1e400, "R": 1})");
  EXPECT_EQ(error_of("kf", big, meas),
            big.string() + ": /Q = 1e400. Expected a number within the range of a double (magnitude below 1.8e308)");
}

}  // namespace
}  // namespace rgbdflow::filters

// The marker observations file: a round trip through the writer and the reader, and the errors
// the reader gives for bad input (file:line and what was expected).
#include <rgbdflow/calib/observations.hpp>

#include <gtest/gtest.h>

#include <fstream>

namespace rgbdflow::calib {
namespace {

namespace fs = std::filesystem;

fs::path write(const std::string& name, const std::string& text) {
  const fs::path p = fs::path(testing::TempDir()) / name;
  std::ofstream(p) << text;
  return p;
}

std::string error_of(const fs::path& p) {
  try {
    read_observations(p);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

TEST(Observations, RoundTripKeepsEveryDigit) {
  ObservationRow a;
  a.tick = 12;
  a.camera = "k3";
  a.markers = {Eigen::Vector3d(0.1, -0.2, 2.5), Eigen::Vector3d(1.0 / 3.0, 0, 3), Eigen::Vector3d(-1e-9, 2, 1)};
  ObservationRow b = a;
  b.camera = "k4";
  b.reference = Triangle{Eigen::Vector3d(2, 2, 0.3), Eigen::Vector3d(1.9, 2.1, 0.3), Eigen::Vector3d(1.9, 1.9, 0.3)};
  const auto p =
      write("obs.csv", std::string(kObservationsHeader) + "\n" + format_observation(a) + format_observation(b));
  const auto rows = read_observations(p);
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[0].tick, 12u);
  EXPECT_EQ(rows[0].camera, "k3");
  EXPECT_EQ(rows[0].markers[1].x(), 1.0 / 3.0);
  EXPECT_FALSE(rows[0].reference.has_value());
  ASSERT_TRUE(rows[1].reference.has_value());
  EXPECT_EQ((*rows[1].reference)[1].y(), 2.1);

  const auto set = to_views(rows, {"k4", "k9"});
  EXPECT_EQ(set.views.size(), 1u);
  EXPECT_EQ(set.views[0].camera, 0);
  EXPECT_EQ(set.unknown_rows, 1u);
  ASSERT_EQ(set.reference.size(), 1u);
  EXPECT_EQ(set.reference[0].tick, 12u);
}

TEST(Observations, BadInputNamesTheLineAndWhatWasExpected) {
  const std::string h = std::string(kObservationsHeader) + "\n";
  const std::string good = "1,k0,0,0,1,0,0,1,0,0,1,0,,,,,,,,,\n";
  EXPECT_NE(error_of(write("h.csv", "tick,cam\n")).find(":1: expected the header line"), std::string::npos);
  EXPECT_NE(error_of(write("e.csv", "")).find(":1: empty file"), std::string::npos);
  EXPECT_NE(error_of(write("n.csv", h + good + "2,k0,0,0,1,0,0,nan,0,0,1,0,,,,,,,,,\n")).find(":3: field 8 ('nan')"),
            std::string::npos);
  EXPECT_NE(error_of(write("f.csv", h + "2,k0,0,0\n")).find(":2: 4 fields; expected 21"), std::string::npos);
  EXPECT_NE(error_of(write("t.csv", h + "-2,k0,0,0,1,0,0,1,0,0,1,0,,,,,,,,,\n")).find(":2: tick"), std::string::npos);
  EXPECT_NE(error_of(write("c.csv", h + "2,,0,0,1,0,0,1,0,0,1,0,,,,,,,,,\n")).find(":2: camera"), std::string::npos);
  EXPECT_NE(error_of(write("r.csv", h + "2,k0,0,0,1,0,0,1,0,0,1,2,,,,,,,,,\n")).find(":2: ref"), std::string::npos);
  EXPECT_NE(error_of(write("d.csv", h + good + good)).find(":3: a second row for camera 'k0' at tick 1"),
            std::string::npos);
  EXPECT_NE(error_of("/nonexistent/obs.csv").find("cannot read"), std::string::npos);
}

}  // namespace
}  // namespace rgbdflow::calib

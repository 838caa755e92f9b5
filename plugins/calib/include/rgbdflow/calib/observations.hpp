// rgbdflow/calib/observations.hpp: the marker observations file that calibrate-rig reads
// (written by the calib.observations stage; docs/recording-format.md "Marker observations").
//
// CSV, a header line then one row per camera and tick at which the camera saw the triangle:
//   tick,camera,m0_x,m0_y,m0_z,m1_x,m1_y,m1_z,m2_x,m2_y,m2_z,ref,r0_x,r0_y,r0_z,r1_x,...,r2_z
// m*: the markers in the camera's IR frame (m, front marker first); ref 1 when the row carries
// reference marker positions r* in the world frame (the simulator's ground truth, a
// motion-capture system), else 0 and the r* fields empty.
#pragma once

#include <rgbdflow/calib/rig_calibration.hpp>

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace rgbdflow::calib {

struct ObservationRow {
  std::uint64_t tick = 0;
  std::string camera;
  Triangle markers{Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()};
  std::optional<Triangle> reference;
};

inline constexpr const char* kObservationsHeader =
    "tick,camera,m0_x,m0_y,m0_z,m1_x,m1_y,m1_z,m2_x,m2_y,m2_z,ref,r0_x,r0_y,r0_z,r1_x,r1_y,r1_z,r2_x,r2_y,r2_z";

// One CSV line (with its newline) for a row; numbers with 17 significant digits.
std::string format_observation(const ObservationRow& row);

// Reads a file; throws std::invalid_argument "file:line: what was expected" for bad input
// (wrong header, a missing or non-finite number, an empty camera id).
std::vector<ObservationRow> read_observations(const std::filesystem::path& file);

// The views and reference markers of `rows` for the cameras `ids` (rows of other cameras are
// counted in `unknown_rows`).
struct ObservationSet {
  std::vector<TriangleView> views;
  std::vector<ReferenceMarkers> reference;
  std::size_t unknown_rows = 0;
};
ObservationSet to_views(const std::vector<ObservationRow>& rows, const std::vector<std::string>& ids);

}  // namespace rgbdflow::calib

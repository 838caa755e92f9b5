// rgbdflow/filters/filter_replay.hpp: run a filter over recorded measurements (the engine of
// `rgbdflow filter-replay --filter rf|kf --config FILE.json --measurements FILE.csv --out FILE.csv`).
//
// Config (JSON object; matrices are arrays of rows; a square matrix of known size may be given
// as one number s, meaning s I, and F as one number means a 1-state system):
//   F  n x n (required; defines n)        H  m x n (required; defines m)
//   Q  n x n (required)                    R  m x m (required)
//   x0 n numbers (default 0)
//   rf: M1 n x p (required; defines p), M2 m x p (default 0), N q x n (required; defines q),
//       L l x n (default I), theta > 0, alpha > 0 (required), eps >= 0 (default 1e-8),
//       S1, S2 n x n (default 1e4 I), pt_bound_fraction in [0, 1) (default 0.5; the Pt bound of
//       robust_hinf_filter.hpp, 0 = off)
//   kf: P0 n x n (default S1 when given, else 1e4 I)
// Keys of the other filter are accepted and ignored; any other key is an error.
//
// Measurements (CSV): an optional header line (its first field is not a number), then one row
// per step: t, y1..ym. A row whose y fields are all empty is a missing measurement (the filter
// predicts only); blank lines are skipped.
//
// Output (CSV, every number with %.17g): header `t,x1..xn`, for rf followed by `g<i>_<j>` (gain
// row i, column j, 1-based, row-major) and `p1..pn` (diagonal of P). One row per step:
//   rf: the filter output after using y_k, i.e. its prediction of x_{k+1}, the gain G of step k
//       (0 when predicting only) and diag P_{k+1};
//   kf: the filtered state x_{k|k}. x0, P0 are the prior of step 1: step 1 updates with y_1
//       without a prior predict; every later step predicts, then updates (a missing
//       measurement: predict only; at step 1: the prior itself).
//
// Errors throw std::invalid_argument: "CONFIG: /pointer: message" for the config (e.g.
// "c.json: /Q: expected a 6x6 matrix (array of 6 rows of 6 numbers), got 5 rows"),
// "MEASUREMENTS:LINE: message" for the CSV, "OUT: message" for the output file. Input is
// checked completely before the output file is opened. The config is read as every rgbdflow
// JSON file (rgbdflow/json_file.hpp: bounded depth, no duplicate keys, no overflowing numbers).
// A measurements file without rows is an error unless `allow_empty`. A step whose output is not
// finite (magnitudes that overflow doubles, e.g. Q = 1e308) is an error naming the line, the
// step and (rf) the robust-filter conditions that failed there; the output is written
// atomically once every step is finite, so a failed replay writes nothing.
//
// Returns a warning for the user, empty when there is none: for rf, how many steps failed a
// robust-filter condition (and used the Kalman fallback), the first such step with its line
// and conditions, and the union of the failed conditions.
#pragma once

#include <filesystem>
#include <string>

namespace rgbdflow::filters {

std::string run_filter_replay(const std::string& filter, const std::filesystem::path& config,
                              const std::filesystem::path& measurements, const std::filesystem::path& out,
                              bool allow_empty = false);

}  // namespace rgbdflow::filters

// Helpers shared by the pipeline benchmarks (pipeline_bench.cpp, view_bench.cpp).
#pragma once

#include <algorithm>
#include <fstream>
#include <string>
#include <vector>

namespace rgbdflow::bench {

// The three load averages of /proc/loadavg, as one line ("" where it cannot be read).
inline std::string loadavg() {
  std::ifstream f("/proc/loadavg");
  std::string a, b, c;
  f >> a >> b >> c;
  return a + " " + b + " " + c;
}

inline double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : (v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]));
}

}  // namespace rgbdflow::bench

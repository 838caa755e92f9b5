#include <rgbdflow/calib/observations.hpp>

#include <fmt/format.h>

#include <charconv>
#include <cmath>
#include <fstream>
#include <map>
#include <set>
#include <stdexcept>

namespace rgbdflow::calib {

namespace {

void append_triangle(std::string& s, const Triangle& t) {
  for (const auto& p : t)
    for (int i = 0; i < 3; ++i) s += fmt::format(",{:.17g}", p[i]);
}

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> f;
  std::size_t start = 0;
  for (;;) {
    const std::size_t comma = line.find(',', start);
    f.push_back(line.substr(start, comma == std::string::npos ? std::string::npos : comma - start));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return f;
}

}  // namespace

std::string format_observation(const ObservationRow& row) {
  std::string s = fmt::format("{},{}", row.tick, row.camera);
  append_triangle(s, row.markers);
  if (row.reference) {
    s += ",1";
    append_triangle(s, *row.reference);
  } else {
    s += ",0,,,,,,,,,";
  }
  s += '\n';
  return s;
}

std::vector<ObservationRow> read_observations(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) throw std::invalid_argument(file.string() + ": cannot read the file (does it exist?)");
  std::string line;
  std::size_t line_no = 1;
  const auto fail = [&](const std::string& what) {
    throw std::invalid_argument(fmt::format("{}:{}: {}", file.string(), line_no, what));
  };
  if (!std::getline(in, line)) fail("empty file; expected the header line '" + std::string(kObservationsHeader) + "'");
  if (!line.empty() && line.back() == '\r') line.pop_back();
  if (line != kObservationsHeader) fail("expected the header line '" + std::string(kObservationsHeader) + "'");
  std::vector<ObservationRow> rows;
  std::set<std::pair<std::uint64_t, std::string>> seen;
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) continue;
    const auto f = split(line);
    if (f.size() != 21) fail(fmt::format("{} fields; expected 21 ({})", f.size(), kObservationsHeader));
    ObservationRow r;
    const auto [end, ec] = std::from_chars(f[0].data(), f[0].data() + f[0].size(), r.tick);
    if (ec != std::errc() || end != f[0].data() + f[0].size()) fail("tick: expected a non-negative integer");
    r.camera = f[1];
    if (r.camera.empty()) fail("camera: expected a camera id");
    const auto number = [&](std::size_t i) {
      double v = 0;
      const auto [e, err] = std::from_chars(f[i].data(), f[i].data() + f[i].size(), v);
      if (err != std::errc() || e != f[i].data() + f[i].size() || !std::isfinite(v))
        fail(fmt::format("field {} ('{}'): expected a finite number", i + 1, f[i]));
      return v;
    };
    for (int m = 0; m < 3; ++m)
      for (int k = 0; k < 3; ++k) r.markers[m][k] = number(2 + 3 * m + k);
    if (f[11] == "1") {
      Triangle t;
      for (int m = 0; m < 3; ++m)
        for (int k = 0; k < 3; ++k) t[m][k] = number(12 + 3 * m + k);
      r.reference = t;
    } else if (f[11] != "0") {
      fail("ref: expected 0 or 1");
    }
    if (!seen.insert({r.tick, r.camera}).second)
      fail(fmt::format("a second row for camera '{}' at tick {}", r.camera, r.tick));
    rows.push_back(std::move(r));
  }
  return rows;
}

ObservationSet to_views(const std::vector<ObservationRow>& rows, const std::vector<std::string>& ids) {
  std::map<std::string, int> index;
  for (std::size_t i = 0; i < ids.size(); ++i) index[ids[i]] = static_cast<int>(i);
  ObservationSet set;
  std::set<std::uint64_t> reference_ticks;
  for (const ObservationRow& r : rows) {
    const auto it = index.find(r.camera);
    if (it == index.end()) {
      ++set.unknown_rows;
      continue;
    }
    set.views.push_back({r.tick, it->second, r.markers});
    if (r.reference && reference_ticks.insert(r.tick).second) set.reference.push_back({r.tick, *r.reference});
  }
  return set;
}

}  // namespace rgbdflow::calib

#include <rgbdflow/capture/tum.hpp>
#include <rgbdflow/error.hpp>

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

namespace rgbdflow::capture {

namespace fs = std::filesystem;

namespace {

struct Listed {
  double stamp;
  std::string file;
};

// "stamp file" lines of rgb.txt / depth.txt.
std::vector<Listed> read_list(const fs::path& file) {
  std::ifstream in(file);
  if (!in) throw InputError(file.string(), "", "cannot open");
  std::vector<Listed> out;
  std::string line;
  for (int lineno = 1; std::getline(in, line); ++lineno) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ss(line);
    Listed l;
    if (!(ss >> l.stamp >> l.file))
      throw InputError(file.string(), "", fmt::format("line {}: expected \"stamp file\"", lineno));
    out.push_back(std::move(l));
  }
  return out;
}

}  // namespace

bool TumSequence::looks_like(const fs::path& folder) {
  return fs::exists(folder / "associations.txt") ||
         (fs::exists(folder / "rgb.txt") && fs::exists(folder / "depth.txt"));
}

TumSequence::TumSequence(const fs::path& folder, double max_dt) {
  const fs::path assoc = folder / "associations.txt";
  if (fs::exists(assoc)) {
    std::ifstream in(assoc);
    std::string line;
    for (int lineno = 1; std::getline(in, line); ++lineno) {
      if (line.empty() || line[0] == '#') continue;
      std::istringstream ss(line);
      TumFrame f;
      std::string rgb, depth;
      if (!(ss >> f.rgb_stamp >> rgb >> f.stamp >> depth))
        throw InputError(assoc.string(), "",
                         fmt::format("line {}: expected \"ts_rgb rgb_file ts_depth depth_file\"", lineno));
      f.rgb_file = folder / rgb;
      f.depth_file = folder / depth;
      frames_.push_back(std::move(f));
    }
  } else {
    const auto rgb = read_list(folder / "rgb.txt");
    const auto depth = read_list(folder / "depth.txt");
    std::vector<char> used(rgb.size(), 0);
    for (const auto& d : depth) {
      // Nearest rgb stamp (lists are in time order).
      const auto it =
          std::lower_bound(rgb.begin(), rgb.end(), d.stamp, [](const Listed& l, double t) { return l.stamp < t; });
      std::ptrdiff_t best = -1;
      double best_dt = max_dt;
      // The candidates by index: it - 1 before begin() (an empty or later rgb list) would be
      // undefined behaviour (found by tests/fuzz/fuzz_tum.cpp).
      const std::ptrdiff_t at = it - rgb.begin();
      for (const std::ptrdiff_t c : {at - 1, at}) {
        if (c < 0 || c >= static_cast<std::ptrdiff_t>(rgb.size())) continue;
        const double dt = std::abs(rgb[static_cast<std::size_t>(c)].stamp - d.stamp);
        if (dt < best_dt && !used[static_cast<std::size_t>(c)]) {
          best_dt = dt;
          best = c;
        }
      }
      if (best < 0) continue;
      used[static_cast<std::size_t>(best)] = 1;
      frames_.push_back({d.stamp, rgb[static_cast<std::size_t>(best)].stamp, folder / d.file,
                         folder / rgb[static_cast<std::size_t>(best)].file});
    }
  }
  std::sort(frames_.begin(), frames_.end(), [](const TumFrame& a, const TumFrame& b) { return a.stamp < b.stamp; });
  const fs::path gt = folder / "groundtruth.txt";
  std::ifstream in(gt);
  std::string line;
  for (int lineno = 1; in && std::getline(in, line); ++lineno) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ss(line);
    TumPose p;
    double qx, qy, qz, qw;
    if (!(ss >> p.t >> p.position.x() >> p.position.y() >> p.position.z() >> qx >> qy >> qz >> qw))
      throw InputError(gt.string(), "", fmt::format("line {}: expected \"t tx ty tz qx qy qz qw\"", lineno));
    p.orientation = Eigen::Quaterniond(qw, qx, qy, qz).normalized();
    poses_.push_back(p);
  }
}

GroundTruth TumSequence::truth_at(double t) const {
  GroundTruth g;
  g.stamp = t;
  if (poses_.size() < 2 || t < poses_.front().t || t > poses_.back().t) return g;
  auto it = std::upper_bound(poses_.begin(), poses_.end(), t, [](double v, const TumPose& p) { return v < p.t; });
  if (it == poses_.end()) --it;
  const TumPose& b = *it;
  const TumPose& a = *(it - 1);
  const double span = b.t - a.t;
  if (!(span > 0) || span > 0.1) return g;
  const double s = (t - a.t) / span;
  g.valid = true;
  g.position = (1 - s) * a.position + s * b.position;
  g.velocity = (b.position - a.position) / span;
  g.orientation = a.orientation.slerp(s, b.orientation);
  const Eigen::Quaterniond& q = g.orientation;
  g.yaw = std::atan2(2.0 * (q.w() * q.z() + q.x() * q.y()), 1.0 - 2.0 * (q.y() * q.y() + q.z() * q.z()));
  return g;
}

}  // namespace rgbdflow::capture

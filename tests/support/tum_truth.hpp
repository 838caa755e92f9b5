// The TUM RGB-D excerpt in data/tum_fr1_xyz (data/tum_fr1_xyz/README.md): its association list and
// the motion-capture pose of the colour camera at any stamp, for the real-data suites.
#pragma once

#include <rgbdflow/camera_model.hpp>

#include <Eigen/Geometry>

#include <algorithm>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace rgbdflow::tum {

inline const std::string kDir = std::string(RGBDFLOW_DATA_DIR) + "/tum_fr1_xyz/";

struct FramePair {
  double t_rgb = 0, t_depth = 0;
  std::string rgb, depth;  // relative to kDir
};

inline std::vector<FramePair> associations() {
  std::ifstream in(kDir + "associations.txt");
  std::vector<FramePair> out;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ss(line);
    FramePair f;
    ss >> f.t_rgb >> f.rgb >> f.t_depth >> f.depth;
    out.push_back(f);
  }
  return out;
}

// Colour camera pose (camera -> motion-capture world) at time t: linear / slerp interpolation of
// groundtruth.txt's rows.
struct GroundTruth {
  std::vector<double> t;
  std::vector<Eigen::Vector3d> p;
  std::vector<Eigen::Quaterniond> q;
  GroundTruth() {
    std::ifstream in(kDir + "groundtruth.txt");
    std::string line;
    while (std::getline(in, line)) {
      if (line.empty() || line[0] == '#') continue;
      std::istringstream ss(line);
      double ts, x, y, z, qx, qy, qz, qw;
      ss >> ts >> x >> y >> z >> qx >> qy >> qz >> qw;
      t.push_back(ts);
      p.emplace_back(x, y, z);
      q.emplace_back(qw, qx, qy, qz);
    }
  }
  RigidTransform at(double ts) const {
    const auto it = std::upper_bound(t.begin(), t.end(), ts);
    const auto i = static_cast<std::size_t>(
        std::clamp<std::ptrdiff_t>(it - t.begin(), 1, static_cast<std::ptrdiff_t>(t.size()) - 1));
    const double a = (ts - t[i - 1]) / (t[i] - t[i - 1]);
    RigidTransform r;
    r.R = q[i - 1].slerp(a, q[i]).normalized().toRotationMatrix();
    r.T = (1 - a) * p[i - 1] + a * p[i];
    return r;
  }
};

}  // namespace rgbdflow::tum

#include <rgbdflow/capture/sim/calibration.hpp>

#include "random.hpp"

#include <cmath>
#include <cstdio>

namespace rgbdflow::capture::sim {

std::vector<CalibrationSample> calibration_samples(const CameraSpec& camera, const CalibrationOptions& options) {
  std::vector<CalibrationSample> out;
  detail::Rng rng(detail::hash_combine(options.seed, camera.sim.seed_offset));
  const KinectDisparityModel& m = camera.disparity;
  const int steps = static_cast<int>(std::floor((options.z_last - options.z_first) / options.z_step + 1e-9)) + 1;
  out.reserve(static_cast<std::size_t>(steps) * options.samples_per_distance);
  for (int s = 0; s < steps; ++s) {
    const double z = options.z_first + s * options.z_step;
    const double d_true = m.baseline * m.focal / (z + camera.sim.bias_at(z));
    for (int i = 0; i < options.samples_per_distance; ++i) {
      const double d = d_true + camera.sim.disparity_noise_px * rng.normal();
      const int kd = static_cast<int>(std::floor(m.doff - 8.0 * d + 0.5));
      if (kd < 0 || kd >= KinectDisparityModel::kNoDisparity) continue;
      out.push_back({kd, m.depth(kd), z});
    }
  }
  return out;
}

void write_calibration_csv(std::ostream& os, const std::string& camera_id,
                           const std::vector<CalibrationSample>& samples, bool header) {
  if (header) os << "camera,raw,z_measured,z_true\n";
  char line[128];
  for (const CalibrationSample& s : samples) {
    std::snprintf(line, sizeof line, ",%d,%.6f,%.6f\n", s.raw, s.z_measured, s.z_true);
    os << camera_id << line;
  }
}

}  // namespace rgbdflow::capture::sim

#include <rgbdflow/capture/sim/lab_layout.hpp>

#include "random.hpp"

#include <cmath>

namespace rgbdflow::capture::sim {

namespace {

constexpr double kDeg = M_PI / 180.0;

// Unit vector in a seeded random direction.
Eigen::Vector3d random_direction(detail::Rng& rng) {
  Eigen::Vector3d v;
  do v = Eigen::Vector3d(rng.normal(), rng.normal(), rng.normal());
  while (v.norm() < 1e-6);
  return v.normalized();
}

nlohmann::json matrix_json(const Eigen::Matrix3d& m) {
  nlohmann::json j = nlohmann::json::array();
  for (int r = 0; r < 3; ++r) j.push_back({m(r, 0), m(r, 1), m(r, 2)});
  return j;
}

nlohmann::json transform_json(const RigidTransform& t) {
  return {{"R", matrix_json(t.R)}, {"T", {t.T.x(), t.T.y(), t.T.z()}}};
}

// camera_to_world_uncertainty: the sigmas when the axes are independent and alike (rotation and
// translation each), else the 6 x 6 covariance.
nlohmann::json uncertainty_json(const Eigen::Matrix<double, 6, 6>& c) {
  const Eigen::Matrix<double, 6, 6> off = c - Eigen::Matrix<double, 6, 6>(c.diagonal().asDiagonal());
  if (off.isZero(0.0) && c(0, 0) == c(1, 1) && c(1, 1) == c(2, 2) && c(3, 3) == c(4, 4) && c(4, 4) == c(5, 5))
    return {{"sigma_rotation_deg", std::sqrt(c(0, 0)) / kDeg}, {"sigma_translation_m", std::sqrt(c(3, 3))}};
  nlohmann::json rows = nlohmann::json::array();
  for (int r = 0; r < 6; ++r) rows.push_back({c(r, 0), c(r, 1), c(r, 2), c(r, 3), c(r, 4), c(r, 5)});
  return {{"covariance", rows}};
}

nlohmann::json distortion_json(const Distortion& d) {
  return {{"k1", d.k1}, {"k2", d.k2}, {"p1", d.p1}, {"p2", d.p2}, {"k3", d.k3}};
}

// The distortion only where there is one, so pinhole rigs read as before.
nlohmann::json intrinsics_json(const Intrinsics& k) {
  nlohmann::json j = {{"width", k.width}, {"height", k.height}, {"fx", k.fx}, {"fy", k.fy}, {"cx", k.cx}, {"cy", k.cy}};
  if (k.distorted()) j["distortion"] = distortion_json(k.distortion);
  return j;
}

}  // namespace

double bias_rms(const SensorSimulation& sim, double lo, double hi) {
  double sum = 0.0;
  int n = 0;
  for (double z = lo; z <= hi + 1e-9; z += 0.001, ++n) sum += sim.bias_at(z) * sim.bias_at(z);
  return std::sqrt(sum / n);
}

std::vector<CameraSpec> default_lab_cameras(const LabLayoutOptions& options) {
  struct Placement {
    Eigen::Vector3d eye, target;
    std::vector<double> bias;
    double interference;
  };
  // Good sensors: mild over- or under-estimation of a few cm RMS; the drifty one is set below.
  const Placement placements[5] = {
      {{2.0, 0.05, 2.5}, {2.0, 2.3, 0.0}, {0.0, 0.0, 0.008}, 0.08},     // south wall
      {{3.95, 1.3, 2.4}, {2.5, 1.7, 0.0}, {-0.01, 0.0, 0.006}, 0.10},   // east wall, over the cabinet
      {{0.3, 3.7, 2.6}, {2.1, 1.9, 0.0}, {0.01, 0.012, 0.0}, 0.12},     // north-west corner, over the shelf
      {{3.0, 3.95, 2.35}, {2.0, 1.8, 0.0}, {0.0, 0.005, 0.004}, 0.06},  // north wall
      {{0.3, 0.3, 2.45}, {2.2, 2.2, 0.0}, {0.0, 0.01, 0.005}, 0.15},    // south-west corner
  };
  detail::Rng rng(detail::hash_combine(options.seed, 0x6c616235ull));
  std::vector<CameraSpec> cams;
  for (int i = 0; i < 5; ++i) {
    const Placement& pl = placements[i];
    CameraSpec c;
    c.id = std::string("k").append(std::to_string(i));
    c.ir = Intrinsics{640, 480, 594.21, 591.04, 339.31, 242.74};
    c.rgb = Intrinsics{640, 480, 529.22, 525.56, 328.94, 267.48};
    c.ir_to_rgb.R = Eigen::AngleAxisd(0.2 * kDeg, Eigen::Vector3d(0.3, 1.0, 0.1).normalized()).toRotationMatrix();
    c.ir_to_rgb.T = Eigen::Vector3d(0.020, -0.001, -0.011);
    c.sim.true_camera_to_world = look_at(pl.eye, pl.target);
    c.sim.depth_bias = pl.bias;
    if (i == options.drifty_camera) c.sim.depth_bias = {0.0, -0.005, 0.02};
    c.sim.disparity_noise_px = 0.06;  // sigma_z = z^2 sigma_d / (b f) = 1.4e-3 z^2 (Khoshelham)
    c.sim.lateral_noise_px = 0.5;
    c.sim.interference_rate = pl.interference;
    c.sim.colour_noise = 2.0;
    c.sim.seed_offset = 1000 + i;
    // Calibrated pose: the true one with a rotation of fixed angle about a seeded axis and a
    // translation of fixed length in a seeded direction.
    const Eigen::Matrix3d dR =
        Eigen::AngleAxisd(options.calibration_error_deg * kDeg, random_direction(rng)).toRotationMatrix();
    c.camera_to_world.R = c.sim.true_camera_to_world.R * dR;
    c.camera_to_world.T = c.sim.true_camera_to_world.T + options.calibration_error_m * random_direction(rng);
    // What the rig states of that error: a fixed size in a uniformly random direction has, per
    // axis, a standard deviation of size / sqrt(3).
    const double sr = options.calibration_error_deg * kDeg / std::sqrt(3.0);
    const double st = options.calibration_error_m / std::sqrt(3.0);
    c.camera_to_world_covariance.diagonal() << sr * sr, sr * sr, sr * sr, st * st, st * st, st * st;
    const double rms = bias_rms(c.sim);
    c.correction.residual_covariance = Eigen::Vector3d(1e-4, 1e-4, rms * rms).asDiagonal();
    cams.push_back(std::move(c));
  }
  return cams;
}

nlohmann::json rig_json(const std::vector<CameraSpec>& cameras, const std::string& name,
                        const Eigen::Vector3d& room_size) {
  nlohmann::json cams = nlohmann::json::array();
  for (const CameraSpec& c : cameras) {
    cams.push_back({
        {"id", c.id},
        {"ir", intrinsics_json(c.ir)},
        {"rgb", intrinsics_json(c.rgb)},
        {"ir_to_rgb", transform_json(c.ir_to_rgb)},
        {"camera_to_world", transform_json(c.camera_to_world)},
        {"disparity", {{"baseline", c.disparity.baseline}, {"focal", c.disparity.focal}, {"doff", c.disparity.doff}}},
        {"depth_correction",
         {{"coefficients", c.correction.coefficients},
          {"domain", {c.correction.domain_lo, c.correction.domain_hi}},
          {"residual_covariance", matrix_json(c.correction.residual_covariance)}}},
        {"simulation",
         {{"true_camera_to_world", transform_json(c.sim.true_camera_to_world)},
          {"depth_bias", c.sim.depth_bias},
          {"disparity_noise_px", c.sim.disparity_noise_px},
          {"lateral_noise_px", c.sim.lateral_noise_px},
          {"interference_rate", c.sim.interference_rate},
          {"colour_noise", c.sim.colour_noise},
          {"seed_offset", c.sim.seed_offset}}},
    });
    if (!c.camera_to_world_covariance.isZero(0.0))
      cams.back()["camera_to_world_uncertainty"] = uncertainty_json(c.camera_to_world_covariance);
    if (c.min_depth > 0.0 && c.max_depth > c.min_depth) cams.back()["working_range"] = {c.min_depth, c.max_depth};
    nlohmann::json& sim = cams.back()["simulation"];
    if (c.sim.ir_distortion) sim["ir_distortion"] = distortion_json(*c.sim.ir_distortion);
    if (c.sim.rgb_distortion) sim["rgb_distortion"] = distortion_json(*c.sim.rgb_distortion);
  }
  return {{"name", name}, {"room", {{"size", {room_size.x(), room_size.y(), room_size.z()}}}}, {"cameras", cams}};
}

}  // namespace rgbdflow::capture::sim

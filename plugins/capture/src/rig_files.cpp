#include <rgbdflow/capture/rig_files.hpp>
#include <rgbdflow/capture/sim/calibration.hpp>
#include <rgbdflow/capture/sim/lab_layout.hpp>
#include <rgbdflow/depth/depth_calibration.hpp>

#include <cmath>

namespace rgbdflow::capture {

std::vector<CameraSpec> with_fitted_corrections(std::vector<CameraSpec> cameras, int degree) {
  for (auto& cam : cameras) {
    std::vector<depth::DepthPair> pairs;
    for (const auto& s : sim::calibration_samples(cam)) pairs.push_back({cam.id, s.z_measured, s.z_true, s.raw});
    depth::DepthFitOptions opt;
    opt.degree = degree;
    opt.ir = cam.ir;
    cam.correction = depth::fit_depth_correction(pairs, opt).correction;
  }
  return cameras;
}

std::vector<CameraSpec> lab6_cameras() {
  std::vector<CameraSpec> cams = sim::default_lab_cameras();
  CameraSpec c = cams[0];
  c.id = "k5";
  c.sim.true_camera_to_world = sim::look_at({3.7, 3.7, 2.5}, {1.9, 1.9, 0.0});
  c.sim.depth_bias = {0.005, 0.0, 0.004};
  c.sim.interference_rate = 0.10;
  c.sim.seed_offset = 1005;
  // Calibration error of the same size as the others' (1 cm, 0.3 degrees), fixed directions.
  const Eigen::Matrix3d dR =
      Eigen::AngleAxisd(0.3 * M_PI / 180.0, Eigen::Vector3d(1, -2, 1).normalized()).toRotationMatrix();
  c.camera_to_world.R = c.sim.true_camera_to_world.R * dR;
  c.camera_to_world.T = c.sim.true_camera_to_world.T + 0.01 * Eigen::Vector3d(-1, 1, 1).normalized();
  const double rms = sim::bias_rms(c.sim);
  c.correction.residual_covariance = Eigen::Vector3d(1e-4, 1e-4, rms * rms).asDiagonal();
  cams.push_back(std::move(c));
  return cams;
}

std::map<std::string, nlohmann::json> shipped_rigs() {
  std::map<std::string, nlohmann::json> rigs;
  // The lab rigs carry the depth correction fitted to each simulated sensor, as a user would get
  // it from `rgbdflow calibrate-depth` on the simulator's calibration CSV.
  const auto lab5 = with_fitted_corrections(sim::default_lab_cameras());
  rigs["lab5"] = sim::rig_json(lab5, "lab5");
  rigs["lab6"] = sim::rig_json(with_fitted_corrections(lab6_cameras()), "lab6");
  rigs["single"] = sim::rig_json({lab5[0]}, "single");
  // TUM's published freiburg1 RGB calibration (ROS format, d0..d4 = k1, k2, p1, p2, k3); fr1
  // depth is registered to the RGB image, so the depth grid has the same lens.
  const nlohmann::json tum_k = {
      {"width", 640},
      {"height", 480},
      {"fx", 517.306408},
      {"fy", 516.469215},
      {"cx", 318.643040},
      {"cy", 255.313989},
      {"distortion", {{"k1", 0.262383}, {"k2", -0.953104}, {"p1", -0.005358}, {"p2", 0.002628}, {"k3", 1.163314}}}};
  const nlohmann::json identity = {{"R", {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}}, {"T", {0, 0, 0}}};
  rigs["tum_fr1"] = {{"name", "tum_fr1"},
                     {"cameras",
                      {{{"id", "fr1"},
                        {"ir", tum_k},
                        {"rgb", tum_k},
                        {"ir_to_rgb", identity},
                        {"camera_to_world", identity},
                        {"depth_registered", true},
                        {"depth_scale", 5000},
                        // A Kinect v1 measures from about 0.5 m (the frames' nearest depth is
                        // 0.57 m, the desk 0.5-1.1 m away); the paper's 0.8 m is a room's range.
                        {"working_range", {0.5, 4.5}}}}}};
  return rigs;
}

}  // namespace rgbdflow::capture

// rgbdflow/rig.hpp: the camera rig a graph runs on (graphs/rigs/*.json; docs/rig-format.md).
//
// A rig lists the cameras: per camera its IR (depth) and RGB intrinsics with their optional lens
// distortion, the IR->RGB transform, the camera->world extrinsics the pipeline uses
// ("calibrated") with their uncertainty, the raw-disparity model, the depth correction polynomial with its residual
// covariance K_n, and simulator-only sensor parameters (true pose, true lenses, bias, noise,
// interference). Parsing checks every field and reports problems with their JSON pointers.
#pragma once

#include <rgbdflow/camera_model.hpp>
#include <rgbdflow/export.hpp>

#include <nlohmann/json.hpp>

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace rgbdflow {

// Depth correction z_cor = z - f(z), f a polynomial in the scaled variable
// t = (2 z - (lo + hi)) / (hi - lo) over the domain [lo, hi], in the Chebyshev basis
// (numerically sound for degree 8). An empty coefficient list means no correction.
struct DepthCorrection {
  std::vector<double> coefficients;  // c_0 .. c_degree (Chebyshev T_i)
  double domain_lo = 0.8, domain_hi = 4.5;
  Eigen::Matrix3d residual_covariance = Eigen::Matrix3d::Zero();  // K_n, m^2, camera frame

  bool enabled() const { return !coefficients.empty(); }
  // f(z) (the estimated error z_measured - z_true), 0 when disabled.
  double error_at(double z) const {
    if (coefficients.empty()) return 0.0;
    const double t = (2.0 * z - (domain_lo + domain_hi)) / (domain_hi - domain_lo);
    // Clenshaw recurrence for sum c_i T_i(t).
    double b1 = 0.0, b2 = 0.0;
    for (std::size_t i = coefficients.size(); i-- > 1;) {
      const double b0 = 2.0 * t * b1 - b2 + coefficients[i];
      b2 = b1;
      b1 = b0;
    }
    return t * b1 - b2 + coefficients[0];
  }
  double corrected(double z) const { return z - error_at(z); }
};

// Simulator-only parameters of one sensor (ignored by real capture).
struct SensorSimulation {
  RigidTransform true_camera_to_world;  // where the camera really is
  std::vector<double> depth_bias{0.0};  // systematic error b(z) = sum b_i z^i, metres
  double disparity_noise_px = 0.05;     // std of sub-pixel disparity noise, px
  double lateral_noise_px = 0.5;        // std of the pattern's lateral shift, px
  double interference_rate = 0.0;       // fraction of pixels lost where views overlap
  double colour_noise = 2.0;            // std of colour sensor noise, 8-bit levels
  std::uint64_t seed_offset = 0;        // decorrelates the cameras' noise
  // The lenses the simulator renders with; empty: the camera's own ir / rgb distortion. Set to
  // render a distortion the pipeline is not told about (or a different one).
  std::optional<Distortion> ir_distortion, rgb_distortion;

  double bias_at(double z) const {
    double b = 0.0, p = 1.0;
    for (double c : depth_bias) {
      b += c * p;
      p *= z;
    }
    return b;
  }
};

struct CameraSpec {
  std::string id;  // e.g. "k0"; used in node ids through ${camera}
  Intrinsics ir, rgb;
  RigidTransform ir_to_rgb;        // IR-camera point -> RGB-camera point
  RigidTransform camera_to_world;  // calibrated extrinsics used by the pipeline
  // How well camera_to_world is known: the covariance of [theta (rad), t (m)], the camera's true
  // pose being R = exp([theta]x) R_rig, T = T_rig + t (theta a small rotation about the world
  // axes, through the camera centre). Zero: the extrinsics are taken as exact.
  Eigen::Matrix<double, 6, 6> camera_to_world_covariance = Eigen::Matrix<double, 6, 6>::Zero();
  KinectDisparityModel disparity;
  DepthCorrection correction;
  bool depth_registered = false;  // depth already given on the RGB grid (TUM data)
  double depth_scale = 0.0;       // >0: depth PNG units per metre (TUM: 5000) instead of raw
  // The sensor's working range as the rig states it ("working_range": [min, max], m): the
  // validity bounds of the depth stages whose graph sets none. 0: not stated (the stages' 0.8, 4.5 m).
  double min_depth = 0.0, max_depth = 0.0;
  SensorSimulation sim;

  // The grid of the depth image: the RGB camera's when depth is registered to it, else the IR's.
  const Intrinsics& depth_grid() const { return depth_registered ? rgb : ir; }
};

// The covariance that the uncertainty of a camera's extrinsics adds to a world point p_w it sees
// (first order): J C J^T with J = [-[p_w - T]x, I], C = camera_to_world_covariance.
inline Eigen::Matrix3d extrinsic_point_covariance(const CameraSpec& camera, const Eigen::Vector3d& p_world) {
  const Eigen::Vector3d r = p_world - camera.camera_to_world.T;
  Eigen::Matrix<double, 3, 6> J;
  J.leftCols<3>() << 0.0, r.z(), -r.y(), -r.z(), 0.0, r.x(), r.y(), -r.x(), 0.0;  // -[r]x
  J.rightCols<3>().setIdentity();
  return J * camera.camera_to_world_covariance * J.transpose();
}

// The world's vertical (its z axis) in the camera's frame, through the calibrated extrinsics.
inline Eigen::Vector3d world_up_in_camera(const CameraSpec& camera) {
  return camera.camera_to_world.R.transpose() * Eigen::Vector3d::UnitZ();
}

struct RGBDFLOW_API Rig {
  std::string name;
  std::filesystem::path file;  // where it was read from ("" when built in code)
  Eigen::Vector3d room_size{4.0, 4.0, 3.0};
  std::vector<CameraSpec> cameras;
  nlohmann::json raw;  // the document as read, for stage-specific extras

  int index_of(const std::string& camera_id) const;  // -1 when absent
};

// Parses a rig; throws InputError listing every problem (file and JSON pointer).
RGBDFLOW_API Rig parse_rig(const nlohmann::json& doc, const std::string& file_for_messages);
RGBDFLOW_API Rig load_rig(const std::filesystem::path& file);

// JSON helpers shared by rig and parameter parsing.
RGBDFLOW_API Eigen::Matrix3d matrix3_from_json(const nlohmann::json& j);
RGBDFLOW_API nlohmann::json to_json(const Eigen::Matrix3d& m);
RGBDFLOW_API nlohmann::json to_json(const RigidTransform& t);

}  // namespace rgbdflow

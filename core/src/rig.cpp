#include <rgbdflow/error.hpp>
#include <rgbdflow/rig.hpp>

#include "json_util.hpp"

#include <fmt/format.h>
#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <limits>
#include <fstream>
#include <iterator>
#include <tuple>

namespace rgbdflow {

using nlohmann::json;

int Rig::index_of(const std::string& camera_id) const {
  for (std::size_t i = 0; i < cameras.size(); ++i)
    if (cameras[i].id == camera_id) return static_cast<int>(i);
  return -1;
}

Eigen::Matrix3d matrix3_from_json(const json& j) {
  Eigen::Matrix3d m;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m(r, c) = j.at(r).at(c).get<double>();
  return m;
}

json to_json(const Eigen::Matrix3d& m) {
  json a = json::array();
  for (int r = 0; r < 3; ++r) a.push_back({m(r, 0), m(r, 1), m(r, 2)});
  return a;
}

json to_json(const RigidTransform& t) { return {{"R", to_json(t.R)}, {"T", {t.T.x(), t.T.y(), t.T.z()}}}; }

namespace {

using detail::JsonFields;

// {"k1": .., "k2": .., "p1": .., "p2": .., "k3": ..}: OpenCV's coefficients, each optional (0),
// finite; other fields are errors (k4..k6 of OpenCV's rational model are not supported).
Distortion read_distortion(JsonFields& f) {
  Distortion d;
  static const char* const kNames[] = {"k1", "k2", "p1", "p2", "k3"};
  double* const values[] = {&d.k1, &d.k2, &d.p1, &d.p2, &d.k3};
  for (const std::string& key : f.keys())
    if (std::find(std::begin(kNames), std::end(kNames), key) == std::end(kNames))
      f.problem("/" + key,
                "unknown distortion coefficient; expected k1, k2, p1, p2, k3 (OpenCV's 5-coefficient model)");
  for (int i = 0; i < 5; ++i) {
    if (!f.has(kNames[i])) continue;
    const double x = f.number(kNames[i]);
    if (std::isfinite(x))
      *values[i] = x;
    else
      f.problem(std::string("/") + kNames[i], fmt::format("= {}. Expected a finite number", x));
  }
  return d;
}

// A distortion the image can be undistorted with (Intrinsics::lens_invertible).
void check_invertible(JsonFields& f, const std::string& sub, const Intrinsics& k) {
  if (!k.distorted() || !(k.fx > 0 && k.fy > 0)) return;
  int u = 0, v = 0;
  if (!k.lens_invertible(&u, &v))
    f.problem(sub, fmt::format("cannot be inverted at pixel ({}, {}) of the {} x {} image (no undistorted ray there, "
                               "or the model folds before it)",
                               u, v, k.width, k.height));
}

Intrinsics read_intrinsics(JsonFields f) {
  Intrinsics k;
  k.width = f.integer("width", 640, 1, 1 << 14);
  k.height = f.integer("height", 480, 1, 1 << 14);
  k.fx = f.positive("fx");
  k.fy = f.positive("fy");
  k.cx = f.number("cx");
  k.cy = f.number("cy");
  if (f.has("distortion")) {
    auto d = f.object("distortion");
    k.distortion = read_distortion(d);
    if (f.ok() && d.ok()) check_invertible(d, "", k);
  }
  return k;
}

// A rigid transform: {"R": 3x3, "T": [3]} or {"position": [3], "look_at": [3], "up": [3]}.
RigidTransform read_transform(JsonFields f) {
  RigidTransform t;
  if (!f.ok()) return t;
  if (f.has("position") || f.has("look_at")) {
    const Eigen::Vector3d eye = f.vector3("position");
    const Eigen::Vector3d target = f.vector3("look_at");
    const Eigen::Vector3d up = f.has("up") ? f.vector3("up") : Eigen::Vector3d(0, 0, 1);
    const Eigen::Vector3d forward = (target - eye).normalized();
    const Eigen::Vector3d right = forward.cross(up);
    if (!forward.allFinite() || right.norm() < 1e-9) {
      f.problem("", "look_at must differ from position and not be along 'up'");
      return t;
    }
    t.R.col(0) = right.normalized();
    t.R.col(1) = forward.cross(t.R.col(0));
    t.R.col(2) = forward;
    t.T = eye;
    return t;
  }
  t.R = f.matrix3("R");
  t.T = f.vector3("T");
  if (f.ok() && (t.R * t.R.transpose() - Eigen::Matrix3d::Identity()).norm() > 1e-4)
    f.problem("/R", "is not a rotation matrix (R R^T != I)");
  if (f.ok() && t.R.determinant() < 0) f.problem("/R", "is a reflection (det R < 0)");
  return t;
}

// {"sigma_rotation_deg": s_r, "sigma_translation_m": s_t} (independent per axis, each optional, 0)
// or {"covariance": 6 x 6 over [rotation rad, translation m]} (rig.hpp: camera_to_world_covariance).
Eigen::Matrix<double, 6, 6> read_pose_uncertainty(JsonFields f) {
  Eigen::Matrix<double, 6, 6> cov = Eigen::Matrix<double, 6, 6>::Zero();
  for (const std::string& key : f.keys())
    if (key != "covariance" && key != "sigma_rotation_deg" && key != "sigma_translation_m")
      f.problem("/" + key, "unknown field; expected covariance, or sigma_rotation_deg and sigma_translation_m");
  if (f.has("covariance")) {
    if (f.has("sigma_rotation_deg") || f.has("sigma_translation_m"))
      f.problem("", "give either covariance or the sigmas, not both");
    const Eigen::MatrixXd m = f.matrix("covariance", 6, 6);
    if (!f.ok()) return cov;
    const double scale = m.cwiseAbs().maxCoeff();
    if (!m.allFinite()) {
      f.problem("/covariance", "has a value that is not a finite number");
    } else if ((m - m.transpose()).cwiseAbs().maxCoeff() > 1e-9 * scale) {
      f.problem("/covariance", "is not symmetric");
    } else if (Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(m, Eigen::EigenvaluesOnly).eigenvalues().minCoeff() <
               -1e-9 * scale) {
      f.problem("/covariance", "is not positive semi-definite (a variance cannot be negative)");
    } else {
      cov = 0.5 * (m + m.transpose());
    }
    return cov;
  }
  // Bounds where the small-angle (first-order) model still holds, and beyond which a number is a typo.
  const double sr = f.number_in("sigma_rotation_deg", 0.0, 0.0, 10.0) * M_PI / 180.0;
  const double st = f.number_in("sigma_translation_m", 0.0, 0.0, 1.0);
  cov.diagonal() << sr * sr, sr * sr, sr * sr, st * st, st * st, st * st;
  return cov;
}

CameraSpec read_camera(JsonFields f) {
  CameraSpec c;
  c.id = f.string("id");
  if (f.has("id") && f.ok()) {
    // The id becomes part of node ids (rf_${camera}), edges (sim.frames[k0]) and file names.
    if (c.id.empty())
      f.problem("/id", "= \"\". Expected a non-empty camera id such as \"k0\"");
    else if (c.id.find_first_of(".[]/\\ \t\n\r${}") != std::string::npos)
      f.problem("/id", fmt::format("= \"{}\". Expected a camera id without '.', '[', ']', '/', '\\', '$', braces or "
                                   "spaces (it becomes part of node ids, edges and file names)",
                                   c.id));
  }
  c.ir = read_intrinsics(f.object("ir"));
  c.rgb = f.has("rgb") ? read_intrinsics(f.object("rgb")) : c.ir;
  if (f.has("ir_to_rgb")) c.ir_to_rgb = read_transform(f.object("ir_to_rgb"));
  c.camera_to_world = read_transform(f.object("camera_to_world"));
  if (f.has("camera_to_world_uncertainty"))
    c.camera_to_world_covariance = read_pose_uncertainty(f.object("camera_to_world_uncertainty"));
  c.depth_registered = f.boolean("depth_registered", false);
  c.depth_scale = f.non_negative("depth_scale", 0.0);  // 0: raw disparity; > 0: units per metre
  if (f.has("working_range")) {
    // numbers() returns the default {NaN} (no JSON number) after reporting a value of the wrong type.
    const auto r = f.numbers("working_range", {std::numeric_limits<double>::quiet_NaN()});
    if (r.size() == 1 && std::isnan(r[0])) {
    } else if (r.size() != 2 || !(r[0] > 0.0) || !(r[0] < r[1]) || !(r[1] <= 20.0)) {
      std::string v;
      for (const double x : r) v += (v.empty() ? "" : ", ") + fmt::format("{}", x);
      f.problem("/working_range", fmt::format("= [{}]. Expected [min, max] in metres with 0 < min < max <= 20", v));
    } else {
      c.min_depth = r[0];
      c.max_depth = r[1];
    }
  }
  if (f.has("disparity")) {
    auto d = f.object("disparity");
    c.disparity.baseline = d.positive("baseline", 0.075);
    c.disparity.focal = d.positive("focal", 580.0);
    c.disparity.doff = d.number("doff", 1090.0);
  }
  if (f.has("depth_correction")) {
    auto d = f.object("depth_correction");
    c.correction.coefficients = d.numbers("coefficients", {});
    if (d.has("domain")) {
      const auto dom = d.numbers("domain", {});
      if (dom.size() != 2 || !(dom[0] < dom[1])) {
        d.problem("/domain", "expected [lo, hi] with lo < hi");
      } else {
        c.correction.domain_lo = dom[0];
        c.correction.domain_hi = dom[1];
      }
    }
    if (d.has("residual_covariance")) c.correction.residual_covariance = d.matrix3("residual_covariance");
  }
  c.sim.true_camera_to_world = c.camera_to_world;
  if (f.has("simulation")) {
    auto s = f.object("simulation");
    if (s.has("true_camera_to_world")) c.sim.true_camera_to_world = read_transform(s.object("true_camera_to_world"));
    c.sim.depth_bias = s.numbers("depth_bias", {0.0});
    // The simulator's bias polynomial has at most 4 coefficients (b0 + b1 z + b2 z^2 + b3 z^3):
    // refused here, so that validate says what run would.
    if (c.sim.depth_bias.size() > 4)
      s.problem("/depth_bias", fmt::format("has {} coefficients. Expected at most 4 (b0 .. b3 of sum b_i z^i)",
                                           c.sim.depth_bias.size()));
    c.sim.disparity_noise_px = s.non_negative("disparity_noise_px", c.sim.disparity_noise_px);
    c.sim.lateral_noise_px = s.non_negative("lateral_noise_px", c.sim.lateral_noise_px);
    c.sim.interference_rate = s.number_in("interference_rate", c.sim.interference_rate, 0.0, 1.0);
    c.sim.colour_noise = s.non_negative("colour_noise", c.sim.colour_noise);
    c.sim.seed_offset = static_cast<std::uint64_t>(s.integer("seed_offset", 0, 0, 1LL << 40));
    // The true lenses (simulator only): default the camera's own distortion.
    for (const auto& [key, lens, k] : {std::tuple{"ir_distortion", &c.sim.ir_distortion, &c.ir},
                                       std::tuple{"rgb_distortion", &c.sim.rgb_distortion, &c.rgb}}) {
      if (!s.has(key)) continue;
      auto d = s.object(key);
      *lens = read_distortion(d);
      if (d.ok()) {
        Intrinsics rendered = *k;
        rendered.distortion = **lens;
        check_invertible(d, "", rendered);
      }
    }
  }
  return c;
}

}  // namespace

Rig parse_rig(const json& doc, const std::string& file) {
  std::vector<Problem> problems;
  JsonFields root(doc, file, "", problems);
  Rig rig;
  rig.raw = doc;
  rig.name = root.string("name", "");
  if (root.has("room")) {
    auto room = root.object("room");
    rig.room_size = room.vector3("size");
  }
  const json* cams = root.array("cameras");
  if (cams) {
    if (cams->empty()) root.problem("/cameras", "a rig needs at least one camera");
    for (std::size_t i = 0; i < cams->size(); ++i) {
      JsonFields cf((*cams)[i], file, fmt::format("/cameras/{}", i), problems);
      if (!(*cams)[i].is_object()) {
        cf.problem("", "expected an object");
        continue;
      }
      CameraSpec c = read_camera(cf);
      for (std::size_t j = 0; j < rig.cameras.size(); ++j)
        if (!c.id.empty() && rig.cameras[j].id == c.id)
          cf.problem("/id", fmt::format("duplicate camera id '{}' (also /cameras/{})", c.id, j));
      rig.cameras.push_back(std::move(c));
    }
  }
  if (!problems.empty()) throw InputError(std::move(problems));
  return rig;
}

Rig load_rig(const std::filesystem::path& file) {
  const json doc = detail::read_json_file(file);
  Rig rig = parse_rig(doc, file.string());
  rig.file = file;
  return rig;
}

}  // namespace rgbdflow

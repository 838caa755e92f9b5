// rgbdflow/camera_model.hpp: plain camera and sensor types shared by the algorithm libraries.
//
// Header-only, no framework types: pinhole intrinsics with optional lens distortion (OpenCV's
// k1, k2, p1, p2, k3 model), rigid transforms and the Kinect v1 raw-disparity <-> depth model
// (docs/algorithms.md §1). Conventions, pinned by tests:
//   - camera frames are OpenCV's: x right, y down, z forward (metres);
//   - a RigidTransform maps points of its source frame into its target frame: p' = R p + T.
//     `ir_to_rgb` maps IR-camera points into the RGB camera; `camera_to_world` maps IR-camera
//     points into the world (room) frame, whose z axis points up.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cmath>
#include <cstdint>

namespace rgbdflow {

// Lens distortion, OpenCV's model (cv::projectPoints with k1, k2, p1, p2, k3), on normalised
// coordinates (x, y) = (X / Z, Y / Z) of a camera-frame point:
//   r^2 = x^2 + y^2,  radial = 1 + k1 r^2 + k2 r^4 + k3 r^6,
//   x_d = x radial + 2 p1 x y + p2 (r^2 + 2 x^2),
//   y_d = y radial + p1 (r^2 + 2 y^2) + 2 p2 x y,
// and the pixel is (fx x_d + cx, fy y_d + cy). All zero (the default): a pinhole camera.
struct Distortion {
  double k1 = 0, k2 = 0, p1 = 0, p2 = 0, k3 = 0;

  bool none() const { return k1 == 0.0 && k2 == 0.0 && p1 == 0.0 && p2 == 0.0 && k3 == 0.0; }
  bool operator==(const Distortion& o) const {
    return k1 == o.k1 && k2 == o.k2 && p1 == o.p1 && p2 == o.p2 && k3 == o.k3;
  }
  bool operator!=(const Distortion& o) const { return !(*this == o); }

  // Distorted normalised coordinates of undistorted ones.
  Eigen::Vector2d distort(const Eigen::Vector2d& n) const {
    const double x = n.x(), y = n.y();
    const double r2 = x * x + y * y;
    const double radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
    return {x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
            y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y};
  }
  // d distort / d (x, y).
  Eigen::Matrix2d jacobian(const Eigen::Vector2d& n) const {
    const double x = n.x(), y = n.y();
    const double r2 = x * x + y * y;
    const double radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
    const double dradial = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2);  // d radial / d r^2
    Eigen::Matrix2d j;
    j(0, 0) = radial + 2.0 * x * x * dradial + 2.0 * p1 * y + 6.0 * p2 * x;
    j(0, 1) = 2.0 * x * y * dradial + 2.0 * p1 * x + 2.0 * p2 * y;
    j(1, 0) = 2.0 * x * y * dradial + 2.0 * p1 * x + 2.0 * p2 * y;
    j(1, 1) = radial + 2.0 * y * y * dradial + 6.0 * p1 * y + 2.0 * p2 * x;
    return j;
  }
  // Undistorted normalised coordinates n with distort(n) = nd: Newton's method from nd with step
  // halving, until the residual stops decreasing (at most 100 steps). *converged (when given)
  // says whether |distort(n) - nd| <= 1e-12 (5e-10 px at f = 500); the best iterate is returned
  // either way. A strong model that folds may converge to a preimage beyond the fold: check
  // unfolded_to(n) (Intrinsics::lens_invertible does, at an image's border).
  Eigen::Vector2d undistort(const Eigen::Vector2d& nd, bool* converged = nullptr) const {
    Eigen::Vector2d n = nd;
    double err = 0.0;
    if (!none()) {
      Eigen::Vector2d f = distort(n) - nd;
      err = f.squaredNorm();
      for (int it = 0; it < 100 && err > 1e-32; ++it) {
        const Eigen::Matrix2d j = jacobian(n);
        if (!(std::abs(j.determinant()) > 1e-300)) break;
        const Eigen::Vector2d step = j.inverse() * f;
        bool better = false;
        double s = 1.0;
        for (int h = 0; h < 30 && !better; ++h, s *= 0.5) {
          const Eigen::Vector2d m = n - s * step;
          const Eigen::Vector2d fm = distort(m) - nd;
          if (fm.squaredNorm() < err) {
            n = m;
            f = fm;
            err = fm.squaredNorm();
            better = true;
          }
        }
        if (!better) break;
      }
    }
    if (converged) *converged = err <= 1e-24;
    return n;
  }
  // Whether the model is one to one from the optical axis out to n: the Jacobian's determinant
  // stays positive along the segment [0, n] (32 samples). False past a fold (e.g. k1 = -1 alone
  // at r >= 0.58), where two rays map to one pixel.
  bool unfolded_to(const Eigen::Vector2d& n) const {
    for (int i = 1; i <= 32; ++i)
      if (!(jacobian(n * (i / 32.0)).determinant() > 0.0)) return false;
    return true;
  }
};

struct Intrinsics {
  int width = 640;
  int height = 480;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  Distortion distortion;  // lens distortion; zero: pinhole

  Intrinsics() = default;
  // {width, height, fx, fy, cx, cy} as before the lens, or with it.
  Intrinsics(int width_px, int height_px, double fx_px, double fy_px, double cx_px, double cy_px, Distortion lens = {})
      : width(width_px), height(height_px), fx(fx_px), fy(fy_px), cx(cx_px), cy(cy_px), distortion(lens) {}

  bool distorted() const { return !distortion.none(); }

  // Pixel (u, v) of a camera-frame point, through the lens; the point must have z > 0.
  Eigen::Vector2d project(const Eigen::Vector3d& p) const {
    if (distortion.none()) return {fx * p.x() / p.z() + cx, fy * p.y() / p.z() + cy};
    return pixel(distortion.distort({p.x() / p.z(), p.y() / p.z()}));
  }
  // Pixel of distorted normalised coordinates: (fx x_d + cx, fy y_d + cy).
  Eigen::Vector2d pixel(const Eigen::Vector2d& nd) const { return {fx * nd.x() + cx, fy * nd.y() + cy}; }
  // The ray (x / z, y / z) of pixel (u, v): the undistorted normalised coordinates, so the pixel
  // sees the points z (x, y, 1). Iterative with distortion (Distortion::undistort): build tables
  // once rather than calling it per pixel and frame.
  Eigen::Vector2d ray(double u, double v, bool* converged = nullptr) const {
    const Eigen::Vector2d nd((u - cx) / fx, (v - cy) / fy);
    if (distortion.none()) {
      if (converged) *converged = true;
      return nd;
    }
    return distortion.undistort(nd, converged);
  }
  // Camera-frame point at depth z (along the optical axis) seen at pixel (u, v).
  Eigen::Vector3d back_project(double u, double v, double z) const {
    if (distortion.none()) return {(u - cx) * z / fx, (v - cy) * z / fy, z};
    const Eigen::Vector2d r = ray(u, v);
    return {r.x() * z, r.y() * z, z};
  }
  // Whether every pixel has one ray: at each border pixel (they bound the image's radius) the
  // undistortion converges and the model does not fold between the axis and the ray. Otherwise
  // false, with the first bad pixel in *bad_u, *bad_v (when given). True for a pinhole.
  bool lens_invertible(int* bad_u = nullptr, int* bad_v = nullptr) const {
    if (distortion.none()) return true;
    auto bad = [&](int u, int v) {
      bool converged = false;
      const Eigen::Vector2d n = ray(u, v, &converged);
      if (converged && distortion.unfolded_to(n)) return false;
      if (bad_u) *bad_u = u;
      if (bad_v) *bad_v = v;
      return true;
    };
    for (int u = 0; u < width; ++u)
      if (bad(u, 0) || bad(u, height - 1)) return false;
    for (int v = 1; v + 1 < height; ++v)
      if (bad(0, v) || bad(width - 1, v)) return false;
    return true;
  }
};

struct RigidTransform {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d T = Eigen::Vector3d::Zero();

  Eigen::Vector3d apply(const Eigen::Vector3d& p) const { return R * p + T; }
  RigidTransform inverse() const { return {R.transpose(), -(R.transpose() * T)}; }
  RigidTransform operator*(const RigidTransform& o) const { return {R * o.R, R * o.T + T}; }
};

// Kinect v1 raw 11-bit disparity kd (0..2047, 2047 = none): d = (doff - kd) / 8 pixels and
// z = b f / d (ROS kinect_calibration technical notes; docs/algorithms.md §1).
struct KinectDisparityModel {
  static constexpr std::uint16_t kNoDisparity = 2047;
  static constexpr int kLevels = 2048;

  double baseline = 0.075;  // m
  double focal = 580.0;     // IR focal length used by the disparity model, px
  double doff = 1090.0;     // disparity offset, raw units

  // Depth in metres for a raw level, or 0 where the level has no (positive) disparity.
  double depth(int kd) const {
    if (kd >= kNoDisparity || kd < 0) return 0.0;
    const double d = (doff - kd) / 8.0;
    return d > 0 ? baseline * focal / d : 0.0;
  }
  // Real-valued raw level for a depth (inverse of depth()).
  double raw_level(double z) const { return doff - 8.0 * baseline * focal / z; }
  // Depth step between adjacent raw levels at depth z: dz = z^2 / (8 b f).
  double quantisation_step(double z) const { return z * z / (8.0 * baseline * focal); }
};

}  // namespace rgbdflow

#include <rgbdflow/capture/sim/simulator.hpp>

#include "random.hpp"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>

namespace rgbdflow::capture::sim {

namespace {

constexpr std::uint8_t kBlocked = 1;  // no return: grazing incidence or projector shadow
constexpr std::uint8_t kOverlap = 2;  // surface also seen by another camera (interference)
constexpr std::uint8_t kDark = 4;     // dark surface: loses returns in clusters (realism)
constexpr std::uint8_t kShiny = 8;    // shiny marker tape: loses returns in clusters (realism)
constexpr float kInf = std::numeric_limits<float>::infinity();

constexpr int kNoisePool = 1 << 16;    // entries of the per-row noise pools (plus one row)
constexpr int kClusterCell = 3;        // interference hole clusters: 3 x 3 pixels
constexpr int kClusterMarginX = 128;   // horizontal offset range of the cluster pool, px
constexpr int kClusterRowsFactor = 3;  // cluster pool height: 3 image heights

// Streams of per-row offsets, hashed with (camera seed, tick, row).
enum Stream : std::uint64_t { kDisparity = 1, kLateral = 2, kColour = 3, kCluster = 4, kSurfaceHoles = 5 };

// 8-bit luma (BT.601) of a BGR albedo.
inline double luma(const Eigen::Vector3d& bgr) { return 0.114 * bgr[0] + 0.587 * bgr[1] + 0.299 * bgr[2]; }

// Per-pixel rays of one camera: the world direction of pixel (u, v) is a0 + u au + v av, scaled
// so its camera-frame z is 1; the ray parameter is then the depth along the optical axis. With a
// lens (K.distortion, the TRUE lens the camera renders with) the direction is R (x, y, 1), (x, y)
// the pixel's undistorted normalised coordinates from a per-pixel table built once.
struct RayGrid {
  Eigen::Vector3d origin, a0, au, av;
  Eigen::Matrix3d R;  // camera -> world rotation
  Intrinsics K;
  std::vector<Eigen::Vector2d> n;  // per pixel (row-major), with a lens only
  double r2_max = kInf;            // with a lens: points with larger (x^2 + y^2) project outside

  RayGrid() = default;
  RayGrid(const RigidTransform& camera_to_world, const Intrinsics& k) : R(camera_to_world.R), K(k) {
    origin = camera_to_world.T;
    au = R.col(0) / k.fx;
    av = R.col(1) / k.fy;
    a0 = R.col(2) - k.cx * au - k.cy * av;
    if (!k.distorted()) return;
    int bad_u = 0, bad_v = 0;
    if (!k.lens_invertible(&bad_u, &bad_v))
      throw std::invalid_argument("MultiKinectSimulator: the lens distortion cannot be inverted at pixel (" +
                                  std::to_string(bad_u) + ", " + std::to_string(bad_v) +
                                  ") (it folds within the image)");
    n.resize(static_cast<std::size_t>(k.width) * k.height);
    double r2 = 0.0;
    for (int v = 0; v < k.height; ++v)
      for (int u = 0; u < k.width; ++u) {
        bool converged = false;
        const Eigen::Vector2d q = k.ray(u, v, &converged);
        if (!converged)
          throw std::invalid_argument("MultiKinectSimulator: the lens distortion cannot be inverted at pixel (" +
                                      std::to_string(u) + ", " + std::to_string(v) + ")");
        n[static_cast<std::size_t>(v) * k.width + u] = q;
        if (u == 0 || v == 0 || u == k.width - 1 || v == k.height - 1) r2 = std::max(r2, q.squaredNorm());
      }
    r2_max = 1.21 * r2;  // the image border's largest radius with a 10 % margin
  }
  bool lens() const { return !n.empty(); }
  // Direction of the integer pixel (u, v).
  Eigen::Vector3d dir(int u, int v) const {
    if (!lens()) return a0 + double(u) * au + double(v) * av;
    const Eigen::Vector2d& q = n[static_cast<std::size_t>(v) * K.width + u];
    return R.col(0) * q.x() + R.col(1) * q.y() + R.col(2);
  }
  Eigen::Vector3d to_camera(const Eigen::Vector3d& p) const { return R.transpose() * (p - origin); }
  // Pixel of a camera-frame point with z > 0 through the lens; false (and no pixel) where a lens
  // cannot bring it into the image (beyond r2_max).
  bool project(const Eigen::Vector3d& q, Eigen::Vector2d* px) const {
    if (lens() && (q.x() * q.x() + q.y() * q.y()) > r2_max * q.z() * q.z()) return false;
    *px = K.project(q);
    return true;
  }
};

// The directions of a RayGrid's pixels in another frame (the robot's): M (camera -> that
// frame) applied to the camera-frame ray; the same floats as the world rays for a pinhole grid.
struct FrameRays {
  Eigen::Vector3d b0, bu, bv;  // pinhole: b0 + u bu + v bv
  Eigen::Matrix3d M;           // lens: M (x, y, 1)
  const RayGrid* g = nullptr;

  FrameRays(const RayGrid& grid, const Eigen::Matrix3d& world_to_frame)
      : b0(world_to_frame * grid.a0),
        bu(world_to_frame * grid.au),
        bv(world_to_frame * grid.av),
        M(world_to_frame * grid.R),
        g(&grid) {}
  Eigen::Vector3d dir(int u, int v) const {
    if (!g->lens()) return b0 + u * bu + v * bv;
    const Eigen::Vector2d& q = g->n[static_cast<std::size_t>(v) * g->K.width + u];
    return M.col(0) * q.x() + M.col(1) * q.y() + M.col(2);
  }
};

struct SurfaceHit {
  double t = kInf;
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  Eigen::Vector3d bgr = Eigen::Vector3d::Zero();
};

// Slab test of the ray o + t d against [lo, hi]; returns the entry parameter (inf on a miss or
// when o is inside) and the entry axis.
inline double ray_box(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Eigen::Vector3d& lo,
                      const Eigen::Vector3d& hi, int* axis) {
  double tmin = -kInf, tmax = kInf;
  int ax = 0;
  for (int k = 0; k < 3; ++k) {
    const double inv = 1.0 / d[k];
    double t1 = (lo[k] - o[k]) * inv, t2 = (hi[k] - o[k]) * inv;
    if (t1 > t2) std::swap(t1, t2);
    if (t1 > tmin) {
      tmin = t1;
      ax = k;
    }
    tmax = std::min(tmax, t2);
  }
  if (!(tmax >= tmin) || !(tmin > 0)) return kInf;
  *axis = ax;
  return tmin;
}

Eigen::Vector3d room_albedo(int axis, bool high_side, const Eigen::Vector3d& p) {
  if (axis == 2) {
    if (high_side) return {235, 235, 230};  // ceiling
    const int tile = static_cast<int>(std::floor(p.x() / 0.5)) + static_cast<int>(std::floor(p.y() / 0.5));
    return (tile & 1) ? Eigen::Vector3d(150, 140, 130) : Eigen::Vector3d(105, 100, 95);  // floor tiles
  }
  static const Eigen::Vector3d kWalls[2][2] = {{{150, 190, 150}, {200, 170, 140}},   // x = 0, x = size
                                               {{180, 180, 175}, {190, 150, 170}}};  // y = 0, y = size
  const double stripe = (static_cast<int>(std::floor(p.z() / 0.25)) & 1) ? 1.06 : 0.94;
  return kWalls[axis][high_side ? 1 : 0] * stripe;
}

SurfaceHit cast_static(const SceneConfig& s, const Eigen::Vector3d& o, const Eigen::Vector3d& d) {
  SurfaceHit h;
  int axis = 2;
  bool high = false;
  for (int k = 0; k < 3; ++k) {
    if (d[k] == 0) continue;
    const bool hi = d[k] > 0;
    const double t = ((hi ? s.room_size[k] : 0.0) - o[k]) / d[k];
    if (t < h.t) {
      h.t = t;
      axis = k;
      high = hi;
    }
  }
  h.normal = Eigen::Vector3d::Zero();
  h.normal[axis] = high ? -1.0 : 1.0;
  h.bgr = room_albedo(axis, high, o + h.t * d);
  for (const Obstacle& ob : s.obstacles) {
    int ax = 0;
    const double t = ray_box(o, d, ob.min, ob.max, &ax);
    if (t < h.t) {
      h.t = t;
      h.normal = Eigen::Vector3d::Zero();
      h.normal[ax] = d[ax] > 0 ? -1.0 : 1.0;
      h.bgr = ob.bgr;
    }
  }
  return h;
}

// The robot at one tick, in its own frame (x forward, y left, z up, origin at the base).
struct RobotPose {
  Eigen::Matrix3d R;  // robot -> world
  Eigen::Vector3d base;
  Eigen::Vector3d lo, hi;  // body box in the robot frame
  double disc_z = 0, disc_r2 = 0;
  std::array<Eigen::Vector2d, 3> discs;

  RobotPose(const RobotGeometry& g, const GroundTruth& gt) {
    R = gt.orientation.toRotationMatrix();
    base = gt.base;
    lo = Eigen::Vector3d(-g.length / 2, -g.width / 2, 0.0);
    hi = Eigen::Vector3d(g.length / 2, g.width / 2, g.height);
    disc_z = g.height + g.markers.thickness;
    disc_r2 = g.markers.radius * g.markers.radius;
    discs = g.markers.centres;
  }
  Eigen::Vector3d to_robot(const Eigen::Vector3d& p) const { return R.transpose() * (p - base); }
};

enum class RobotPart { none, side, top, marker };

// Ray (robot frame) against the body and the marker discs; returns t (inf on a miss), the part
// hit and its robot-frame normal.
inline double cast_robot(const RobotPose& rp, const Eigen::Vector3d& o, const Eigen::Vector3d& d, RobotPart* part,
                         Eigen::Vector3d* normal) {
  int ax = 0;
  double t = ray_box(o, d, rp.lo, rp.hi, &ax);
  if (t < kInf) {
    *part = ax == 2 ? RobotPart::top : RobotPart::side;
    *normal = Eigen::Vector3d::Zero();
    (*normal)[ax] = d[ax] > 0 ? -1.0 : 1.0;
  }
  if (d.z() < 0) {
    const double tp = (rp.disc_z - o.z()) / d.z();
    if (tp > 0 && tp < t) {
      const Eigen::Vector2d q = o.head<2>() + tp * d.head<2>();
      bool in = false;
      for (const auto& c : rp.discs) in |= (q - c).squaredNorm() < rp.disc_r2;
      if (in) {
        t = tp;
        *part = RobotPart::marker;
        *normal = Eigen::Vector3d::UnitZ();
      }
    }
  }
  return t;
}

inline std::uint8_t to_u8(double x) { return static_cast<std::uint8_t>(std::clamp(std::lround(x), 0L, 255L)); }

}  // namespace

// Everything one camera needs per tick, allocated once.
struct MultiKinectSimulator::CameraState {
  RayGrid ir, rgb;
  Eigen::Vector3d projector;  // world position of the IR projector
  int w = 0, h = 0, rw = 0, rh = 0;
  std::uint64_t seed = 0;
  std::vector<float> z_static, z_work;  // IR grid, true depth, m
  std::vector<std::uint8_t> flags_static, flags_work;
  std::vector<float> t_rgb;                // RGB grid, background depth, m
  cv::Mat bg_on, bg_off;                   // RGB grid, shaded background
  std::vector<float> disparity_pool;       // N(0, disparity_noise_px)
  std::vector<std::int8_t> lateral_pool;   // round(N(0, lateral_noise_px)), |x| <= 3
  std::vector<std::int16_t> colour_pool;   // round(N(0, colour_noise))
  std::vector<std::uint8_t> cluster_pool;  // (3 h) x (w + margin) cluster thresholds
  int cluster_stride = 0;
  std::uint8_t cluster_threshold = 0;  // interference_rate * 256
  std::uint8_t dark_threshold = 0;     // realism: dark_hole_rate * 256
  std::uint8_t shiny_threshold = 0;    // realism: marker_hole_rate * 256
  std::array<double, 3> gain{1.0, 1.0, 1.0};  // realism: the camera's white balance, B G R
  std::array<float, 4> bias{};         // b(z) = sum bias[i] z^i
  std::array<float, KinectDisparityModel::kLevels> depth_lut{};
  float bf = 0, doff = 0;
  cv::Rect prev_region;             // IR region the robot was drawn into
  std::vector<int> colour_offsets;  // per RGB row, this tick
  std::vector<float> row_z;         // one IR row, gathered at the jittered pixels
  std::vector<std::uint8_t> row_flags;
  bool robot_overlap = false;  // robot also seen by another camera
};

RealismConfig RealismConfig::lab() {
  RealismConfig r;
  r.invalid_band_px = 8;
  r.dark_luminance = 80;
  r.dark_hole_rate = 0.3;
  r.marker_hole_rate = 0.12;
  r.specular = 0.5;
  r.specular_exponent = 12;
  r.white_balance = 0.05;
  r.exposure_s = 0.015;
  r.blur_samples = 3;
  r.distractors = true;
  return r;
}

bool LightingSchedule::light_on(double t) const {
  for (const auto& [t0, t1] : off_intervals)
    if (t >= t0 && t < t1) return false;
  return true;
}

MultiKinectSimulator::~MultiKinectSimulator() = default;
MultiKinectSimulator::MultiKinectSimulator(MultiKinectSimulator&&) noexcept = default;
MultiKinectSimulator& MultiKinectSimulator::operator=(MultiKinectSimulator&&) noexcept = default;

MultiKinectSimulator::MultiKinectSimulator(SimConfig config, std::vector<CameraSpec> cameras)
    : config_(std::move(config)),
      cameras_(std::move(cameras)),
      trajectory_(config_.motion, config_.robot, config_.seed) {
  if (cameras_.empty()) throw std::invalid_argument("MultiKinectSimulator: no cameras");
  if (!(config_.fps > 0)) throw std::invalid_argument("MultiKinectSimulator: fps must be > 0");
  const RealismConfig& real = config_.realism;
  if (real.invalid_band_px < 0 || !(real.dark_hole_rate >= 0 && real.dark_hole_rate <= 1) ||
      !(real.marker_hole_rate >= 0 && real.marker_hole_rate <= 1) || !(real.specular >= 0) ||
      !(real.white_balance >= 0 && real.white_balance < 0.5) || !(real.exposure_s >= 0) || real.blur_samples < 1)
    throw std::invalid_argument(
        "MultiKinectSimulator: realism needs invalid_band_px >= 0, hole rates in [0, 1], specular >= 0, white_balance "
        "in [0, 0.5), exposure_s >= 0 and blur_samples >= 1");
  if (real.distractors)
    for (const Obstacle& d : SceneConfig::distractors(config_.scene.room_size)) config_.scene.obstacles.push_back(d);
  const double cos_grazing = std::cos(config_.grazing_limit_deg * M_PI / 180.0);
  const int n = static_cast<int>(cameras_.size());
  states_.resize(n);
  for (int c = 0; c < n; ++c) {
    const CameraSpec& cam = cameras_[c];
    if (cam.ir.width <= 0 || cam.ir.height <= 0 || cam.rgb.width <= 0 || cam.rgb.height <= 0)
      throw std::invalid_argument("MultiKinectSimulator: camera '" + cam.id + "' has an empty image size");
    if (cam.sim.depth_bias.size() > 4)
      throw std::invalid_argument("MultiKinectSimulator: camera '" + cam.id +
                                  "' sim.depth_bias has more than 4 coefficients");
    auto st = std::make_unique<CameraState>();
    CameraState& s = *st;
    // The true lenses: sim.ir_distortion / rgb_distortion where given, else the rig's.
    Intrinsics ir_lens = cam.ir, rgb_lens = cam.rgb;
    if (cam.sim.ir_distortion) ir_lens.distortion = *cam.sim.ir_distortion;
    if (cam.sim.rgb_distortion) rgb_lens.distortion = *cam.sim.rgb_distortion;
    s.ir = RayGrid(cam.sim.true_camera_to_world, ir_lens);
    s.rgb = RayGrid(cam.sim.true_camera_to_world * cam.ir_to_rgb.inverse(), rgb_lens);
    s.projector = cam.sim.true_camera_to_world.apply(Eigen::Vector3d(cam.disparity.baseline, 0, 0));
    s.w = cam.ir.width;
    s.h = cam.ir.height;
    s.rw = cam.rgb.width;
    s.rh = cam.rgb.height;
    s.seed = detail::hash_combine(detail::hash_combine(config_.seed, cam.sim.seed_offset), c);
    for (std::size_t i = 0; i < cam.sim.depth_bias.size(); ++i) s.bias[i] = static_cast<float>(cam.sim.depth_bias[i]);
    s.bf = static_cast<float>(cam.disparity.baseline * cam.disparity.focal);
    s.doff = static_cast<float>(cam.disparity.doff);
    for (int k = 0; k < KinectDisparityModel::kLevels; ++k) s.depth_lut[k] = static_cast<float>(cam.disparity.depth(k));

    // Static IR background: depth, grazing incidence, projector shadows of the obstacles.
    const std::size_t npx = static_cast<std::size_t>(s.w) * s.h;
    s.z_static.resize(npx);
    s.flags_static.assign(npx, 0);
    for (int v = 0; v < s.h; ++v)
      for (int u = 0; u < s.w; ++u) {
        const Eigen::Vector3d d = s.ir.dir(u, v);
        const SurfaceHit hit = cast_static(config_.scene, s.ir.origin, d);
        const std::size_t i = static_cast<std::size_t>(v) * s.w + u;
        s.z_static[i] = static_cast<float>(hit.t);
        const Eigen::Vector3d p = s.ir.origin + hit.t * d;
        bool blocked = std::abs(hit.normal.dot(d)) < cos_grazing * d.norm();
        const Eigen::Vector3d e = p - s.projector;
        blocked |= hit.normal.dot(e) >= 0;  // the projector sees the surface from behind
        for (const Obstacle& ob : config_.scene.obstacles) {
          int ax = 0;
          blocked |= ray_box(s.projector, e, ob.min, ob.max, &ax) < 0.999;
        }
        s.flags_static[i] = (blocked ? kBlocked : 0) | (luma(hit.bgr) < real.dark_luminance ? kDark : 0);
      }
    s.z_work = s.z_static;
    s.flags_work = s.flags_static;

    // The camera's white balance (realism): a fixed gain per colour channel.
    if (real.white_balance > 0) {
      detail::Rng wb(detail::hash_combine(s.seed, 0x77686974ull));
      for (double& g : s.gain) g = std::clamp(1.0 + real.white_balance * wb.normal(), 0.5, 1.5);
    }
    // Static colour background, lit and unlit.
    const std::size_t nrgb = static_cast<std::size_t>(s.rw) * s.rh;
    s.t_rgb.resize(nrgb);
    s.bg_on.create(s.rh, s.rw, CV_8UC3);
    s.bg_off.create(s.rh, s.rw, CV_8UC3);
    for (int v = 0; v < s.rh; ++v) {
      auto* on = s.bg_on.ptr<std::uint8_t>(v);
      auto* off = s.bg_off.ptr<std::uint8_t>(v);
      for (int u = 0; u < s.rw; ++u) {
        const Eigen::Vector3d d = s.rgb.dir(u, v);
        const SurfaceHit hit = cast_static(config_.scene, s.rgb.origin, d);
        s.t_rgb[static_cast<std::size_t>(v) * s.rw + u] = static_cast<float>(hit.t);
        const Eigen::Vector3d p = s.rgb.origin + hit.t * d;
        const double lambert = std::max(0.0, hit.normal.dot((config_.scene.light_position - p).normalized()));
        const double level = config_.scene.ambient + config_.scene.diffuse * lambert;
        for (int k = 0; k < 3; ++k) {
          on[3 * u + k] = to_u8(hit.bgr[k] * level * s.gain[k]);
          off[3 * u + k] = to_u8(hit.bgr[k] * config_.lighting.off_level * s.gain[k]);
        }
      }
    }

    // Noise pools, deterministic from the camera seed.
    detail::Rng rng(detail::hash_combine(s.seed, 0x706f6f6cull));
    s.disparity_pool.resize(kNoisePool + s.w);
    for (float& x : s.disparity_pool) x = static_cast<float>(cam.sim.disparity_noise_px * rng.normal());
    s.lateral_pool.resize(kNoisePool + s.w);
    for (auto& x : s.lateral_pool)
      x = static_cast<std::int8_t>(std::clamp(std::lround(cam.sim.lateral_noise_px * rng.normal()), -3L, 3L));
    s.colour_pool.resize(2 * kNoisePool + 3 * s.rw);
    for (auto& x : s.colour_pool)
      x = static_cast<std::int16_t>(std::clamp(std::lround(cam.sim.colour_noise * rng.normal()), -127L, 127L));
    s.cluster_stride = s.w + kClusterMarginX;
    const int cluster_rows = kClusterRowsFactor * s.h;
    s.cluster_pool.resize(static_cast<std::size_t>(cluster_rows) * s.cluster_stride);
    const int cells_x = (s.cluster_stride + kClusterCell - 1) / kClusterCell;
    const int cells_y = (cluster_rows + kClusterCell - 1) / kClusterCell;
    std::vector<std::uint8_t> cells(static_cast<std::size_t>(cells_x) * cells_y);
    for (auto& x : cells) x = static_cast<std::uint8_t>(rng.next() >> 56);
    for (int y = 0; y < cluster_rows; ++y)
      for (int x = 0; x < s.cluster_stride; ++x)
        s.cluster_pool[static_cast<std::size_t>(y) * s.cluster_stride + x] =
            cells[static_cast<std::size_t>(y / kClusterCell) * cells_x + x / kClusterCell];
    s.cluster_threshold =
        static_cast<std::uint8_t>(std::clamp(std::lround(cam.sim.interference_rate * 256.0), 0L, 255L));
    s.dark_threshold = static_cast<std::uint8_t>(std::clamp(std::lround(real.dark_hole_rate * 256.0), 0L, 255L));
    s.shiny_threshold = static_cast<std::uint8_t>(std::clamp(std::lround(real.marker_hole_rate * 256.0), 0L, 255L));
    s.colour_offsets.resize(s.rh);
    s.row_z.resize(s.w);
    s.row_flags.resize(s.w);
    states_[c] = std::move(st);
  }
  sees_.assign(n, 0);

  // Interference: a static surface point also seen (in range, unoccluded) by another camera.
  for (int c = 0; c < n; ++c) {
    CameraState& s = *states_[c];
    for (int v = 0; v < s.h; ++v)
      for (int u = 0; u < s.w; ++u) {
        const std::size_t i = static_cast<std::size_t>(v) * s.w + u;
        const Eigen::Vector3d p = s.ir.origin + double(s.z_static[i]) * s.ir.dir(u, v);
        bool seen = false;
        for (int j = 0; j < n && !seen; ++j) {
          if (j == c) continue;
          const CameraState& o = *states_[j];
          const Eigen::Vector3d q = o.ir.to_camera(p);
          if (q.z() < config_.range_min || q.z() > config_.range_max) continue;
          Eigen::Vector2d px;
          if (!o.ir.project(q, &px)) continue;
          const long uu = std::lround(px.x()), vv = std::lround(px.y());
          if (uu < 0 || vv < 0 || uu >= o.w || vv >= o.h) continue;
          const float zo = o.z_static[static_cast<std::size_t>(vv) * o.w + uu];
          seen = std::abs(zo - q.z()) < 0.03 + 0.02 * q.z();
        }
        if (seen) s.flags_static[i] |= kOverlap;
      }
    s.flags_work = s.flags_static;
  }
}

bool MultiKinectSimulator::delivers(int camera, std::uint64_t tick) const {
  for (const Dropout& d : config_.dropouts)
    if (d.camera == camera && tick >= d.first_tick && tick <= d.last_tick) return false;
  return true;
}

cv::Mat MultiKinectSimulator::interference_mask(int camera) const {
  const CameraState& s = *states_.at(camera);
  cv::Mat m(s.h, s.w, CV_8UC1);
  for (int i = 0; i < s.w * s.h; ++i) m.data[i] = (s.flags_static[i] & kOverlap) ? 1 : 0;
  return m;
}

bool MultiKinectSimulator::marker_visible(const GroundTruth& gt, int camera, int marker, View view) const {
  const CameraState& s = *states_.at(camera);
  const Eigen::Vector3d p = gt.markers.at(marker);
  const Eigen::Vector3d q = s.ir.to_camera(p);
  if (q.z() < config_.range_min || q.z() > config_.range_max) return false;
  const RayGrid& g = view == View::kIr ? s.ir : s.rgb;
  const int w = view == View::kIr ? s.w : s.rw, h = view == View::kIr ? s.h : s.rh;
  const Eigen::Vector3d qv = g.to_camera(p);
  if (qv.z() <= 0) return false;
  Eigen::Vector2d px;
  if (!g.project(qv, &px)) return false;
  if (px.x() < 0 || px.y() < 0 || px.x() > w - 1 || px.y() > h - 1) return false;
  if (g.origin.z() <= p.z()) return false;  // the disc faces up
  const Eigen::Vector3d d = p - g.origin;
  if (cast_static(config_.scene, g.origin, d).t < 0.999) return false;
  if (!config_.render_robot) return false;
  const RobotPose rp(config_.robot, gt);
  int ax = 0;
  const Eigen::Vector3d o = rp.to_robot(g.origin);
  return !(ray_box(o, rp.R.transpose() * d, rp.lo, rp.hi, &ax) < 0.999);
}

void MultiKinectSimulator::render(std::uint64_t tick, std::vector<SimFrame>& out) {
  const int n = static_cast<int>(cameras_.size());
  out.resize(n);
  const GroundTruth gt = truth(tick);
  // Robot pixels may lose disparity to interference when another camera sees the robot.
  for (int c = 0; c < n; ++c) {
    const CameraState& s = *states_[c];
    const Eigen::Vector3d q = s.ir.to_camera(gt.position);
    Eigen::Vector2d px(-1, -1);
    if (!(q.z() > 0 && s.ir.project(q, &px))) px = Eigen::Vector2d(-1, -1);
    sees_[c] = q.z() >= config_.range_min && q.z() <= config_.range_max && px.x() >= 0 && px.y() >= 0 && px.x() < s.w &&
               px.y() < s.h;
  }
  const int seeing = static_cast<int>(std::count(sees_.begin(), sees_.end(), char(1)));
  for (int c = 0; c < n; ++c) states_[c]->robot_overlap = seeing - sees_[c] > 0;
  auto one = [&](int c) { render_camera(c, tick, gt, out[c]); };
  if (config_.parallel && n > 1)
    tbb::parallel_for(0, n, one);
  else
    for (int c = 0; c < n; ++c) one(c);
}

namespace {

// Screen bounding box of the robot (body + discs) in a camera; empty when it is behind the
// camera, the whole image when it straddles the camera plane (or, with a lens, leaves the radius
// the lens brings into the image). *z_near: nearest corner depth. With a lens the box's edges
// project to curves: 9 points along each edge are projected besides the corners.
cv::Rect robot_region(const RayGrid& g, int w, int h, const RobotPose& rp, double* z_near) {
  double umin = kInf, umax = -kInf, vmin = kInf, vmax = -kInf, zn = kInf;
  int behind = 0, outside = 0;
  auto corner = [&rp](int k) {
    return Eigen::Vector3d((k & 1) ? rp.hi.x() : rp.lo.x(), (k & 2) ? rp.hi.y() : rp.lo.y(),
                           (k & 4) ? rp.disc_z : rp.lo.z());
  };
  auto add = [&](const Eigen::Vector3d& pr) {
    const Eigen::Vector3d q = g.to_camera(rp.R * pr + rp.base);
    zn = std::min(zn, q.z());
    if (q.z() < 0.05) {
      ++behind;
      return;
    }
    Eigen::Vector2d px;
    if (!g.project(q, &px)) {
      ++outside;
      return;
    }
    umin = std::min(umin, px.x());
    umax = std::max(umax, px.x());
    vmin = std::min(vmin, px.y());
    vmax = std::max(vmax, px.y());
  };
  for (int k = 0; k < 8; ++k) add(corner(k));
  *z_near = std::max(zn, 0.05);
  if (behind == 8) return {};
  if (behind > 0 || outside > 0) return {0, 0, w, h};
  if (g.lens())
    for (int a = 0; a < 8; ++a)
      for (int bit = 1; bit < 8; bit <<= 1)
        if (!(a & bit))  // the 12 edges (a, a | bit)
          for (int i = 1; i < 8; ++i) add(corner(a) + (corner(a | bit) - corner(a)) * (i / 8.0));
  if (behind > 0 || outside > 0) return {0, 0, w, h};
  const int u0 = std::max(0, static_cast<int>(std::floor(umin)) - 2);
  const int v0 = std::max(0, static_cast<int>(std::floor(vmin)) - 2);
  const int u1 = std::min(w, static_cast<int>(std::ceil(umax)) + 3);
  const int v1 = std::min(h, static_cast<int>(std::ceil(vmax)) + 3);
  if (u1 <= u0 || v1 <= v0) return {};
  return {u0, v0, u1 - u0, v1 - v0};
}

inline int row_offset(std::uint64_t seed, std::uint64_t tick, int row, Stream stream, int range) {
  const std::uint64_t h = detail::hash_combine(detail::hash_combine(detail::hash_combine(seed, tick), row), stream);
  return static_cast<int>(h % static_cast<std::uint64_t>(range));
}

}  // namespace

// Compiled for AVX2 and the x86-64 baseline (GCC function multiversioning; the loader picks one):
// the per-pixel depth-model and colour-noise loops run 8-wide on AVX2. No FMA and no reassociation
// in either clone, so frames are bit-identical on every machine.
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && !defined(RGBDFLOW_NO_MULTIVERSIONING)
__attribute__((target_clones("avx2", "default")))
#endif
void MultiKinectSimulator::render_camera(int c, std::uint64_t tick, const GroundTruth& gt, SimFrame& f) {
  CameraState& s = *states_[c];
  f.tick = tick;
  f.stamp = stamp(tick);
  f.delivered = delivers(c, tick);
  if (!f.delivered) return;
  const double cos_grazing = std::cos(config_.grazing_limit_deg * M_PI / 180.0);
  const bool light = config_.lighting.light_on(f.stamp);
  const RobotPose rp(config_.robot, gt);
  const Eigen::Matrix3d Rt = rp.R.transpose();

  // 1. IR: restore the previous robot region, then draw the robot and its projector shadow.
  for (int v = s.prev_region.y; v < s.prev_region.y + s.prev_region.height; ++v) {
    const std::size_t i = static_cast<std::size_t>(v) * s.w + s.prev_region.x;
    std::memcpy(&s.z_work[i], &s.z_static[i], sizeof(float) * s.prev_region.width);
    std::memcpy(&s.flags_work[i], &s.flags_static[i], s.prev_region.width);
  }
  s.prev_region = {};
  if (config_.render_robot) {
    double z_near = 1.0;
    cv::Rect r = robot_region(s.ir, s.w, s.h, rp, &z_near);
    if (r.area() > 0) {
      // The shadow lies on the same rows (projector offset along x), within the largest
      // disparity difference b fx / z_near of the robot's edge.
      // A lens magnifies locally (by less than 2 for the shipped models): twice the margin.
      const int margin =
          static_cast<int>(std::ceil(cameras_[c].disparity.baseline * s.ir.K.fx / z_near)) * (s.ir.lens() ? 2 : 1) + 2;
      r = cv::Rect(r.x - margin, r.y, r.width + 2 * margin, r.height) & cv::Rect(0, 0, s.w, s.h);
      const Eigen::Vector3d o = rp.to_robot(s.ir.origin);
      const Eigen::Vector3d op = rp.to_robot(s.projector);
      const FrameRays rays(s.ir, Rt);  // robot frame, camera z = 1
      const std::uint8_t robot_flags = s.robot_overlap ? kOverlap : 0;
      const RobotGeometry& geo = config_.robot;
      const double dark = config_.realism.dark_luminance;
      const std::uint8_t surface[3] = {static_cast<std::uint8_t>(luma(geo.side_bgr) < dark ? kDark : 0),
                                       static_cast<std::uint8_t>(luma(geo.top_bgr) < dark ? kDark : 0),
                                       static_cast<std::uint8_t>(config_.realism.marker_hole_rate > 0 ? kShiny : 0)};
      for (int v = r.y; v < r.y + r.height; ++v)
        for (int u = r.x; u < r.x + r.width; ++u) {
          const std::size_t i = static_cast<std::size_t>(v) * s.w + u;
          const Eigen::Vector3d d = rays.dir(u, v);
          RobotPart part = RobotPart::none;
          Eigen::Vector3d nr;
          const double t = cast_robot(rp, o, d, &part, &nr);
          if (t < s.z_work[i]) {
            s.z_work[i] = static_cast<float>(t);
            s.flags_work[i] = robot_flags | (std::abs(nr.dot(d)) < cos_grazing * d.norm() ? kBlocked : 0) |
                              surface[part == RobotPart::side ? 0 : (part == RobotPart::top ? 1 : 2)];
          }
          const Eigen::Vector3d p = o + double(s.z_work[i]) * d;
          int ax = 0;
          if (ray_box(op, p - op, rp.lo, rp.hi, &ax) < 0.999) s.flags_work[i] |= kBlocked;
        }
      s.prev_region = r;
    }
  }

  // 2. Depth model, one pass over the IR grid (docs/algorithms.md §2).
  f.raw_disparity.create(s.h, s.w, CV_16UC1);
  if (config_.emit_depth_m) f.depth_m.create(s.h, s.w, CV_32FC1);
  const float zmin = static_cast<float>(config_.range_min), zmax = static_cast<float>(config_.range_max);
  const float b0 = s.bias[0], b1 = s.bias[1], b2 = s.bias[2], b3 = s.bias[3];
  const float bf = s.bf, doff = s.doff;
  const std::uint8_t thr = s.cluster_threshold;
  const int cl_ox = row_offset(s.seed, tick, -1, kCluster, kClusterMarginX);
  const int cl_oy = row_offset(s.seed, tick, -2, kCluster, (kClusterRowsFactor - 1) * s.h);
  // Dark and shiny surfaces' holes: the same cluster pool at another per-tick offset.
  const int sh_ox = row_offset(s.seed, tick, -1, kSurfaceHoles, kClusterMarginX);
  const int sh_oy = row_offset(s.seed, tick, -2, kSurfaceHoles, (kClusterRowsFactor - 1) * s.h);
  const std::uint8_t thr_dark = s.dark_threshold, thr_shiny = s.shiny_threshold;
  const int band = std::min(config_.realism.invalid_band_px, s.w);
  const int w = s.w;
  for (int v = 0; v < s.h; ++v) {
    const float* zr = &s.z_work[static_cast<std::size_t>(v) * w];
    const std::uint8_t* fr = &s.flags_work[static_cast<std::size_t>(v) * w];
    const float* dn = &s.disparity_pool[row_offset(s.seed, tick, v, kDisparity, kNoisePool)];
    const std::int8_t* lj = &s.lateral_pool[row_offset(s.seed, tick, v, kLateral, kNoisePool)];
    const std::uint8_t* cl = &s.cluster_pool[static_cast<std::size_t>(v + cl_oy) * s.cluster_stride + cl_ox];
    const std::uint8_t* sh = &s.cluster_pool[static_cast<std::size_t>(v + sh_oy) * s.cluster_stride + sh_ox];
    auto* raw = f.raw_disparity.ptr<std::uint16_t>(v);
    // (a) lateral error: gather at the jittered pixel (scalar), (b) the disparity model,
    // branch-free so it vectorises, (c) depth by lookup.
    float* gz = s.row_z.data();
    std::uint8_t* gf = s.row_flags.data();
    for (int u = 0; u < w; ++u) {
      const int uu = std::min(std::max(u + lj[u], 0), w - 1);
      gz[u] = zr[uu];
      gf[u] = fr[uu];
    }
    for (int u = 0; u < w; ++u) {
      const float z = gz[u];
      const float zb = z + (((b3 * z + b2) * z + b1) * z + b0);
      const float d = bf / zb + dn[u];
      const float level = std::min(std::max(doff - 8.0f * d, -1.0f), 4095.0f);
      const int k = static_cast<int>(level + 1.5f) - 1;  // round half up; level >= -1
      const int fl = gf[u];
      const int in_range = static_cast<int>(z >= zmin) & static_cast<int>(z <= zmax) &
                           static_cast<int>(static_cast<unsigned>(k) <= 2046u);
      const int dropped = (fl & kBlocked) | ((fl >> 1) & static_cast<int>(cl[u] < thr)) |
                          ((fl >> 2) & static_cast<int>(sh[u] < thr_dark)) | ((fl >> 3) & static_cast<int>(sh[u] < thr_shiny));
      const int ok = in_range & (dropped ^ 1);  // 1: a disparity is delivered
      raw[u] = static_cast<std::uint16_t>(KinectDisparityModel::kNoDisparity +
                                          ok * (k - KinectDisparityModel::kNoDisparity));
    }
    for (int u = 0; u < band; ++u) raw[u] = KinectDisparityModel::kNoDisparity;  // the invalid band
    if (config_.emit_depth_m) {
      float* dm = f.depth_m.ptr<float>(v);
      for (int u = 0; u < w; ++u) dm[u] = s.depth_lut[raw[u]];
    }
  }

  // 3. Colour: noisy static background, then the robot's region ray-cast from the RGB pose.
  f.bgr.create(s.rh, s.rw, CV_8UC3);
  const cv::Mat& bg = light ? s.bg_on : s.bg_off;
  const int rowlen = 3 * s.rw;
  for (int v = 0; v < s.rh; ++v) {
    const int off = row_offset(s.seed, tick, v, kColour, 2 * kNoisePool);
    s.colour_offsets[v] = off;
    const std::uint8_t* src = bg.ptr<std::uint8_t>(v);
    const std::int16_t* nz = &s.colour_pool[off];
    std::uint8_t* dst = f.bgr.ptr<std::uint8_t>(v);
    for (int i = 0; i < rowlen; ++i) dst[i] = static_cast<std::uint8_t>(std::min(std::max(src[i] + nz[i], 0), 255));
  }
  if (config_.render_robot) {
    // Motion blur (realism): the robot at `samples` instants over the exposure, centred on the
    // frame's; each colour pixel averages what it sees at each (the robot or the background).
    const RealismConfig& real = config_.realism;
    const int samples = real.exposure_s > 0 ? std::max(real.blur_samples, 1) : 1;
    // Per instant: the robot's pose, and the camera and the light in the robot's frame.
    struct Instant {
      std::optional<RobotPose> pose;
      Eigen::Matrix3d world_to_robot;
      Eigen::Vector3d camera, light;
    };
    std::array<Instant, 8> instants;
    const int ns = std::min(samples, static_cast<int>(instants.size()));
    cv::Rect r;
    for (int k = 0; k < ns; ++k) {
      const double dt = ns > 1 ? real.exposure_s * (static_cast<double>(k) / (ns - 1) - 0.5) : 0.0;
      Instant& in = instants[k];
      in.pose.emplace(config_.robot, ns > 1 ? trajectory_.at(f.stamp + dt) : gt);
      in.world_to_robot = in.pose->R.transpose();
      in.camera = in.pose->to_robot(s.rgb.origin);
      in.light = in.pose->to_robot(config_.scene.light_position);
      double z_near = 1.0;
      r |= robot_region(s.rgb, s.rw, s.rh, *in.pose, &z_near);
    }
    const RobotGeometry& g = config_.robot;
    for (int v = r.y; v < r.y + r.height; ++v) {
      std::uint8_t* dst = f.bgr.ptr<std::uint8_t>(v);
      const std::uint8_t* back = bg.ptr<std::uint8_t>(v);
      const std::int16_t* nz = &s.colour_pool[s.colour_offsets[v]];
      for (int u = r.x; u < r.x + r.width; ++u) {
        const float t_bg = s.t_rgb[static_cast<std::size_t>(v) * s.rw + u];
        const Eigen::Vector3d ray = s.rgb.dir(u, v);
        Eigen::Vector3d acc = Eigen::Vector3d::Zero();
        int hits = 0;
        for (int k = 0; k < ns; ++k) {
          const Instant& in = instants[k];
          const Eigen::Vector3d& o = in.camera;
          const Eigen::Vector3d d = in.world_to_robot * ray;
          RobotPart part = RobotPart::none;
          Eigen::Vector3d nr;
          const double t = cast_robot(*in.pose, o, d, &part, &nr);
          if (!(t < t_bg)) {
            for (int c = 0; c < 3; ++c) acc[c] += back[3 * u + c];
            continue;
          }
          ++hits;
          const Eigen::Vector3d p = o + t * d;
          const Eigen::Vector3d to_light = (in.light - p).normalized();
          const double level = light ? config_.scene.ambient + config_.scene.diffuse * std::max(0.0, nr.dot(to_light))
                                     : config_.lighting.off_level;
          const Eigen::Vector3d& albedo =
              part == RobotPart::marker ? g.markers.bgr : (part == RobotPart::top ? g.top_bgr : g.side_bgr);
          double highlight = 0.0;  // the marker tape's specular highlight (white), room light only
          if (part == RobotPart::marker && light && real.specular > 0) {
            const Eigen::Vector3d mirror = 2.0 * nr.dot(to_light) * nr - to_light;
            highlight = real.specular * std::pow(std::max(0.0, mirror.dot(-d.normalized())), real.specular_exponent);
          }
          for (int c = 0; c < 3; ++c) acc[c] += (albedo[c] * level + 255.0 * highlight) * s.gain[c];
        }
        if (hits == 0) continue;
        for (int c = 0; c < 3; ++c)
          dst[3 * u + c] = static_cast<std::uint8_t>(
              std::clamp(static_cast<int>(std::lround(acc[c] / ns)) + nz[3 * u + c], 0, 255));
      }
    }
  }
}

}  // namespace rgbdflow::capture::sim

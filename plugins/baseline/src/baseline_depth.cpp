// BaselineDepth (baseline_depth.hpp): depth.pipeline's chain, one OpenCV call per step where
// OpenCV has one, the obvious plain loop where it has none.
#include <rgbdflow/baseline/baseline_depth.hpp>

#include <rgbdflow/depth/projection.hpp>

#include <opencv2/imgproc.hpp>

#include <cstdint>
#include <stdexcept>

namespace rgbdflow::baseline {

BaselineDepth::BaselineDepth(const CameraSpec& camera, const depth::DepthPipelineOptions& o) : cam_(camera) {
  if (cam_.depth_scale > 0.0 || cam_.depth_registered)
    throw std::invalid_argument("baseline.depth supports Kinect raw disparity on the IR grid only");
  validity_ = o.lut.validity;
  min_depth_ = o.lut.min_depth;
  max_depth_ = o.lut.max_depth;
  correction_ = o.lut.correction && cam_.correction.enabled();
  filter_ = o.temporal_filter;
  depth::TemporalFilterOptions fo = o.filter;
  fo.disparity = cam_.disparity;
  kc_ = depth::KalmanCoefficients::from(fo);
  // Raw level -> corrected metres, once per level in double: z = b f / d, d = (doff - raw) / 8;
  // no disparity (2047) or d <= 0, outside [min_depth, max_depth] (on the measured depth) or
  // corrected to <= 0: 0.
  const KinectDisparityModel& dm = cam_.disparity;
  table_.assign(KinectDisparityModel::kLevels, 0.0f);
  for (int raw = 0; raw < KinectDisparityModel::kNoDisparity; ++raw) {
    const double d = (dm.doff - raw) / 8.0;
    if (d <= 0.0) continue;
    double z = dm.baseline * dm.focal / d;
    if (validity_ && (z < min_depth_ || z > max_depth_)) continue;
    if (correction_) z = cam_.correction.corrected(z);
    if (z > 0.0) table_[raw] = static_cast<float>(z);
  }
  // Per-pixel ray images (x/z, y/z) of the IR grid (undistorted through its lens).
  const depth::RayTable rays(cam_.ir, true);
  const cv::Size size(cam_.ir.width, cam_.ir.height);
  ax_.create(size, CV_32FC1);
  ay_.create(size, CV_32FC1);
  for (int v = 0; v < size.height; ++v)
    for (int u = 0; u < size.width; ++u) {
      ax_.at<float>(v, u) = rays.rx_row(v)[u];
      ay_.at<float>(v, u) = rays.ry_row(v)[u];
    }
  zs_ = cv::Mat::zeros(size, CV_32FC1);
  ps_ = cv::Mat::zeros(size, CV_32FC1);
  if (kc_.constant_velocity) {
    ws_ = cv::Mat::zeros(size, CV_32FC1);
    p12s_ = cv::Mat::zeros(size, CV_32FC1);
    p22s_ = cv::Mat::zeros(size, CV_32FC1);
  }
}

void BaselineDepth::process(const cv::Mat& raw, const cv::Mat& bgr, cv::Mat& depth, cv::Mat& xyz, cv::Mat& colour) {
  to_depth(raw);
  filter(depth);
  back_project(depth, xyz);
  if (bgr.empty()) return;
  registration_maps(depth);
  remap(bgr, colour);
}

// z = table[raw] (levels above 2047 are not 11-bit: invalid).
void BaselineDepth::to_depth(const cv::Mat& raw) {
  if (raw.type() != CV_16UC1 || raw.size() != ax_.size())
    throw std::invalid_argument("baseline.depth: raw depth must be CV_16UC1 of the IR grid's size");
  z_.create(raw.size(), CV_32FC1);
  for (int v = 0; v < raw.rows; ++v) {
    const std::uint16_t* r = raw.ptr<std::uint16_t>(v);
    float* z = z_.ptr<float>(v);
    for (int u = 0; u < raw.cols; ++u) z[u] = r[u] < KinectDisparityModel::kLevels ? table_[r[u]] : 0.0f;
  }
}

// The temporal filter of temporal_filter.hpp, pixel by pixel; m: measured depth (0 = invalid).
void BaselineDepth::filter(cv::Mat& depth) {
  depth.create(z_.size(), CV_32FC1);
  if (!filter_) {
    z_.copyTo(depth);
    return;
  }
  if (kc_.constant_velocity) return filter_constant_velocity(depth);
  for (int v = 0; v < z_.rows; ++v) {
    const float* mr = z_.ptr<float>(v);
    float* zr = zs_.ptr<float>(v);
    float* pr = ps_.ptr<float>(v);
    float* out = depth.ptr<float>(v);
    for (int u = 0; u < z_.cols; ++u) {
      const float m = mr[u];
      float& z = zr[u];
      float& p = pr[u];
      if (m <= 0.0f) {  // no measurement: no depth
        z = 0.0f;
        p = 0.0f;
      } else {
        const float r = kc_.r_coeff * m * m * m * m;     // r = sigma_z(m)^2 = c m^4
        const float pp = p + kc_.q_abs + kc_.q_rel * r;  // P- = P + q
        const float nu = m - z;                          // innovation
        const float s = pp + r;
        if (z <= 0.0f || nu * nu > kc_.gate2 * s) {  // no state, or outside the gate: reset
          z = m;
          p = r;
        } else {
          const float k = pp / s;  // eq. 4
          z = z + k * nu;          // eq. 5
          p = (1.0f - k) * pp;     // eq. 6
        }
      }
      out[u] = z;
    }
  }
}

// The constant-velocity filter of temporal_filter.hpp, pixel by pixel: state (z, w), P 2 x 2.
void BaselineDepth::filter_constant_velocity(cv::Mat& depth) {
  const float qa = kc_.accel_var;
  for (int v = 0; v < z_.rows; ++v)
    for (int u = 0; u < z_.cols; ++u) {
      const float m = z_.at<float>(v, u);
      float& z = zs_.at<float>(v, u);
      float& w = ws_.at<float>(v, u);
      float& p11 = ps_.at<float>(v, u);
      float& p12 = p12s_.at<float>(v, u);
      float& p22 = p22s_.at<float>(v, u);
      if (m <= 0.0f) {  // no measurement: no depth, no state
        z = w = p11 = p12 = p22 = 0.0f;
      } else {
        const float r = kc_.r_coeff * m * m * m * m;
        // Prediction: x- = F x, P- = F P F' + Q with F = [1 1; 0 1], Q = qa [1/4 1/2; 1/2 1].
        const float zp = z + w;
        const float a11 = p11 + 2.0f * p12 + p22 + qa / 4.0f;
        const float a12 = p12 + p22 + qa / 2.0f;
        const float a22 = p22 + qa;
        const float nu = m - zp;
        const float s = a11 + r;
        if (z <= 0.0f || nu * nu > kc_.gate2 * s) {  // no state, or outside the gate: reset
          z = m;
          w = 0.0f;
          p11 = r;
          p12 = 0.0f;
          p22 = kc_.velocity_var0;
        } else {
          const float k1 = a11 / s, k2 = a12 / s;
          z = zp + k1 * nu;
          w = w + k2 * nu;
          p11 = (1.0f - k1) * a11;
          p12 = (1.0f - k1) * a12;
          p22 = a22 - k2 * a12;
        }
      }
      depth.at<float>(v, u) = z;
    }
}

// xyz = z (ax, ay, 1).
void BaselineDepth::back_project(const cv::Mat& depth, cv::Mat& xyz) {
  cv::multiply(depth, ax_, x_);
  cv::multiply(depth, ay_, y_);
  const cv::Mat channels[3] = {x_, y_, depth};
  cv::merge(channels, 3, xyz);
}

// p' = R (z ray) + T projected with the RGB intrinsics (through the RGB lens: OpenCV's model,
// camera_model.hpp), pixel by pixel in double (the calibration's type); map -1e4 (outside:
// black) without depth or behind the camera.
void BaselineDepth::registration_maps(const cv::Mat& depth) {
  const Eigen::Matrix3d& R = cam_.ir_to_rgb.R;
  const Eigen::Vector3d& T = cam_.ir_to_rgb.T;
  const Distortion& dist = cam_.rgb.distortion;
  const bool distorted = cam_.rgb.distorted();
  map_x_.create(depth.size(), CV_32FC1);
  map_y_.create(depth.size(), CV_32FC1);
  for (int v = 0; v < depth.rows; ++v) {
    const float* zr = depth.ptr<float>(v);
    const float* axr = ax_.ptr<float>(v);
    const float* ayr = ay_.ptr<float>(v);
    float* mxr = map_x_.ptr<float>(v);
    float* myr = map_y_.ptr<float>(v);
    for (int u = 0; u < depth.cols; ++u) {
      const double z = zr[u];
      float& mx = mxr[u];
      float& my = myr[u];
      mx = my = -1e4f;
      if (z <= 0.0) continue;
      const double x = axr[u] * z, y = ayr[u] * z;
      const double px = R(0, 0) * x + R(0, 1) * y + R(0, 2) * z + T(0);
      const double py = R(1, 0) * x + R(1, 1) * y + R(1, 2) * z + T(1);
      const double pz = R(2, 0) * x + R(2, 1) * y + R(2, 2) * z + T(2);
      if (pz <= 1e-6) continue;
      Eigen::Vector2d n(px / pz, py / pz);
      if (distorted) n = dist.distort(n);
      const double nx = n.x(), ny = n.y();
      mx = static_cast<float>(cam_.rgb.fx * nx + cam_.rgb.cx);
      my = static_cast<float>(cam_.rgb.fy * ny + cam_.rgb.cy);
    }
  }
}

// NEAREST, as depth.pipeline (which rounds floor(x + 0.5) where OpenCV rounds half to even: the
// two differ only on exact ties).
void BaselineDepth::remap(const cv::Mat& bgr, cv::Mat& colour) {
  cv::remap(bgr, colour, map_x_, map_y_, cv::INTER_NEAREST, cv::BORDER_CONSTANT, cv::Scalar(0, 0, 0));
}

}  // namespace rgbdflow::baseline

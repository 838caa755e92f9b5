// BaselineDepth (baseline_depth.hpp): depth.pipeline's chain, one OpenCV call per step.
#include <rgbdflow/baseline/baseline_depth.hpp>

#include <rgbdflow/depth/projection.hpp>

#include <opencv2/imgproc.hpp>

#include <stdexcept>
#include <utility>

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
}

void BaselineDepth::process(const cv::Mat& raw, const cv::Mat& bgr, cv::Mat& depth, cv::Mat& xyz, cv::Mat& colour) {
  to_depth(raw);
  if (validity_) validity();
  if (correction_) correct();
  mask_invalid();
  filter(depth);
  back_project(depth, xyz);
  if (bgr.empty()) return;
  registration_maps(depth);
  remap(bgr, colour);
}

// Raw level -> metres: z = b f / d, d = (doff - raw) / 8; no disparity (2047) or d <= 0 invalid.
void BaselineDepth::to_depth(const cv::Mat& raw) {
  if (raw.type() != CV_16UC1 || raw.size() != ax_.size())
    throw std::invalid_argument("baseline.depth: raw depth must be CV_16UC1 of the IR grid's size");
  const KinectDisparityModel& dm = cam_.disparity;
  raw.convertTo(rawf_, CV_32F);
  cv::subtract(cv::Scalar(dm.doff), rawf_, d_);
  d_ *= 1.0 / 8.0;
  cv::divide(dm.baseline * dm.focal, d_, z_);
  cv::compare(raw, KinectDisparityModel::kNoDisparity, valid_, cv::CMP_LT);
  cv::compare(d_, 0.0, mask_, cv::CMP_GT);
  cv::bitwise_and(valid_, mask_, valid_);
}

void BaselineDepth::validity() {
  cv::compare(z_, min_depth_, mask_, cv::CMP_GE);
  cv::bitwise_and(valid_, mask_, valid_);
  cv::compare(z_, max_depth_, mask_, cv::CMP_LE);
  cv::bitwise_and(valid_, mask_, valid_);
}

// z -= f(z), f = sum c_i T_i(t), t = (2 z - (lo + hi)) / (hi - lo): Clenshaw per frame, over
// every pixel (the invalid ones too: mask_invalid() zeroes them after).
void BaselineDepth::correct() {
  const DepthCorrection& c = cam_.correction;
  const double a = 2.0 / (c.domain_hi - c.domain_lo), b = -(c.domain_lo + c.domain_hi) / (c.domain_hi - c.domain_lo);
  z_.convertTo(t_, CV_32F, a, b);
  b1_ = cv::Mat::zeros(z_.size(), CV_32FC1);
  b2_ = cv::Mat::zeros(z_.size(), CV_32FC1);
  for (std::size_t i = c.coefficients.size(); i-- > 1;) {
    cv::multiply(t_, b1_, tmp_, 2.0);
    cv::subtract(tmp_, b2_, tmp_);
    cv::add(tmp_, cv::Scalar(c.coefficients[i]), tmp_);
    std::swap(b2_, b1_);
    std::swap(b1_, tmp_);
  }
  cv::multiply(t_, b1_, tmp_);
  cv::subtract(tmp_, b2_, tmp_);
  cv::add(tmp_, cv::Scalar(c.coefficients[0]), tmp_);
  cv::subtract(z_, tmp_, z_);
  cv::compare(z_, 0.0, mask_, cv::CMP_GT);
  cv::bitwise_and(valid_, mask_, valid_);
}

void BaselineDepth::mask_invalid() {
  cv::bitwise_not(valid_, mask_);
  z_.setTo(0.0, mask_);
}

void BaselineDepth::filter(cv::Mat& depth) {
  depth.create(z_.size(), CV_32FC1);
  if (filter_)
    kalman(z_, depth);
  else
    z_.copyTo(depth);
}

// The temporal filter of temporal_filter.hpp in whole-frame arithmetic; m: measured depth.
void BaselineDepth::kalman(const cv::Mat& m, cv::Mat& out) {
  cv::multiply(m, m, tmp_);
  cv::multiply(tmp_, tmp_, r_, kc_.r_coeff);  // r = c m^4
  cv::scaleAdd(r_, kc_.q_rel, ps_, pp_);      // P- = P + q_rel r
  cv::add(pp_, cv::Scalar(kc_.q_abs), pp_);   //      + q_abs
  cv::subtract(m, zs_, nu_);                  // nu = m - z
  cv::add(pp_, r_, s_);                       // s = P- + r
  cv::multiply(nu_, nu_, tmp_);
  cv::multiply(s_, cv::Scalar(kc_.gate2), t_);
  cv::compare(tmp_, t_, keep_, cv::CMP_LE);  // nu^2 <= g^2 s
  cv::compare(m, 0.0, mask_, cv::CMP_GT);
  cv::bitwise_and(keep_, mask_, keep_);
  cv::compare(zs_, 0.0, mask_, cv::CMP_GT);
  cv::bitwise_and(keep_, mask_, keep_);
  cv::add(s_, cv::Scalar(1e-30), tmp_);
  cv::divide(pp_, tmp_, k_);  // eq. 4: K = P- / s
  cv::multiply(k_, nu_, tmp_);
  cv::add(zs_, tmp_, tmp_);  // eq. 5: z + K nu
  m.copyTo(zs_);             // reset: z = m
  tmp_.copyTo(zs_, keep_);
  cv::subtract(cv::Scalar(1.0), k_, tmp_);
  cv::multiply(tmp_, pp_, tmp_);  // eq. 6: (1 - K) P-
  r_.copyTo(ps_);                 // reset: P = r
  tmp_.copyTo(ps_, keep_);
  cv::compare(m, 0.0, mask_, cv::CMP_LE);  // invalid: P = 0
  ps_.setTo(0.0, mask_);
  zs_.copyTo(out);
}

// xyz = z (ax, ay, 1).
void BaselineDepth::back_project(const cv::Mat& depth, cv::Mat& xyz) {
  cv::multiply(depth, ax_, x_);
  cv::multiply(depth, ay_, y_);
  const cv::Mat channels[3] = {x_, y_, depth};
  cv::merge(channels, 3, xyz);
}

// p' = R (z ray) + T projected with the RGB intrinsics (through the RGB lens: OpenCV's model,
// camera_model.hpp); map_x -1e4 (outside: black) without depth or behind the camera.
void BaselineDepth::registration_maps(const cv::Mat& z) {
  const Eigen::Matrix3d& R = cam_.ir_to_rgb.R;
  const Eigen::Vector3d& T = cam_.ir_to_rgb.T;
  cv::Mat p[3];
  for (int i = 0; i < 3; ++i) {
    cv::addWeighted(ax_, R(i, 0), ay_, R(i, 1), R(i, 2), tmp_);  // ray . R row i
    cv::multiply(tmp_, z, p[i]);
    cv::add(p[i], cv::Scalar(T[i]), p[i]);
  }
  cv::compare(p[2], 1e-6, mask_, cv::CMP_LE);
  p[2].setTo(1.0, mask_);
  if (cam_.rgb.distorted()) {
    const Distortion& d = cam_.rgb.distortion;
    cv::divide(p[0], p[2], nx_);
    cv::divide(p[1], p[2], ny_);
    cv::multiply(nx_, nx_, x2_);
    cv::multiply(ny_, ny_, y2_);
    cv::multiply(nx_, ny_, xy_);
    cv::add(x2_, y2_, r2_);
    // radial = 1 + r2 (k1 + r2 (k2 + r2 k3))
    cv::multiply(r2_, d.k3, radial_);
    cv::add(radial_, cv::Scalar(d.k2), radial_);
    cv::multiply(radial_, r2_, radial_);
    cv::add(radial_, cv::Scalar(d.k1), radial_);
    cv::multiply(radial_, r2_, radial_);
    cv::add(radial_, cv::Scalar(1.0), radial_);
    // x_d = x radial + 2 p1 x y + p2 (r2 + 2 x^2); y_d = y radial + p1 (r2 + 2 y^2) + 2 p2 x y
    cv::multiply(nx_, radial_, map_x_);
    cv::scaleAdd(xy_, 2.0 * d.p1, map_x_, map_x_);
    cv::scaleAdd(r2_, d.p2, map_x_, map_x_);
    cv::scaleAdd(x2_, 2.0 * d.p2, map_x_, map_x_);
    cv::multiply(ny_, radial_, map_y_);
    cv::scaleAdd(xy_, 2.0 * d.p2, map_y_, map_y_);
    cv::scaleAdd(r2_, d.p1, map_y_, map_y_);
    cv::scaleAdd(y2_, 2.0 * d.p1, map_y_, map_y_);
    map_x_.convertTo(map_x_, CV_32F, cam_.rgb.fx, cam_.rgb.cx);
    map_y_.convertTo(map_y_, CV_32F, cam_.rgb.fy, cam_.rgb.cy);
  } else {
    cv::divide(p[0], p[2], map_x_, cam_.rgb.fx);
    cv::add(map_x_, cv::Scalar(cam_.rgb.cx), map_x_);
    cv::divide(p[1], p[2], map_y_, cam_.rgb.fy);
    cv::add(map_y_, cv::Scalar(cam_.rgb.cy), map_y_);
  }
  cv::compare(z, 0.0, keep_, cv::CMP_LE);
  cv::bitwise_or(mask_, keep_, mask_);
  map_x_.setTo(-1e4, mask_);  // outside the image: black border
}

// NEAREST, as depth.pipeline (which rounds floor(x + 0.5) where OpenCV rounds half to even: the
// two differ only on exact ties).
void BaselineDepth::remap(const cv::Mat& bgr, cv::Mat& colour) {
  cv::remap(bgr, colour, map_x_, map_y_, cv::INTER_NEAREST, cv::BORDER_CONSTANT, cv::Scalar(0, 0, 0));
}

}  // namespace rgbdflow::baseline

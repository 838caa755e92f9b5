// baseline.depth: the per-camera depth chain of depth.pipeline written "the obvious way", one
// OpenCV call per step over the whole frame (a reference for the benchmarks, not for use):
//   raw -> float (convertTo), depth = b f / ((doff - raw) / 8) (cv::divide), validity by
//   cv::compare masks, the correction polynomial by Clenshaw's recurrence in whole-frame cv::Mat
//   arithmetic, the per-pixel temporal Kalman filter (temporal_filter.hpp: eqs. 4-6 with the gate)
//   in whole-frame cv::Mat arithmetic, back-projection by cv::multiply + cv::merge, and colour
//   registration with cv::remap INTER_LINEAR on maps computed in cv::Mat arithmetic.
// Differences from depth.pipeline (documented in docs/performance.md):
//   - depth is computed in float per pixel rather than looked up in a table built in double:
//     values differ by float rounding (about 1e-7 relative), so a value exactly at min_depth or
//     max_depth may fall on the other side of the bound;
//   - colour is sampled bilinearly (LINEAR) instead of NEAREST, so marker edges blend with
//     their neighbours; pixels without depth are black here, while depth.pipeline registers
//     colour into those within colour_hole_fill (3) px of valid depth along the row;
//   - only Kinect raw disparity on the IR grid is supported (no TUM fixed-point depth).
// Inputs:  frame  RgbdFrame   Kinect raw disparity on the IR grid and colour
// Outputs: depth  DepthFrame  depth (m, 0 = invalid), xyz, bgr on the depth grid (valid = false
//                             when the frame was not delivered)
// Params:  validity true, min_depth 0.8, max_depth 4.5, correction true, temporal_filter true,
//          q_abs 0, q_rel 0.02, gate_sigma 3, sigma_coeff 1.425e-3,
//          noise_model quantisation_aware|axial, registration true: depth.pipeline's parameters
//          (the same declaration, pipeline_stage_base.hpp) without colour_hole_fill
// Example: {"id": "depth_${camera}", "stage": "baseline.depth"}
#include "pipeline_stage_base.hpp"  // plugins/depth/src: depth.pipeline's parameters

#include <rgbdflow/depth/projection.hpp>
#include <rgbdflow/depth/temporal_filter.hpp>
#include <rgbdflow/messages.hpp>
#include <rgbdflow/plugin.hpp>

#include <opencv2/imgproc.hpp>

#include <memory>
#include <stdexcept>
#include <string>

namespace rgbdflow::baseline {
namespace {

// The options are depth.pipeline's (PipelineStageOptions; colour_hole_fill and outputs unused).
class BaselineDepthStage final : public StageOf<depth::PipelineStageOptions> {
 public:
  void declare(StageSpec<depth::PipelineStageOptions>& s) override {
    s.stage("baseline.depth", "depth.pipeline done with one OpenCV call per step (benchmark baseline)");
    s.input(frame_, "frame", "raw Kinect disparity on the IR grid and colour");
    s.output(depth_, "depth", "depth (m), xyz and colour on the depth grid");
    depth::declare_depth_chain_params(s);
    s.stateful();
  }

  void configure(const depth::PipelineStageOptions& o, const StageContext& ctx) override {
    if (ctx.camera < 0) throw std::invalid_argument("baseline.depth must be a per-camera node");
    cam_ = ctx.camera_spec();
    if (cam_.depth_scale > 0.0 || cam_.depth_registered)
      throw std::invalid_argument("baseline.depth supports Kinect raw disparity on the IR grid only");
    validity_ = o.lut.validity;
    min_depth_ = o.lut.min_depth;
    max_depth_ = o.lut.max_depth;
    correction_ = o.lut.correction && cam_.correction.enabled();
    filter_ = o.temporal_filter;
    registration_ = o.registration;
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

  void process(StageIO& io) override {
    const auto frame = io.get(frame_);
    auto out = derived_message<DepthFrame>(frame);
    if (!frame || !frame->delivered || frame->depth.empty()) return io.emit(depth_, std::move(out));
    if (frame->depth.type() != CV_16UC1 || frame->depth.size() != ax_.size())
      throw std::invalid_argument("baseline.depth: raw depth must be CV_16UC1 of the IR grid's size");
    const KinectDisparityModel& dm = cam_.disparity;

    // Raw level -> metres: z = b f / d, d = (doff - raw) / 8; no disparity (2047) or d <= 0 invalid.
    frame->depth.convertTo(rawf_, CV_32F);
    cv::subtract(cv::Scalar(dm.doff), rawf_, d_);
    d_ *= 1.0 / 8.0;
    cv::divide(dm.baseline * dm.focal, d_, z_);
    cv::compare(frame->depth, KinectDisparityModel::kNoDisparity, valid_, cv::CMP_LT);
    cv::compare(d_, 0.0, mask_, cv::CMP_GT);
    cv::bitwise_and(valid_, mask_, valid_);
    if (validity_) {
      cv::compare(z_, min_depth_, mask_, cv::CMP_GE);
      cv::bitwise_and(valid_, mask_, valid_);
      cv::compare(z_, max_depth_, mask_, cv::CMP_LE);
      cv::bitwise_and(valid_, mask_, valid_);
    }
    if (correction_) {
      // z -= f(z), f = sum c_i T_i(t), t = (2 z - (lo + hi)) / (hi - lo): Clenshaw per frame.
      const DepthCorrection& c = cam_.correction;
      const double a = 2.0 / (c.domain_hi - c.domain_lo),
                   b = -(c.domain_lo + c.domain_hi) / (c.domain_hi - c.domain_lo);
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
    cv::bitwise_not(valid_, mask_);
    z_.setTo(0.0, mask_);

    out->depth.create(z_.size(), CV_32FC1);
    if (filter_) {
      kalman(z_, out->depth);
    } else {
      z_.copyTo(out->depth);
    }
    const cv::Mat& z = out->depth;

    // xyz = z (ax, ay, 1).
    cv::multiply(z, ax_, x_);
    cv::multiply(z, ay_, y_);
    const cv::Mat channels[3] = {x_, y_, z};
    cv::merge(channels, 3, out->xyz);

    if (registration_ && !frame->bgr.empty()) register_colour(z, frame->bgr, out->bgr);
    out->valid = true;
    io.emit(depth_, std::move(out));
  }

 private:
  // The temporal filter of temporal_filter.hpp in whole-frame arithmetic; m: measured depth.
  void kalman(const cv::Mat& m, cv::Mat& out) {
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

  // p' = R (z ray) + T projected with the RGB intrinsics (through the RGB lens: OpenCV's model,
  // camera_model.hpp); cv::remap LINEAR; black without depth.
  void register_colour(const cv::Mat& z, const cv::Mat& bgr, cv::Mat& out) {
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
    cv::remap(bgr, out, map_x_, map_y_, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(0, 0, 0));
  }

  Input<RgbdFrame> frame_;
  Output<DepthFrame> depth_;
  CameraSpec cam_;
  bool validity_ = true, correction_ = true, filter_ = true, registration_ = true;
  double min_depth_ = 0.8, max_depth_ = 4.5;
  depth::KalmanCoefficients kc_;
  cv::Mat ax_, ay_, zs_, ps_;
  cv::Mat rawf_, d_, z_, valid_, mask_, t_, b1_, b2_, tmp_;
  cv::Mat r_, pp_, nu_, s_, k_, keep_, x_, y_, map_x_, map_y_;
  cv::Mat nx_, ny_, x2_, y2_, xy_, r2_, radial_;  // the RGB lens (distorted cameras only)
};

RGBDFLOW_REGISTER_STAGE(BaselineDepthStage);

}  // namespace
}  // namespace rgbdflow::baseline

#include <rgbdflow/depth/temporal_filter.hpp>

#include "depth_kernels.hpp"

#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>

namespace rgbdflow::depth {

KalmanCoefficients KalmanCoefficients::from(const TemporalFilterOptions& o) {
  if (!(o.q_abs >= 0.0) || !(o.q_rel >= 0.0) || !(o.gate_sigma > 0.0) || !(o.sigma_coeff > 0.0) ||
      !(o.accel_sigma > 0.0) || !(o.velocity_sigma > 0.0) || !std::isfinite(o.q_abs) || !std::isfinite(o.q_rel) ||
      !std::isfinite(o.gate_sigma) || !std::isfinite(o.sigma_coeff) || !std::isfinite(o.accel_sigma) ||
      !std::isfinite(o.velocity_sigma))
    throw std::invalid_argument(
        "temporal filter: q_abs = " + std::to_string(o.q_abs) + ", q_rel = " + std::to_string(o.q_rel) +
        ", gate_sigma = " + std::to_string(o.gate_sigma) + ", sigma_coeff = " + std::to_string(o.sigma_coeff) +
        ", accel_sigma = " + std::to_string(o.accel_sigma) + ", velocity_sigma = " + std::to_string(o.velocity_sigma) +
        ". Violated constraint: all finite, q_abs >= 0, q_rel >= 0, gate_sigma > 0, sigma_coeff > 0, "
        "accel_sigma > 0, velocity_sigma > 0");
  // r = c z^4: (k z^2)^2 = k^2 z^4; dz^2 / 12 = z^4 / (12 (8 b f)^2).
  double c = o.sigma_coeff * o.sigma_coeff;
  if (o.noise == DepthNoiseModel::kQuantisationAware) {
    const double bf8 = 8.0 * o.disparity.baseline * o.disparity.focal;
    c += 1.0 / (12.0 * bf8 * bf8);
  }
  KalmanCoefficients k;
  k.q_abs = static_cast<float>(o.q_abs);
  k.q_rel = static_cast<float>(o.q_rel);
  k.r_coeff = static_cast<float>(c);
  k.gate2 = static_cast<float>(o.gate_sigma * o.gate_sigma);
  k.constant_velocity = o.model == PixelMotionModel::kConstantVelocity;
  k.accel_var = static_cast<float>(o.accel_sigma * o.accel_sigma);
  k.velocity_var0 = static_cast<float>(o.velocity_sigma * o.velocity_sigma);
  return k;
}

TemporalDepthFilter::TemporalDepthFilter(int width, int height, const TemporalFilterOptions& options)
    : c_(KalmanCoefficients::from(options)),
      z_(height, width, CV_32FC1, cv::Scalar(0)),
      p_(height, width, CV_32FC1, cv::Scalar(0)) {
  if (c_.constant_velocity)
    for (cv::Mat* m : {&w_, &p12_, &p22_}) *m = cv::Mat::zeros(height, width, CV_32FC1);
}

void TemporalDepthFilter::reset() {
  for (cv::Mat* m : {&z_, &p_, &w_, &p12_, &p22_})
    if (!m->empty()) m->setTo(0);
}

TemporalDepthFilter::StateRow TemporalDepthFilter::row(int v) {
  if (!c_.constant_velocity) return {z_.ptr<float>(v), p_.ptr<float>(v), nullptr, nullptr, nullptr};
  return {z_.ptr<float>(v), p_.ptr<float>(v), w_.ptr<float>(v), p12_.ptr<float>(v), p22_.ptr<float>(v)};
}

RGBDFLOW_PIXEL_CLONES void TemporalDepthFilter::update(const cv::Mat& in, cv::Mat& out) {
  if (in.type() != CV_32FC1 || in.size() != z_.size())
    throw std::invalid_argument("temporal filter: input must be CV_32FC1 of " + std::to_string(z_.cols) + "x" +
                                std::to_string(z_.rows));
  // The rows are filtered in place: into out, a row copied from in first unless out is in.
  const bool in_place = out.data == in.data;
  if (!in_place) out.create(in.size(), CV_32FC1);
  for (int v = 0; v < in.rows; ++v) {
    float* o = out.ptr<float>(v);
    if (!in_place) std::memcpy(o, in.ptr<float>(v), sizeof(float) * static_cast<std::size_t>(in.cols));
    detail::filter_row(row(v), o, c_, in.cols);
  }
}

}  // namespace rgbdflow::depth

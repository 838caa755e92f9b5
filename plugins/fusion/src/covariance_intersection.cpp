// Covariance intersection and baselines; rules and contracts in covariance_intersection.hpp.
#include <rgbdflow/fusion/covariance_intersection.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <limits>
#include <stdexcept>
#include <string>

namespace rgbdflow::fusion {
namespace {

constexpr std::array<std::pair<WeightRule, std::string_view>, 8> kRuleNames{{
    {WeightRule::kTraceInformation, "trace_information"},
    {WeightRule::kImprovedFast, "improved_fast"},
    {WeightRule::kOptimal, "optimal"},
    {WeightRule::kP, "p"},
    {WeightRule::kPK, "pk"},
    {WeightRule::kPKZ, "pkz"},
    {WeightRule::kNaive, "naive"},
    {WeightRule::kNearestCamera, "nearest_camera"},
}};

[[noreturn]] void bad_input(std::size_t index, const std::string& what) {
  throw std::invalid_argument("covariance intersection: input " + std::to_string(index) + ": " + what);
}

// det of a symmetric positive semi-definite matrix: prod diag(L)^2, 0 when the Cholesky fails
// (then the matrix is singular, e.g. I_total - I_1 = 0 for one input).
double det_psd(const Eigen::MatrixXd& m, Eigen::LLT<Eigen::MatrixXd>& llt) {
  llt.compute(m);
  if (llt.info() != Eigen::Success) return 0.0;
  const double d = llt.matrixLLT().diagonal().prod();
  return d * d;
}

// Euclidean projection of v onto the probability simplex (sort-based; scratch has v's size).
void project_to_simplex(std::vector<double>& v, std::vector<double>& scratch) {
  scratch = v;
  std::sort(scratch.begin(), scratch.end(), std::greater<>());
  double cum = 0, tau = 0;
  for (std::size_t j = 0; j < scratch.size(); ++j) {
    cum += scratch[j];
    const double t = (cum - 1.0) / static_cast<double>(j + 1);
    if (scratch[j] - t > 0) tau = t;
  }
  for (double& x : v) x = std::max(x - tau, 0.0);
}

}  // namespace

std::string_view to_string(WeightRule rule) {
  for (const auto& [r, name] : kRuleNames) {
    if (r == rule) return name;
  }
  return "unknown";
}

WeightRule weight_rule_from_string(std::string_view name) {
  std::string all;
  for (const auto& [r, n] : kRuleNames) {
    if (n == name) return r;
    all += (all.empty() ? "" : ", ") + std::string(n);
  }
  throw std::invalid_argument("unknown weight rule '" + std::string(name) + "'; expected one of: " + all);
}

void CovarianceIntersection::prepare(std::span<const CameraEstimate> inputs, FusionOutput& out) {
  used_.clear();
  d_ = 0;
  for (std::size_t i = 0; i < inputs.size(); ++i) {
    const CameraEstimate& e = inputs[i];
    if (!e.valid) continue;
    const auto d = static_cast<int>(e.mean.size());
    if (d < 1) bad_input(i, "empty mean");
    if (e.covariance.rows() != d || e.covariance.cols() != d) {
      bad_input(i, "covariance must be " + std::to_string(d) + "x" + std::to_string(d));
    }
    if (e.shared.size() != 0 && (e.shared.rows() != d || e.shared.cols() != d || !e.shared.allFinite())) {
      bad_input(i, "shared covariance must be empty or a finite " + std::to_string(d) + "x" + std::to_string(d));
    }
    if (d_ == 0) d_ = d;
    if (d != d_) {
      bad_input(i,
                "dimension " + std::to_string(d) + " differs from " + std::to_string(d_) + " of the first valid input");
    }
    used_.push_back(static_cast<int>(i));
  }
  out.weights.assign(inputs.size(), 0.0);
  out.used = static_cast<int>(used_.size());
  out.has_estimate = !used_.empty();
  if (used_.empty()) return;

  const std::size_t k = used_.size();
  if (info_.size() < k) {
    info_.resize(k);
    info_x_.resize(k);
  }
  w_.resize(k);
  for (std::size_t j = 0; j < k; ++j) {
    const CameraEstimate& e = inputs[static_cast<std::size_t>(used_[j])];
    llt_.compute(e.covariance);
    if (llt_.info() != Eigen::Success || !e.covariance.allFinite() || !e.mean.allFinite()) {
      bad_input(static_cast<std::size_t>(used_[j]), "covariance is not positive definite (or not finite)");
    }
    info_[j].setIdentity(d_, d_);
    llt_.solveInPlace(info_[j]);  // I_n = P_n^-1
    info_x_[j].resize(d_);
    info_x_[j].noalias() = info_[j] * e.mean;  // I_n x_n
  }
  sum_.resize(d_, d_);
  inv_.resize(d_, d_);
  tmp_.resize(d_, d_);
  tmp2_.resize(d_, d_);
}

// tr((sum_n w_n I_n)^-1); inv_ holds the inverse afterwards. +inf when not positive definite.
double CovarianceIntersection::trace_of_fused(const double* w) {
  sum_.setZero();
  for (std::size_t j = 0; j < used_.size(); ++j) sum_ += w[j] * info_[j];
  llt_.compute(sum_);
  if (llt_.info() != Eigen::Success) return std::numeric_limits<double>::infinity();
  inv_.setIdentity();
  llt_.solveInPlace(inv_);
  return inv_.trace();
}

// w_ for trace_information (eq. 48) or improved_fast (Franken & Hupper 2005).
void CovarianceIntersection::closed_form_weights(WeightRule rule) {
  const std::size_t k = used_.size();
  if (rule == WeightRule::kTraceInformation) {
    double s = 0;
    for (std::size_t j = 0; j < k; ++j) s += info_[j].trace();
    for (std::size_t j = 0; j < k; ++j) w_[j] = info_[j].trace() / s;
    return;
  }
  sum_.setZero();
  for (std::size_t j = 0; j < k; ++j) sum_ += info_[j];
  tmp2_ = sum_;  // I_total
  const double D = det_psd(tmp2_, llt_);
  double denom = static_cast<double>(k) * D;
  grad_.resize(k);
  for (std::size_t j = 0; j < k; ++j) {
    tmp_ = tmp2_ - info_[j];
    grad_[j] = det_psd(tmp_, llt_);   // det(I_total - I_j)
    w_[j] = det_psd(info_[j], llt_);  // det(I_j)
    denom += w_[j] - grad_[j];
  }
  for (std::size_t j = 0; j < k; ++j) w_[j] = (D - grad_[j] + w_[j]) / denom;
}

void CovarianceIntersection::weights_optimal() {
  const std::size_t k = used_.size();
  if (k == 1) {
    w_[0] = 1.0;
    return;
  }
  if (k == 2) {
    // Golden-section search of f(t) = tr((t I_1 + (1 - t) I_2)^-1), convex on [0, 1].
    const double g = 0.5 * (std::sqrt(5.0) - 1.0);
    const auto f = [this](double t) {
      const double w[2] = {t, 1.0 - t};
      return trace_of_fused(w);
    };
    double lo = 0, hi = 1;
    double x1 = hi - g * (hi - lo), x2 = lo + g * (hi - lo);
    double f1 = f(x1), f2 = f(x2);
    while (hi - lo > 1e-12) {
      if (f1 <= f2) {
        hi = x2;
        x2 = x1;
        f2 = f1;
        x1 = hi - g * (hi - lo);
        f1 = f(x1);
      } else {
        lo = x1;
        x1 = x2;
        f1 = f2;
        x2 = lo + g * (hi - lo);
        f2 = f(x2);
      }
    }
    double best_t = 0.5 * (lo + hi), best = f(best_t);
    for (const double t : {0.0, 1.0}) {
      const double ft = f(t);
      if (ft < best) {
        best = ft;
        best_t = t;
      }
    }
    w_[0] = best_t;
    w_[1] = 1.0 - best_t;
    return;
  }

  // N >= 3: start from the better of the two closed-form rules.
  w_try_.resize(k);
  grad_.resize(k);
  double best = std::numeric_limits<double>::infinity();
  std::vector<double>& start = start_;
  for (const WeightRule r : {WeightRule::kTraceInformation, WeightRule::kImprovedFast}) {
    closed_form_weights(r);
    const double f = trace_of_fused(w_.data());
    if (f < best) {
      best = f;
      start = w_;
    }
  }
  w_try_ = start;
  w_ = w_try_;
  double fw = trace_of_fused(w_.data());
  for (int it = 0; it < 500; ++it) {
    tmp2_.noalias() = inv_ * inv_;  // P^2
    double gmax = 0;
    for (std::size_t j = 0; j < k; ++j) {
      grad_[j] = -(info_[j].cwiseProduct(tmp2_)).sum();  // d tr P / d w_j = -tr(I_j P^2)
      gmax = std::max(gmax, std::abs(grad_[j]));
    }
    if (!(gmax > 0)) break;
    double step = 1.0 / gmax;
    bool moved = false;
    double change = 0;
    for (int bt = 0; bt < 60; ++bt, step *= 0.5) {
      for (std::size_t j = 0; j < k; ++j) w_try_[j] = w_[j] - step * grad_[j];
      project_to_simplex(w_try_, proj_);
      double sq = 0;
      change = 0;
      for (std::size_t j = 0; j < k; ++j) {
        const double dw = w_try_[j] - w_[j];
        sq += dw * dw;
        change = std::max(change, std::abs(dw));
      }
      if (change == 0) break;
      const double ft = trace_of_fused(w_try_.data());
      if (ft <= fw - 0.5 / step * sq * 1e-4 || (ft < fw && change < 1e-12)) {
        w_.swap(w_try_);
        fw = ft;
        moved = true;
        break;
      }
    }
    if (!moved || change < 1e-12) break;
  }
}

void CovarianceIntersection::fuse(std::span<const CameraEstimate> inputs, FusionOutput& out) {
  prepare(inputs, out);
  if (used_.empty()) return;
  const std::size_t k = used_.size();

  switch (rule_) {
    case WeightRule::kNearestCamera: {
      std::size_t best = 0;
      for (std::size_t j = 1; j < k; ++j) {
        if (inputs[static_cast<std::size_t>(used_[j])].distance <
            inputs[static_cast<std::size_t>(used_[best])].distance) {
          best = j;
        }
      }
      const CameraEstimate& e = inputs[static_cast<std::size_t>(used_[best])];
      out.mean = e.mean;
      out.covariance = e.covariance;
      out.covariance_independent = e.covariance;
      out.covariance_split = e.covariance;
      out.weights[static_cast<std::size_t>(used_[best])] = 1.0;
      return;
    }
    case WeightRule::kNaive:
      for (std::size_t j = 0; j < k; ++j) w_[j] = 1.0;
      break;
    case WeightRule::kTraceInformation:
    case WeightRule::kImprovedFast:
      closed_form_weights(rule_);
      break;
    case WeightRule::kOptimal:
      weights_optimal();
      break;
    case WeightRule::kP:
    case WeightRule::kPK:
    case WeightRule::kPKZ: {
      if (k == 1) {
        w_[0] = 1.0;
        break;
      }
      double S = 0;
      for (std::size_t j = 0; j < k; ++j) {
        const CameraEstimate& e = inputs[static_cast<std::size_t>(used_[j])];
        double s = e.covariance.trace();
        if (rule_ != WeightRule::kP) s += e.K.trace();
        if (rule_ == WeightRule::kPKZ) s += e.distance;
        w_[j] = s;
        S += s;
      }
      const double nm1 = static_cast<double>(k - 1);
      for (std::size_t j = 0; j < k; ++j) {
        w_[j] = S > 0 ? (S - w_[j]) / (nm1 * S) : 1.0 / static_cast<double>(k);
      }
      break;
    }
  }
  combine(inputs, out);
}

void CovarianceIntersection::combine(std::span<const CameraEstimate> inputs, FusionOutput& out) {
  const std::size_t k = used_.size();
  sum_.setZero();
  out.mean.resize(d_);
  out.mean.setZero();
  for (std::size_t j = 0; j < k; ++j) {
    sum_ += w_[j] * info_[j];  // P^-1 = sum w_n I_n   (eq. 45)
    out.mean += w_[j] * info_x_[j];
    out.weights[static_cast<std::size_t>(used_[j])] = w_[j];
  }
  llt_.compute(sum_);
  if (llt_.info() != Eigen::Success) {
    throw std::invalid_argument(
        "covariance intersection: fused information is not positive "
        "definite");
  }
  out.covariance.setIdentity(d_, d_);
  llt_.solveInPlace(out.covariance);  // P
  llt_.solveInPlace(out.mean);        // x = P sum w_n I_n x_n (eq. 44)
  tmp_.setZero();
  for (std::size_t j = 0; j < k; ++j) tmp_ += (w_[j] * w_[j]) * info_[j];
  tmp2_.noalias() = tmp_ * out.covariance;  // two products, no temporary
  out.covariance_independent.noalias() = out.covariance * tmp2_;
  // Shared parts S_n: cov(sum G_n s_n) <= sum G_n S_n G_n^T / omega_n for any correlation of the
  // s_n (omega_n = w_n / sum w, CI's argument), so each adds (1 / omega_n - 1) G_n S_n G_n^T =
  // w_n (W - w_n) P I_n S_n I_n P to the independent covariance.
  out.covariance_split = out.covariance_independent;
  double W = 0;
  for (std::size_t j = 0; j < k; ++j) W += w_[j];
  for (std::size_t j = 0; j < k; ++j) {
    const Eigen::MatrixXd& S = inputs[static_cast<std::size_t>(used_[j])].shared;
    const double c = w_[j] * (W - w_[j]);
    if (S.size() == 0 || !(c > 0)) continue;
    tmp2_.noalias() = info_[j] * S;
    tmp_.noalias() = tmp2_ * info_[j];
    tmp2_.noalias() = out.covariance * tmp_;
    tmp_.noalias() = tmp2_ * out.covariance;
    out.covariance_split += c * tmp_;
  }
}

void transform_to_world(const RigidTransform& tf, Eigen::VectorXd& mean, Eigen::MatrixXd& covariance) {
  const Eigen::Matrix3d& R = tf.R;
  const auto d = mean.size();
  if ((d != 3 && d != 6) || covariance.rows() != d || covariance.cols() != d) {
    throw std::invalid_argument(
        "transform_to_world: expected a 3- or 6-state mean with a "
        "matching covariance, got " +
        std::to_string(d) + " and " + std::to_string(covariance.rows()) + "x" + std::to_string(covariance.cols()));
  }
  const Eigen::Vector3d p = mean.head<3>();
  mean.head<3>() = R * p + tf.T;
  if (d == 6) {
    const Eigen::Vector3d v = mean.tail<3>();
    mean.tail<3>() = R * v;
  }
  // B P B^T block by block, B = blockdiag(R, R): block (i, j) becomes R P_ij R^T.
  for (Eigen::Index i = 0; i < d; i += 3) {
    for (Eigen::Index j = 0; j < d; j += 3) {
      const Eigen::Matrix3d b = covariance.block<3, 3>(i, j);
      covariance.block<3, 3>(i, j) = R * b * R.transpose();
    }
  }
}

}  // namespace rgbdflow::fusion

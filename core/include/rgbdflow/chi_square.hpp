// rgbdflow/chi_square.hpp: the consistency checks of a 3-D position estimate against the truth:
// the chi-square quantile of its NEES, and the three-sigma test.
#pragma once

#include <Eigen/Core>

#include <cmath>

namespace rgbdflow {

// The 95% point of the chi-square distribution with 3 degrees of freedom: a consistent 3 x 3
// covariance has 95% of its NEES values below it.
inline constexpr double kChi2Dof3P95 = 7.814727903251178;

// "The error exceeds three standard deviations": on some axis, |e_i| > 3 sqrt(P_ii). With a
// consistent Gaussian covariance this happens on at most 0.81% of ticks (3 x 0.27%, the two-sided
// 3-sigma tail per axis), which is what lets "at most 1%" be a consistency statement; the norm
// against the largest sigma (|e| > 3 sqrt(lambda_max)) is exceeded on 2.9% of the ticks of an
// isotropic consistent covariance (chi-square 3 dof beyond 9). A P with a non-positive or
// non-finite diagonal counts as exceeded.
inline bool beyond_three_sigma(const Eigen::Vector3d& e, const Eigen::Matrix3d& P) {
  for (int i = 0; i < 3; ++i) {
    if (!(P(i, i) > 0.0) || !std::isfinite(P(i, i)) || !(std::abs(e(i)) <= 3.0 * std::sqrt(P(i, i)))) return true;
  }
  return false;
}

}  // namespace rgbdflow

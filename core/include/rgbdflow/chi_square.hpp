// rgbdflow/chi_square.hpp: chi-square quantiles the consistency checks use (NEES of a 3-D position).
#pragma once

namespace rgbdflow {

// The 95% point of the chi-square distribution with 3 degrees of freedom: a consistent 3 x 3
// covariance has 95% of its NEES values below it.
inline constexpr double kChi2Dof3P95 = 7.814727903251178;

}  // namespace rgbdflow

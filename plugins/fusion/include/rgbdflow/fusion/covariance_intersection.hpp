// rgbdflow/fusion/covariance_intersection.hpp: fusion of per-camera estimates by covariance
// intersection (paper sec. VI; docs/algorithms.md §6) and the baselines.
//
// Covariance intersection (eqs. 44-46), I_n = P_n^-1 the information of input n:
//   P^-1 = sum w_n I_n,  x = P sum w_n I_n x_n,  w_n >= 0,  sum w_n = 1,
// over the valid inputs only (an invalid one gets w_n = 0). Weight rules:
//   trace_information  w_n = tr(I_n) / sum_j tr(I_j)                    (eq. 48, Niehsen)
//   improved_fast      Franken & Hupper 2005, with D = det(I_total), I_total = sum_j I_j:
//                      w_n = (D - det(I_total - I_n) + det(I_n))
//                            / (N D + sum_j (det(I_j) - det(I_total - I_j)))
//   optimal            w minimising tr(P) over the simplex (tr P(w) is convex in w). N = 2:
//                      golden-section search on w_1 in [0, 1] (to 1e-12), endpoints included.
//                      N >= 3: projected gradient (gradient -tr(P I_n P), Euclidean projection
//                      onto the simplex, Armijo backtracking) started from the better of
//                      trace_information and improved_fast, so it is never worse than either;
//                      stops when a step changes w by < 1e-12 or after 500 iterations.
//   p, pk, pkz         the paper's eqs. 51/52 with s_n = tr(P_n), tr(P_n) + tr(K_n),
//                      tr(P_n) + tr(K_n) + Z_n, S = sum s_n:  w_n = (S - s_n) / ((N - 1) S).
//                      As printed, (S - s_n) / S sums to N - 1; the division by N - 1 makes the
//                      weights sum to 1. N = 1 gives w = 1; S = 0 gives uniform weights.
//                      pkz adds Z_n (metres) to traces (square metres), as the paper does; the
//                      mix is kept for fidelity, so the relative influence of Z depends on units.
//                      These weights are nearly uniform for N = 5 (each in [0, 1/(N-1)]).
//   naive              eqs. 42-43, independent information: P^-1 = sum I_n, x = P sum I_n x_n
//                      (not a convex combination; reported weights are 1 for each input used).
//   nearest_camera     the valid input with the smallest Z_n (first one on ties), unchanged;
//                      its weight is 1.
// tr(P_n), tr(K_n) are over the matrices as given; the fused estimates are usually the 3 x 3
// position blocks (the paper fuses positions).
//
// FusionOutput reports the mean, covariance, per-input weights, how many inputs were used and
// has_estimate = false when no input is valid (mean and covariance are then left unchanged,
// e.g. holding the caller's last prediction). Buffers grow to the largest input count and
// dimension seen and are then reused: a fuse() of the same shape does not allocate.
#pragma once

#include <rgbdflow/camera_model.hpp>

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace rgbdflow::fusion {

enum class WeightRule {
  kTraceInformation,
  kImprovedFast,
  kOptimal,
  kP,
  kPK,
  kPKZ,
  kNaive,
  kNearestCamera,
};

// "trace_information", "improved_fast", "optimal", "p", "pk", "pkz", "naive", "nearest_camera".
std::string_view to_string(WeightRule rule);
// Throws std::invalid_argument "unknown weight rule 'X'; expected one of: ..." for others.
WeightRule weight_rule_from_string(std::string_view name);

// One camera's estimate in the common (world) frame.
struct CameraEstimate {
  bool valid = false;
  Eigen::VectorXd mean;                         // d
  Eigen::MatrixXd covariance;                   // d x d, positive definite when valid
  Eigen::Matrix3d K = Eigen::Matrix3d::Zero();  // residual covariance of the depth
                                                // correction of this camera, m^2
  double distance = 0;                          // Z_n: target to camera distance, m
  // The part of `covariance` whose error other inputs may share, correlated in any way (d x d,
  // positive semi-definite, at most `covariance`); the rest is this input's own, independent of
  // the others'. Empty: all of it is its own.
  Eigen::MatrixXd shared;
};

struct FusionOutput {
  bool has_estimate = false;
  Eigen::VectorXd mean;
  Eigen::MatrixXd covariance;  // the rule's P (CI: conservative for any correlation of the inputs)
  // The covariance of `mean` if the inputs' errors are independent: mean = sum G_n x_n with the
  // gains G_n = P w_n I_n, so cov = sum G_n P_n G_n^T = P (sum w_n^2 I_n) P (naive and
  // nearest_camera: their P).
  Eigen::MatrixXd covariance_independent;
  // The covariance of `mean` when each input's error is its own part (covariance - shared,
  // independent between inputs) plus its shared part S_n, correlated in any way: with
  // omega_n = w_n / sum w, cov <= sum G_n (S_n / omega_n + P_n - S_n) G_n^T
  //   = covariance_independent + sum w_n (sum w - w_n) P I_n S_n I_n P.
  // No shared parts: covariance_independent; every input all shared under CI (sum w = 1): the
  // rule's P. nearest_camera: its P.
  Eigen::MatrixXd covariance_split;
  std::vector<double> weights;  // one per input, 0 for the excluded ones
  int used = 0;                 // number of valid inputs used
};

class CovarianceIntersection {
 public:
  explicit CovarianceIntersection(WeightRule rule = WeightRule::kImprovedFast) : rule_(rule) {}

  WeightRule rule() const { return rule_; }
  void set_rule(WeightRule rule) { rule_ = rule; }

  // Fuses the valid inputs into out. Throws std::invalid_argument when valid inputs differ in
  // dimension or a valid covariance is not positive definite (names the input index).
  void fuse(std::span<const CameraEstimate> inputs, FusionOutput& out);

 private:
  void prepare(std::span<const CameraEstimate> inputs, FusionOutput& out);
  void combine(std::span<const CameraEstimate> inputs, FusionOutput& out);
  double trace_of_fused(const double* w);
  void closed_form_weights(WeightRule rule);
  void weights_optimal();

  WeightRule rule_;
  int d_ = 0;
  std::vector<int> used_;                // indices of valid inputs
  std::vector<Eigen::MatrixXd> info_;    // I_n of the used inputs
  std::vector<Eigen::VectorXd> info_x_;  // I_n x_n
  std::vector<double> w_, w_try_, grad_, proj_, start_;
  Eigen::MatrixXd sum_, inv_, tmp_, tmp2_;
  Eigen::LLT<Eigen::MatrixXd> llt_;
};

// Camera frame -> world frame with the camera's extrinsics (p' = R p + T, docs/algorithms.md §6).
// mean: 3 (position: R x + T) or 6 (position and velocity: R x + T, R v); covariance 3 x 3
// (R P R^T) or 6 x 6 (B P B^T, B = blockdiag(R, R)). In place; throws std::invalid_argument
// for other sizes.
void transform_to_world(const RigidTransform& camera_to_world, Eigen::VectorXd& mean, Eigen::MatrixXd& covariance);
inline void transform_to_world(const RigidTransform& camera_to_world, CameraEstimate& e) {
  transform_to_world(camera_to_world, e.mean, e.covariance);
}

}  // namespace rgbdflow::fusion

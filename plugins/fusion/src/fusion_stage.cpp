// The adapter shared by the fusion stages; contracts in fusion_stage.hpp.
#include "fusion_stage.hpp"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <string>

namespace rgbdflow::fusion {

void FusionStage::declare(StageSpec<FusionStageOptions>& s) {
  s.per_camera_input(estimates_, "estimates", "each camera's track (camera frame)");
  s.output(fused_, "fused", "fused position (world frame), weights per rig camera");
  s.param("hold_last", &FusionStageOptions::hold_last)
      .describe("with no camera: carry the last fused position (valid=false)");
  s.choice("covariance",
           Choices<FusedCovariance>{{"split", FusedCovariance::kSplit},
                                    {"independent", FusedCovariance::kIndependent},
                                    {"intersection", FusedCovariance::kIntersection}},
           &FusionStageOptions::covariance)
      .describe(
          "reported covariance on measured ticks: of the fused position with each camera's error split into its "
          "own part (measurement noise, extrinsics) and a part shared with the other cameras (the motion model's), "
          "with all camera errors independent, or the rule's own (CI: a bound for any correlation)");
  s.param("max_coast_s", &FusionStageOptions::max_coast_s)
      .minimum(0)
      .describe("s of prediction without any camera measuring, after which the track is lost (not reported)");
  s.param("max_sigma_m", &FusionStageOptions::max_sigma_m)
      .exclusive_minimum(0)
      .describe("largest position standard deviation reported while coasting, m; beyond it the track is lost");
  s.stateful();
}

void FusionStage::configure(const FusionStageOptions& options, const StageContext& ctx) {
  rig_ = ctx.rig;
  ci_.set_rule(fixed_rule_ ? *fixed_rule_ : options.rule);
  hold_last_ = options.hold_last;
  covariance_ = options.covariance;
  max_coast_s_ = options.max_coast_s;
  max_sigma_m_ = options.max_sigma_m;
  lost_ = true;
  started_ = false;
  inputs_.assign(rig_->cameras.size(), CameraEstimate{});
  est_.assign(rig_->cameras.size(), nullptr);
  for (CameraEstimate& e : inputs_) {
    e.mean = Eigen::VectorXd::Zero(3);
    e.covariance = Eigen::MatrixXd::Identity(3, 3);
  }
}

void FusionStage::process(StageIO& io) {
  auto f = std::make_shared<FusedEstimate>();
  const std::size_t n = inputs_.size();
  auto& est = est_;
  bool measured = false;
  for (std::size_t c = 0; c < n; ++c) {
    CameraEstimate& in = inputs_[c];
    in.valid = false;
    if (!io.connected(estimates_, c)) continue;
    est[c] = io.get(estimates_, c);
    const TrackEstimate* e = est[c].get();
    if (e == nullptr) continue;
    if (!f->truth && e->truth) f->truth = e->truth;
    if (f->stamp == 0.0) f->stamp = e->stamp;
    if (!e->valid || !e->x.allFinite() || !e->P.allFinite()) continue;
    const RigidTransform& T = rig_->cameras[c].camera_to_world;
    in.valid = true;
    in.mean = e->x.head<3>();
    in.covariance = e->P.topLeftCorner<3, 3>();
    transform_to_world(T, in);  // R x + T, R P R^T
    // The motion model's share of the track's covariance may be shared with the other cameras;
    // the measurement noise's and the extrinsics' are this camera's own.
    const double own = std::isfinite(e->measurement_share) ? std::clamp(e->measurement_share, 0.0, 1.0) : 1.0;
    in.shared = (1.0 - own) * in.covariance;
    in.covariance += extrinsic_point_covariance(rig_->cameras[c], in.mean);
    in.K = T.R * e->K * T.R.transpose();  // K_n in the world frame
    in.distance = e->distance;            // Z_n
    measured = measured || e->measured;
  }
  ci_.fuse(inputs_, out_);
  // Measured ticks: the covariance asked for (split: each camera's own part independent, the
  // motion's part shared). A tick of prediction only: CI's bound, since every camera's prediction
  // error comes from the one motion they all extrapolate.
  const Eigen::MatrixXd& fused_P = !measured                                      ? out_.covariance
                                   : covariance_ == FusedCovariance::kSplit       ? out_.covariance_split
                                   : covariance_ == FusedCovariance::kIndependent ? out_.covariance_independent
                                                                                  : out_.covariance;
  f->weights.assign(n, 0.0);
  if (out_.has_estimate && !started_) {  // the first estimate starts the coasting clock
    started_ = true;
    lost_ = false;
    last_measured_stamp_ = f->stamp;
  }
  if (out_.has_estimate && measured) {
    f->status = TrackStatus::kMeasured;
    last_measured_stamp_ = f->stamp;
    lost_ = false;
  } else {
    if (started_) f->coast_s = f->stamp - last_measured_stamp_;  // also while lost
    if (out_.has_estimate && !lost_) {
      const double sigma = std::sqrt(std::max(
          0.0, Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(fused_P, Eigen::EigenvaluesOnly).eigenvalues()(2)));
      if (f->coast_s > max_coast_s_ || !(sigma <= max_sigma_m_))
        lost_ = true;
      else
        f->status = TrackStatus::kCoasting;
    } else {
      lost_ = true;
    }
  }
  if (f->status != TrackStatus::kLost) {
    f->valid = true;
    f->position = out_.mean;
    f->P = fused_P;
    f->cameras_used = out_.used;
    std::size_t best = n;
    for (std::size_t c = 0; c < n; ++c) {
      f->weights[c] = inputs_[c].valid ? out_.weights[c] : 0.0;
      if (inputs_[c].valid && (best == n || f->weights[c] > f->weights[best])) best = c;
    }
    const Eigen::Matrix3d Rw = rig_->cameras[best].camera_to_world.R * est[best]->rotation;
    f->orientation = Eigen::Quaterniond(Rw).normalized();
    have_last_ = true;
    last_position_ = f->position;
    last_P_ = f->P;
  } else if (hold_last_ && have_last_) {
    f->position = last_position_;
    f->P = last_P_;
  }
  for (auto& e : est) e.reset();
  io.emit(fused_, std::move(f));
}

}  // namespace rgbdflow::fusion

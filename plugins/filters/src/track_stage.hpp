// track_stage.hpp: what filters.robust_hinf, filters.kalman and filters.none share: their common
// ports and parameters and one adapter class over TrackFilter (track_filter.hpp has the track
// life, the noise model and the output convention). Each stage file names its stage, adds its own
// parameters and registers it.
#pragma once

#include "track_filter.hpp"

#include <rgbdflow/messages.hpp>
#include <rgbdflow/stage_spec.hpp>

#include <nlohmann/json.hpp>

#include <cstdint>
#include <memory>
#include <string>

namespace rgbdflow::filters {

// The parameters of the filter stages: the track filter's own options (their defaults are
// TrackFilterConfig's) and the tick rate, from which TrackFilterConfig::dt is derived.
struct TrackStageOptions : TrackFilterConfig {
  double fps = 30.0;  // Hz
};

// filters.robust_hinf, filters.kalman and filters.none: ports "pose" (in) and "estimate" (out),
// the noise-model parameters and, unless the kind is FilterKind::kNone, the motion-model and
// track-life parameters. Each stage's declare() names it and calls this one.
class TrackStage : public StageOf<TrackStageOptions> {
 public:
  explicit TrackStage(FilterKind kind) : kind_(kind) {}
  void declare(StageSpec<TrackStageOptions>& s) override;
  void configure(const TrackStageOptions& options, const StageContext& ctx) override;
  void process(StageIO& io) override;
  void finish() override;

 private:
  FilterKind kind_;
  Input<PoseMeasurement> pose_;
  Output<TrackEstimate> estimate_;
  std::string node_id_;
  std::unique_ptr<TrackFilter> filter_;
  Eigen::Matrix3d K_ = Eigen::Matrix3d::Zero();
  Eigen::Matrix3d rotation_ = Eigen::Matrix3d::Identity();
  std::uint64_t first_failed_tick_ = 0;
  bool failed_seen_ = false;
};

}  // namespace rgbdflow::filters

// track_stage.hpp: what filters.robust_hinf, filters.kalman and filters.none share: their common
// parameters and one adapter class over TrackFilter (track_filter.hpp has the track life, the
// noise model and the output convention). Each stage file adds its own info() and registration.
#pragma once

#include "track_filter.hpp"

#include <rgbdflow/messages.hpp>
#include <rgbdflow/stage.hpp>

#include <nlohmann/json.hpp>

#include <cstdint>
#include <memory>
#include <string>

namespace rgbdflow::filters {

// Ports "pose" (in) and "estimate" (out), the noise-model parameters and, unless `measurement_only`
// (filters.none), the motion-model and track-life parameters.
void add_track_ports_and_params(StageInfo& info, bool measurement_only);

// Reads the parameters declared above (validated, defaults filled) into a config; the focal length
// of the lateral noise term is the camera's IR fx.
TrackFilterConfig track_config_from_params(const nlohmann::json& params, const StageContext& ctx,
                                           FilterKind kind);

class TrackStage : public Stage {
 public:
  explicit TrackStage(FilterKind kind) : kind_(kind) {}
  void configure(const nlohmann::json& params, const StageContext& ctx) override;
  void process(StageIO& io) override;
  void finish() override;

 protected:
  virtual void configure_extra(const nlohmann::json& params, TrackFilterConfig& config) {}

 private:
  FilterKind kind_;
  std::string node_id_;
  std::unique_ptr<TrackFilter> filter_;
  Eigen::Matrix3d K_ = Eigen::Matrix3d::Zero();
  Eigen::Matrix3d rotation_ = Eigen::Matrix3d::Identity();
  std::uint64_t first_failed_tick_ = 0;
  bool failed_seen_ = false;
};

}  // namespace rgbdflow::filters

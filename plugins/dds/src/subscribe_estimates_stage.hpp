// dds.subscribe_estimates: a source that receives every rig camera's estimate topic and emits,
// per tick, one estimate per camera grouped by capture stamp (plugins/dds/README.md; the
// grouping rules are in rgbdflow/dds/sync.hpp, the receiving in rgbdflow/dds/receiver.hpp).
// Inputs:  none (source)
// Outputs: estimates  TrackEstimate per camera  the camera's estimate of the group (its own
//                                               capture stamp and truth), or valid=false with
//                                               the group's stamp when the camera is missing
//          truth      GroundTruth               the truth carried by the group's first estimate
//                                               that has one (valid=false when none), group stamp
// Topics:  rt/<topic_prefix>/<camera_id>/estimate for every rig camera (dds.publish_estimates)
// Params:  tolerance_ms              number > 0, default 5      same group when stamps differ by <=
//          deadline_ms               number > 0, default 100    longest wait for a missing camera
//                                                               after a group's first estimate
//          absent_after              integer >= 1, default 3    missed groups in a row after which
//                                                               a camera is not waited for (until
//                                                               it sends again: rejoin)
//          start_wait_ms             number >= 0, default 5000  start-up: wait this long after the
//                                                               first estimate for every camera
//          idle_timeout_ms           number > 0, default 5000   end of stream (more() = false) when
//                                                               nothing arrived this long
//          first_sample_timeout_ms   number > 0, default 60000  end of stream when nothing at all
//                                                               arrived this long after configure
//          stats_file                string, default ""         per-camera counts as JSON in the
//                                                               output folder ("" = <node id>_sync.json)
//          and the shared transport parameters (transport_options.hpp)
// Ticks: output tick t is the capture's tick k0 + t, k0 the first group's (ticks nobody delivered
// come out as all-missing ticks, sync.hpp); stamps are the capture's. process() blocks until a
// group is ready, at most deadline_ms after its first estimate (idle_timeout_ms or
// first_sample_timeout_ms at the stream's ends), never forever; once the stream has ended it
// emits all-invalid ticks at once (the ones the executor issued before it saw more() = false).
// finish() stops the receiver (a guard condition wakes a blocked wait), logs the counts per camera
// (received, used, late, missing, duplicates, rejoined, lost, wrong camera, wrong type,
// incompatible qos, writers gone, malformed, invalid; receiver.hpp) and writes them to stats_file.
// Example: {"id": "sub", "stage": "dds.subscribe_estimates", "params": {"deadline_ms": 60}}
#pragma once

#include "transport_options.hpp"

#include <rgbdflow/dds/receiver.hpp>
#include <rgbdflow/messages.hpp>

#include <memory>

namespace rgbdflow::dds {

struct SubscribeEstimatesOptions : DdsStageOptions {
  double tolerance_ms = SyncOptions{}.tolerance_s * 1000;
  double deadline_ms = SyncOptions{}.deadline_s * 1000;
  int absent_after = SyncOptions{}.absent_after;
  double start_wait_ms = SyncOptions{}.start_wait_s * 1000;
  double idle_timeout_ms = ReceiverOptions{}.idle_timeout_s * 1000;
  double first_sample_timeout_ms = ReceiverOptions{}.first_sample_timeout_s * 1000;
  std::string stats_file;
};

class SubscribeEstimatesStage final : public StageOf<SubscribeEstimatesOptions> {
 public:
  void declare(StageSpec<SubscribeEstimatesOptions>& s) override;
  void configure(const SubscribeEstimatesOptions& options, const StageContext& ctx) override;
  void process(StageIO& io) override;
  void finish() override;
  bool more() const override { return !ended_; }

 private:
  void emit_empty(StageIO& io, double stamp);

  PerCameraOutput<TrackEstimate> estimates_;
  Output<GroundTruth> truth_;
  std::string node_;
  std::filesystem::path stats_file_;
  std::unique_ptr<EstimateReceiver> receiver_;
  std::size_t cameras_ = 0;
  bool ended_ = false, finished_ = false;
  double last_stamp_ = 0.0;
  std::uint64_t groups_ = 0, gaps_ = 0;
};

}  // namespace rgbdflow::dds

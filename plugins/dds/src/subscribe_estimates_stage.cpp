// dds.subscribe_estimates; contract in subscribe_estimates_stage.hpp.
#include "subscribe_estimates_stage.hpp"

#include <rgbdflow/output_file.hpp>
#include <rgbdflow/plugin.hpp>

#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <nlohmann/json.hpp>

namespace rgbdflow::dds {

void SubscribeEstimatesStage::declare(StageSpec<SubscribeEstimatesOptions>& s) {
  using O = SubscribeEstimatesOptions;
  s.stage("dds.subscribe_estimates",
          "receives every rig camera's estimate topic and emits them grouped by capture stamp (source)");
  s.per_camera_output(estimates_, "estimates", "each camera's track (camera frame); valid=false when missing");
  s.output(truth_, "truth", "ground truth carried by the estimates (valid=false when none)");
  s.param("tolerance_ms", &O::tolerance_ms)
      .exclusive_minimum(0)
      .describe("estimates whose stamps differ by at most this form one group, ms");
  s.param("deadline_ms", &O::deadline_ms)
      .exclusive_minimum(0)
      .describe("longest wait for a missing camera after a group's first estimate, ms");
  s.param("absent_after", &O::absent_after)
      .minimum(1)
      .describe("missed groups in a row after which a camera is not waited for until it sends again");
  s.param("start_wait_ms", &O::start_wait_ms)
      .minimum(0)
      .describe("start-up: wait this long after the first estimate for every camera, ms");
  s.param("idle_timeout_ms", &O::idle_timeout_ms)
      .exclusive_minimum(0)
      .describe("end of the stream when no estimate arrived this long, ms");
  s.param("first_sample_timeout_ms", &O::first_sample_timeout_ms)
      .exclusive_minimum(0)
      .describe("end of the stream when no estimate at all arrived this long after start, ms");
  s.param("stats_file", &O::stats_file)
      .describe("per-camera counts as JSON, relative to the output folder (\"\": <node id>_sync.json)");
  declare_transport(s);
  s.stateful();
}

void SubscribeEstimatesStage::configure(const SubscribeEstimatesOptions& o, const StageContext& ctx) {
  const Rig& rig = *ctx.rig;
  if (rig.cameras.empty())
    throw std::invalid_argument("dds.subscribe_estimates needs a rig with cameras (set the graph's \"rig\")");
  node_ = ctx.node_id;
  stats_file_ = ctx.output_path(o.stats_file.empty() ? node_ + "_sync.json" : o.stats_file);
  cameras_ = rig.cameras.size();
  std::vector<std::string> topics, ids;
  for (const CameraSpec& c : rig.cameras) {
    ids.push_back(c.id);
    topics.push_back(topic_name(o, c.id + "/estimate"));
  }
  ReceiverOptions r;
  r.sync.tolerance_s = o.tolerance_ms / 1000.0;
  r.sync.deadline_s = o.deadline_ms / 1000.0;
  r.sync.absent_after = o.absent_after;
  r.sync.start_wait_s = o.start_wait_ms / 1000.0;
  r.idle_timeout_s = o.idle_timeout_ms / 1000.0;
  r.first_sample_timeout_s = o.first_sample_timeout_ms / 1000.0;
  receiver_ = std::make_unique<EstimateReceiver>(transport_of(o, ctx), topics, ids, qos_of(o), r);
  ended_ = finished_ = false;
}

void SubscribeEstimatesStage::emit_empty(StageIO& io, double stamp) {
  for (std::size_t c = 0; c < cameras_; ++c) {
    auto e = std::make_shared<TrackEstimate>();
    e->stamp = stamp;
    io.emit(estimates_, c, std::move(e));
  }
  auto t = std::make_shared<GroundTruth>();
  t->stamp = stamp;
  io.emit(truth_, std::move(t));
}

void SubscribeEstimatesStage::process(StageIO& io) {
  if (ended_) {
    emit_empty(io, last_stamp_);
    return;
  }
  EstimateReceiver::Sync::Group g;
  const auto result = receiver_->next(g);
  if (result != EstimateReceiver::Result::kGroup) {
    ended_ = true;
    if (result == EstimateReceiver::Result::kEnded)
      spdlog::info("{}: end of stream: {}", node_, receiver_->end_reason());
    else
      spdlog::info("{}: stopped", node_);
    emit_empty(io, last_stamp_);
    return;
  }
  ++groups_;
  if (g.gap) ++gaps_;
  last_stamp_ = g.stamp;
  std::shared_ptr<const GroundTruth> truth;
  for (std::size_t c = 0; c < cameras_; ++c) {
    std::shared_ptr<TrackEstimate> e;
    if (g.samples[c]) {
      e = std::move(g.samples[c]->estimate);
      if (!truth && e->truth) truth = e->truth;
    } else {
      e = std::make_shared<TrackEstimate>();
      e->stamp = g.stamp;
    }
    io.emit(estimates_, c, std::move(e));
  }
  auto t = std::make_shared<GroundTruth>();
  if (truth) *t = *truth;
  t->stamp = g.stamp;
  io.emit(truth_, std::move(t));
}

void SubscribeEstimatesStage::finish() {
  if (finished_ || !receiver_) return;
  finished_ = true;
  receiver_->stop();
  spdlog::info("{}: {} groups emitted ({} ticks no camera delivered)", node_, groups_, gaps_);
  for (const auto& line : receiver_->summary()) spdlog::info("{}: {}", node_, line);
  nlohmann::json j = {{"node", node_},
                      {"groups", groups_},
                      {"gap_ticks", gaps_},
                      {"end_reason", receiver_->end_reason()},
                      {"cameras", nlohmann::json::object()}};
  for (std::size_t c = 0; c < cameras_; ++c) {
    const CameraCounts& k = receiver_->sync().counts()[c];
    const TopicCounts& tc = receiver_->topic_counts()[c];
    j["cameras"][receiver_->camera_ids()[c]] = {{"received", k.received},
                                                {"used", k.used},
                                                {"late", k.late},
                                                {"missing", k.missing},
                                                {"duplicates", k.duplicates},
                                                {"rejoined", k.rejoined},
                                                {"lost", k.lost},
                                                {"wrong_camera", tc.wrong_camera},
                                                {"wrong_type", tc.wrong_type},
                                                {"incompatible_qos", tc.incompatible_qos},
                                                {"writers_gone", tc.writers_gone},
                                                {"malformed", tc.malformed},
                                                {"invalid", tc.invalid}};
  }
  if (stats_file_.has_parent_path()) std::filesystem::create_directories(stats_file_.parent_path());
  // Complete or absent, never torn; a failure (full disk) fails the run naming the file.
  write_file_atomically(stats_file_, j.dump(2) + '\n');
}

RGBDFLOW_REGISTER_STAGE(SubscribeEstimatesStage);

}  // namespace rgbdflow::dds

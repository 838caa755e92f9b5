// The estimate receiver; contracts in rgbdflow/dds/receiver.hpp.
#include <rgbdflow/dds/receiver.hpp>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

namespace rgbdflow::dds {

EstimateReceiver::EstimateReceiver(const TransportOptions& transport, std::vector<std::string> topics,
                                   std::vector<std::string> camera_ids, const Qos& qos, ReceiverOptions options)
    : o_(options),
      ids_(std::move(camera_ids)),
      participant_(transport),
      waitset_(participant_),
      sync_(ids_.size(), options.sync),
      topics_(ids_.size()) {
  if (topics.size() != ids_.size()) throw std::invalid_argument("EstimateReceiver: one topic per camera id");
  for (std::size_t c = 0; c < topics.size(); ++c) {
    readers_.push_back(std::make_unique<Reader<CameraEstimateMsg>>(participant_, topics[c], qos));
    waitset_.attach(*readers_.back());
    malformed_before_.push_back(deserialization_failures(topics[c]));
  }
  topic_names_ = std::move(topics);
  created_ = now();
}

EstimateReceiver::~EstimateReceiver() { waitset_.stop(); }

double EstimateReceiver::now() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

void EstimateReceiver::drain(double t) {
  const double wall =
      std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
  for (std::size_t c = 0; c < readers_.size(); ++c) {
    Reader<CameraEstimateMsg>& r = *readers_[c];
    TopicCounts& k = topics_[c];
    r.take([&](const CameraEstimateMsg& m, const SampleInfo& info) {
      if (!info.valid_data) {
        if (info.writers_gone) {
          ++k.writers_gone;
          sync_.camera_lost(c);
          spdlog::info("dds: camera {} ({}): every writer went away; not waiting for it until it sends again", ids_[c],
                       r.topic());
        }
        return;
      }
      ReceivedEstimate e = from_camera_estimate(m);
      if (e.camera_id != ids_[c]) {
        if (k.wrong_camera++ == 0)
          spdlog::warn("dds: topic {} carries estimates of camera '{}', not '{}'; dropped (counted)", r.topic(),
                       e.camera_id, ids_[c]);
        return;
      }
      std::string problem = estimate_problem(m, static_cast<int>(c));
      if (problem.empty() && e.stamp > newest_stamp_ + o_.max_stamp_jump_s && newest_stamp_ > -1e300)
        problem = fmt::format("stamp {:.3f} s is more than max_stamp_jump {} s after the newest stamp {:.3f} s",
                              e.stamp, o_.max_stamp_jump_s, newest_stamp_);
      if (!problem.empty()) {
        if (k.invalid++ == 0)
          spdlog::warn("dds: topic {}: an estimate with absurd values ({}); dropped (counted, only the first is logged)",
                       r.topic(), problem);
        return;
      }
      e.written = static_cast<double>(info.source_timestamp) * 1e-9;
      e.received = wall;
      newest_stamp_ = std::max(newest_stamp_, e.stamp);
      const double stamp = e.stamp;
      const std::uint64_t tick = e.tick;
      sync_.add(c, stamp, tick, std::move(e), t);
    });
    const std::uint64_t malformed = deserialization_failures(topic_names_[c]) - malformed_before_[c];
    if (malformed > k.malformed) {
      if (k.malformed == 0)
        spdlog::warn("dds: topic {}: a sample that is not a valid {} (Cyclone could not deserialise it); dropped "
                     "(counted)",
                     r.topic(), TopicType<CameraEstimateMsg>::descriptor().m_typename);
      k.malformed = malformed;
    }
    const EndpointStatus s = r.status();
    k.matched = s.matched;
    if (s.incompatible > k.wrong_type + k.incompatible_qos) {
      const std::uint32_t more = s.incompatible - (k.wrong_type + k.incompatible_qos);
      if (s.last_policy_id == kTypeConsistencyPolicyId) {
        k.wrong_type += more;
        spdlog::warn(
            "dds: topic {}: a writer of another type than {} (DDS type consistency); it is ignored (counted: {})",
            r.topic(), TopicType<CameraEstimateMsg>::descriptor().m_typename, k.wrong_type);
      } else {
        k.incompatible_qos += more;
        spdlog::warn("dds: topic {}: a writer with incompatible QoS (policy id {}); it is ignored (counted: {})",
                     r.topic(), s.last_policy_id, k.incompatible_qos);
      }
    }
  }
}

EstimateReceiver::Result EstimateReceiver::next(Sync::Group& out) {
  for (;;) {
    if (waitset_.stopped()) return Result::kStopped;
    const double t = now();
    drain(t);
    if (auto g = sync_.pop(t)) {
      out = std::move(*g);
      return Result::kGroup;
    }
    double until;
    if (!sync_.started()) {
      until = created_ + o_.first_sample_timeout_s;
      if (t >= until) {
        end_reason_ = fmt::format("no estimate arrived within {} s (first_sample_timeout)", o_.first_sample_timeout_s);
        return Result::kEnded;
      }
    } else {
      const double idle_end = sync_.last_arrival() + o_.idle_timeout_s;
      if (sync_.pending() > 0) {
        until = sync_.next_due();  // pending groups go out by their deadline before the stream ends
      } else if (t >= idle_end) {
        end_reason_ = fmt::format("no estimate arrived for {} s (idle_timeout)", o_.idle_timeout_s);
        return Result::kEnded;
      } else {
        until = idle_end;
      }
    }
    // A short floor so that a due time that has just passed is seen by pop() without spinning.
    const double wait = std::clamp(until - t, 0.0005, 1.0);
    if (waitset_.wait(wait) == WaitSet::Wake::kStopped) return Result::kStopped;
  }
}

std::vector<std::string> EstimateReceiver::summary() const {
  std::vector<std::string> lines;
  for (std::size_t c = 0; c < ids_.size(); ++c) {
    const CameraCounts& k = sync_.counts()[c];
    const TopicCounts& t = topics_[c];
    lines.push_back(fmt::format(
        "camera {}: received {}, used {}, late {}, missing {}, duplicates {}, rejoined {}, lost {}, wrong camera {}, "
        "wrong type {}, incompatible qos {}, malformed {}, invalid {}",
        ids_[c], k.received, k.used, k.late, k.missing, k.duplicates, k.rejoined, k.lost, t.wrong_camera, t.wrong_type,
        t.incompatible_qos, t.malformed, t.invalid));
  }
  return lines;
}

}  // namespace rgbdflow::dds

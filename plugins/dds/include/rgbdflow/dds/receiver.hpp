// rgbdflow/dds/receiver.hpp: receives every camera's CameraEstimate_ topic and hands out groups of
// one estimate per camera by capture stamp (StampSynchronizer, sync.hpp). The algorithm behind
// dds.subscribe_estimates; no framework types but the messages.
//
// next() blocks until a group is ready, and never forever:
//   - kGroup: a group (sync.hpp says when one is ready: complete, or its deadline passed);
//   - kEnded: the stream is over: nothing arrived for `idle_timeout_s` after the first sample
//     (and nothing is pending), or no sample at all within `first_sample_timeout_s`;
//   - kStopped: stop() was called (from any thread; a guard condition wakes the wait at once).
// What it meets on the topics is counted per camera and logged once per kind: samples whose
// camera_id is not the topic's camera (dropped), writers of another type on the topic (DDS type
// consistency: they never match, the reader reports REQUESTED_INCOMPATIBLE_QOS with policy 24),
// writers with incompatible QoS, and every writer of a camera going away (the camera is then
// not waited for until it sends again; see sync.hpp). Malformed samples (bytes that are not a CDR
// encoding of CameraEstimate_) never reach the reader: Cyclone drops them while deserialising;
// they are counted from Cyclone's warning (deserialization_failures, domain.hpp), for writers in
// other processes.
#pragma once

#include <rgbdflow/dds/convert.hpp>
#include <rgbdflow/dds/entities.hpp>
#include <rgbdflow/dds/sync.hpp>

#include <memory>
#include <string>
#include <vector>

namespace rgbdflow::dds {

struct ReceiverOptions {
  SyncOptions sync;
  double idle_timeout_s = 5.0;           // after the first sample: end when nothing arrives this long
  double first_sample_timeout_s = 60.0;  // end when no sample at all arrives this long
  // A sample stamped more than this after the newest stamp used so far is dropped (counted
  // invalid): one far-future stamp would otherwise become the stream's watermark and make every
  // later sample late. All cameras share one capture clock, and the stream ends after
  // idle_timeout_s without samples, so a real stream does not jump this far.
  double max_stamp_jump_s = 60.0;
};

// What one camera's topic showed besides its samples.
struct TopicCounts {
  std::uint64_t wrong_camera = 0;      // samples naming another camera (dropped)
  std::uint32_t wrong_type = 0;        // writers of another type met (never matched)
  std::uint32_t incompatible_qos = 0;  // writers with incompatible QoS met (never matched)
  std::uint64_t writers_gone = 0;      // times every writer of the topic went away
  std::uint64_t invalid = 0;           // decoded, but absurd values (estimate_problem, stamp jump; dropped)
  std::uint64_t malformed = 0;         // samples Cyclone could not deserialise (dropped by it; domain.hpp)
  int matched = 0;                     // writers matched now
};

class EstimateReceiver {
 public:
  using Sync = StampSynchronizer<ReceivedEstimate>;
  enum class Result : std::uint8_t { kGroup, kEnded, kStopped };

  // topics[c]: the topic of camera_ids[c]. Throws what Participant, Reader and WaitSet throw.
  EstimateReceiver(const TransportOptions& transport, std::vector<std::string> topics,
                   std::vector<std::string> camera_ids, const Qos& qos, ReceiverOptions options);
  ~EstimateReceiver();

  Result next(Sync::Group& out);
  void stop() { waitset_.stop(); }

  const Sync& sync() const { return sync_; }
  const std::vector<TopicCounts>& topic_counts() const { return topics_; }
  const std::vector<std::string>& camera_ids() const { return ids_; }
  const Participant& participant() const { return participant_; }
  // Why next() returned kEnded (empty before).
  const std::string& end_reason() const { return end_reason_; }
  // One line per camera: received, used, late, missing, duplicates, rejoined, lost, wrong_camera,
  // wrong_type.
  std::vector<std::string> summary() const;

 private:
  double now() const;
  void drain(double now);

  ReceiverOptions o_;
  std::vector<std::string> ids_;
  Participant participant_;
  std::vector<std::unique_ptr<Reader<CameraEstimateMsg>>> readers_;
  WaitSet waitset_;
  Sync sync_;
  std::vector<TopicCounts> topics_;
  std::vector<std::string> topic_names_;
  std::vector<std::uint64_t> malformed_before_;  // deserialization_failures at construction
  double created_ = 0.0;
  double newest_stamp_ = -1e300;  // of the samples accepted so far
  std::string end_reason_;
};

}  // namespace rgbdflow::dds

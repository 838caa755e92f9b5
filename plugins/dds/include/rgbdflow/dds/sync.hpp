// rgbdflow/dds/sync.hpp: groups per-camera samples by capture stamp (no DDS, no framework types;
// time is passed in, so tests drive it with a fake clock).
//
// Samples of N cameras arrive in any interleaving, each with its capture stamp and tick, and
// per camera in the order they were sent (DDS keeps a writer's order). A group is a set of
// samples whose stamps lie within `tolerance_s` of the group's stamp (its first sample's); each
// camera contributes at most one sample. Groups come out of pop() strictly in stamp order, once
// the oldest is ready:
//   - every camera is in it, or has already sent a later sample (stamp > group + tolerance: it
//     will not send this one), or is absent (see below); or
//   - `deadline_s` has passed since the group's first sample arrived (local clock).
// Start-up: no group is emitted until every camera has been heard from, or `start_wait_s` after
// the very first sample, so edges started one after the other all take part from the first
// group; the deadline of a group held then counts from the end of start-up. A camera never heard
// from is not waited for after start-up.
// Counting, per camera: received, late (a sample whose stamp is within tolerance of, or before,
// the last emitted group: its group is gone; dropped), missing (an emitted group without the
// camera), duplicates (a second sample for one group; the first is kept; dropped).
// Absent cameras: a camera that misses `absent_after` groups in a row, or whose writers are gone
// (camera_lost()), is not waited for; its next sample makes it present again (counted as a
// rejoin), so an edge that restarts takes part again from its first new sample on (its stamps
// must come from the same clock: samples stamped before the last emitted group are late).
// Ticks: the groups' ticks are a dense count, starting at the first group's capture tick. Gaps
// are found by stamp, not by the edges' tick numbers (an edge that restarts numbers its ticks
// from 0 again, while its stamps go on on the shared capture clock). The frame period is the
// median of the last 15 stamp steps between consecutive groups. When the next group's stamp is
// k > 1 periods after the last emitted one (rounded), pop() first returns the k - 1 skipped
// ticks as empty groups (`gap` = true, stamps one period apart, every camera missing), up to
// kMaxGapTicks; a longer silence is not filled. No gap is filled before three steps are known.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <map>
#include <optional>
#include <vector>

namespace rgbdflow::dds {

struct SyncOptions {
  double tolerance_s = 0.005;  // stamps this close belong to one group (< half the frame period)
  double deadline_s = 0.1;     // the longest a group waits for missing cameras after its first sample
  int absent_after = 3;        // consecutive missed groups after which a camera is not waited for
  double start_wait_s = 5.0;   // start-up: the longest the first group waits for every camera
};

struct CameraCounts {
  std::uint64_t received = 0, used = 0, late = 0, missing = 0, duplicates = 0, rejoined = 0, lost = 0;
};

inline constexpr std::uint64_t kMaxGapTicks = 10000;

template <typename P>
class StampSynchronizer {
 public:
  struct Group {
    double stamp = 0.0;
    std::uint64_t tick = 0;
    bool gap = false;                       // a tick no camera delivered
    std::vector<std::optional<P>> samples;  // per camera; empty = missing
  };

  StampSynchronizer(std::size_t cameras, SyncOptions o)
      : o_(o),
        n_(cameras),
        counts_(cameras),
        latest_(cameras, -kInf),
        heard_(cameras, false),
        absent_(cameras, false),
        missed_in_row_(cameras, 0) {}

  void add(std::size_t camera, double stamp, std::uint64_t tick, P payload, double now) {
    CameraCounts& k = counts_.at(camera);
    ++k.received;
    if (!first_arrival_) first_arrival_ = now;
    last_arrival_ = now;
    if (absent_[camera] && heard_[camera]) ++k.rejoined;
    absent_[camera] = false;
    heard_[camera] = true;
    missed_in_row_[camera] = 0;
    if (!startup_end_) {
      bool all_heard = true;
      for (std::size_t c = 0; c < n_; ++c) all_heard = all_heard && heard_[c];
      if (all_heard) startup_end_ = now;
    }
    if (stamp > latest_[camera]) latest_[camera] = stamp;
    if (emitted_any_ && stamp <= watermark_ + o_.tolerance_s) {
      ++k.late;
      return;
    }
    Entry* g = find(stamp);
    if (!g) {
      Entry e;
      e.group.stamp = stamp;
      e.group.tick = tick;
      e.group.samples.resize(n_);
      e.first_arrival = now;
      g = &pending_.emplace(stamp, std::move(e))->second;
    }
    if (g->group.samples[camera]) {
      ++k.duplicates;
      return;
    }
    g->group.samples[camera] = std::move(payload);
  }

  // Every writer of this camera went away: stop waiting for it.
  void camera_lost(std::size_t camera) {
    if (!absent_.at(camera) && heard_[camera]) ++counts_[camera].lost;
    absent_[camera] = true;
  }

  // The next group ready at `now` (see the top of the file), or nothing.
  std::optional<Group> pop(double now) {
    if (!startup_end_ && first_arrival_ && now >= *first_arrival_ + o_.start_wait_s)
      startup_end_ = *first_arrival_ + o_.start_wait_s;
    if (pending_.empty()) return std::nullopt;
    auto it = pending_.begin();
    Entry& e = it->second;
    if (!ready(e, now)) return std::nullopt;
    const double period = period_estimate();
    if (emitted_any_ && period > 0.0) {
      const double skipped = std::round((e.group.stamp - watermark_) / period) - 1.0;
      if (skipped >= 1.0 && skipped <= static_cast<double>(kMaxGapTicks)) {
        Group gap;
        gap.gap = true;
        gap.tick = next_tick_++;
        gap.stamp = watermark_ + period;
        gap.samples.resize(n_);
        for (auto& k : counts_) ++k.missing;
        watermark_ = gap.stamp;  // a sample for this tick that still comes is late
        last_was_gap_ = true;
        return gap;
      }
    }
    Group out = std::move(e.group);
    pending_.erase(it);
    for (std::size_t c = 0; c < n_; ++c) {
      if (out.samples[c]) {
        ++counts_[c].used;
      } else {
        ++counts_[c].missing;
        if (++missed_in_row_[c] >= o_.absent_after) absent_[c] = true;
      }
    }
    if (emitted_any_) {
      out.tick = next_tick_;
      if (!last_was_gap_ && out.stamp > watermark_) {
        steps_[step_count_ % steps_.size()] = out.stamp - watermark_;
        ++step_count_;
      }
    }
    emitted_any_ = true;
    last_was_gap_ = false;
    watermark_ = out.stamp;
    next_tick_ = out.tick + 1;
    return out;
  }

  // The frame period learned from the stamps (0 while fewer than three steps are known).
  double period_estimate() const {
    const std::size_t n = std::min<std::size_t>(step_count_, steps_.size());
    if (n < 3) return 0.0;
    std::array<double, 15> sorted{};
    std::copy(steps_.begin(), steps_.begin() + static_cast<std::ptrdiff_t>(n), sorted.begin());
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(n / 2),
                     sorted.begin() + static_cast<std::ptrdiff_t>(n));
    return sorted[n / 2];
  }

  // The local time at which the oldest group is due without further samples (+inf: none pending).
  double next_due() const {
    if (pending_.empty()) return kInf;
    if (!startup_end_) return *first_arrival_ + o_.start_wait_s;
    return std::max(pending_.begin()->second.first_arrival, *startup_end_) + o_.deadline_s;
  }

  bool started() const { return first_arrival_.has_value(); }
  double last_arrival() const { return last_arrival_; }
  std::size_t pending() const { return pending_.size(); }
  bool absent(std::size_t camera) const { return absent_.at(camera); }
  const std::vector<CameraCounts>& counts() const { return counts_; }
  const SyncOptions& options() const { return o_; }

 private:
  static constexpr double kInf = std::numeric_limits<double>::infinity();
  struct Entry {
    Group group;
    double first_arrival = 0.0;
  };

  Entry* find(double stamp) {
    // The pending group nearest to `stamp`, if within tolerance.
    Entry* best = nullptr;
    double best_d = kInf;
    auto lo = pending_.lower_bound(stamp - o_.tolerance_s);
    for (auto it = lo; it != pending_.end() && it->first <= stamp + o_.tolerance_s; ++it) {
      const double d = it->first > stamp ? it->first - stamp : stamp - it->first;
      if (d < best_d) {
        best_d = d;
        best = &it->second;
      }
    }
    return best;
  }

  bool ready(const Entry& e, double now) const {
    if (!startup_end_) return false;
    // A group held during start-up counts its deadline from the end of start-up.
    if (now >= std::max(e.first_arrival, *startup_end_) + o_.deadline_s) return true;
    for (std::size_t c = 0; c < n_; ++c) {
      if (e.group.samples[c]) continue;
      if (latest_[c] > e.group.stamp + o_.tolerance_s) continue;  // it has moved past this group
      if (absent_[c] || !heard_[c]) continue;                     // not waited for
      return false;
    }
    return true;
  }

  SyncOptions o_;
  std::size_t n_;
  std::vector<CameraCounts> counts_;
  std::vector<double> latest_;
  std::vector<bool> heard_, absent_;
  std::vector<int> missed_in_row_;
  std::multimap<double, Entry> pending_;
  std::optional<double> first_arrival_;
  std::optional<double> startup_end_;  // every camera heard from, or the start-up wait is over
  double last_arrival_ = -kInf;
  bool emitted_any_ = false;
  double watermark_ = -kInf;
  std::uint64_t next_tick_ = 0;
  bool last_was_gap_ = false;
  std::array<double, 15> steps_{};  // the last stamp steps between consecutive groups (ring)
  std::size_t step_count_ = 0;
};

}  // namespace rgbdflow::dds

// rgbdflow/executor.hpp: runs an expanded graph on a oneTBB flow graph.
//
// Topology built for a graph (docs/architecture.md "Execution" has the node-by-node picture):
//
//   ticks (input_node) -> limiter (at most `in_flight` ticks in the graph) -> every source stage
//   each stage:  gather by tick (one emission from each upstream node) -> [sequencer: stateful and
//                source stages get ticks in order] -> work (serial if stateful, else unlimited)
//   every node without successors -> completion (counts a tick done, frees a limiter slot)
//
// Per-camera chains are separate flow-graph nodes, so they run in parallel; memory is bounded by
// the in-flight limit whatever the run length. A stage exception cancels the run: no new ticks
// are issued, ticks in flight drain without calling further stages, every stage's finish() runs,
// and the result names the node, the stage and the tick. A stop request (Ctrl-C) stops issuing
// ticks; the ticks in flight complete normally, so everything written is complete.
#pragma once

#include <rgbdflow/export.hpp>
#include <rgbdflow/graph.hpp>
#include <rgbdflow/registry.hpp>

#include <nlohmann/json.hpp>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace rgbdflow {

struct RunOptions {
  std::uint64_t max_ticks = 0;  // 0: the graph's "frames", else until sources end
  std::filesystem::path output_dir = "out";
  std::optional<std::filesystem::path> trace_file;  // Chrome trace of every stage invocation
  bool realtime = false;
  std::size_t in_flight = 0;                // 0: the graph's in_flight
  const std::atomic<bool>* stop = nullptr;  // set to stop cleanly
  // Called about every 250 ms from a monitor thread: ticks done, total when known, seconds.
  std::function<void(std::uint64_t, std::optional<std::uint64_t>, double)> progress;
};

struct NodeStats {
  std::string id, stage;
  std::uint64_t count = 0;    // process() calls that completed
  std::uint64_t drops = 0;    // ticks dropped by this node ("on_error": "drop_tick")
  std::uint64_t skipped = 0;  // ticks not processed because an upstream node dropped or failed
  double p50_ms = 0, p99_ms = 0, mean_ms = 0, max_ms = 0;
};

struct RGBDFLOW_API RunResult {
  std::uint64_t ticks = 0;  // ticks that completed
  double seconds = 0.0;
  double tick_p50_ms = 0, tick_p99_ms = 0;  // latency from a tick's first source to its completion
  bool stopped = false;                     // ended by a stop request
  bool failed = false;
  std::string error;  // "node 'x' (stage y) failed at tick N: ..."
  std::vector<NodeStats> nodes;

  nlohmann::json to_json() const;
  std::string table() const;  // per-node statistics, one line each
};

class RGBDFLOW_API Executor {
 public:
  // Creates and configures every stage (throws InputError / std::exception when one refuses its
  // configuration; nothing has run then).
  Executor(const Graph& graph, const Registry& registry, const RunOptions& options);
  ~Executor();
  Executor(const Executor&) = delete;
  Executor& operator=(const Executor&) = delete;

  RunResult run();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The statistics so far of the run that executes `stage` (a stage created by a live Executor), in
// the format of OUT/stats.json (RunResult::to_json: ticks, seconds, per node count, drops,
// skipped, p50/p99 latency); nullopt when no Executor holds that stage (the test harness, or after
// the Executor is destroyed). Thread-safe: a stage's own thread (a live view) may call it while
// the run goes on.
RGBDFLOW_API std::optional<nlohmann::json> run_statistics_of(const Stage& stage);

// Log-binned latency histogram: constant memory, thread-safe, about 6% resolution.
class RGBDFLOW_API LatencyHistogram {
 public:
  static constexpr int kBinsPerDecade = 40;
  static constexpr int kDecades = 10;  // 10 ns .. 100 s
  void record(std::chrono::nanoseconds d);
  std::uint64_t count() const { return count_.load(std::memory_order_relaxed); }
  double quantile_ms(double q) const;
  double mean_ms() const;
  double max_ms() const { return static_cast<double>(max_ns_.load()) * 1e-6; }

 private:
  std::atomic<std::uint64_t> bins_[kBinsPerDecade * kDecades + 1]{};
  std::atomic<std::uint64_t> count_{0};
  std::atomic<std::uint64_t> sum_ns_{0};
  std::atomic<std::uint64_t> max_ns_{0};
};

}  // namespace rgbdflow

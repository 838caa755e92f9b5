// Test-only stages and message type for the core suites (never shipped as plugins).
#pragma once

#include <rgbdflow/registry.hpp>
#include <rgbdflow/stage.hpp>

#include <atomic>
#include <mutex>
#include <vector>

namespace rgbdflow::testing {

struct TestValue final : MessageOf<TestValue> {
  static constexpr const char* kTypeName = "TestValue";
  bool valid = true;
  std::int64_t value = 0;
  void write_payload(BinaryWriter& w) const override {
    w.put<std::uint8_t>(valid);
    w.put<std::int64_t>(value);
  }
};

struct OtherValue final : MessageOf<OtherValue> {
  static constexpr const char* kTypeName = "OtherValue";
  void write_payload(BinaryWriter&) const override {}
};

// Shared observations of the test stages (reset by each test).
struct Observations {
  std::mutex mutex;
  std::vector<std::uint64_t> sink_ticks;  // order seen by test.sink
  std::vector<std::int64_t> sink_values;
  std::vector<int> join_valid_counts;      // per tick, cameras with a valid value
  std::atomic<int> finished{0};            // finish() calls
  std::atomic<bool>* stop_flag = nullptr;  // test.sink sets it at stop_at
  std::vector<long> rss_kb;                // test.sink samples at sample_ticks
  // test.pass: configure() and process() calls, and at each warm_up() call how many of each
  // had been made by then.
  std::atomic<int> configured{0}, processed{0};
  std::vector<std::pair<int, int>> warm_ups;
  void reset() {
    std::lock_guard lock(mutex);
    sink_ticks.clear();
    sink_values.clear();
    join_valid_counts.clear();
    finished = 0;
    stop_flag = nullptr;
    rss_kb.clear();
    configured = 0;
    processed = 0;
    warm_ups.clear();
  }
};
Observations& observations();

// Adds test.source, test.camera_source, test.pass, test.sink, test.join, test.params,
// test.other_sink, test.rules.
void add_test_stages(Registry& r);

long current_rss_kb();

}  // namespace rgbdflow::testing

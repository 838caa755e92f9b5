// Executor: tick order through serial stages, joins by tick with "no measurement" messages,
// flat memory over 100,000 ticks, cancellation by an exception, the stop flag, warm-up before
// the first tick.
#include "sanitizers.hpp"
#include "test_stages.hpp"
#include "test_util.hpp"

#include <rgbdflow/executor.hpp>

#include <gtest/gtest.h>

#include <numeric>

namespace rgbdflow::testing {
namespace {

class ExecutorTest : public ::testing::Test {
 protected:
  ExecutorTest() {
    add_test_stages(registry_);
    dir_.write("rig5.json", rig_json(5));
    observations().reset();
  }
  RunResult run(const std::string& text, RunOptions opt = {}, std::vector<std::string> sets = {}) {
    dir_.write("g.json", text);
    Graph g = load_graph(dir_.path() / "g.json", sets, registry_);
    opt.output_dir = dir_.path() / "out";
    Executor ex(g, registry_, opt);
    return ex.run();
  }
  Registry registry_;
  TempDir dir_;
};

// Stateless stages with jitter let ticks overtake each other; the serial sink must still see
// them in order.
constexpr const char* kJitterChain = R"({
  "frames": 400, "in_flight": 8,
  "nodes": [{"id": "src", "stage": "test.source"},
            {"id": "a", "stage": "test.pass", "params": {"jitter_us": 300}},
            {"id": "b", "stage": "test.pass", "params": {"jitter_us": 200}},
            {"id": "sink", "stage": "test.sink"}],
  "edges": ["src.out -> a.in", "a.out -> b.in", "b.out -> sink.in"]
})";

TEST_F(ExecutorTest, SerialStageSeesTicksInOrder) {
  const RunResult r = run(kJitterChain);
  ASSERT_FALSE(r.failed) << r.error;
  EXPECT_EQ(r.ticks, 400u);
  auto& o = observations();
  ASSERT_EQ(o.sink_ticks.size(), 400u);
  for (std::size_t i = 0; i < o.sink_ticks.size(); ++i) {
    ASSERT_EQ(o.sink_ticks[i], i);
    ASSERT_EQ(o.sink_values[i], static_cast<std::int64_t>(i));  // the value of the same tick
  }
  EXPECT_EQ(o.finished.load(), 4);  // source, a, b, sink
}

constexpr const char* kFiveWay = R"({
  "rig": "rig5.json", "frames": 300, "in_flight": 6,
  "nodes": [{"id": "src", "stage": "test.camera_source", "params": {"missing_every": 4}},
            {"id": "join", "stage": "test.join"}, {"id": "sink", "stage": "test.sink"}],
  "per_camera": {"nodes": [{"id": "pass_${camera}", "stage": "test.pass", "params": {"jitter_us": 150}}],
                 "edges": ["src.out -> pass_${camera}.in", "pass_${camera}.out -> join.in"]},
  "edges": ["join.out -> sink.in"]
})";

TEST_F(ExecutorTest, FiveWayJoinByTickWithNoMeasurementTicks) {
  const RunResult r = run(kFiveWay);
  ASSERT_FALSE(r.failed) << r.error;
  EXPECT_EQ(r.ticks, 300u);
  auto& o = observations();
  ASSERT_EQ(o.join_valid_counts.size(), 300u);
  for (std::size_t t = 0; t < 300; ++t) {
    // Camera c has no measurement when (t + c) % 4 == 0: exactly one or two of the five cameras.
    int expected = 0;
    for (std::size_t c = 0; c < 5; ++c) expected += (t + c) % 4 != 0 ? 1 : 0;
    ASSERT_EQ(o.join_valid_counts[t], expected) << "tick " << t;
    ASSERT_EQ(o.sink_values[t], expected);
  }
  // Per-node statistics exist for every node.
  EXPECT_EQ(r.nodes.size(), 8u);
  for (const auto& n : r.nodes) EXPECT_EQ(n.count, 300u) << n.id;
}

TEST_F(ExecutorTest, MemoryStaysFlatOver100000Ticks) {
  if (test_support::kUnderAddressSanitizer)
    GTEST_SKIP() << "AddressSanitizer's quarantine keeps freed memory resident: RSS grows by design";
  // Five parallel chains joined by tick; RSS sampled at 20,000 and at 100,000 ticks.
  std::string g = kFiveWay;
  g.replace(g.find("\"frames\": 300"), 13, "\"frames\": 100001");
  g.replace(g.find("\"jitter_us\": 150"), 16, "\"jitter_us\": 0");
  RunOptions opt;
  const RunResult r = run(g, opt, {"sink.record=false", "sink.sample_ticks=[20000,100000]"});
  ASSERT_FALSE(r.failed) << r.error;
  EXPECT_EQ(r.ticks, 100001u);
  auto& o = observations();
  ASSERT_EQ(o.rss_kb.size(), 2u);
  // Growth between the samples: allocator noise only (< 4 MiB), not per-tick state.
  EXPECT_LT(o.rss_kb[1] - o.rss_kb[0], 4096) << o.rss_kb[0] << " kB -> " << o.rss_kb[1] << " kB";
}

TEST_F(ExecutorTest, ExceptionCancelsTheRunAndNamesNodeStageAndTick) {
  const RunResult r = run(kJitterChain, {}, {"b.fail_at=57"});
  EXPECT_TRUE(r.failed);
  EXPECT_EQ(r.error, "node 'b' (stage test.pass) failed at tick 57: pass failed on purpose");
  auto& o = observations();
  // The sink saw every tick before 57 that got through, in order, and never tick 57.
  for (std::size_t i = 0; i < o.sink_ticks.size(); ++i) EXPECT_EQ(o.sink_ticks[i], i);
  EXPECT_LT(o.sink_ticks.size(), 57u + 1);
  EXPECT_LT(r.ticks, 400u);
  EXPECT_EQ(o.finished.load(), 4);  // finish() ran on every stage
}

TEST_F(ExecutorTest, EveryStageWarmsUpOnceAfterAllAreConfiguredAndBeforeTheFirstTick) {
  const RunResult r = run(kJitterChain, {}, {"src.fail_at=-1"});
  ASSERT_FALSE(r.failed) << r.error;
  auto& o = observations();
  ASSERT_EQ(o.warm_ups.size(), 2u);  // a and b, once each
  for (const auto& [configured, processed] : o.warm_ups) {
    EXPECT_EQ(configured, 2);  // both pass stages configured before either warms up
    EXPECT_EQ(processed, 0);   // and no tick yet
  }
  EXPECT_EQ(o.processed.load(), 800);  // 400 ticks through a and b
}

TEST_F(ExecutorTest, AFailedWarmUpNamesTheNodeAndRunsNoTick) {
  try {
    run(kJitterChain, {}, {"b.fail_warm_up=true"});
    FAIL() << "expected the executor to refuse the graph";
  } catch (const std::runtime_error& e) {
    EXPECT_STREQ(e.what(), "node 'b' (stage test.pass) failed to warm up: warm-up failed on purpose");
  }
  EXPECT_EQ(observations().processed.load(), 0);
}

TEST_F(ExecutorTest, DropTickGoesOn) {
  dir_.write("base.json", kJitterChain);
  const RunResult r =
      run(R"({"extends": "base.json", "nodes": [{"id": "b", "on_error": "drop_tick"}]})", {}, {"b.fail_at=57"});
  ASSERT_FALSE(r.failed) << r.error;
  auto& o = observations();
  EXPECT_EQ(o.sink_ticks.size(), 399u);
  EXPECT_EQ(std::count(o.sink_ticks.begin(), o.sink_ticks.end(), 57u), 0);
  for (const auto& n : r.nodes) {
    if (n.id == "b") {
      EXPECT_EQ(n.drops, 1u);
    }
    if (n.id == "sink") {
      EXPECT_EQ(n.skipped, 1u);
    }
  }
}

TEST_F(ExecutorTest, StopFlagEndsTheRunCleanly) {
  std::atomic<bool> stop{false};
  observations().stop_flag = &stop;
  RunOptions opt;
  opt.stop = &stop;
  std::string g = kJitterChain;
  g.replace(g.find("\"frames\": 400"), 13, "\"frames\": 0");  // unbounded: only the flag ends it
  dir_.write("g.json", g);
  Graph graph = load_graph(dir_.path() / "g.json", {"sink.stop_at=100"}, registry_);
  opt.output_dir = dir_.path() / "out";
  opt.max_ticks = 0;
  graph.doc.frames.reset();
  Executor ex(graph, registry_, opt);
  const RunResult r = ex.run();
  EXPECT_TRUE(r.stopped);
  EXPECT_FALSE(r.failed);
  // Ticks already in flight when the flag was set complete: at most in_flight more.
  EXPECT_GE(r.ticks, 101u);
  EXPECT_LE(r.ticks, 101u + 8u);
  auto& o = observations();
  EXPECT_EQ(o.sink_ticks.size(), r.ticks);
  EXPECT_EQ(o.finished.load(), 4);
}

TEST_F(ExecutorTest, TraceFileIsChromeTraceJson) {
  RunOptions opt;
  opt.trace_file = dir_.path() / "trace.json";
  const RunResult r = run(kJitterChain, opt, {});
  ASSERT_FALSE(r.failed);
  std::ifstream in(dir_.path() / "trace.json");
  const auto j = nlohmann::json::parse(in);
  ASSERT_TRUE(j.contains("traceEvents"));
  EXPECT_EQ(j["traceEvents"].size(), 4u * 400u);  // every stage invocation
  const auto& e = j["traceEvents"][0];
  EXPECT_EQ(e["ph"], "X");
  EXPECT_TRUE(e.contains("ts") && e.contains("dur") && e["args"].contains("tick"));
}

TEST(LatencyHistogram, QuantilesWithinBinResolution) {
  LatencyHistogram h;
  for (int i = 1; i <= 1000; ++i) h.record(std::chrono::microseconds(i));  // 1 us .. 1 ms uniform
  EXPECT_EQ(h.count(), 1000u);
  EXPECT_NEAR(h.quantile_ms(0.5), 0.5, 0.5 * 0.06);
  EXPECT_NEAR(h.quantile_ms(0.99), 0.99, 0.99 * 0.06);
  EXPECT_NEAR(h.mean_ms(), 0.5005, 1e-9);
  EXPECT_NEAR(h.max_ms(), 1.0, 1e-12);
}

}  // namespace
}  // namespace rgbdflow::testing

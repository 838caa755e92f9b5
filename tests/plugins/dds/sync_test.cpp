// StampSynchronizer (rgbdflow/dds/sync.hpp) on a fake clock: tolerance, deadline, late, missing,
// absent cameras and their rejoin, start-up, tick gaps. Payloads are ints; no timing involved.
#include <rgbdflow/dds/sync.hpp>

#include <gtest/gtest.h>

namespace rgbdflow::dds {
namespace {

using Sync = StampSynchronizer<int>;
constexpr double kPeriod = 1.0 / 30.0;

SyncOptions options() {
  SyncOptions o;
  o.tolerance_s = 0.005;
  o.deadline_s = 0.1;
  o.absent_after = 3;
  o.start_wait_s = 1.0;
  return o;
}

// Adds camera c's sample of capture tick k at local time now (payload 100 k + c).
void add(Sync& s, std::size_t c, std::uint64_t k, double now, double jitter = 0.0) {
  s.add(c, static_cast<double>(k) * kPeriod + jitter, k, static_cast<int>(100 * k + c), now);
}

TEST(DdsSync, CompleteGroupsComeOutAtOnceWithinTolerance) {
  Sync s(3, options());
  add(s, 0, 0, 10.0);
  add(s, 1, 0, 10.001, 0.004);  // 4 ms off: same group
  EXPECT_FALSE(s.pop(10.002));  // camera 2 not heard yet: start-up waits
  add(s, 2, 0, 10.002, -0.003);
  auto g = s.pop(10.002);
  ASSERT_TRUE(g);
  EXPECT_EQ(g->tick, 0u);
  EXPECT_FALSE(g->gap);
  EXPECT_EQ(g->samples[0], 0);
  EXPECT_EQ(g->samples[1], 1);
  EXPECT_EQ(g->samples[2], 2);
  EXPECT_FALSE(s.pop(10.002));
  // 6 ms off is another group.
  add(s, 0, 1, 10.04);
  s.add(1, kPeriod + 0.006, 1, 999, 10.04);
  EXPECT_EQ(s.pending(), 2u);
}

TEST(DdsSync, DeadlineEmitsWhatItHasAndCountsMissing) {
  Sync s(2, options());
  add(s, 0, 0, 0.0);
  add(s, 1, 0, 0.0);
  ASSERT_TRUE(s.pop(0.0));
  add(s, 0, 1, 0.03);
  EXPECT_FALSE(s.pop(0.1));  // camera 1 may still come: waits
  EXPECT_DOUBLE_EQ(s.next_due(), 0.03 + 0.1);
  auto g = s.pop(0.13);  // the deadline: emitted without camera 1
  ASSERT_TRUE(g);
  EXPECT_EQ(g->tick, 1u);
  EXPECT_EQ(g->samples[0], 100);
  EXPECT_FALSE(g->samples[1]);
  EXPECT_EQ(s.counts()[1].missing, 1u);
  EXPECT_EQ(s.counts()[0].missing, 0u);
  EXPECT_EQ(s.counts()[0].used, 2u);
  // Camera 1's tick-1 estimate arrives after its group went out: late, dropped.
  add(s, 1, 1, 0.14);
  EXPECT_EQ(s.counts()[1].late, 1u);
  EXPECT_EQ(s.pending(), 0u);
}

TEST(DdsSync, ALaterSampleReleasesAnOlderGroupWithoutWaiting) {
  Sync s(2, options());
  add(s, 0, 0, 0.0);
  add(s, 1, 0, 0.0);
  ASSERT_TRUE(s.pop(0.0));
  add(s, 0, 1, 0.03);
  add(s, 1, 2, 0.04);  // camera 1 skipped tick 1: it will not send it
  auto g = s.pop(0.04);
  ASSERT_TRUE(g);
  EXPECT_EQ(g->tick, 1u);
  EXPECT_FALSE(g->samples[1]);
  EXPECT_FALSE(s.pop(0.04));  // tick 2 still waits for camera 0
  add(s, 0, 2, 0.07);
  g = s.pop(0.07);
  ASSERT_TRUE(g);
  EXPECT_EQ(g->tick, 2u);
  EXPECT_EQ(g->samples[0], 200);
  EXPECT_EQ(g->samples[1], 201);
}

TEST(DdsSync, AbsentCameraIsNotWaitedForAndRejoins) {
  Sync s(2, options());
  double t = 0.0;
  add(s, 0, 0, t);
  add(s, 1, 0, t);
  ASSERT_TRUE(s.pop(t));
  // Camera 1 stops: ticks 1..3 each wait the deadline.
  for (std::uint64_t k = 1; k <= 3; ++k) {
    t += 0.2;
    add(s, 0, k, t);
    EXPECT_FALSE(s.pop(t));
    auto g = s.pop(t + 0.1);
    ASSERT_TRUE(g);
    EXPECT_FALSE(g->samples[1]);
  }
  EXPECT_TRUE(s.absent(1));
  // Absent: tick 4 goes out as soon as camera 0 delivers it.
  t += 0.2;
  add(s, 0, 4, t);
  auto g = s.pop(t);
  ASSERT_TRUE(g);
  EXPECT_EQ(g->tick, 4u);
  EXPECT_EQ(s.counts()[1].missing, 4u);
  // Camera 1 restarts (same clock): its next estimate makes it present again.
  t += 0.2;
  add(s, 1, 5, t);
  EXPECT_FALSE(s.absent(1));
  EXPECT_EQ(s.counts()[1].rejoined, 1u);
  EXPECT_FALSE(s.pop(t));  // waits for camera 0 again
  add(s, 0, 5, t + 0.01);
  g = s.pop(t + 0.01);
  ASSERT_TRUE(g);
  EXPECT_EQ(g->samples[1], 501);
  EXPECT_EQ(g->samples[0], 500);
}

TEST(DdsSync, LostWritersStopTheWait) {
  Sync s(2, options());
  add(s, 0, 0, 0.0);
  add(s, 1, 0, 0.0);
  ASSERT_TRUE(s.pop(0.0));
  add(s, 0, 1, 0.03);
  EXPECT_FALSE(s.pop(0.03));
  s.camera_lost(1);
  EXPECT_TRUE(s.pop(0.03));
  EXPECT_EQ(s.counts()[1].lost, 1u);
}

TEST(DdsSync, StartUpWaitsForEveryCameraThenGivesUp) {
  Sync s(3, options());
  add(s, 0, 0, 0.0);
  add(s, 1, 0, 0.0);
  add(s, 0, 1, 0.5);
  add(s, 1, 1, 0.5);
  EXPECT_FALSE(s.pop(0.9));  // camera 2 not heard: held (no deadline during start-up)
  EXPECT_DOUBLE_EQ(s.next_due(), 1.0);
  auto g = s.pop(1.0);  // start-up wait over: camera 2 is not waited for
  ASSERT_TRUE(g);
  EXPECT_EQ(g->tick, 0u);
  EXPECT_FALSE(g->samples[2]);
  g = s.pop(1.0);
  ASSERT_TRUE(g);
  EXPECT_EQ(g->tick, 1u);
}

TEST(DdsSync, StartUpHeldGroupsWaitForALateEdge) {
  Sync s(2, options());
  add(s, 0, 0, 0.0);
  add(s, 0, 1, 0.2);
  add(s, 0, 2, 0.4);
  // The second edge starts 0.5 s later with the same clock: its first estimates complete the
  // held groups, whose deadlines count from the end of start-up.
  add(s, 1, 0, 0.5);
  auto g = s.pop(0.5);
  ASSERT_TRUE(g);
  EXPECT_EQ(g->samples[1], 1);
  EXPECT_FALSE(s.pop(0.55));  // tick 1 waits for camera 1 (deadline 0.5 + 0.1)
  add(s, 1, 1, 0.55);
  g = s.pop(0.55);
  ASSERT_TRUE(g);
  EXPECT_EQ(g->samples[1], 101);
}

TEST(DdsSync, DuplicatesAreDropped) {
  Sync s(2, options());
  add(s, 0, 0, 0.0);
  s.add(0, 0.001, 0, 77, 0.0);
  EXPECT_EQ(s.counts()[0].duplicates, 1u);
  add(s, 1, 0, 0.0);
  auto g = s.pop(0.0);
  ASSERT_TRUE(g);
  EXPECT_EQ(g->samples[0], 0);  // the first one is kept
}

// Emits complete groups of both cameras for capture ticks [from, to) and pops each.
void deliver(Sync& s, std::uint64_t from, std::uint64_t to, double now, std::uint64_t edge_tick_offset = 0) {
  for (std::uint64_t k = from; k < to; ++k) {
    for (std::size_t c = 0; c < 2; ++c)
      s.add(c, static_cast<double>(k) * kPeriod, k - (c == 1 ? edge_tick_offset : 0), static_cast<int>(100 * k + c),
            now);
    const auto g = s.pop(now);
    ASSERT_TRUE(g);
    ASSERT_FALSE(g->gap) << k;
  }
}

TEST(DdsSync, TicksNobodyDeliveredComeOutAsGaps) {
  Sync s(2, options());
  deliver(s, 10, 14, 0.0);  // four groups: the period (1/30 s) is known from their stamps
  add(s, 0, 17, 0.1);
  add(s, 1, 17, 0.1);
  for (std::uint64_t k = 14; k <= 16; ++k) {
    const auto g = s.pop(0.1);
    ASSERT_TRUE(g);
    EXPECT_TRUE(g->gap);
    EXPECT_EQ(g->tick, k);
    EXPECT_NEAR(g->stamp, static_cast<double>(k) * kPeriod, 1e-9);  // one period apart
    EXPECT_FALSE(g->samples[0]);
  }
  const auto g = s.pop(0.1);
  ASSERT_TRUE(g);
  EXPECT_FALSE(g->gap);
  EXPECT_EQ(g->tick, 17u);
  EXPECT_EQ(*g->samples[1], 1701);
  EXPECT_EQ(s.counts()[0].missing, 3u);
  // A sample for a tick that went out as a gap is late.
  add(s, 0, 15, 0.2);
  EXPECT_EQ(s.counts()[0].late, 1u);
}

TEST(DdsSync, NoGapsBeforeThePeriodIsKnown) {
  Sync s(2, options());
  deliver(s, 10, 12, 0.0);  // one step only
  add(s, 0, 15, 0.1);
  add(s, 1, 15, 0.1);
  const auto g = s.pop(0.1);
  ASSERT_TRUE(g);
  EXPECT_FALSE(g->gap);
  EXPECT_EQ(g->tick, 12u);  // dense: the next tick after 11
}

TEST(DdsSync, AnEdgeThatRestartsItsTickCountMakesNoGap) {
  // Camera 1's edge restarts: its ticks start again at 0 while its stamps go on on the capture
  // clock. The groups stay dense, nothing is counted missing, no tick is repeated.
  Sync s(2, options());
  deliver(s, 0, 100, 0.0);
  deliver(s, 100, 200, 1.0, /*edge_tick_offset=*/100);  // camera 1 says ticks 0..99
  EXPECT_EQ(s.counts()[0].missing, 0u);
  EXPECT_EQ(s.counts()[1].missing, 0u);
  EXPECT_EQ(s.counts()[0].used, 200u);
  // The same with camera 1 the first of its group to arrive.
  for (std::uint64_t k = 200; k < 203; ++k) {
    s.add(1, static_cast<double>(k) * kPeriod, k - 200, static_cast<int>(100 * k + 1), 2.0);
    s.add(0, static_cast<double>(k) * kPeriod, k, static_cast<int>(100 * k), 2.0);
    const auto g = s.pop(2.0);
    ASSERT_TRUE(g);
    EXPECT_FALSE(g->gap);
    EXPECT_EQ(g->tick, k);
  }
  // ... and back to camera 0 first (its tick 203 after camera 1's 2): still no gap.
  deliver(s, 203, 206, 3.0, /*edge_tick_offset=*/200);
  EXPECT_EQ(s.counts()[0].missing, 0u);
  EXPECT_EQ(s.counts()[1].missing, 0u);
}

}  // namespace
}  // namespace rgbdflow::dds

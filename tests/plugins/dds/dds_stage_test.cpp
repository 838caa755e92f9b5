// The dds stages through the SDK's StageRunner and the built plugin, on loopback in one process:
// publish -> subscribe round trip with the values, the ground truth, a missing camera and a late
// estimate; and the receiver meeting bad input: a stop while blocked, a writer of another type,
// a missing peer, bad config files, a port already taken, two configurations for one domain.
#include "dds_test_util.hpp"

#include <rgbdflow/dds/receiver.hpp>
#include <rgbdflow/messages.hpp>
#include <rgbdflow/testing/stage_runner.hpp>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>

#include <chrono>
#include <thread>

namespace rgbdflow::testing {
namespace {

using ::testing::HasSubstr;

nlohmann::json transport() { return {{"domain_id", test_domain()}, {"topic_prefix", test_prefix()}}; }

std::shared_ptr<TrackEstimate> estimate(std::uint64_t tick, int camera) {
  auto e = std::make_shared<TrackEstimate>();
  e->tick = tick;
  e->stamp = static_cast<double>(tick) / 30.0;
  e->valid = true;
  e->measured = tick % 2 == 0;
  for (int i = 0; i < 6; ++i) e->x[i] = 0.1 * static_cast<double>(tick) + i + 10 * camera;
  // A covariance (the receiver drops others): symmetric, diagonally dominant, so positive definite.
  for (int r = 0; r < 6; ++r)
    for (int c = 0; c < 6; ++c)
      e->P(r, c) = r == c ? 1e-4 * (r + 1) + 1e-7 * static_cast<double>(tick) : 1e-6 * (r + c + 1);
  e->K = Eigen::Matrix3d::Identity() * (1e-5 * (camera + 1));
  e->distance = 2.0 + camera;
  auto t = std::make_shared<GroundTruth>();
  t->valid = true;
  t->stamp = e->stamp;
  t->position = {0.01 * static_cast<double>(tick), 1.0, 0.12};
  t->visible_mask = 0b11;
  e->truth = t;
  return e;
}

nlohmann::json read_json(const std::filesystem::path& p) {
  std::ifstream in(p);
  return nlohmann::json::parse(in);
}

TEST(DdsStages, PublishSubscribeRoundTrip) {
  TempDir dir;
  const auto rig = two_camera_rig();
  nlohmann::json sp = transport();
  sp.update({{"deadline_ms", 300}, {"idle_timeout_ms", 500}, {"start_wait_ms", 5000}, {"stats_file", "sync.json"}});
  StageRunner sub(dds_registry(), "dds.subscribe_estimates", sp, rig, -1, dir.path());
  StageRunner pub(dds_registry(), "dds.publish_estimates", transport(), rig, -1, dir.path());
  // Matching inside one process (one domain) is immediate; the volatile topics need no wait.
  for (std::uint64_t t = 0; t < 5; ++t) {
    pub.input("estimates", 0, estimate(t, 0)).input("estimates", 1, estimate(t, 1)).run(t);
    sub.run(t);
    for (int c = 0; c < 2; ++c) {
      const auto in = estimate(t, c);
      const auto out = sub.output<TrackEstimate>("estimates", static_cast<std::size_t>(c));
      ASSERT_TRUE(out);
      EXPECT_TRUE(out->valid);
      EXPECT_EQ(out->measured, in->measured);
      EXPECT_NEAR(out->stamp, in->stamp, 1e-9);  // the capture's stamp, through builtin_interfaces/Time
      EXPECT_EQ(out->x, in->x);
      EXPECT_EQ(out->P, in->P);
      EXPECT_EQ(out->K, in->K);
      EXPECT_EQ(out->distance, in->distance);
      ASSERT_TRUE(out->truth);
      EXPECT_EQ(out->truth->position, in->truth->position);
    }
    const auto truth = sub.output<GroundTruth>("truth");
    ASSERT_TRUE(truth);
    EXPECT_TRUE(truth->valid);
    EXPECT_EQ(truth->position, estimate(t, 0)->truth->position);
    EXPECT_EQ(truth->visible_mask, 0b11u);
  }
  // Tick 5: camera k1 delivers nothing; the group goes out at its deadline without it.
  pub.input("estimates", 0, estimate(5, 0)).input("estimates", 1, nullptr).run(5);
  sub.run(5);
  EXPECT_TRUE(sub.output<TrackEstimate>("estimates", 0)->valid);
  EXPECT_FALSE(sub.output<TrackEstimate>("estimates", 1)->valid);
  EXPECT_NEAR(sub.output<TrackEstimate>("estimates", 1)->stamp, 5.0 / 30.0, 1e-9);
  // k1's tick-5 estimate arrives after its group went out: late.
  pub.input("estimates", 0, nullptr).input("estimates", 1, estimate(5, 1)).run(6);
  EXPECT_TRUE(sub.stage().more());
  sub.run(6);  // nothing more arrives: idle_timeout ends the stream
  EXPECT_FALSE(sub.stage().more());
  EXPECT_FALSE(sub.output<TrackEstimate>("estimates", 0)->valid);
  sub.finish();
  const auto stats = read_json(dir.path() / "sync.json");
  EXPECT_EQ(stats["groups"], 6);
  EXPECT_EQ(stats["cameras"]["k0"]["used"], 6);
  EXPECT_EQ(stats["cameras"]["k0"]["missing"], 0);
  EXPECT_EQ(stats["cameras"]["k1"]["used"], 5);
  EXPECT_EQ(stats["cameras"]["k1"]["missing"], 1);
  EXPECT_EQ(stats["cameras"]["k1"]["late"], 1);
  EXPECT_THAT(stats["end_reason"].get<std::string>(), HasSubstr("idle_timeout"));
}

TEST(DdsStages, PublishedOnlyTheOwnedCameras) {
  TempDir dir;
  const auto rig = two_camera_rig();
  nlohmann::json sp = transport();
  sp.update({{"deadline_ms", 200}, {"start_wait_ms", 200}, {"idle_timeout_ms", 300}, {"stats_file", "s.json"}});
  StageRunner sub(dds_registry(), "dds.subscribe_estimates", sp, rig, -1, dir.path());
  nlohmann::json pp = transport();
  pp["cameras"] = {"k1"};
  StageRunner pub(dds_registry(), "dds.publish_estimates", pp, rig, -1, dir.path());
  pub.input("estimates", 0, estimate(0, 0)).input("estimates", 1, estimate(0, 1)).run(0);
  sub.run(0);  // k0 is never heard: after start_wait_ms the group goes out without it
  EXPECT_FALSE(sub.output<TrackEstimate>("estimates", 0)->valid);
  EXPECT_TRUE(sub.output<TrackEstimate>("estimates", 1)->valid);
  sub.finish();
  EXPECT_EQ(read_json(dir.path() / "s.json")["cameras"]["k0"]["received"], 0);
}

TEST(DdsStages, UnknownCameraIsAConfigurationError) {
  nlohmann::json pp = transport();
  pp["cameras"] = {"k7"};
  try {
    StageRunner pub(dds_registry(), "dds.publish_estimates", pp, two_camera_rig());
    FAIL() << "accepted a camera that is not in the rig";
  } catch (const std::exception& e) {
    EXPECT_THAT(e.what(), HasSubstr("k7"));
  }
}

TEST(DdsStages, BadTopicPrefixIsReported) {
  nlohmann::json pp = transport();
  pp["topic_prefix"] = "/robot//pose";
  try {
    StageRunner pub(dds_registry(), "dds.publish_estimates", pp, two_camera_rig());
    FAIL() << "accepted a bad topic prefix";
  } catch (const std::exception& e) {
    EXPECT_THAT(e.what(), HasSubstr("topic_prefix"));
  }
}

dds::TransportOptions options() {
  dds::TransportOptions o;
  o.domain_id = static_cast<std::uint32_t>(test_domain());
  return o;
}
std::string topic(const std::string& camera) { return "rt/" + test_prefix() + "/" + camera + "/estimate"; }

TEST(DdsReceiver, StopWakesABlockedWait) {
  dds::ReceiverOptions ro;
  ro.first_sample_timeout_s = 60;
  dds::EstimateReceiver r(options(), {topic("k0")}, {"k0"}, dds::Qos{}, ro);
  std::thread stopper([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    r.stop();
  });
  dds::EstimateReceiver::Sync::Group g;
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(r.next(g), dds::EstimateReceiver::Result::kStopped);
  stopper.join();
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(30));  // not the 60 s timeout
  EXPECT_EQ(r.next(g), dds::EstimateReceiver::Result::kStopped);               // for good
}

TEST(DdsReceiver, NothingArrivesEndsTheStream) {
  dds::ReceiverOptions ro;
  ro.first_sample_timeout_s = 0.3;
  dds::EstimateReceiver r(options(), {topic("k0")}, {"k0"}, dds::Qos{}, ro);
  dds::EstimateReceiver::Sync::Group g;
  EXPECT_EQ(r.next(g), dds::EstimateReceiver::Result::kEnded);
  EXPECT_THAT(r.end_reason(), HasSubstr("first_sample_timeout"));
}

TEST(DdsReceiver, WriterOfAnotherTypeIsCountedAndIgnored) {
  dds::ReceiverOptions ro;
  ro.first_sample_timeout_s = 1.0;
  dds::EstimateReceiver r(options(), {topic("k0")}, {"k0"}, dds::Qos{}, ro);
  dds::Participant other(options());
  dds::Writer<dds::RosHeader> w(other, topic("k0"), dds::Qos{});
  dds::RosHeader h{};
  h.frame_id = const_cast<char*>("k0");
  w.write(h);
  dds::EstimateReceiver::Sync::Group g;
  EXPECT_EQ(r.next(g), dds::EstimateReceiver::Result::kEnded);  // nothing of the right type arrived
  EXPECT_GE(r.topic_counts()[0].wrong_type, 1u);
  EXPECT_EQ(r.sync().counts()[0].received, 0u);
  EXPECT_GE(w.status().incompatible, 1u);
}

TEST(DdsReceiver, SamplesOfAnotherCameraAreDropped) {
  dds::ReceiverOptions ro;
  ro.first_sample_timeout_s = 0.5;
  ro.idle_timeout_s = 0.3;
  dds::EstimateReceiver r(options(), {topic("k0")}, {"k0"}, dds::Qos{}, ro);
  dds::Participant other(options());
  dds::Writer<dds::CameraEstimateMsg> w(other, topic("k0"), dds::Qos{});
  const std::string wrong = "k9";
  w.write(dds::to_camera_estimate(*estimate(0, 0), wrong, 9));
  dds::EstimateReceiver::Sync::Group g;
  EXPECT_EQ(r.next(g), dds::EstimateReceiver::Result::kEnded);
  EXPECT_EQ(r.topic_counts()[0].wrong_camera, 1u);
}

// A malformed sample (bytes that are not a CDR encoding of CameraEstimate_, from a writer in
// another process: dds_malformed_writer) between three valid ones: Cyclone drops it while
// deserialising, before any take; the receiver counts it from Cyclone's warning, and the valid
// samples around it are all used, with no crash and no hang.
TEST(DdsReceiver, MalformedSampleIsCountedAndTheValidOnesAroundItUsed) {
  dds::ReceiverOptions ro;
  ro.first_sample_timeout_s = 20;
  ro.idle_timeout_s = 1.0;
  ro.sync.deadline_s = 0.2;
  dds::EstimateReceiver r(options(), {topic("k0")}, {"k0"}, dds::Qos{}, ro);
  std::string exe = RGBDFLOW_MALFORMED_WRITER, domain = std::to_string(test_domain()), name = topic("k0"), cam = "k0";
  char* argv[] = {exe.data(), domain.data(), name.data(), cam.data(), nullptr};
  pid_t child = 0;
  ASSERT_EQ(::posix_spawn(&child, RGBDFLOW_MALFORMED_WRITER, nullptr, nullptr, argv, environ), 0);
  std::vector<double> stamps;
  dds::EstimateReceiver::Sync::Group g;
  const auto t0 = std::chrono::steady_clock::now();
  auto unix_now = [] {
    return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
  };
  const double spawned = unix_now();
  while (r.next(g) == dds::EstimateReceiver::Result::kGroup) {
    ASSERT_TRUE(g.samples[0]);
    stamps.push_back(g.stamp);
    // When the other process wrote it (DDS's source timestamp, the same host's clock) and when
    // the receiver took it: after the writer started, in that order, before now.
    const double written = g.samples[0]->written, taken = g.samples[0]->received;
    EXPECT_GE(written, spawned - 0.001);
    EXPECT_LE(written, taken + 0.001);
    EXPECT_LE(taken, unix_now());
  }
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(25));
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFEXITED(status));
  ASSERT_EQ(WEXITSTATUS(status), 0) << "dds_malformed_writer failed (2: its writers were not matched)";
  EXPECT_THAT(r.end_reason(), HasSubstr("idle_timeout"));
  EXPECT_THAT(stamps, ::testing::ElementsAre(0.0, ::testing::DoubleNear(1.0 / 30, 1e-9), ::testing::DoubleNear(2.0 / 30, 1e-9)));
  EXPECT_EQ(r.sync().counts()[0].received, 3u);
  EXPECT_EQ(r.sync().counts()[0].used, 3u);
  EXPECT_EQ(r.topic_counts()[0].malformed, 2u);
}

// Estimates that decode fine but hold absurd values, between valid ones: a NaN state, a
// non-PSD covariance, another rig index, a stamp 10^6 s ahead (dropped: counted invalid) and a
// stamp 0 after the stream has moved on (late: the synchroniser's count). The valid ones are all
// used, on time: the far-future stamp did not become the stream's watermark.
TEST(DdsReceiver, AbsurdValuesAreCountedAndDropped) {
  dds::ReceiverOptions ro;
  ro.first_sample_timeout_s = 5;
  ro.idle_timeout_s = 0.5;
  ro.sync.deadline_s = 0.1;
  dds::EstimateReceiver r(options(), {topic("k0")}, {"k0"}, dds::Qos{}, ro);
  dds::Participant other(options());
  dds::Writer<dds::CameraEstimateMsg> w(other, topic("k0"), dds::Qos{});
  const std::string k0 = "k0";
  const auto good = [&](std::uint64_t tick) { return dds::to_camera_estimate(*estimate(tick, 0), k0, 0); };
  w.write(good(0));
  w.write(good(1));
  auto m = good(2);
  m.x[2] = std::nan("");
  w.write(m);
  m = good(2);
  m.covariance[0] = -1.0;
  w.write(m);
  m = good(2);
  m.camera_index = 3;
  w.write(m);
  m = good(2);
  m.header.stamp.sec += 1000000;
  w.write(m);
  w.write(good(2));
  std::vector<double> stamps;
  dds::EstimateReceiver::Sync::Group g;
  for (int i = 0; i < 3; ++i) {  // groups 0, 1, 2 out before the stamp-0 sample is sent
    ASSERT_EQ(r.next(g), dds::EstimateReceiver::Result::kGroup);
    ASSERT_TRUE(g.samples[0]);
    stamps.push_back(g.stamp);
  }
  m = good(3);
  m.header.stamp = {};
  w.write(m);
  w.write(good(3));
  while (r.next(g) == dds::EstimateReceiver::Result::kGroup) {
    ASSERT_TRUE(g.samples[0]);
    stamps.push_back(g.stamp);
  }
  EXPECT_THAT(stamps, ::testing::ElementsAre(0.0, ::testing::DoubleNear(1.0 / 30, 1e-9),
                                             ::testing::DoubleNear(2.0 / 30, 1e-9), ::testing::DoubleNear(0.1, 1e-9)));
  EXPECT_EQ(r.topic_counts()[0].invalid, 4u);
  EXPECT_EQ(r.sync().counts()[0].late, 1u);  // the stamp-0 one
  EXPECT_EQ(r.sync().counts()[0].used, 4u);
}

TEST(DdsTransport, MissingPeerDoesNotBlock) {
  // A peer nobody answers on (loopback, so nothing leaves the host): writing and an empty
  // subscription both return.
  TempDir dir;
  nlohmann::json p = transport();
  p["peers"] = {"127.0.0.1", "127.0.0.77"};
  StageRunner pub(dds_registry(), "dds.publish_estimates", p, two_camera_rig(), -1, dir.path());
  for (std::uint64_t t = 0; t < 3; ++t)
    pub.input("estimates", 0, estimate(t, 0)).input("estimates", 1, estimate(t, 1)).run(t);
  p.update({{"first_sample_timeout_ms", 300}, {"stats_file", "s.json"}, {"topic_prefix", test_prefix() + "_none"}});
  StageRunner sub(dds_registry(), "dds.subscribe_estimates", p, two_camera_rig(), -1, dir.path());
  sub.run(0);
  EXPECT_FALSE(sub.stage().more());
  EXPECT_FALSE(sub.output<TrackEstimate>("estimates", 0)->valid);
}

TEST(DdsTransport, MissingConfigFileIsNamed) {
  nlohmann::json p = transport();
  p["config_file"] = "/nonexistent/cyclone.xml";
  try {
    StageRunner pub(dds_registry(), "dds.publish_estimates", p, two_camera_rig());
    FAIL() << "accepted a missing config file";
  } catch (const std::exception& e) {
    EXPECT_THAT(e.what(), HasSubstr("/nonexistent/cyclone.xml"));
  }
}

TEST(DdsTransport, InvalidConfigFileIsNamedWithCyclonesReason) {
  TempDir dir;
  const auto file = dir.write(
      "bad.xml", "<CycloneDDS><Domain><General><NoSuchElement>1</NoSuchElement></General></Domain></CycloneDDS>");
  dds::TransportOptions o = options();
  o.config_file = file;
  try {
    dds::Participant p(o);
    FAIL() << "accepted an invalid config file";
  } catch (const std::exception& e) {
    EXPECT_THAT(e.what(), HasSubstr(file.string()));
    EXPECT_THAT(e.what(), HasSubstr("NoSuchElement"));
  }
  // The failed domain was not left behind: the built-in configuration works afterwards.
  EXPECT_NO_THROW(dds::Participant q(options()));
}

TEST(DdsTransport, OneDomainOneConfiguration) {
  dds::Participant a(options());
  dds::TransportOptions o = options();
  o.peers = {"127.0.0.1", "127.0.0.2"};
  try {
    dds::Participant b(o);
    FAIL() << "accepted a second configuration for one domain";
  } catch (const std::exception& e) {
    EXPECT_THAT(e.what(), HasSubstr("already in use in this process"));
  }
  EXPECT_NO_THROW(dds::Participant c(options()));  // the same configuration shares the domain
}

TEST(DdsTransport, PortInUseMovesToTheNextParticipantIndex) {
  // Hold the unicast discovery and data ports of participant index 0 of our domain.
  const int base = 7400 + 250 * test_domain() + 10;
  int socks[2];
  for (int i = 0; i < 2; ++i) {
    socks[i] = ::socket(AF_INET, SOCK_DGRAM, 0);
    ASSERT_GE(socks[i], 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_ANY);
    a.sin_port = htons(static_cast<std::uint16_t>(base + i));
    if (::bind(socks[i], reinterpret_cast<sockaddr*>(&a), sizeof a) != 0)
      GTEST_SKIP() << "port " << base + i << " is taken by someone else already";
  }
  {
    dds::Participant p(options());
    ASSERT_TRUE(p.domain().participant_index());
    EXPECT_GE(*p.domain().participant_index(), 1);
    EXPECT_NE(*p.domain().discovery_port(), base);
  }
  for (int s : socks) ::close(s);
}

}  // namespace
}  // namespace rgbdflow::testing

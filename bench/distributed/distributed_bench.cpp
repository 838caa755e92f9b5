// rgbdflow_bench_distributed: how many camera-estimate streams one fusion process sustains at
// 30 Hz over Cyclone DDS on loopback (docs/distributed.md). A child process publishes N streams
// (rt/bench/s<i>/estimate, rgbdflow_msgs CameraEstimate, the dds stages' QoS), all N stamped with
// the tick's capture time (the wall time the tick is due); the parent receives them with the
// subscribe stage's EstimateReceiver (grouping by stamp, deadline 100 ms) and fuses each group
// with covariance intersection (pkz). Per N it reports the latency from capture stamp to fused
// estimate (p50, p99: writing N samples, transport, grouping and fusion), from the last sample's
// write (DDS source timestamp: transport, grouping and fusion, without the publisher writing the
// N samples one after the other), from this process taking the last sample (grouping and
// fusion), and the groups that missed a stream. A rate is sustained when the fusion process's
// latency (last write -> fused) has p99 < 5 ms and no group missed a stream; capture -> fused
// adds this one publisher writing the N samples back to back, which N hosts would not.
//   rgbdflow_bench_distributed [--streams 5,10,25,50,100] [--seconds 5] [--domain 97]
// With --pose-epoch E it instead listens to rt/rgbdflow/fused_pose of a running rig whose edges
// capture on the clock epoch_s = E (scripts/distributed-rig.sh with RIG_EPOCH=E): the latency
// from each pose's capture time (E + header.stamp) to its arrival, the whole pipeline end to end,
// until no pose came for 3 s.
//   rgbdflow_bench_distributed --pose-epoch E [--domain 73]
#include "../options.hpp"

#include <rgbdflow/dds/convert.hpp>
#include <rgbdflow/dds/entities.hpp>
#include <rgbdflow/dds/receiver.hpp>
#include <rgbdflow/fusion/covariance_intersection.hpp>

#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

using namespace rgbdflow;

namespace {

double wall() { return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count(); }

std::vector<std::string> topics(int n) {
  std::vector<std::string> t;
  for (int i = 0; i < n; ++i) t.push_back(fmt::format("rt/bench/s{}/estimate", i));
  return t;
}
std::vector<std::string> ids(int n) {
  std::vector<std::string> t;
  for (int i = 0; i < n; ++i) t.push_back(fmt::format("s{}", i));
  return t;
}

dds::Qos qos() {
  dds::Qos q;
  q.history_depth = 100;  // the dds stages' default
  return q;
}

// The child: N writers, then `ticks` ticks at 30 Hz starting at `start` (Unix s).
int publish(const dds::TransportOptions& t, int n, int ticks, double start) {
  dds::Participant p(t);
  std::vector<std::unique_ptr<dds::Writer<dds::CameraEstimateMsg>>> writers;
  for (const auto& topic : topics(n))
    writers.push_back(std::make_unique<dds::Writer<dds::CameraEstimateMsg>>(p, topic, qos()));
  TrackEstimate e;
  e.valid = e.measured = true;
  e.P = Eigen::Matrix<double, 6, 6>::Identity() * 1e-4;
  e.K = Eigen::Matrix3d::Identity() * 1e-5;
  e.distance = 2.5;
  const auto names = ids(n);
  for (int k = 0; k < ticks; ++k) {
    const double due = start + k / 30.0;
    const double now = wall();
    if (due > now) std::this_thread::sleep_for(std::chrono::duration<double>(due - now));
    e.tick = static_cast<std::uint64_t>(k);
    e.stamp = due;
    for (int i = 0; i < n; ++i) {
      e.x << 1.0 + 0.001 * i, 2.0, 0.2, 0, 0, 0;
      writers[static_cast<std::size_t>(i)]->write(dds::to_camera_estimate(e, names[static_cast<std::size_t>(i)], i));
    }
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // let the reliable writers deliver
  return 0;
}

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(q * static_cast<double>(v.size())))];
}

int pose_latency(const dds::TransportOptions& t, double epoch) {
  dds::Participant p(t);
  dds::Reader<dds::RosPoseWithCovarianceStamped> r(p, "rt/rgbdflow/fused_pose", qos());
  dds::WaitSet ws(p);
  ws.attach(r);
  std::vector<double> ms, written_ms;  // capture -> received; capture -> written by the fusion
  double last = wall();
  while (wall() - last < (ms.empty() ? 60.0 : 3.0)) {
    ws.wait(0.2);
    r.take([&](const dds::RosPoseWithCovarianceStamped& m, const dds::SampleInfo& i) {
      if (!i.valid_data) return;
      const double now = wall();
      last = now;
      const double capture = epoch + m.header.stamp.sec + m.header.stamp.nanosec * 1e-9;
      ms.push_back((now - capture) * 1000);
      written_ms.push_back((static_cast<double>(i.source_timestamp) * 1e-9 - capture) * 1000);
    });
  }
  fmt::print("fused poses {}  capture -> fused pose received: p50 {:.2f} ms  p99 {:.2f} ms  max {:.2f} ms\n", ms.size(),
             percentile(ms, 0.5), percentile(ms, 0.99), percentile(ms, 1.0));
  fmt::print("capture -> fused pose written (DDS source timestamp): p50 {:.2f} ms  p99 {:.2f} ms\n",
             percentile(written_ms, 0.5), percentile(written_ms, 0.99));
  if (ms.size() > 30) {
    const std::vector<double> steady(ms.begin() + 30, ms.end());
    fmt::print("after the first second ({} poses): p50 {:.2f} ms  p99 {:.2f} ms  max {:.2f} ms\n", steady.size(),
               percentile(steady, 0.5), percentile(steady, 0.99), percentile(steady, 1.0));
  }
  fmt::print("the first second, pose by pose (ms):");
  for (std::size_t k = 0; k < std::min<std::size_t>(30, ms.size()); ++k) fmt::print(" {:.0f}", ms[k]);
  fmt::print("\n");
  return ms.empty() ? 1 : 0;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<int> streams = {5, 10, 25, 50, 100};
  int seconds = 5;
  std::uint32_t domain = 97;
  double pose_epoch = 0;
  const int status = bench::parse_options(
      argc, argv, "[--streams 5,10,25,50,100] [--seconds S] [--domain D] | --pose-epoch E [--domain D]",
      [&](const std::string& a, const std::string& v) {
        if (a == "--streams") {
          streams.clear();
          std::stringstream in(v);
          for (std::string s; std::getline(in, s, ',');) streams.push_back(std::stoi(s));
        } else if (a == "--seconds") {
          seconds = std::stoi(v);
        } else if (a == "--pose-epoch") {
          pose_epoch = std::stod(v);
        } else if (a == "--domain") {
          domain = static_cast<std::uint32_t>(std::stoul(v));
        } else {
          return false;
        }
        return true;
      });
  if (status >= 0) return status;
  spdlog::set_level(spdlog::level::warn);
  dds::TransportOptions t;
  t.domain_id = domain;
  if (pose_epoch > 0) return pose_latency(t, pose_epoch);
  fmt::print(
      "streams  groups  missed  capture->fused p50 ms  p99 ms  last write->fused p50 ms  p99 ms  "
      "last take->fused p99 ms  fusion p99 ms  sustained (write->fused p99 < 5 ms)\n");
  for (const int n : streams) {
    const int ticks = seconds * 30;
    const double start = wall() + 2.0;  // discovery first
    const pid_t child = fork();
    if (child == 0) _exit(publish(t, n, ticks, start));
    int missed = 0;
    std::vector<double> latency, from_write, from_take, fusion_ms;
    {
      dds::ReceiverOptions ro;
      ro.sync.deadline_s = 0.1;
      ro.idle_timeout_s = 1.0;
      ro.first_sample_timeout_s = 10.0;
      dds::EstimateReceiver rx(t, topics(n), ids(n), qos(), ro);
      fusion::CovarianceIntersection ci(fusion::WeightRule::kPKZ);
      std::vector<fusion::CameraEstimate> in(static_cast<std::size_t>(n));
      fusion::FusionOutput out;
      dds::EstimateReceiver::Sync::Group g;
      while (rx.next(g) == dds::EstimateReceiver::Result::kGroup) {
        const double t0 = wall();
        bool all = true;
        double last_written = 0.0, last_taken = 0.0;
        for (std::size_t c = 0; c < in.size(); ++c) {
          in[c].valid = g.samples[c].has_value();
          all = all && in[c].valid;
          if (!in[c].valid) continue;
          last_written = std::max(last_written, g.samples[c]->written);
          last_taken = std::max(last_taken, g.samples[c]->received);
          const TrackEstimate& e = *g.samples[c]->estimate;
          in[c].mean = e.x.head<3>();
          in[c].covariance = e.P.topLeftCorner<3, 3>();
          in[c].K = e.K;
          in[c].distance = e.distance;
        }
        ci.fuse(in, out);
        const double t1 = wall();
        if (!all) ++missed;
        latency.push_back((t1 - g.stamp) * 1000);
        from_write.push_back((t1 - last_written) * 1000);
        from_take.push_back((t1 - last_taken) * 1000);
        fusion_ms.push_back((t1 - t0) * 1000);
      }
    }
    int status = 0;
    waitpid(child, &status, 0);
    const double p99 = percentile(latency, 0.99);
    fmt::print("{:7d}  {:6d}  {:6d}  {:21.3f}  {:6.3f}  {:24.3f}  {:6.3f}  {:23.3f}  {:13.3f}  {}\n", n,
               latency.size(), missed, percentile(latency, 0.5), p99, percentile(from_write, 0.5),
               percentile(from_write, 0.99), percentile(from_take, 0.99), percentile(fusion_ms, 0.99),
               percentile(from_write, 0.99) < 5.0 && missed == 0 && static_cast<int>(latency.size()) >= ticks ? "yes"
                                                                                                             : "no");
  }
  return 0;
}

// The whole five-camera graph (graphs/five_kinect.json: every stage of the paper, the per-pixel
// filter on every pixel) end to end, in one run of this program:
//   (a) preloaded:       capture.playback with preload on a recording of N ticks (no capture,
//                        disk or PNG decoding measured);
//   (b) simulator:       the simulator as source (what `rgbdflow run graphs/five_kinect.json` does);
//   (c) baseline/preload: graphs/five_kinect_baseline.json on the same preloaded recording;
//   (d) memory:          a long simulator run (10,000 ticks), RSS sampled at 1,000 and at the end.
// Graphs run through load_graph + Executor with --set overrides swapping the source; plugins come
// from the build's plugin folder. Each of (a)-(c) runs --repeat times, interleaved, and the table
// gives medians. Peak memory is VmHWM of this process, reset (/proc/self/clear_refs) before each
// run, so it includes the preloaded recording (about 7.7 MB per tick).
//
//   build-perf/bench/pipeline/rgbdflow_bench_pipeline [--ticks 200] [--repeat 3] [--long 10000]
//                                                     [--recording DIR] [--threads T]
// Each of (a) and (b) runs twice: as it is (demand-driven: registration, xyz and HSV only where
// markers.detect searches) and "today", the graph as it was before (full-frame registration and
// xyz, full-resolution full-frame searches, the random-walk pixel filter; three --set overrides),
// with an "x today" column.
// The preloaded graph runs at in_flight 1 (five_kinect.json's) and 2, each set explicitly: with a
// source that never waits (preload) a tick's latency is about in_flight / throughput, so
// in_flight sets the p99 latency; the cameras of one tick still run in parallel at in_flight 1.
#include "../options.hpp"
#include "bench_util.hpp"

#include <rgbdflow/executor.hpp>
#include <rgbdflow/graph.hpp>
#include <rgbdflow/registry.hpp>

#include <fmt/format.h>
#include <oneapi/tbb/global_control.h>
#include <spdlog/spdlog.h>
#include <opencv2/core.hpp>

#include <malloc.h>
#include <unistd.h>
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <vector>

namespace fs = std::filesystem;
using namespace rgbdflow;

namespace {

// Value of a "Key:   123 kB" line of /proc/self/status, MiB.
double status_mib(const char* key) {
  std::ifstream f("/proc/self/status");
  std::string line;
  const std::string k = std::string(key) + ":";
  while (std::getline(f, line))
    if (line.rfind(k, 0) == 0) return std::strtod(line.c_str() + k.size(), nullptr) / 1024.0;
  return 0.0;
}
double rss_mib() {
  long pages = 0, resident = 0;
  if (FILE* f = std::fopen("/proc/self/statm", "r")) {
    if (std::fscanf(f, "%ld %ld", &pages, &resident) != 2) resident = 0;
    std::fclose(f);
  }
  return static_cast<double>(resident) * static_cast<double>(sysconf(_SC_PAGESIZE)) / (1024.0 * 1024.0);
}
void reset_peak() {
  std::ofstream f("/proc/self/clear_refs");
  f << "5";
}

struct Sample {
  double ticks_per_s = 0, p50 = 0, p99 = 0, peak_mib = 0;
  std::uint64_t ticks = 0;
  std::map<std::string, double> stage_ms;  // mean ms per call, by stage name (mean over nodes)
};

const fs::path kGraphs = fs::path(RGBDFLOW_SOURCE_DIR) / "graphs";

Sample run_graph(const Registry& reg, const fs::path& graph, const std::vector<std::string>& sets, std::uint64_t ticks,
                 const fs::path& out, std::size_t in_flight, std::function<void(std::uint64_t)> progress = {}) {
  malloc_trim(0);  // the previous run's freed images (a preloaded recording) leave the RSS
  GraphDocument doc = load_graph_document(graph);
  // Swapping the source's stage: the simulator's own parameters go (what "params": {"seed": null}
  // does in a variant file), then the overrides apply as --set would.
  const bool swap_source = std::find(sets.begin(), sets.end(), "sim.stage=capture.playback") != sets.end();
  for (NodeSpec& n : doc.nodes)
    if (swap_source && n.id == "sim") {
      n.params = nlohmann::json::object();
      n.param_origins.clear();
    }
  add_overrides(doc, sets);
  const Graph g = build_graph(std::move(doc), reg);
  RunOptions o;
  o.max_ticks = ticks;
  o.output_dir = out;
  o.in_flight = in_flight;  // 0: the graph's
  if (progress) o.progress = [&](std::uint64_t done, std::optional<std::uint64_t>, double) { progress(done); };
  Executor ex(g, reg, o);  // configures: the preload happens here, outside the timing
  reset_peak();
  const RunResult r = ex.run();
  if (r.failed) throw std::runtime_error(r.error);
  Sample s;
  s.ticks = r.ticks;
  s.ticks_per_s = r.seconds > 0 ? static_cast<double>(r.ticks) / r.seconds : 0;
  s.p50 = r.tick_p50_ms;
  s.p99 = r.tick_p99_ms;
  s.peak_mib = status_mib("VmHWM");
  std::map<std::string, int> n;
  for (const auto& node : r.nodes) {
    s.stage_ms[node.stage] += node.mean_ms;
    ++n[node.stage];
  }
  for (auto& [k, v] : s.stage_ms) v /= n[k];
  return s;
}

using rgbdflow::bench::loadavg;
using rgbdflow::bench::median;

}  // namespace

int main(int argc, char** argv) {
  std::uint64_t ticks = 200, long_ticks = 10000;
  int repeat = 3, threads = 0;
  fs::path recording;
  const int status = bench::parse_options(
      argc, argv, "[--ticks N] [--repeat R] [--long N (0: skip)] [--recording DIR] [--threads T]",
      [&](const std::string& a, const std::string& v) {
        if (a == "--ticks")
          ticks = std::stoull(v);
        else if (a == "--repeat")
          repeat = std::stoi(v);
        else if (a == "--long")
          long_ticks = std::stoull(v);
        else if (a == "--recording")
          recording = v;
        else if (a == "--threads")
          threads = std::stoi(v);
        else
          return false;
        return true;
      });
  if (status >= 0) return status;
  spdlog::set_level(spdlog::level::err);  // the filters' per-run warnings are not benchmark output
  cv::setNumThreads(1);                   // parallelism is the graph's (cameras in parallel), as in the CLI
  std::optional<tbb::global_control> gc;
  if (threads > 0) gc.emplace(tbb::global_control::max_allowed_parallelism, threads);

  std::printf("load average at start: %s (other processes share these cores)\n", loadavg().c_str());
  Registry reg;
  reg.load_directory(RGBDFLOW_PLUGIN_BUILD_DIR);
  const fs::path work = fs::temp_directory_path() / fmt::format("rgbdflow_bench_pipeline_{}", getpid());
  fs::create_directories(work);

  // The recording: N ticks of the five-Kinect simulator (graphs/sim_record.json).
  if (recording.empty() && repeat > 0) {
    std::printf("recording %llu ticks (graphs/sim_record.json) ...\n", static_cast<unsigned long long>(ticks));
    std::fflush(stdout);
    run_graph(reg, kGraphs / "sim_record.json", {}, ticks, work / "record", 0);
    recording = work / "record" / "recording";
  }
  const std::vector<std::string> playback = {"sim.stage=capture.playback",
                                             "sim.path=" + fs::absolute(recording).string(), "sim.preload=true"};

  struct Config {
    std::string name, label;
    fs::path graph;
    std::vector<std::string> sets;
    std::size_t in_flight = 0;  // 0 would be the graph's (five_kinect.json: 1); every row sets it
    int today = -1;             // the row of the same run as it was before demand-driven work
  };
  // "today": the graph as it was before demand-driven work, kept as a variant through two
  // parameters: depth.pipeline registers colour and back-projects every pixel (full_frame) and
  // markers.detect searches the full frame at full resolution when it has no track
  // (coarse_step 1). Results are the same (tests/plugins/depth/demand_driven_test.cpp). The
  // per-pixel filter was then the random walk; the constant-velocity model that is the default
  // since costs more per pixel (bench/depth: BM_TemporalFilter), and "x today" includes that.
  auto with = [](std::vector<std::string> a, const std::vector<std::string>& b) {
    a.insert(a.end(), b.begin(), b.end());
    return a;
  };
  const std::vector<std::string> today = {"depth_${camera}.full_frame=true", "markers_${camera}.coarse_step=1",
                                          "depth_${camera}.pixel_model=random_walk"};
  const std::vector<Config> configs = {
      {"new, preloaded, in_flight 1", "pre/1", kGraphs / "five_kinect.json", playback, 1, 1},
      {"today, preloaded, in_flight 1", "tpre/1", kGraphs / "five_kinect.json", with(playback, today), 1},
      {"new, preloaded, in_flight 2", "pre/2", kGraphs / "five_kinect.json", playback, 2, 3},
      {"today, preloaded, in_flight 2", "tpre/2", kGraphs / "five_kinect.json", with(playback, today), 2},
      {"new, simulator, in_flight 1", "sim/1", kGraphs / "five_kinect.json", {}, 1, 5},
      {"today, simulator, in_flight 1", "tsim/1", kGraphs / "five_kinect.json", today, 1},
      {"baseline, preloaded, in_fl. 1", "base/1", kGraphs / "five_kinect_baseline.json", playback, 1},
  };
  const std::size_t base = configs.size() - 1;
  // One discarded warm-up run, so no measured run pays the process's one-off costs (first touch
  // of the image pools, OpenCV's lazily built tables, oneTBB's worker threads).
  if (repeat > 0)
    run_graph(reg, configs[0].graph, configs[0].sets, std::min<std::uint64_t>(ticks, 60), work / "warmup",
              configs[0].in_flight);
  std::vector<std::vector<Sample>> samples(configs.size());
  for (int r = 0; r < repeat; ++r)
    for (std::size_t c = 0; c < configs.size(); ++c) {
      samples[c].push_back(run_graph(reg, configs[c].graph, configs[c].sets, ticks, work / fmt::format("run{}", c),
                                     configs[c].in_flight));
      std::printf("  %-31s rep %d: %7.1f ticks/s, p99 %6.2f ms (load %s)\n", configs[c].name.c_str(), r + 1,
                  samples[c].back().ticks_per_s, samples[c].back().p99, loadavg().c_str());
      std::fflush(stdout);
    }

  const int cameras = 5;
  if (repeat > 0) {
    std::printf("\n%llu ticks per run, %d runs each, medians; %d cameras at 640x480\n",
                static_cast<unsigned long long>(ticks), repeat, cameras);
    std::printf("%-31s %12s %9s %9s %9s %10s %9s %9s\n", "graph", "cam-frames/s", "ticks/s", "p50 ms", "p99 ms",
                "peak MiB", "x base", "x today");
    std::vector<double> tps(configs.size());
    for (std::size_t c = 0; c < configs.size(); ++c) {
      std::vector<double> t, p50, p99, peak;
      for (const auto& s : samples[c]) {
        t.push_back(s.ticks_per_s);
        p50.push_back(s.p50);
        p99.push_back(s.p99);
        peak.push_back(s.peak_mib);
      }
      tps[c] = median(t);
    }
    for (std::size_t c = 0; c < configs.size(); ++c) {
      std::vector<double> p50, p99, peak;
      for (const auto& s : samples[c]) {
        p50.push_back(s.p50);
        p99.push_back(s.p99);
        peak.push_back(s.peak_mib);
      }
      const std::string vs_today =
          configs[c].today >= 0 ? fmt::format("{:.2f}", tps[c] / tps[static_cast<std::size_t>(configs[c].today)]) : "-";
      std::printf("%-31s %12.0f %9.1f %9.2f %9.2f %10.0f %9.2f %9s\n", configs[c].name.c_str(), tps[c] * cameras,
                  tps[c], median(p50), median(p99), median(peak), tps[c] / tps[base], vs_today.c_str());
    }
    std::printf("\nmean ms per call by stage (median over runs):\n%-22s", "stage");
    for (const auto& c : configs) std::printf(" %9s", c.label.c_str());
    std::printf("\n");
    std::map<std::string, bool> names;
    for (const auto& sv : samples)
      for (const auto& [k, v] : sv.front().stage_ms) names[k] = true;
    for (const auto& [name, _] : names) {
      std::printf("%-22s", name.c_str());
      for (std::size_t c = 0; c < configs.size(); ++c) {
        std::vector<double> v;
        for (const auto& s : samples[c])
          if (s.stage_ms.count(name)) v.push_back(s.stage_ms.at(name));
        if (v.empty())
          std::printf(" %9s", "-");
        else
          std::printf(" %9.3f", median(v));
      }
      std::printf("\n");
    }
  }

  if (long_ticks > 0) {
    // RSS sampled from the progress callback (every 250 ms, while the graph runs) at the first
    // callback past each 1,000 ticks.
    std::vector<std::pair<std::uint64_t, double>> rss;
    const Sample s =
        run_graph(reg, kGraphs / "five_kinect.json", {}, long_ticks, work / "long", 4, [&](std::uint64_t done) {
          if (done >= 1000 * (rss.size() + 1)) rss.emplace_back(done, rss_mib());
        });
    std::printf(
        "\nmemory over %llu ticks (simulator source, in_flight 4): %.1f ticks/s, peak %.1f MiB; RSS (MiB) at tick:",
        static_cast<unsigned long long>(s.ticks), s.ticks_per_s, s.peak_mib);
    for (const auto& [t, m] : rss) std::printf(" %llu: %.1f", static_cast<unsigned long long>(t), m);
    std::printf("\n");
  }
  std::printf("load average at the end: %s\n", loadavg().c_str());
  std::error_code ec;
  fs::remove_all(work, ec);
  return 0;
}

// The live view's cost to the main job (docs/live-view.md "Cost"): graphs/five_kinect.json on the
// simulator (its own in_flight, 1), without the view, with the view node and no client, and with a view.server node wired as
// `rgbdflow run --view` wires it and one Foxglove client connected (subscribed to every channel:
// poses, rig, statistics and the ten camera images at the default 5 per second; it reads
// everything). The two alternate in one process, --repeat times each, after a warm-up run; the
// table gives ticks/s (median), the ratio with/without (the median of each repetition's pair, and
// the ratio of the medians), the process's CPU time per tick with and
// without (the view's cost on a machine whose load makes ticks/s noisy) and the load average. The machine may be
// shared: the load average is printed with every run.
//
//   build/bench/pipeline/rgbdflow_bench_view [--ticks 300] [--repeat 7] [--image-fps 5]
#include "../options.hpp"
#include "bench_util.hpp"

#include <rgbdflow/executor.hpp>
#include <rgbdflow/graph.hpp>
#include <rgbdflow/registry.hpp>
#include <rgbdflow/view/reading_client.hpp>

#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <opencv2/core.hpp>

#include <sys/resource.h>
#include <unistd.h>
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

namespace fs = std::filesystem;
using namespace rgbdflow;

namespace {

using rgbdflow::bench::loadavg;
using rgbdflow::bench::median;

struct Sample {
  double ticks_per_s = 0;
  double cpu_ms_per_tick = 0;  // the process's user + system CPU time over the run, per tick
  std::uint64_t messages = 0, bytes = 0;
};

double process_cpu_s() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec) * 1e-6;
}

// The view node as `rgbdflow run --view` adds it to five_kinect.json (apps/rgbdflow/view_wiring.cpp).
void add_view(GraphDocument& doc, const Rig& rig) {
  NodeSpec n;
  n.id = "view";
  n.stage = "view.server";
  n.params = {{"port", 0}, {"url_file", "url.txt"}};
  n.origin = n.stage_origin = {"view_bench", "/nodes/view"};
  doc.nodes.push_back(n);
  auto edge = [&](const std::string& from, const std::string& to) {
    EdgeSpec e;
    e.from = from;
    e.to = to;
    e.origin = {"view_bench", "/edges"};
    doc.edges.push_back(e);
  };
  edge("fusion.fused", "view.fused");
  edge("sim.truth", "view.truth");
  for (const CameraSpec& c : rig.cameras) {
    edge("rf_" + c.id + ".estimate", "view.estimates[" + c.id + "]");
    edge("markers_" + c.id + ".pose", "view.poses[" + c.id + "]");
    edge("depth_" + c.id + ".depth", "view.depth[" + c.id + "]");
  }
}

Sample run(const Registry& reg, bool view, bool client_connected, std::uint64_t ticks, const fs::path& out,
           double image_fps) {
  const fs::path graph = fs::path(RGBDFLOW_SOURCE_DIR) / "graphs/five_kinect.json";
  GraphDocument doc = load_graph_document(graph);
  add_overrides(doc, {"trajectory.plots=false"});
  if (view) add_view(doc, load_rig(fs::path(RGBDFLOW_SOURCE_DIR) / "graphs/rigs/lab5.json"));
  const Graph g = build_graph(std::move(doc), reg);
  RunOptions o;
  o.max_ticks = ticks;
  o.output_dir = out;
  Executor ex(g, reg, o);  // the view's server listens from here
  std::unique_ptr<view::ReadingClient> client;
  if (view && client_connected) {
    std::ifstream f(out / "url.txt");
    std::string url;
    f >> url;  // http://127.0.0.1:PORT/
    const auto port = static_cast<unsigned short>(std::stoi(url.substr(url.rfind(':') + 1)));
    client = std::make_unique<view::ReadingClient>("127.0.0.1", port, image_fps);
    // Subscribed before the run starts.
    for (int i = 0; i < 200 && client->channels() == 0; ++i) usleep(10000);
    if (client->channels() == 0) throw std::runtime_error("the client did not subscribe");
  }
  const double cpu0 = process_cpu_s();
  const RunResult r = ex.run();
  const double cpu = process_cpu_s() - cpu0;
  if (r.failed) throw std::runtime_error(r.error);
  Sample s;
  s.ticks_per_s = r.seconds > 0 ? static_cast<double>(r.ticks) / r.seconds : 0;
  s.cpu_ms_per_tick = r.ticks > 0 ? 1e3 * cpu / static_cast<double>(r.ticks) : 0;
  if (client) {
    s.messages = client->binary_messages();
    s.bytes = client->bytes();
  }
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  std::uint64_t ticks = 300;
  int repeat = 7;
  double image_fps = 5.0;
  const int status = bench::parse_options(argc, argv, "[--ticks N] [--repeat R] [--image-fps F]",
                                          [&](const std::string& a, const std::string& v) {
                                            if (a == "--ticks")
                                              ticks = std::stoull(v);
                                            else if (a == "--repeat")
                                              repeat = std::stoi(v);
                                            else if (a == "--image-fps")
                                              image_fps = std::stod(v);
                                            else
                                              return false;
                                            return true;
                                          });
  if (status >= 0) return status;
  spdlog::set_level(spdlog::level::err);
  cv::setNumThreads(1);  // as in the CLI: the graph's parallelism is the cameras'
  std::printf("load average at start: %s (other processes share these cores)\n", loadavg().c_str());
  Registry reg;
  reg.load_directory(RGBDFLOW_PLUGIN_BUILD_DIR);
  const fs::path work = fs::temp_directory_path() / fmt::format("rgbdflow_bench_view_{}", getpid());
  fs::create_directories(work);
  run(reg, true, true, std::min<std::uint64_t>(ticks, 60), work / "warmup", image_fps);
  std::vector<double> without, with, cpu_without, cpu_with, pair_ratio, idle, cpu_idle;
  std::uint64_t messages = 0, bytes = 0;
  // Three variants per repetition, their order rotated from one repetition to the next (a
  // variant's place in the sequence must not decide its speed): 0 without the view, 1 with the
  // view and one client, 2 the view node without a client (the stage's and the graph's share).
  std::vector<double> ticks_of[3], cpu_of[3];
  const char* const kLabel[3] = {"without the view:", "view + 1 client:", "view, no client:"};
  for (int r = 0; r < repeat; ++r) {
    for (int k = 0; k < 3; ++k) {
      const int variant = (r + k) % 3;
      const Sample s = run(reg, variant != 0, variant == 1, ticks, work / fmt::format("v{}", variant), image_fps);
      ticks_of[variant].push_back(s.ticks_per_s);
      cpu_of[variant].push_back(s.cpu_ms_per_tick);
      if (variant == 1) {
        messages += s.messages;
        bytes += s.bytes;
      }
      std::printf("  rep %d %-20s %7.1f ticks/s, %.2f CPU ms/tick%s (load %s)\n", r + 1, kLabel[variant],
                  s.ticks_per_s, s.cpu_ms_per_tick,
                  variant == 1
                      ? fmt::format(", the client read {} messages, {:.1f} MB", s.messages, s.bytes / 1e6).c_str()
                      : "",
                  loadavg().c_str());
      std::fflush(stdout);
    }
    pair_ratio.push_back(ticks_of[1].back() / ticks_of[0].back());  // neighbours in time: slow drift cancels
  }
  without = ticks_of[0];
  with = ticks_of[1];
  idle = ticks_of[2];
  cpu_without = cpu_of[0];
  cpu_with = cpu_of[1];
  cpu_idle = cpu_of[2];
  const double a = median(without), b = median(with);
  std::printf("\ngraphs/five_kinect.json, simulator, %llu ticks per run, %d runs each (median):\n",
              static_cast<unsigned long long>(ticks), repeat);
  std::printf("  without the view          %7.1f ticks/s\n", a);
  std::printf("  view + 1 client (all channels, images at %.0f/s)  %7.1f ticks/s\n", image_fps, b);
  const double pr = median(pair_ratio);
  std::printf("  ratio of the medians      %7.3f\n", a > 0 ? b / a : 0.0);
  std::printf("  ratio (median of the runs' pairs)  %.3f (%s 0.95)\n", pr, pr >= 0.95 ? ">=" : "<");
  const double ca = median(cpu_without), cb = median(cpu_with), ci = median(cpu_idle);
  std::printf("  view, no client           %7.1f ticks/s\n", median(idle));
  std::printf("  CPU per tick (the process)   %.2f ms without, %.2f ms with the view and no client, %.2f ms with "
              "a client: the view costs %.1f%% (%.1f%% without a client)\n",
              ca, ci, cb, ca > 0 ? 100.0 * (cb - ca) / ca : 0.0, ca > 0 ? 100.0 * (ci - ca) / ca : 0.0);
  std::printf("  the client read %.1f messages and %.2f MB per run\n", static_cast<double>(messages) / repeat,
              static_cast<double>(bytes) / repeat / 1e6);
  std::printf("load average at the end: %s\n", loadavg().c_str());
  std::error_code ec;
  fs::remove_all(work, ec);
  return 0;
}

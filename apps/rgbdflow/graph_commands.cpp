// rgbdflow run | validate | plugins | dot
#include "commands.hpp"

#include <rgbdflow/output_file.hpp>

#include <rgbdflow/executor.hpp>
#include <rgbdflow/graph.hpp>
#include <rgbdflow/json_file.hpp>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <unistd.h>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iostream>

namespace rgbdflow::cli {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// SIGINT, SIGTERM (timeout, docker stop, systemd) and SIGHUP all ask the run to stop: the sources
// issue no more ticks, the ticks in flight finish, every stage's finish() flushes its files. A
// repeated signal changes nothing (the run is already stopping; SIGKILL is the way to force it).
std::atomic<bool> g_stop{false};
std::atomic<int> g_signal{0};
extern "C" void on_stop_signal(int sig) {
  int none = 0;
  g_signal.compare_exchange_strong(none, sig);
  g_stop.store(true);
}

// Installs on_stop_signal for SIGINT, SIGTERM and SIGHUP for its lifetime (the outermost scope
// installs and restores; nested ones change nothing). A signal that arrives before the run starts
// (while plugins load or stages open their files) is kept: the run then stops at once, with its
// files complete, instead of the process dying and leaving them as .partial.
class StopSignalScope {
 public:
  StopSignalScope() {
    if (depth_++ > 0) return;
    g_stop = false;
    g_signal = 0;
    for (int i = 0; i < 3; ++i) previous_[i] = std::signal(kSignals[i], on_stop_signal);
  }
  ~StopSignalScope() {
    if (--depth_ > 0) return;
    for (int i = 0; i < 3; ++i) std::signal(kSignals[i], previous_[i]);
  }
  StopSignalScope(const StopSignalScope&) = delete;
  StopSignalScope& operator=(const StopSignalScope&) = delete;

 private:
  static constexpr int kSignals[3] = {SIGINT, SIGTERM, SIGHUP};
  static inline int depth_ = 0;
  static inline void (*previous_[3])(int) = {};
};

std::string human_duration(double s) {
  const auto t = static_cast<long>(s + 0.5);
  return t >= 3600 ? fmt::format("{}:{:02}:{:02}", t / 3600, t / 60 % 60, t % 60)
                   : fmt::format("{}:{:02}", t / 60, t % 60);
}

std::string describe_param(const std::string& name, const json& s) {
  std::string type = s.value("type", "any");
  if (s.contains("enum")) {
    std::vector<std::string> v;
    for (const auto& e : s["enum"]) v.push_back(e.get<std::string>());
    type = fmt::format("{}", fmt::join(v, "|"));
  }
  std::string range;
  if (s.contains("minimum")) range += fmt::format(" >={}", s["minimum"].dump());
  if (s.contains("exclusiveMinimum")) range += fmt::format(" >{}", s["exclusiveMinimum"].dump());
  if (s.contains("maximum")) range += fmt::format(" <={}", s["maximum"].dump());
  if (s.contains("exclusiveMaximum")) range += fmt::format(" <{}", s["exclusiveMaximum"].dump());
  std::string def = s.contains("default") ? s["default"].dump() : "(required)";
  if (def.size() > 40) def = def.substr(0, 37) + "...";
  return fmt::format("    {:<22} {:<10} default {}{}\n{}", name, type, def, range,
                     s.contains("description") ? fmt::format("      {}\n", s["description"].get<std::string>()) : "");
}

void print_stage(const Registry::Entry& e) {
  const StageInfo& i = e.info;
  std::string s =
      fmt::format("{}\n  {}\n  library: {}\n  {}{}\n", i.name, i.summary, e.origin, i.is_source() ? "source, " : "",
                  i.is_stateful ? "stateful (ticks in order)" : "stateless (ticks in parallel)");
  auto ports = [&](const char* title, const std::vector<PortSpec>& ps) {
    if (ps.empty()) return;
    s += fmt::format("  {}:\n", title);
    for (const auto& p : ps)
      s += fmt::format("    {:<22} {}{}{}{}{}\n", p.name, p.type,
                       p.multiplicity == PortMultiplicity::kPerCamera ? " (per camera)" : "",
                       p.optional && p.multiplicity == PortMultiplicity::kSingle ? " (optional)" : "",
                       p.reads_regions ? " (reads regions)" : "", p.description.empty() ? "" : "  " + p.description);
  };
  ports("inputs", i.inputs);
  ports("outputs", i.outputs);
  const auto& props = i.params_schema["properties"];
  if (!props.empty()) {
    s += "  params:\n";
    for (const auto& [k, v] : props.items()) s += describe_param(k, v);
  }
  std::cout << s << '\n';
}

struct RunArgs {
  std::string graph;
  std::vector<std::string> sets;
  std::uint64_t frames = 0;
  std::string out = "out";
  std::string trace;
  std::string stats;
  bool realtime = false;
  std::size_t in_flight = 0;
  bool quiet = false;
  bool view = false;
  std::string view_address;
};

// Output paths that cannot be written are bad input (exit 2), reported before the run rather
// than after it: --out must be a folder (or absent: it is created), --stats and --trace must name
// a file in a folder that exists (or in --out).
void check_output_paths(const RunArgs& a) {
  std::vector<Problem> problems;
  std::error_code ec;
  const fs::path out = fs::path(a.out).lexically_normal();
  if (fs::exists(out, ec) && !fs::is_directory(out, ec))
    problems.push_back({"command line", "--out " + a.out, "exists and is not a folder (expected an output folder)"});
  for (const auto& [flag, value] : {std::pair{"--stats", &a.stats}, std::pair{"--trace", &a.trace}}) {
    if (value->empty()) continue;
    const fs::path file = fs::path(*value).lexically_normal();
    const fs::path dir = file.parent_path().empty() ? fs::path(".") : file.parent_path();
    if (fs::is_directory(file, ec))
      problems.push_back({"command line", std::string(flag) + " " + *value, "is a folder (expected a file name)"});
    else if (dir != out && !fs::is_directory(dir, ec))
      problems.push_back({"command line", std::string(flag) + " " + *value,
                          fmt::format("the folder {} does not exist", dir.string())});
  }
  if (!problems.empty()) throw InputError(std::move(problems));
}

int run_command(const GlobalOptions& g, const RunArgs& a) {
  const StopSignalScope signals;  // from the start: a stop while loading still ends cleanly
  check_output_paths(a);
  auto registry = make_registry(g);
  GraphDocument doc = load_graph_document(a.graph);
  add_overrides(doc, a.sets);
  if (a.view) add_view_node(doc, *registry, parse_view_address(a.view_address));
  Graph graph = build_graph(std::move(doc), *registry);
  RunOptions opt;
  opt.max_ticks = a.frames;
  opt.output_dir = a.out;
  if (!a.trace.empty()) opt.trace_file = fs::path(a.trace);
  opt.realtime = a.realtime;
  opt.in_flight = a.in_flight;
  int stop_signal = 0;
  RunResult r = run_graph(graph, *registry, opt, !a.quiet, stop_signal);
  const fs::path stats_file = a.stats.empty() ? fs::path(a.out) / "stats.json" : fs::path(a.stats);
  int code = kExitOk;
  try {
    write_file_atomically(stats_file, r.to_json().dump(2) + '\n');
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << '\n';
    code = kExitRunFailed;
  }
  if (!a.quiet) std::cerr << r.table();
  if (r.failed) {
    std::cerr << "error: " << r.error << "\n(outputs written so far are in " << a.out << ")\n";
    return kExitRunFailed;
  }
  if (r.stopped) {
    const int sig = stop_signal;
    std::cerr << fmt::format("stopped after {} ticks{}; outputs are complete up to there\n", r.ticks,
                             sig ? fmt::format(" ({})", strsignal(sig)) : "");
    // An interrupted run is not a success: 128 + the signal, as shells report it (130 for Ctrl-C).
    if (sig && code == kExitOk) code = 128 + sig;
  }
  return code;
}

}  // namespace

RunResult run_graph(const Graph& graph, const Registry& registry, RunOptions opt, bool progress, int& stop_signal) {
  opt.stop = &g_stop;
  const bool tty = progress && isatty(STDERR_FILENO);
  if (tty) {
    opt.progress = [](std::uint64_t done, std::optional<std::uint64_t> total, double secs) {
      const double rate = secs > 0 ? static_cast<double>(done) / secs : 0.0;
      std::string line = fmt::format("\r  tick {}", done);
      if (total)
        line += fmt::format("/{} ({:.0f}%)", *total,
                            *total ? 100.0 * static_cast<double>(done) / static_cast<double>(*total) : 0.0);
      line += fmt::format("  {:.1f} ticks/s", rate);
      if (total && rate > 0 && done < *total)
        line += fmt::format("  ETA {}", human_duration(static_cast<double>(*total - done) / rate));
      std::fprintf(stderr, "%s\033[K", line.c_str());
      std::fflush(stderr);
    };
  }
  const StopSignalScope signals;  // before the stages open their files (in configure)
  Executor exec(graph, registry, opt);
  RunResult r = exec.run();
  if (tty) std::fprintf(stderr, "\r\033[K");
  stop_signal = g_signal.load();
  return r;
}

void register_graph_commands(CLI::App& app, GlobalOptions& g) {
  // run ---------------------------------------------------------------------------------------
  auto ra = std::make_shared<RunArgs>();
  auto* run = app.add_subcommand("run", "Run a graph");
  run->add_option("graph", ra->graph, "Graph file (JSON)")->required()->check(CLI::ExistingFile);
  run->add_option("--set", ra->sets,
                  "Override: node.param=value or node.stage=name (repeatable; node may be a "
                  "template id like rf_${camera} or an expanded id like rf_k2)")
      ->type_name("K=V");
  run->add_option("--frames", ra->frames,
                  "Number of ticks (default: the graph's \"frames\", else until the sources end)")
      ->check(CLI::NonNegativeNumber)
      ->check(CLI::Range(std::uint64_t{0}, std::uint64_t{1} << 53, "TICKS"));
  run->add_option("--out", ra->out, "Output folder for results, plots and stats.json")->capture_default_str();
  run->add_option("--trace", ra->trace, "Write a Chrome trace (chrome://tracing, Perfetto) of every stage call")
      ->type_name("FILE");
  run->add_option("--stats", ra->stats, "Where to write per-node statistics (default OUT/stats.json)")
      ->type_name("FILE");
  run->add_option("--in-flight", ra->in_flight, "Ticks in the graph at once (default: the graph's in_flight)");
  run->add_flag("--realtime", ra->realtime, "Sources keep their frame rate instead of running as fast as possible");
  run->add_flag("-q,--quiet", ra->quiet, "No progress line and no statistics table");
  auto* view = run->add_option("--view", ra->view_address,
                               "Watch the run live: serve a web page and the Foxglove WebSocket protocol on ADDR:PORT "
                               "(default 127.0.0.1:8765; PORT 0 picks a free one; the URL is printed). "
                               "See docs/live-view.md")
                   ->expected(0, 1)
                   ->type_name("[ADDR:PORT]");
  run->callback([&g, ra, view] {
    ra->view = view->count() > 0;
    g.exit_code = guarded([&] { return run_command(g, *ra); });
  });

  // validate ----------------------------------------------------------------------------------
  auto va = std::make_shared<RunArgs>();
  auto* validate =
      app.add_subcommand("validate", "Check a graph (stages, parameters, ports, types, files) without running it");
  validate->add_option("graph", va->graph, "Graph file (JSON)")->required();
  validate->add_option("--set", va->sets, "Override as for run")->type_name("K=V");
  validate->callback([&g, va] {
    g.exit_code = guarded([&] {
      auto registry = make_registry(g);
      Graph graph = load_graph(va->graph, va->sets, *registry);
      std::cout << fmt::format("{}: ok ({} nodes, {} edges, {} cameras)\n", graph.doc.label, graph.nodes.size(),
                               graph.edges.size(), graph.rig->cameras.size());
      return kExitOk;
    });
  });

  // plugins -----------------------------------------------------------------------------------
  auto json_flag = std::make_shared<bool>(false);
  auto filter = std::make_shared<std::string>();
  auto* plugins =
      app.add_subcommand("plugins", "List every stage with its ports, types and parameters (like gst-inspect)");
  plugins->add_flag("--json", *json_flag, "Machine-readable output");
  plugins->add_option("stage", *filter, "Show only stages whose name contains this text");
  plugins->callback([&g, json_flag, filter] {
    g.exit_code = guarded([&] {
      auto registry = make_registry(g, !*json_flag);
      json all = json::array();
      for (const auto& name : registry->names()) {
        if (!filter->empty() && name.find(*filter) == std::string::npos) continue;
        const auto* e = registry->find(name);
        if (*json_flag) {
          json j = e->info.to_json();
          j["library"] = e->origin;
          all.push_back(j);
        } else {
          print_stage(*e);
        }
      }
      if (*json_flag) {
        json rejected = json::array();
        for (const auto& r : registry->rejections())
          rejected.push_back({{"library", r.library.string()}, {"reason", r.reason}});
        std::cout << json{{"stages", all}, {"rejected", rejected}}.dump(2) << '\n';
      }
      return kExitOk;
    });
  });

  // dot ---------------------------------------------------------------------------------------
  auto da = std::make_shared<RunArgs>();
  auto* dot = app.add_subcommand("dot", "Print the expanded graph as Graphviz DOT (pipe into 'dot -Tpng')");
  dot->add_option("graph", da->graph, "Graph file (JSON)")->required();
  dot->add_option("--set", da->sets, "Override as for run")->type_name("K=V");
  dot->add_option("--stats", da->stats, "Annotate nodes with the statistics of a run (its stats.json)")
      ->type_name("FILE");
  dot->callback([&g, da] {
    g.exit_code = guarded([&] {
      auto registry = make_registry(g);
      Graph graph = load_graph(da->graph, da->sets, *registry);
      json stats;
      if (!da->stats.empty()) {
        stats = read_json_file(da->stats);
        if (!stats.is_object()) throw InputError(da->stats, "", "not a JSON statistics file (expected an object)");
      }
      std::cout << to_dot(graph, da->stats.empty() ? nullptr : &stats);
      return kExitOk;
    });
  });
}

std::unique_ptr<Registry> make_registry(const GlobalOptions& g, bool warn_rejections) {
  auto r = std::make_unique<Registry>();
  for (const auto& d : g.plugin_dirs) {
    if (!fs::is_directory(d)) throw InputError("command line", "--plugin-dir " + d, "not a folder");
    r->load_directory(d);
  }
  for (const auto& d : Registry::default_search_path()) r->load_directory(d);
  if (warn_rejections)
    for (const auto& rej : r->rejections())
      spdlog::warn("plugin library {} rejected: {}", rej.library.string(), rej.reason);
  if (r->names().empty()) {
    std::vector<std::string> dirs;
    for (const auto& d : Registry::default_search_path()) dirs.push_back(d.string());
    spdlog::warn("no stages found: no plugin library in {} (use --plugin-dir or RGBDFLOW_PLUGIN_PATH)",
                 fmt::join(dirs, ", "));
  }
  return r;
}

int guarded(const std::function<int()>& body) {
  try {
    return body();
  } catch (const InputError& e) {
    for (const auto& p : e.problems()) std::cerr << p.to_string() << '\n';
    if (e.problems().size() > 1) std::cerr << fmt::format("{} problems\n", e.problems().size());
    return kExitBadInput;
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << '\n';
    return kExitRunFailed;
  }
}

}  // namespace rgbdflow::cli

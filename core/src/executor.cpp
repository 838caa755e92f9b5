#include <rgbdflow/executor.hpp>

#include <fmt/format.h>
#include <oneapi/tbb/flow_graph.h>
#include <oneapi/tbb/parallel_for.h>
#include <oneapi/tbb/task_arena.h>

#include <cmath>
#include <condition_variable>
#include <fstream>
#include <mutex>
#include <thread>
#include <unordered_map>

namespace rgbdflow {

namespace tf = oneapi::tbb::flow;
using Clock = std::chrono::steady_clock;
using nlohmann::json;

// ---------------------------------------------------------------------------------------------
// LatencyHistogram

void LatencyHistogram::record(std::chrono::nanoseconds d) {
  const auto ns = static_cast<std::uint64_t>(std::max<std::int64_t>(d.count(), 1));
  const double lg = std::log10(static_cast<double>(ns)) - 1.0;  // bin 0 = 10 ns
  int bin = static_cast<int>(std::floor(lg * kBinsPerDecade));
  bin = std::clamp(bin, 0, kBinsPerDecade * kDecades);
  bins_[bin].fetch_add(1, std::memory_order_relaxed);
  count_.fetch_add(1, std::memory_order_relaxed);
  sum_ns_.fetch_add(ns, std::memory_order_relaxed);
  std::uint64_t m = max_ns_.load(std::memory_order_relaxed);
  while (ns > m && !max_ns_.compare_exchange_weak(m, ns)) {}
}

double LatencyHistogram::quantile_ms(double q) const {
  const std::uint64_t n = count();
  if (n == 0) return 0.0;
  const auto target = static_cast<std::uint64_t>(std::ceil(q * static_cast<double>(n)));
  std::uint64_t cum = 0;
  for (int b = 0; b <= kBinsPerDecade * kDecades; ++b) {
    cum += bins_[b].load(std::memory_order_relaxed);
    if (cum >= std::max<std::uint64_t>(target, 1)) {
      const double centre_ns = std::pow(10.0, 1.0 + (b + 0.5) / kBinsPerDecade);
      return std::min(centre_ns * 1e-6, max_ms());
    }
  }
  return max_ms();
}

double LatencyHistogram::mean_ms() const {
  const std::uint64_t n = count();
  return n ? static_cast<double>(sum_ns_.load()) / static_cast<double>(n) * 1e-6 : 0.0;
}

// ---------------------------------------------------------------------------------------------
// RunResult

json RunResult::to_json() const {
  json nodes_j = json::object();
  for (const auto& n : nodes)
    nodes_j[n.id] = {{"stage", n.stage},   {"count", n.count},   {"drops", n.drops},     {"skipped", n.skipped},
                     {"p50_ms", n.p50_ms}, {"p99_ms", n.p99_ms}, {"mean_ms", n.mean_ms}, {"max_ms", n.max_ms}};
  return {{"ticks", ticks},
          {"seconds", seconds},
          {"ticks_per_second", seconds > 0 ? static_cast<double>(ticks) / seconds : 0.0},
          {"tick_latency_p50_ms", tick_p50_ms},
          {"tick_latency_p99_ms", tick_p99_ms},
          {"stopped", stopped},
          {"failed", failed},
          {"error", error},
          {"nodes", nodes_j}};
}

std::string RunResult::table() const {
  std::size_t w = 4;
  for (const auto& n : nodes) w = std::max(w, n.id.size());
  std::string s = fmt::format("{:<{}}  {:>8}  {:>6}  {:>7}  {:>9}  {:>9}  {}\n", "node", w, "count", "drops", "skipped",
                              "p50 ms", "p99 ms", "stage");
  for (const auto& n : nodes)
    s += fmt::format("{:<{}}  {:>8}  {:>6}  {:>7}  {:>9.3f}  {:>9.3f}  {}\n", n.id, w, n.count, n.drops, n.skipped,
                     n.p50_ms, n.p99_ms, n.stage);
  s += fmt::format("{} ticks in {:.2f} s ({:.1f} ticks/s); tick latency p50 {:.2f} ms, p99 {:.2f} ms\n", ticks, seconds,
                   seconds > 0 ? static_cast<double>(ticks) / seconds : 0.0, tick_p50_ms, tick_p99_ms);
  return s;
}

// ---------------------------------------------------------------------------------------------
// Chrome trace writer (Trace Event Format, "X" complete events).

namespace {

class TraceWriter {
 public:
  explicit TraceWriter(const std::filesystem::path& file) : out_(file), origin_(Clock::now()) {
    if (!out_) throw InputError(file.string(), "", "cannot write the trace file");
    out_ << "{\"displayTimeUnit\":\"ms\",\"traceEvents\":[\n";
  }
  ~TraceWriter() { out_ << "\n]}\n"; }
  void event(const std::string& name, const std::string& stage, Clock::time_point t0, Clock::time_point t1,
             std::uint64_t tick) {
    const double ts = std::chrono::duration<double, std::micro>(t0 - origin_).count();
    const double dur = std::chrono::duration<double, std::micro>(t1 - t0).count();
    const int tid = oneapi::tbb::this_task_arena::current_thread_index();
    std::lock_guard lock(mutex_);
    out_ << (first_ ? "" : ",\n")
         << fmt::format(
                R"({{"name":"{}","cat":"{}","ph":"X","ts":{:.3f},"dur":{:.3f},"pid":1,"tid":{},"args":{{"tick":{}}}}})",
                name, stage, ts, dur, tid, tick);
    first_ = false;
  }

 private:
  std::mutex mutex_;
  std::ofstream out_;
  Clock::time_point origin_;
  bool first_ = true;
};

struct Emission {
  std::uint64_t tick = 0;
  std::uint32_t producer = 0;
  bool aborted = false;
  std::int64_t start_ns = 0;  // when the tick's first source began
  std::shared_ptr<std::vector<MessagePtr>> outputs;
};

struct Gathered {
  std::uint64_t tick = 0;
  bool aborted = false;
  std::int64_t start_ns = 0;
  std::shared_ptr<std::vector<MessagePtr>> inputs;
};

std::int64_t now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now().time_since_epoch()).count();
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Executor

// Which executor runs which stage, for run_statistics_of(). An executor registers its stages when
// it has created them and unregisters them in its destructor, under the same mutex as the lookups.
std::mutex g_live_mutex;
std::unordered_map<const Stage*, std::function<RunResult()>> g_live_stages;

struct Executor::Impl {
  struct Node {
    const GraphNode* spec = nullptr;
    std::shared_ptr<Stage> stage;
    std::uint32_t index = 0;
    bool serial = false;
    bool terminal = true;
    // For each upstream node: its index and the (output slot -> input slot) copies.
    std::vector<std::pair<std::uint32_t, std::vector<std::pair<std::size_t, std::size_t>>>> producers;
    std::vector<int> producer_pos;  // node index -> position in producers, -1
    struct Partial {
      std::size_t count = 0;
      bool aborted = false;
      std::int64_t start_ns = 0;
      std::shared_ptr<std::vector<MessagePtr>> inputs;
    };
    std::mutex gather_mutex;
    std::unordered_map<std::uint64_t, Partial> partial;

    std::unique_ptr<tf::multifunction_node<Emission, std::tuple<Gathered>>> gather;
    std::unique_ptr<tf::sequencer_node<Gathered>> sequencer;
    std::unique_ptr<tf::function_node<Gathered, Emission>> work;
    std::unique_ptr<tf::sequencer_node<std::uint64_t>> source_sequencer;
    std::unique_ptr<tf::function_node<std::uint64_t, Emission>> source_work;

    LatencyHistogram latency;
    std::atomic<std::uint64_t> drops{0}, skipped{0};
  };

  const Graph& graph;
  RunOptions options;
  std::vector<std::unique_ptr<Node>> nodes;
  std::optional<std::uint64_t> limit;
  std::size_t terminals = 0;

  tf::graph g;
  std::unique_ptr<tf::input_node<std::uint64_t>> ticks;
  std::unique_ptr<tf::limiter_node<std::uint64_t>> limiter;
  std::unique_ptr<tf::multifunction_node<Emission, std::tuple<tf::continue_msg>>> completion;

  std::atomic<bool> cancelled{false};
  std::atomic<std::uint64_t> issued{0}, completed{0};
  std::mutex error_mutex;
  std::string error;
  std::mutex completion_mutex;
  std::unordered_map<std::uint64_t, std::size_t> completion_count;
  LatencyHistogram tick_latency;
  std::atomic<std::int64_t> run_start_ns{0};
  std::unique_ptr<TraceWriter> trace;

  ~Impl() {
    std::lock_guard lock(g_live_mutex);
    for (auto& n : nodes) g_live_stages.erase(n->stage.get());
  }

  Impl(const Graph& gr, const Registry& registry, const RunOptions& opt) : graph(gr), options(opt) {
    std::filesystem::create_directories(options.output_dir);
    if (options.trace_file) trace = std::make_unique<TraceWriter>(*options.trace_file);
    if (options.max_ticks > 0)
      limit = options.max_ticks;
    else if (graph.doc.frames)
      limit = graph.doc.frames;
    // Stages.
    for (std::size_t i = 0; i < graph.nodes.size(); ++i) {
      auto n = std::make_unique<Node>();
      n->spec = &graph.nodes[i];
      n->index = static_cast<std::uint32_t>(i);
      n->stage = registry.create(n->spec->stage);
      n->serial = n->spec->info->is_stateful || n->spec->info->is_source();
      n->producer_pos.assign(graph.nodes.size(), -1);
      nodes.push_back(std::move(n));
    }
    for (const auto& e : graph.edges) {
      Node& to = *nodes[e.to_node];
      int& pos = to.producer_pos[e.from_node];
      if (pos < 0) {
        pos = static_cast<int>(to.producers.size());
        to.producers.push_back({static_cast<std::uint32_t>(e.from_node), {}});
      }
      to.producers[static_cast<std::size_t>(pos)].second.emplace_back(e.from_slot, e.to_slot);
      nodes[e.from_node]->terminal = false;
    }
    for (auto& n : nodes) terminals += n->terminal ? 1 : 0;
    // Configure (in topological order).
    for (auto& n : nodes) {
      StageContext ctx;
      ctx.node_id = n->spec->id;
      ctx.rig = graph.rig;
      ctx.camera = n->spec->camera.index_or(n->spec->rig_camera);
      ctx.graph_dir = n->spec->graph_dir;
      ctx.output_dir = options.output_dir;
      ctx.max_ticks = limit.value_or(0);
      ctx.realtime = options.realtime;
      ctx.stop = options.stop;
      ctx.outputs = output_uses(graph, n->index);
      try {
        n->stage->configure(n->spec->params, ctx);
      } catch (const InputError& e) {
        std::vector<Problem> problems = e.problems();
        for (auto& p : problems)
          p.message += fmt::format(" (while configuring node '{}' (stage {}))", n->spec->id, n->spec->stage);
        throw InputError(std::move(problems));
      } catch (const std::exception& ex) {
        throw InputError(
            n->spec->origin.file, n->spec->origin.pointer,
            fmt::format("node '{}' (stage {}) refused its configuration: {}", n->spec->id, n->spec->stage, ex.what()));
      }
      if (n->spec->info->is_source()) {
        if (auto avail = n->stage->frames_available()) limit = limit ? std::min(*limit, *avail) : *avail;
      }
    }
    warm_up();
    build_flow_graph();
    std::lock_guard lock(g_live_mutex);  // last: a constructor that throws registers nothing
    for (auto& n : nodes) g_live_stages[n->stage.get()] = [this] { return statistics(); };
  }

  // Every stage's warm_up(), in parallel (which also starts the executor's worker threads).
  void warm_up() {
    std::mutex m;
    std::string first_error;
    oneapi::tbb::parallel_for(std::size_t{0}, nodes.size(), [&](std::size_t i) {
      Node& n = *nodes[i];
      try {
        n.stage->warm_up();
      } catch (const std::exception& ex) {
        std::lock_guard lock(m);
        if (first_error.empty())
          first_error = fmt::format("node '{}' (stage {}) failed to warm up: {}", n.spec->id, n.spec->stage, ex.what());
      }
    });
    if (!first_error.empty()) throw std::runtime_error(first_error);
  }

  void fail(const Node& n, std::uint64_t tick, const std::string& what) {
    {
      std::lock_guard lock(error_mutex);
      if (error.empty())
        error = fmt::format("node '{}' (stage {}) failed at tick {}: {}", n.spec->id, n.spec->stage, tick, what);
    }
    cancelled = true;
  }

  // Runs one stage on one tick; returns its emission.
  Emission invoke(Node& n, std::uint64_t tick, std::int64_t start_ns, bool aborted,
                  const std::shared_ptr<std::vector<MessagePtr>>& inputs) {
    Emission out;
    out.tick = tick;
    out.producer = n.index;
    out.start_ns = start_ns;
    if (aborted || cancelled.load(std::memory_order_relaxed)) {
      out.aborted = true;
      n.skipped.fetch_add(1, std::memory_order_relaxed);
      return out;
    }
    out.outputs = std::make_shared<std::vector<MessagePtr>>(n.spec->layout.output_slots);
    std::vector<MessagePtr> no_inputs;
    StageIO io(&n.spec->layout, tick, graph.rig->cameras.size(), inputs ? inputs.get() : &no_inputs, out.outputs.get());
    const auto t0 = Clock::now();
    try {
      n.stage->process(io);
      for (std::size_t s = 0; s < out.outputs->size(); ++s)
        if (!(*out.outputs)[s])
          throw std::logic_error(
              fmt::format("emitted nothing on output slot {} (every output must be emitted each tick)", s));
    } catch (const std::exception& ex) {
      if (n.spec->on_error == "drop_tick") {
        n.drops.fetch_add(1, std::memory_order_relaxed);
      } else {
        fail(n, tick, ex.what());
      }
      out.aborted = true;
      out.outputs.reset();
      return out;
    }
    const auto t1 = Clock::now();
    n.latency.record(t1 - t0);
    if (trace) trace->event(n.spec->id, n.spec->stage, t0, t1, tick);
    return out;
  }

  void build_flow_graph() {
    const std::size_t in_flight = options.in_flight ? options.in_flight : graph.doc.in_flight;
    ticks = std::make_unique<tf::input_node<std::uint64_t>>(g, [this](oneapi::tbb::flow_control& fc) -> std::uint64_t {
      const std::uint64_t t = issued.load();
      const bool stop_requested = options.stop && options.stop->load();
      bool sources_more = true;
      for (auto& n : nodes)
        if (n->spec->info->is_source() && !n->stage->more()) sources_more = false;
      if (cancelled || stop_requested || (limit && t >= *limit) || !sources_more) {
        fc.stop();
        return 0;
      }
      issued.store(t + 1);
      return t;
    });
    limiter = std::make_unique<tf::limiter_node<std::uint64_t>>(g, in_flight);
    tf::make_edge(*ticks, *limiter);

    completion = std::make_unique<tf::multifunction_node<Emission, std::tuple<tf::continue_msg>>>(
        g, tf::unlimited, [this](const Emission& e, auto& ports) {
          bool done = false;
          {
            std::lock_guard lock(completion_mutex);
            auto& c = completion_count[e.tick];
            if (++c == terminals) {
              completion_count.erase(e.tick);
              done = true;
            }
          }
          if (!done) return;
          if (!e.aborted) tick_latency.record(std::chrono::nanoseconds(now_ns() - e.start_ns));
          completed.fetch_add(1);
          std::get<0>(ports).try_put(tf::continue_msg());
        });
    tf::make_edge(tf::output_port<0>(*completion), limiter->decrementer());

    for (auto& np : nodes) {
      Node& n = *np;
      if (n.spec->info->is_source()) {
        n.source_sequencer =
            std::make_unique<tf::sequencer_node<std::uint64_t>>(g, [](const std::uint64_t& t) { return t; });
        n.source_work = std::make_unique<tf::function_node<std::uint64_t, Emission>>(
            g, tf::serial, [this, &n](const std::uint64_t& t) { return invoke(n, t, now_ns(), false, nullptr); });
        tf::make_edge(*limiter, *n.source_sequencer);
        tf::make_edge(*n.source_sequencer, *n.source_work);
        continue;
      }
      n.gather = std::make_unique<tf::multifunction_node<Emission, std::tuple<Gathered>>>(
          g, tf::unlimited, [this, &n](const Emission& e, auto& ports) {
            Gathered out;
            {
              std::lock_guard lock(n.gather_mutex);
              auto& p = n.partial[e.tick];
              if (!p.inputs) {
                p.inputs = std::make_shared<std::vector<MessagePtr>>(n.spec->layout.input_slots);
                p.start_ns = e.start_ns;
              }
              p.start_ns = std::min(p.start_ns, e.start_ns);
              if (e.aborted)
                p.aborted = true;
              else
                for (const auto& [from, to] : n.producers[static_cast<std::size_t>(n.producer_pos[e.producer])].second)
                  (*p.inputs)[to] = (*e.outputs)[from];
              if (++p.count < n.producers.size()) return;
              out = {e.tick, p.aborted, p.start_ns, std::move(p.inputs)};
              n.partial.erase(e.tick);
            }
            std::get<0>(ports).try_put(out);
          });
      n.work = std::make_unique<tf::function_node<Gathered, Emission>>(
          g, n.serial ? tf::serial : tf::unlimited,
          [this, &n](const Gathered& in) { return invoke(n, in.tick, in.start_ns, in.aborted, in.inputs); });
      if (n.serial) {
        n.sequencer = std::make_unique<tf::sequencer_node<Gathered>>(g, [](const Gathered& x) { return x.tick; });
        tf::make_edge(tf::output_port<0>(*n.gather), *n.sequencer);
        tf::make_edge(*n.sequencer, *n.work);
      } else {
        tf::make_edge(tf::output_port<0>(*n.gather), *n.work);
      }
    }
    auto sender = [](Node& n) -> tf::sender<Emission>& {
      if (n.source_work) return *n.source_work;
      return *n.work;
    };
    for (auto& np : nodes) {
      Node& n = *np;
      for (const auto& [from, copies] : n.producers) tf::make_edge(sender(*nodes[from]), *n.gather);
      if (n.terminal) tf::make_edge(sender(n), *completion);
    }
  }

  RunResult run() {
    RunResult r;
    const auto t0 = Clock::now();
    run_start_ns = now_ns();
    std::atomic<bool> finished{false};
    std::mutex m;
    std::condition_variable cv;
    std::thread monitor;
    if (options.progress) {
      monitor = std::thread([&] {
        std::unique_lock lock(m);
        while (!cv.wait_for(lock, std::chrono::milliseconds(250), [&] { return finished.load(); }))
          options.progress(completed.load(), limit, std::chrono::duration<double>(Clock::now() - t0).count());
      });
    }
    ticks->activate();
    g.wait_for_all();
    {
      std::lock_guard lock(m);
      finished = true;
    }
    cv.notify_all();
    if (monitor.joinable()) monitor.join();
    r.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
    // finish() on every stage, also after a failure, so sinks flush what they have.
    for (auto& n : nodes) {
      try {
        n->stage->finish();
      } catch (const std::exception& ex) {
        fail(*n, completed.load(), fmt::format("in finish(): {}", ex.what()));
      }
    }
    trace.reset();
    RunResult s = statistics();
    s.seconds = r.seconds;
    return s;
  }

  // The statistics so far (also while the run goes on: every counter is atomic).
  RunResult statistics() {
    RunResult r;
    const std::int64_t t0 = run_start_ns.load();
    r.seconds = t0 ? static_cast<double>(now_ns() - t0) * 1e-9 : 0.0;
    r.ticks = completed.load();
    {
      std::lock_guard lock(error_mutex);
      r.error = error;
    }
    r.failed = !r.error.empty();
    r.stopped = options.stop && options.stop->load();
    r.tick_p50_ms = tick_latency.quantile_ms(0.5);
    r.tick_p99_ms = tick_latency.quantile_ms(0.99);
    for (auto& n : nodes) {
      NodeStats s;
      s.id = n->spec->id;
      s.stage = n->spec->stage;
      s.count = n->latency.count();
      s.drops = n->drops.load();
      s.skipped = n->skipped.load();
      s.p50_ms = n->latency.quantile_ms(0.5);
      s.p99_ms = n->latency.quantile_ms(0.99);
      s.mean_ms = n->latency.mean_ms();
      s.max_ms = n->latency.max_ms();
      r.nodes.push_back(std::move(s));
    }
    return r;
  }
};

std::optional<json> run_statistics_of(const Stage& stage) {
  std::lock_guard lock(g_live_mutex);
  auto it = g_live_stages.find(&stage);
  if (it == g_live_stages.end()) return std::nullopt;
  return it->second().to_json();
}

Executor::Executor(const Graph& graph, const Registry& registry, const RunOptions& options)
    : impl_(std::make_unique<Impl>(graph, registry, options)) {}
Executor::~Executor() = default;
RunResult Executor::run() { return impl_->run(); }

}  // namespace rgbdflow

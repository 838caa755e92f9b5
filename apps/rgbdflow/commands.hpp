// The rgbdflow subcommands. Each registers itself on the CLI11 app and sets exit_code.
#pragma once

#include <rgbdflow/error.hpp>
#include <rgbdflow/executor.hpp>
#include <rgbdflow/graph.hpp>
#include <rgbdflow/registry.hpp>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <filesystem>

#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace rgbdflow::cli {

inline constexpr const char* kVersion = "0.1.0";
inline constexpr int kExitOk = 0;
inline constexpr int kExitBadInput = 2;
inline constexpr int kExitRunFailed = 3;

struct GlobalOptions {
  std::vector<std::string> plugin_dirs;
  bool verbose = false;
  int exit_code = 0;
};

// Loads plugins from --plugin-dir, RGBDFLOW_PLUGIN_PATH and the built-in folder; logs every
// rejected library with its reason.
std::unique_ptr<Registry> make_registry(const GlobalOptions& g, bool warn_rejections = true);

// A JSON document from a file, comments allowed (like graph and rig files); InputError naming the
// file when it cannot be read or is not JSON.
nlohmann::json read_json(const std::filesystem::path& p);

// Runs a command body, mapping InputError to exit 2 (one line per problem on stderr) and any
// other exception to exit 3.
int guarded(const std::function<int()>& body);

// Runs a graph as `rgbdflow run` does: SIGINT, SIGTERM and SIGHUP stop it (the ticks in flight
// finish and every stage flushes its files), with a progress line when stderr is a terminal and
// `progress` is set. `stop_signal` gets the signal that stopped the run (0: none).
RunResult run_graph(const Graph& graph, const Registry& registry, RunOptions opt, bool progress, int& stop_signal);

// rgbdflow run --view [ADDR:PORT] (view_wiring.cpp). parse_view_address reads ADDR:PORT, [V6]:PORT,
// ADDR or PORT (InputError naming --view otherwise); unset parts keep view.server's defaults.
struct ViewAddress {
  std::optional<std::string> address;
  std::optional<int> port;
};
ViewAddress parse_view_address(const std::string& text);
// `--view`'s value is optional, so `run --view graph.json` would read the graph as the address: a
// `--view` followed by a graph file (a name ending in .json, or an existing file) is a bare
// `--view` and moves to the end of the arguments. Everything else is left as it is.
std::vector<std::string> place_bare_view_flag(std::vector<std::string> args);
// Adds a view.server node to the document, wired to the graph's fused estimate (the one an
// eval.trajectory reads), ground truth, and per camera the track feeding the fusion, the markers
// feeding that track and the depth feeding those markers. InputError when the graph already has
// a view.server node, when the stage is not installed, or when nothing can be shown.
void add_view_node(GraphDocument& doc, const Registry& registry, const ViewAddress& where);

void register_graph_commands(CLI::App& app, GlobalOptions& g);         // run, validate, plugins, dot
void register_tool_commands(CLI::App& app, GlobalOptions& g);          // filter-replay, calibrate-depth, ...
void register_calibrate_rig_command(CLI::App& app, GlobalOptions& g);  // calibrate-rig

}  // namespace rgbdflow::cli

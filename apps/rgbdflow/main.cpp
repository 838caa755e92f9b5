// rgbdflow: the command line. Subcommands: run, validate, plugins, dot, and the tools registered
// in tool_commands.cpp (filter-replay, calibrate-depth, ablate, ...; declared in commands.hpp).
//
// Exit codes: 0 ok, 2 bad input (graph, parameters, files), 3 a run failed.
#include "commands.hpp"

#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>
#include <CLI/CLI.hpp>

#include <cstdio>
#include <string>
#include <vector>

int main(int argc, char** argv) {
  using namespace rgbdflow::cli;
  CLI::App app{
      "rgbdflow: real-time multi-camera RGB-D robot tracking as a dataflow graph.\n"
      "Graphs are JSON files (docs/graph-format.md); stages come from plugin libraries."};
  app.require_subcommand(1);
  app.set_version_flag("--version", std::string("rgbdflow ") + kVersion);
  GlobalOptions global;
  app.add_option("--plugin-dir", global.plugin_dirs,
                 "Extra folder of plugin libraries (repeatable; searched before RGBDFLOW_PLUGIN_PATH and the "
                 "built-in plugin folder)")
      ->type_name("DIR");
  app.add_flag("-v,--verbose", global.verbose, "More log output (debug level)");

  register_graph_commands(app, global);
  register_tool_commands(app, global);
  register_calibrate_rig_command(app, global);
  app.parse_complete_callback([&] {
    // The log goes to stderr: stdout carries a command's output (`rgbdflow dot | dot -Tpng`,
    // `plugins --json`).
    spdlog::set_default_logger(spdlog::stderr_color_mt("rgbdflow"));
    spdlog::set_pattern("%^%l%$: %v");
    spdlog::set_level(global.verbose ? spdlog::level::debug : spdlog::level::warn);
  });

  // `run --view graph.json`: the graph is not the view's address.
  std::vector<std::string> args = place_bare_view_flag(std::vector<std::string>(argv, argv + argc));
  std::vector<char*> arg_ptrs;
  for (std::string& a : args) arg_ptrs.push_back(a.data());
  try {
    // Runs the chosen subcommand's callback, which sets exit_code.
    app.parse(static_cast<int>(arg_ptrs.size()), arg_ptrs.data());
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : kExitBadInput;
  }
  return global.exit_code;
}

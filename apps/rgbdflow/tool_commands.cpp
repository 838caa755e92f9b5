// rgbdflow filter-replay | calibrate-depth | ablate: tools around the graph runner.
#include "commands.hpp"

namespace rgbdflow::cli {

void register_tool_commands(CLI::App& app, GlobalOptions& g) {
  (void)app;
  (void)g;
}

}  // namespace rgbdflow::cli

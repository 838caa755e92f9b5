// The per-library stage list that RGBDFLOW_REGISTER_STAGE appends to (a plugin library gets it
// from plugin_export.inc); the tests compile stage sources directly and add them to a Registry.
#include <rgbdflow/plugin.hpp>

namespace rgbdflow::plugin_detail {
std::vector<StageEntry>& stage_list() {
  static std::vector<StageEntry> list;
  return list;
}
}  // namespace rgbdflow::plugin_detail

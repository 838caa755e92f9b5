// The export unit of a plugin library: compiled into every plugin by rgbdflow_add_plugin().
// It defines the library's stage list and the two Boost.DLL aliases the registry looks for.
#include <rgbdflow/plugin.hpp>

#include <boost/dll/alias.hpp>

#ifndef RGBDFLOW_PLUGIN_ABI_VERSION
#define RGBDFLOW_PLUGIN_ABI_VERSION ::rgbdflow::kAbiVersion
#endif

namespace rgbdflow::plugin_detail {
std::vector<StageEntry>& stage_list() {
  static std::vector<StageEntry> list;
  return list;
}
namespace {
const PluginManifest* plugin_manifest() {
  static const PluginManifest manifest{RGBDFLOW_PLUGIN_ABI_VERSION, stage_list()};
  return &manifest;
}
const std::uint32_t plugin_abi = RGBDFLOW_PLUGIN_ABI_VERSION;
}  // namespace
}  // namespace rgbdflow::plugin_detail

BOOST_DLL_ALIAS(rgbdflow::plugin_detail::plugin_abi, rgbdflow_plugin_abi)
BOOST_DLL_ALIAS(rgbdflow::plugin_detail::plugin_manifest, rgbdflow_plugin_manifest)

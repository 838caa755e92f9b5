// rgbdflow/plugin.hpp: exporting stages from a plugin library through Boost.DLL.
//
// In each stage's source file, after the class (a StageOf<Options> stage, stage_spec.hpp, or one
// written against the raw Stage interface with a static info()):
//     RGBDFLOW_REGISTER_STAGE(RobustHinfStage);
// A plugin library (made with the CMake function rgbdflow_add_plugin(), which also compiles the
// export unit below into it) then exports two Boost.DLL aliases:
//     rgbdflow_plugin_abi       std::uint32_t, the SDK's ABI version it was built against
//     rgbdflow_plugin_manifest  function returning the list of the library's stages
// The registry refuses a library without them ("not a plugin") or with another ABI version.
#pragma once

#include <rgbdflow/stage.hpp>
#include <rgbdflow/stage_spec.hpp>

#include <cstdint>
#include <functional>
#include <memory>
#include <vector>

namespace rgbdflow {

// Bump when Stage, StageIO, StageInfo, StageContext, a message type or another class that
// plugins embed (OutputFile) changes layout.
inline constexpr std::uint32_t kAbiVersion = 5;

using StageFactory = std::function<std::unique_ptr<Stage>()>;

struct StageEntry {
  std::function<StageInfo()> info;
  StageFactory create;
};

struct PluginManifest {
  std::uint32_t abi_version = 0;
  std::vector<StageEntry> stages;
};

namespace plugin_detail {
// Per-library list (hidden visibility: each plugin has its own).
RGBDFLOW_HIDDEN std::vector<StageEntry>& stage_list();
template <typename S>
bool add_stage() {
  StageEntry entry;
  entry.info = &stage_info_of<S>;
  entry.create = [] { return std::unique_ptr<Stage>(std::make_unique<S>()); };
  stage_list().push_back(std::move(entry));
  return true;
}
}  // namespace plugin_detail

}  // namespace rgbdflow

#define RGBDFLOW_DETAIL_CONCAT2(a, b) a##b
#define RGBDFLOW_DETAIL_CONCAT(a, b) RGBDFLOW_DETAIL_CONCAT2(a, b)
#define RGBDFLOW_REGISTER_STAGE(StageClass)                                                   \
  [[maybe_unused]] static const bool RGBDFLOW_DETAIL_CONCAT(rgbdflow_registered_, __LINE__) = \
      ::rgbdflow::plugin_detail::add_stage<StageClass>()

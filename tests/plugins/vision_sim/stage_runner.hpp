// Runs one stage by hand (no graph): the stage made from its built plugin library, configured
// with inline JSON parameters over its defaults, fed one message per input port per tick.
// Shared by the depth, markers, baseline, vision_sim and cuda stage tests.
#pragma once

#include <rgbdflow/messages.hpp>
#include <rgbdflow/registry.hpp>
#include <rgbdflow/rig.hpp>
#include <rgbdflow/stage.hpp>

#include <gtest/gtest.h>

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

namespace rgbdflow::testing {

// One registry for the test program with the vision plugins loaded.
inline Registry& vision_registry() {
  static Registry* r = [] {
    auto* reg = new Registry;
    const std::filesystem::path dir = RGBDFLOW_TEST_PLUGIN_DIR;
    for (const char* lib : {"librgbdflow-depth.so", "librgbdflow-markers.so"})
      if (!reg->load_library(dir / lib)) ADD_FAILURE() << "cannot load " << (dir / lib);
    return reg;
  }();
  return *r;
}

// A rig holding the given cameras.
inline std::shared_ptr<const Rig> make_rig(std::vector<CameraSpec> cameras) {
  auto rig = std::make_shared<Rig>();
  rig->name = "test";
  rig->cameras = std::move(cameras);
  return rig;
}

// Single (not per-camera) ports only. `registry`: where the stage is found (default: the vision
// plugins; the cuda tests pass theirs).
class StageRunner {
 public:
  StageRunner(const std::string& stage, const nlohmann::json& params, std::shared_ptr<const Rig> rig,
              int camera = 0, Registry& registry = vision_registry()) {
    const auto* entry = registry.find(stage);
    if (entry == nullptr) throw std::runtime_error("no stage " + stage);
    info_ = entry->info;
    stage_ = registry.create(stage);
    nlohmann::json p = info_.default_params();
    if (params.is_object()) p.merge_patch(params);
    StageContext ctx;
    ctx.node_id = stage + "_test";
    ctx.rig = std::move(rig);
    ctx.camera = camera;
    ctx.output_dir = std::filesystem::temp_directory_path();
    stage_->configure(p, ctx);
    for (std::size_t i = 0; i < info_.inputs.size(); ++i) {
      layout_.input_offset.push_back(i);
      layout_.input_per_camera.push_back(false);
    }
    for (std::size_t i = 0; i < info_.outputs.size(); ++i) {
      layout_.output_offset.push_back(i);
      layout_.output_per_camera.push_back(false);
    }
    layout_.input_slots = info_.inputs.size();
    layout_.output_slots = info_.outputs.size();
    layout_.node_camera = camera;
  }
  ~StageRunner() {
    if (stage_) stage_->finish();
  }

  // Output port 0 of one tick, as type T.
  template <typename T>
  std::shared_ptr<const T> run(std::uint64_t tick, std::vector<MessagePtr> inputs) {
    inputs.resize(info_.inputs.size());
    std::vector<MessagePtr> outputs(info_.outputs.size());
    StageIO io(&layout_, tick, 1, &inputs, &outputs);
    stage_->process(io);
    for (std::size_t i = 0; i < outputs.size(); ++i)
      EXPECT_NE(outputs[i], nullptr) << info_.name << ": output " << i << " not emitted at tick " << tick;
    return std::static_pointer_cast<const T>(outputs.at(0));
  }
  const StageInfo& info() const { return info_; }

 private:
  StageInfo info_{"", ""};
  std::shared_ptr<Stage> stage_;
  StageIO::Layout layout_;
};

}  // namespace rgbdflow::testing

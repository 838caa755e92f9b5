// stage_runner.hpp: runs one stage of a built plugin library by hand on inline JSON parameters
// and hand-made input messages (used by the filters, fusion and eval stage tests).
#pragma once

#include <rgbdflow/graph.hpp>
#include <rgbdflow/registry.hpp>
#include <rgbdflow/rig.hpp>
#include <rgbdflow/stage.hpp>

#include <gtest/gtest.h>

#include <filesystem>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace rgbdflow::testing {

class StageRunner {
 public:
  // library: file name in the build's plugin folder, e.g. "librgbdflow-filters.so".
  StageRunner(const std::string& library, const std::string& stage, const nlohmann::json& params,
              std::shared_ptr<const Rig> rig, int camera = -1, std::filesystem::path output_dir = {}) {
    const auto file = std::filesystem::path(RGBDFLOW_PLUGIN_DIR) / library;
    if (!registry_.load_library(file)) {
      throw std::runtime_error("cannot load " + file.string() + ": " + registry_.rejections().back().reason);
    }
    const auto* entry = registry_.find(stage);
    if (entry == nullptr) throw std::runtime_error("no stage " + stage);
    info_ = std::make_unique<StageInfo>(entry->info);
    std::vector<Problem> problems;
    const nlohmann::json full = validate_params(*info_, params, "test", {}, Origin{"test.json", "/nodes/0"}, problems);
    if (!problems.empty()) throw InputError(problems);
    stage_ = registry_.create(stage);
    ctx_.node_id = "test";
    ctx_.rig = std::move(rig);
    ctx_.camera = camera;
    ctx_.output_dir = std::move(output_dir);
    cameras_ = ctx_.rig->cameras.size();
    auto slots = [&](const std::vector<PortSpec>& ports, std::vector<std::size_t>& offset, std::vector<bool>& per_cam) {
      std::size_t n = 0;
      for (const auto& p : ports) {
        offset.push_back(n);
        const bool pc = p.multiplicity == PortMultiplicity::kPerCamera;
        per_cam.push_back(pc);
        n += pc ? cameras_ : 1;
      }
      return n;
    };
    layout_.input_slots = slots(info_->inputs, layout_.input_offset, layout_.input_per_camera);
    layout_.output_slots = slots(info_->outputs, layout_.output_offset, layout_.output_per_camera);
    layout_.node_camera = camera;
    stage_->configure(full, ctx_);
  }

  // inputs[port]: one message (single port) or one per camera (per-camera port); null = none.
  // Returns the output slots (per-camera ports flattened in port order).
  std::vector<MessagePtr> tick(std::uint64_t t, const std::vector<std::vector<MessagePtr>>& inputs) {
    std::vector<MessagePtr> in(layout_.input_slots), out(layout_.output_slots);
    for (std::size_t p = 0; p < inputs.size(); ++p) {
      for (std::size_t i = 0; i < inputs[p].size(); ++i) in.at(layout_.input_offset.at(p) + i) = inputs[p][i];
    }
    StageIO io(&layout_, t, cameras_, &in, &out);
    stage_->process(io);
    for (const auto& m : out) EXPECT_NE(m, nullptr) << "an output slot was not emitted at tick " << t;
    return out;
  }

  void finish() { stage_->finish(); }
  const StageInfo& info() const { return *info_; }

 private:
  Registry registry_;
  std::unique_ptr<StageInfo> info_;
  std::shared_ptr<Stage> stage_;
  StageContext ctx_;
  StageIO::Layout layout_;
  std::size_t cameras_ = 0;
};

// A rig from JSON text (throws on errors).
inline std::shared_ptr<const Rig> make_rig(const std::string& json_text) {
  return std::make_shared<const Rig>(parse_rig(nlohmann::json::parse(json_text), "rig.json"));
}

// A camera entry for rig JSON with the given camera_to_world (rows of R, T).
inline std::string camera_json(const std::string& id, const std::string& R, const std::string& T) {
  return R"({"id": ")" + id + R"(", "ir": {"fx": 580, "fy": 580, "cx": 320, "cy": 240}, "camera_to_world": {"R": )" +
         R + R"(, "T": )" + T + "}}";
}

}  // namespace rgbdflow::testing

// rgbdflow/testing/stage_runner.hpp: runs one stage by hand, without a graph, for unit tests of
// stages (in the tree and in plugins built outside it; docs/writing-a-stage.md shows one).
//
// The runner takes the stage from a Registry (load your plugin library into it first), validates
// the inline JSON parameters exactly as a graph file's would be (schema, defaults, cross-parameter
// rules; an InputError names the pointer as "/nodes/0/params/..." of "test.json"), configures the
// stage with a rig and a camera like a graph node and warms it up (Stage::warm_up) as the
// executor does, and then runs one tick at a time on the input
// messages you hand it, one per input port (per camera on a per-camera port). After each tick it
// checks that every output port (every camera of a per-camera output) was emitted exactly once,
// as the executor does, and throws std::logic_error naming the port otherwise. It depends on no
// test framework.
//
//     rgbdflow::Registry registry;
//     registry.load_library("build/libmy-plugin.so");
//     rgbdflow::testing::StageRunner r(registry, "example.valid_pixels", {{"path", "n.csv"}}, rig, 0);
//     r.input("frame", frame).run(1);
//     auto out = r.output<rgbdflow::DepthFrame>("depth");
#pragma once

#include <rgbdflow/export.hpp>
#include <rgbdflow/registry.hpp>
#include <rgbdflow/rig.hpp>
#include <rgbdflow/stage.hpp>

#include <nlohmann/json.hpp>

#include <cstdint>
#include <filesystem>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace rgbdflow::testing {

class RGBDFLOW_API StageRunner {
 public:
  // camera: the rig camera of a per-camera node (-1: not per camera). rig: null = a rig without
  // cameras. output_dir: the run's output folder (default: the system's temporary folder).
  // outputs: how a graph would use each output port (StageContext::outputs); empty = every output
  // connected and read whole.
  StageRunner(const Registry& registry, const std::string& stage,
              const nlohmann::json& params = nlohmann::json::object(), std::shared_ptr<const Rig> rig = nullptr,
              int camera = -1, std::filesystem::path output_dir = {}, std::vector<OutputUse> outputs = {});
  ~StageRunner();
  StageRunner(const StageRunner&) = delete;
  StageRunner& operator=(const StageRunner&) = delete;

  // The input of the next tick on a port (by the name it was declared with); null = nothing.
  StageRunner& input(const std::string& port, MessagePtr message);
  StageRunner& input(const std::string& port, std::size_t camera, MessagePtr message);
  // Runs one tick with the inputs set since the last one (then clears them).
  StageRunner& run(std::uint64_t tick);
  // What the last tick emitted on an output port; output<T> checks the message type.
  const MessagePtr& output(const std::string& port, std::size_t camera = 0) const;
  template <typename T>
  std::shared_ptr<const T> output(const std::string& port, std::size_t camera = 0) const {
    const MessagePtr& m = output(port, camera);
    if (m && m->type_name() != T::kTypeName) throw_wrong_type(port, T::kTypeName, m->type_name());
    return std::static_pointer_cast<const T>(m);
  }

  // Positional shortcuts: inputs[port] holds one message (single port) or one per camera; returns
  // every output slot (per-camera ports flattened in port order).
  std::vector<MessagePtr> tick(std::uint64_t tick, const std::vector<std::vector<MessagePtr>>& inputs);
  // One message per (single) input port; returns the first output port's message as T.
  template <typename T>
  std::shared_ptr<const T> run(std::uint64_t tick, const std::vector<MessagePtr>& inputs) {
    std::vector<std::vector<MessagePtr>> in;
    for (const auto& m : inputs) in.push_back({m});
    tick_positional(tick, in);
    return output<T>(info_.outputs.at(0).name);
  }

  // Calls the stage's finish() (once; the destructor calls it otherwise).
  void finish();
  const StageInfo& info() const { return info_; }
  Stage& stage() { return *stage_; }
  const StageContext& context() const { return ctx_; }

 private:
  [[noreturn]] static void throw_wrong_type(const std::string& port, std::string_view want, std::string_view got);
  void tick_positional(std::uint64_t tick, const std::vector<std::vector<MessagePtr>>& inputs);
  std::size_t slot(const std::vector<PortSpec>& ports, const std::vector<std::size_t>& offset, const std::string& port,
                   std::size_t camera, const char* what) const;

  StageInfo info_{"", ""};
  std::shared_ptr<Stage> stage_;
  StageContext ctx_;
  StageIO::Layout layout_;
  std::size_t cameras_ = 0;
  std::vector<MessagePtr> in_, out_;
  bool finished_ = false;
};

}  // namespace rgbdflow::testing

// The stage test harness; contract in rgbdflow/testing/stage_runner.hpp.
#include <rgbdflow/testing/stage_runner.hpp>

#include <rgbdflow/graph.hpp>

#include <fmt/format.h>

namespace rgbdflow::testing {

StageRunner::StageRunner(const Registry& registry, const std::string& stage, const nlohmann::json& params,
                         std::shared_ptr<const Rig> rig, int camera, std::filesystem::path output_dir,
                         std::vector<OutputUse> outputs) {
  const auto* entry = registry.find(stage);
  if (entry == nullptr) throw std::invalid_argument("StageRunner: no stage '" + stage + "' in the registry");
  info_ = entry->info;
  if (!rig) rig = std::make_shared<const Rig>();
  cameras_ = rig->cameras.size();
  if (camera >= 0 && static_cast<std::size_t>(camera) >= cameras_)
    throw std::invalid_argument(fmt::format("StageRunner: camera {} but the rig has {} cameras", camera, cameras_));
  std::vector<Problem> problems;
  const nlohmann::json full = validate_params(info_, params.is_null() ? nlohmann::json::object() : params, "test", {},
                                              Origin{"test.json", "/nodes/0"}, problems);
  if (!problems.empty()) throw InputError(std::move(problems));
  stage_ = registry.create(stage);
  ctx_.node_id = "test";
  ctx_.rig = std::move(rig);
  ctx_.camera = camera;
  ctx_.outputs = std::move(outputs);
  ctx_.output_dir = output_dir.empty() ? std::filesystem::temp_directory_path() : std::move(output_dir);
  layout_ = StageIO::Layout::of(info_, cameras_, camera);
  in_.assign(layout_.input_slots, nullptr);
  out_.assign(layout_.output_slots, nullptr);
  stage_->configure(full, ctx_);
  stage_->warm_up();
}

StageRunner::~StageRunner() {
  try {
    finish();
  } catch (...) {
    // A destructor must not throw; call finish() to see its errors.
  }
}

std::size_t StageRunner::slot(const std::vector<PortSpec>& ports, const std::vector<std::size_t>& offset,
                              const std::string& port, std::size_t camera, const char* what) const {
  for (std::size_t i = 0; i < ports.size(); ++i) {
    if (ports[i].name != port) continue;
    const bool per_camera = ports[i].multiplicity == PortMultiplicity::kPerCamera;
    if (!per_camera && camera != 0)
      throw std::invalid_argument(
          fmt::format("StageRunner: {} port '{}' of {} is not per camera", what, port, info_.name));
    if (per_camera && camera >= cameras_)
      throw std::invalid_argument(fmt::format("StageRunner: camera {} on {} port '{}', but the rig has {} cameras",
                                              camera, what, port, cameras_));
    return offset[i] + camera;
  }
  std::string names;
  for (const auto& p : ports) names += (names.empty() ? "" : ", ") + p.name;
  throw std::invalid_argument(
      fmt::format("StageRunner: {} has no {} port '{}' (it has: {})", info_.name, what, port, names));
}

StageRunner& StageRunner::input(const std::string& port, MessagePtr message) {
  return input(port, 0, std::move(message));
}

StageRunner& StageRunner::input(const std::string& port, std::size_t camera, MessagePtr message) {
  in_.at(slot(info_.inputs, layout_.input_offset, port, camera, "input")) = std::move(message);
  return *this;
}

StageRunner& StageRunner::run(std::uint64_t tick) {
  out_.assign(layout_.output_slots, nullptr);
  StageIO io(&layout_, tick, cameras_, &in_, &out_);
  stage_->process(io);
  in_.assign(layout_.input_slots, nullptr);
  for (std::size_t p = 0; p < info_.outputs.size(); ++p) {
    const std::size_t n = layout_.output_per_camera[p] ? cameras_ : 1;
    for (std::size_t c = 0; c < n; ++c) {
      if (!out_[layout_.output_offset[p] + c])
        throw std::logic_error(fmt::format("{}: output '{}'{} was not emitted at tick {}", info_.name,
                                           info_.outputs[p].name,
                                           layout_.output_per_camera[p] ? fmt::format(" (camera {})", c) : "", tick));
    }
  }
  return *this;
}

const MessagePtr& StageRunner::output(const std::string& port, std::size_t camera) const {
  return out_.at(slot(info_.outputs, layout_.output_offset, port, camera, "output"));
}

void StageRunner::tick_positional(std::uint64_t tick, const std::vector<std::vector<MessagePtr>>& inputs) {
  if (inputs.size() > info_.inputs.size())
    throw std::invalid_argument(
        fmt::format("StageRunner: {} inputs given, {} has {} ports", inputs.size(), info_.name, info_.inputs.size()));
  for (std::size_t p = 0; p < inputs.size(); ++p)
    for (std::size_t c = 0; c < inputs[p].size(); ++c) input(info_.inputs[p].name, c, inputs[p][c]);
  run(tick);
}

std::vector<MessagePtr> StageRunner::tick(std::uint64_t tick, const std::vector<std::vector<MessagePtr>>& inputs) {
  tick_positional(tick, inputs);
  return out_;
}

void StageRunner::finish() {
  if (finished_ || !stage_) return;
  finished_ = true;
  stage_->finish();
}

void StageRunner::throw_wrong_type(const std::string& port, std::string_view want, std::string_view got) {
  throw std::logic_error(fmt::format("StageRunner: output '{}' holds a {}, not a {}", port, got, want));
}

}  // namespace rgbdflow::testing

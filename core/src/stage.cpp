#include <rgbdflow/stage.hpp>
#include <rgbdflow/stage_spec.hpp>

#include <fmt/format.h>

#include <algorithm>
#include <thread>

namespace rgbdflow {

using nlohmann::json;

Stage::~Stage() = default;

// ---------------------------------------------------------------------------------------------
// Param

Param Param::number(double v) {
  Param p;
  p.schema_ = {{"type", "number"}, {"default", v}};
  return p;
}
Param Param::integer(std::int64_t v) {
  Param p;
  p.schema_ = {{"type", "integer"}, {"default", v}};
  return p;
}
Param Param::boolean(bool v) {
  Param p;
  p.schema_ = {{"type", "boolean"}, {"default", v}};
  return p;
}
Param Param::string(std::string v) {
  Param p;
  p.schema_ = {{"type", "string"}, {"default", std::move(v)}};
  return p;
}
Param Param::string_enum(std::vector<std::string> values, std::string v) {
  Param p;
  p.schema_ = {{"type", "string"}, {"enum", std::move(values)}, {"default", std::move(v)}};
  return p;
}
Param Param::number_array(std::vector<double> v) {
  Param p;
  p.schema_ = {{"type", "array"}, {"items", {{"type", "number"}}}, {"default", std::move(v)}};
  return p;
}
Param Param::schema(nlohmann::json s) {
  Param p;
  p.schema_ = std::move(s);
  return p;
}
Param& Param::minimum(double v) {
  schema_["minimum"] = v;
  return *this;
}
Param& Param::maximum(double v) {
  schema_["maximum"] = v;
  return *this;
}
Param& Param::exclusive_minimum(double v) {
  schema_["exclusiveMinimum"] = v;
  return *this;
}
Param& Param::exclusive_maximum(double v) {
  schema_["exclusiveMaximum"] = v;
  return *this;
}
Param& Param::describe(std::string text) {
  schema_["description"] = std::move(text);
  return *this;
}
Param& Param::input_path() {
  schema_["x-input-path"] = true;
  return *this;
}

// ---------------------------------------------------------------------------------------------
// StageInfo

StageInfo::StageInfo(std::string stage_name, std::string one_line_summary)
    : name(std::move(stage_name)), summary(std::move(one_line_summary)) {}

StageInfo& StageInfo::param(const std::string& param_name, const Param& p) {
  params_schema["properties"][param_name] = p.json();
  return *this;
}

int StageInfo::input_index(const std::string& port) const {
  for (std::size_t i = 0; i < inputs.size(); ++i)
    if (inputs[i].name == port) return static_cast<int>(i);
  return -1;
}
int StageInfo::output_index(const std::string& port) const {
  for (std::size_t i = 0; i < outputs.size(); ++i)
    if (outputs[i].name == port) return static_cast<int>(i);
  return -1;
}

json StageInfo::default_params() const {
  json d = json::object();
  for (const auto& [k, v] : params_schema["properties"].items())
    if (v.contains("default")) d[k] = v["default"];
  return d;
}

json StageInfo::to_json() const {
  auto ports = [](const std::vector<PortSpec>& ps, bool in) {
    json a = json::array();
    for (const auto& p : ps) {
      json j = {{"name", p.name},
                {"type", p.type},
                {"description", p.description},
                {"per_camera", p.multiplicity == PortMultiplicity::kPerCamera}};
      if (in) j["optional"] = p.optional;
      if (in && p.reads_regions) j["reads_regions"] = true;
      a.push_back(j);
    }
    return a;
  };
  return {{"name", name},
          {"summary", summary},
          {"stateful", is_stateful},
          {"needs_camera", needs_camera},
          {"source", is_source()},
          {"inputs", ports(inputs, true)},
          {"outputs", ports(outputs, false)},
          {"params", params_schema}};
}

// ---------------------------------------------------------------------------------------------
// StageContext

bool StageContext::sleep_until(std::chrono::steady_clock::time_point due) const {
  using Clock = std::chrono::steady_clock;
  constexpr auto kSlice = std::chrono::milliseconds(20);
  for (;;) {
    if (stop_requested()) return false;
    const auto now = Clock::now();
    if (now >= due) return true;
    std::this_thread::sleep_until(std::min(due, now + kSlice));
  }
}

bool StageContext::output_connected(const port_detail::Handle& port) const {
  if (!port.bound()) throw std::logic_error("StageContext::output_connected: the port handle was not declared");
  return port.index_ >= outputs.size() || outputs[port.index_].connected;
}

bool StageContext::output_read_whole(const port_detail::Handle& port) const {
  if (!port.bound()) throw std::logic_error("StageContext::output_read_whole: the port handle was not declared");
  if (port.index_ >= outputs.size()) return true;
  const OutputUse& u = outputs[port.index_];
  return u.connected && !u.regions_only;
}

const CameraSpec& StageContext::camera_spec() const {
  if (camera < 0 || !rig || static_cast<std::size_t>(camera) >= rig->cameras.size())
    throw std::logic_error(fmt::format("node '{}' has no camera of the rig (not per camera, names none, and the rig does not have exactly one)", node_id));
  return rig->cameras[static_cast<std::size_t>(camera)];
}

std::filesystem::path StageContext::resolve(const std::filesystem::path& p) const {
  if (p.empty() || p.is_absolute()) return p;
  return (graph_dir / p).lexically_normal();
}

std::filesystem::path StageContext::output_path(const std::filesystem::path& p) const {
  if (p.is_absolute()) return p;
  return (output_dir / p).lexically_normal();
}

// ---------------------------------------------------------------------------------------------
// StageIO

std::size_t StageIO::input_slot(std::size_t port, std::size_t cam) const {
  if (port >= layout_->input_offset.size()) throw std::out_of_range(fmt::format("no input port {}", port));
  if (!layout_->input_per_camera[port]) return layout_->input_offset[port];
  if (cam >= camera_count_) throw std::out_of_range(fmt::format("no camera {} on input port {}", cam, port));
  return layout_->input_offset[port] + cam;
}
std::size_t StageIO::output_slot(std::size_t port, std::size_t cam) const {
  if (port >= layout_->output_offset.size()) throw std::out_of_range(fmt::format("no output port {}", port));
  if (!layout_->output_per_camera[port]) return layout_->output_offset[port];
  if (cam >= camera_count_) throw std::out_of_range(fmt::format("no camera {} on output port {}", cam, port));
  return layout_->output_offset[port] + cam;
}

const MessagePtr& StageIO::raw_input(std::size_t port, std::size_t cam) const {
  return (*inputs_)[input_slot(port, cam)];
}
bool StageIO::connected(std::size_t port, std::size_t cam) const { return raw_input(port, cam) != nullptr; }

StageIO::Layout StageIO::Layout::of(const StageInfo& info, std::size_t cameras, int node_camera) {
  Layout L;
  L.node_camera = node_camera;
  for (const auto& p : info.inputs) {
    L.input_offset.push_back(L.input_slots);
    L.input_per_camera.push_back(p.multiplicity == PortMultiplicity::kPerCamera);
    L.input_slots += p.multiplicity == PortMultiplicity::kPerCamera ? cameras : 1;
  }
  for (const auto& p : info.outputs) {
    L.output_offset.push_back(L.output_slots);
    L.output_per_camera.push_back(p.multiplicity == PortMultiplicity::kPerCamera);
    L.output_slots += p.multiplicity == PortMultiplicity::kPerCamera ? cameras : 1;
  }
  return L;
}

void StageIO::wrong_type(std::size_t port, std::string_view want, std::string_view got) {
  throw std::logic_error(fmt::format("input port {} holds a {}, not a {}", port, got, want));
}

void StageIO::unbound_port() {
  throw std::logic_error("a port handle was used that the stage's declare() did not declare");
}

void StageIO::emit(std::size_t port, std::size_t cam, std::shared_ptr<Message> m) {
  const std::size_t slot = output_slot(port, cam);
  auto& out = (*outputs_)[slot];
  if (out) throw std::logic_error(fmt::format("output port {} (camera {}) emitted twice in one tick", port, cam));
  m->tick = tick_;
  if (layout_->output_per_camera[port]) {
    m->camera = static_cast<int>(cam);
  } else if (layout_->node_camera >= 0) {
    m->camera = layout_->node_camera;
  }
  out = std::move(m);
}

// ---------------------------------------------------------------------------------------------
// ParamDoc (stage_spec.hpp)

ParamDoc& ParamDoc::minimum(double v) {
  if (schema_) (*schema_)["minimum"] = v;
  return *this;
}
ParamDoc& ParamDoc::maximum(double v) {
  if (schema_) (*schema_)["maximum"] = v;
  return *this;
}
ParamDoc& ParamDoc::exclusive_minimum(double v) {
  if (schema_) (*schema_)["exclusiveMinimum"] = v;
  return *this;
}
ParamDoc& ParamDoc::exclusive_maximum(double v) {
  if (schema_) (*schema_)["exclusiveMaximum"] = v;
  return *this;
}
ParamDoc& ParamDoc::describe(std::string text) {
  if (schema_) (*schema_)["description"] = std::move(text);
  return *this;
}
ParamDoc& ParamDoc::input_path() {
  if (schema_) (*schema_)["x-input-path"] = true;
  return *this;
}
ParamDoc& ParamDoc::schema(const json& keywords) {
  if (schema_) schema_->update(keywords);
  return *this;
}

namespace spec_detail {
std::string describe_value(const json& v) {
  std::string s = v.dump();
  if (s.size() > 80) s = s.substr(0, 77) + "...";
  return s;
}
}  // namespace spec_detail

}  // namespace rgbdflow

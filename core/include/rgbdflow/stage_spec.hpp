// rgbdflow/stage_spec.hpp: declaring a stage once (ports, parameters, rules) and reading it back.
//
// A stage derives from StageOf<Options>, where Options is a plain struct whose default member
// initialisers are the parameters' defaults (an algorithm's own options struct, or a stage struct
// that holds or derives from it). Its one declare() names the stage, binds each port handle and
// each parameter to a field, and states the rules that span several parameters:
//
//     struct Options : TrackFilterConfig { double fps = 30; };
//     class MyFilterStage final : public StageOf<Options> {
//       Input<PoseMeasurement> pose_;
//       Output<TrackEstimate> estimate_;
//      public:
//       void declare(StageSpec<Options>& s) override {
//         s.stage("filters.mine", "one-line summary").stateful();
//         s.input(pose_, "pose", "robot pose, camera frame");
//         s.output(estimate_, "estimate", "track, camera frame");
//         s.param("fps", &Options::fps).exclusive_minimum(0).describe("tick rate, Hz");
//         s.param("theta", &Options::rf, &RobustHinfTuning::theta).exclusive_minimum(0).describe("...");
//         s.choice("noise", Choices<NoiseModel>{{"depth_model", NoiseModel::kDepth},
//                                               {"fixed", NoiseModel::kFixed}}, &Options::noise);
//         s.rule("/gate", "gate = 0 or gate >= 1", [](const Options& o) { return o.gate == 0 || o.gate >= 1; });
//       }
//       void configure(const Options& o, const StageContext& ctx) override { ... }
//       void process(StageIO& io) override { auto pose = io.get(pose_); ... io.emit(estimate_, e); }
//     };
//     RGBDFLOW_REGISTER_STAGE(MyFilterStage);
//
// The same declare() runs in three modes, so what is declared, what is validated and what is read
// cannot drift apart:
//   - describe (once, when the registry loads the plugin): builds the StageInfo that `rgbdflow
//     plugins`, validation and `rgbdflow dot` use; each parameter's JSON Schema type comes from
//     the field's C++ type (ParamTraits) and its default from the field's default value;
//   - check (graph validation): reads a node's parameters into a fresh Options and evaluates the
//     rules; a broken rule is reported with the JSON pointer it names;
//   - configure (before the run): binds the port handles to their positions, reads the validated
//     parameters into Options, checks the rules again and calls configure(options, context).
// A declaration must not depend on the parameters' values (the same ports and parameters in every
// mode). Base classes can share a declaration: a derived declare() calls the base's.
#pragma once

#include <rgbdflow/error.hpp>
#include <rgbdflow/ports.hpp>
#include <rgbdflow/stage.hpp>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include <cstdint>
#include <filesystem>
#include <functional>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

namespace rgbdflow {

// The options of a stage without parameters.
struct NoOptions {};

// The names a string parameter may take and the enum values they stand for, in schema order.
template <typename E>
using Choices = std::vector<std::pair<std::string, E>>;

// How a field's C++ type maps to JSON: its schema (without default), and the conversions.
// Specialise it for a type of your own.
template <typename V, typename Enable = void>
struct ParamTraits {
  static_assert(sizeof(V) == 0,
                "rgbdflow: no ParamTraits for this field type; use a number, integer, bool, string, path, "
                "std::vector<double|std::string>, a fixed-size Eigen vector, nlohmann::json, std::optional of "
                "one of them, StageSpec::choice() for enums, or specialise ParamTraits");
};

template <>
struct ParamTraits<bool> {
  static nlohmann::json schema() { return {{"type", "boolean"}}; }
  static nlohmann::json to_json(bool v) { return v; }
  static void from_json(const nlohmann::json& j, bool& v) { v = j.get<bool>(); }
};

template <typename V>
struct ParamTraits<V, std::enable_if_t<std::is_integral_v<V> && !std::is_same_v<V, bool>>> {
  static nlohmann::json schema() {
    nlohmann::json s = {{"type", "integer"}};
    if constexpr (std::is_unsigned_v<V>) s["minimum"] = 0;
    return s;
  }
  static nlohmann::json to_json(V v) { return v; }
  static void from_json(const nlohmann::json& j, V& v) {
    // Range-checked: a value that does not fit the field is an error, never a wrap-around.
    if (j.is_number_unsigned()) {
      const auto u = j.get<std::uint64_t>();
      if (u > static_cast<std::uint64_t>(std::numeric_limits<V>::max())) throw std::out_of_range("out of range");
      v = static_cast<V>(u);
    } else {
      const auto s = j.get<std::int64_t>();
      if constexpr (std::is_unsigned_v<V>) {
        if (s < 0) throw std::out_of_range("negative");
        if (static_cast<std::uint64_t>(s) > static_cast<std::uint64_t>(std::numeric_limits<V>::max()))
          throw std::out_of_range("out of range");
      } else {
        if (s < static_cast<std::int64_t>(std::numeric_limits<V>::min()) ||
            s > static_cast<std::int64_t>(std::numeric_limits<V>::max()))
          throw std::out_of_range("out of range");
      }
      v = static_cast<V>(s);
    }
  }
};

template <typename V>
struct ParamTraits<V, std::enable_if_t<std::is_floating_point_v<V>>> {
  static nlohmann::json schema() { return {{"type", "number"}}; }
  static nlohmann::json to_json(V v) { return static_cast<double>(v); }
  static void from_json(const nlohmann::json& j, V& v) { v = static_cast<V>(j.get<double>()); }
};

template <>
struct ParamTraits<std::string> {
  static nlohmann::json schema() { return {{"type", "string"}}; }
  static nlohmann::json to_json(const std::string& v) { return v; }
  static void from_json(const nlohmann::json& j, std::string& v) { v = j.get<std::string>(); }
};

template <>
struct ParamTraits<std::filesystem::path> {
  static nlohmann::json schema() { return {{"type", "string"}}; }
  static nlohmann::json to_json(const std::filesystem::path& v) { return v.string(); }
  static void from_json(const nlohmann::json& j, std::filesystem::path& v) { v = j.get<std::string>(); }
};

template <>
struct ParamTraits<std::vector<double>> {
  static nlohmann::json schema() { return {{"type", "array"}, {"items", {{"type", "number"}}}}; }
  static nlohmann::json to_json(const std::vector<double>& v) { return v; }
  static void from_json(const nlohmann::json& j, std::vector<double>& v) { v = j.get<std::vector<double>>(); }
};

template <>
struct ParamTraits<std::vector<std::string>> {
  static nlohmann::json schema() { return {{"type", "array"}, {"items", {{"type", "string"}}}}; }
  static nlohmann::json to_json(const std::vector<std::string>& v) { return v; }
  static void from_json(const nlohmann::json& j, std::vector<std::string>& v) { v = j.get<std::vector<std::string>>(); }
};

// A fixed-size Eigen vector: an array of exactly N numbers.
template <typename Scalar, int N>
struct ParamTraits<Eigen::Matrix<Scalar, N, 1>, std::enable_if_t<(N > 0)>> {
  static nlohmann::json schema() {
    return {{"type", "array"}, {"items", {{"type", "number"}}}, {"minItems", N}, {"maxItems", N}};
  }
  static nlohmann::json to_json(const Eigen::Matrix<Scalar, N, 1>& v) {
    nlohmann::json a = nlohmann::json::array();
    for (int i = 0; i < N; ++i) a.push_back(static_cast<double>(v[i]));
    return a;
  }
  static void from_json(const nlohmann::json& j, Eigen::Matrix<Scalar, N, 1>& v) {
    if (!j.is_array() || j.size() != static_cast<std::size_t>(N))
      throw std::invalid_argument("expected an array of " + std::to_string(N) + " numbers");
    for (int i = 0; i < N; ++i) v[i] = static_cast<Scalar>(j[static_cast<std::size_t>(i)].get<double>());
  }
};

// Any JSON value; give its schema with .schema({...}).
template <>
struct ParamTraits<nlohmann::json> {
  static nlohmann::json schema() { return nlohmann::json::object(); }
  static nlohmann::json to_json(const nlohmann::json& v) { return v; }
  static void from_json(const nlohmann::json& j, nlohmann::json& v) { v = j; }
};

// A parameter without a default: absent means "not set".
template <typename V>
struct ParamTraits<std::optional<V>> {
  static nlohmann::json schema() { return ParamTraits<V>::schema(); }
  static std::optional<nlohmann::json> default_json(const std::optional<V>& v) {
    if (!v) return std::nullopt;
    return ParamTraits<V>::to_json(*v);
  }
  static nlohmann::json to_json(const std::optional<V>& v) {
    return v ? ParamTraits<V>::to_json(*v) : nlohmann::json();
  }
  static void from_json(const nlohmann::json& j, std::optional<V>& v) {
    if (j.is_null()) {
      v.reset();
      return;
    }
    V x{};
    ParamTraits<V>::from_json(j, x);
    v = std::move(x);
  }
};

enum class SpecMode : std::uint8_t { kDescribe, kCheck, kConfigure };

namespace spec_detail {
// The field a path of member pointers (or callables returning a reference) leads to.
template <typename O, typename F>
decltype(auto) field_at(O& o, F f) {
  return std::invoke(f, o);
}
template <typename O, typename F, typename G, typename... Rest>
decltype(auto) field_at(O& o, F f, G g, Rest... rest) {
  return field_at(std::invoke(f, o), g, rest...);
}
template <typename V>
std::optional<nlohmann::json> default_json(const V& v) {
  if constexpr (requires { ParamTraits<V>::default_json(v); }) {
    return ParamTraits<V>::default_json(v);
  } else {
    return ParamTraits<V>::to_json(v);
  }
}
RGBDFLOW_API std::string describe_value(const nlohmann::json& v);
}  // namespace spec_detail

// Refines one parameter's schema (only in describe mode; a no-op in the others).
class RGBDFLOW_API ParamDoc {
 public:
  explicit ParamDoc(nlohmann::json* schema) : schema_(schema) {}
  ParamDoc& minimum(double v);
  ParamDoc& maximum(double v);
  ParamDoc& exclusive_minimum(double v);
  ParamDoc& exclusive_maximum(double v);
  ParamDoc& describe(std::string text);
  // An input file or folder that must exist; relative values resolve against the graph's folder.
  ParamDoc& input_path();
  // Merges keywords into the schema (items of an array, ...).
  ParamDoc& schema(const nlohmann::json& keywords);

 private:
  nlohmann::json* schema_;  // null outside describe mode
};

template <typename Options>
class StageSpec {
 public:
  // Describe mode: fills `info`.
  explicit StageSpec(StageInfo& info) : mode_(SpecMode::kDescribe), info_(&info) {}
  // Check or configure mode: reads `params` (validated, defaults filled) into options().
  StageSpec(SpecMode mode, const nlohmann::json& params, std::string node_id = {})
      : mode_(mode), params_(&params), node_id_(std::move(node_id)) {}

  SpecMode mode() const { return mode_; }

  StageSpec& stage(std::string name, std::string summary) {
    name_ = name;
    if (info_) {
      info_->name = std::move(name);
      info_->summary = std::move(summary);
    }
    return *this;
  }
  // The stage works on one camera of the rig (ctx.camera_spec()): graph validation requires one
  // for every node of it (per camera, named with "camera", or the rig's only camera).
  StageSpec& needs_camera(bool value = true) {
    if (info_) info_->needs_camera = value;
    return *this;
  }
  StageSpec& stateful(bool value = true) {
    if (info_) info_->is_stateful = value;
    return *this;
  }

  // Ports, in the order they are declared (that order is the port's position).
  template <typename T>
  StageSpec& input(Input<T>& port, std::string name, std::string description = {}) {
    return add_input(port, {std::move(name), T::kTypeName, std::move(description)});
  }
  // An input that reads only regions of its message's images (PortSpec::reads_regions): the
  // stage handles a message whose images are computed on demand (DepthFrame::regions).
  template <typename T>
  StageSpec& region_input(Input<T>& port, std::string name, std::string description = {}) {
    PortSpec p{std::move(name), T::kTypeName, std::move(description)};
    p.reads_regions = true;
    return add_input(port, std::move(p));
  }
  template <typename T>
  StageSpec& optional_input(Input<T>& port, std::string name, std::string description = {}) {
    return add_input(port, {std::move(name), T::kTypeName, std::move(description), PortMultiplicity::kSingle, true});
  }
  template <typename T>
  StageSpec& per_camera_input(PerCameraInput<T>& port, std::string name, std::string description = {}) {
    return add_input(port, {std::move(name), T::kTypeName, std::move(description), PortMultiplicity::kPerCamera, true});
  }
  // A per-camera input that reads only regions (or asks for the whole image itself, on demand):
  // as region_input, one message per camera.
  template <typename T>
  StageSpec& per_camera_region_input(PerCameraInput<T>& port, std::string name, std::string description = {}) {
    PortSpec p{std::move(name), T::kTypeName, std::move(description), PortMultiplicity::kPerCamera, true};
    p.reads_regions = true;
    return add_input(port, std::move(p));
  }
  StageSpec& any_input(AnyInput& port, std::string name, std::string description = {}) {
    return add_input(port, {std::move(name), kAnyType, std::move(description)});
  }
  template <typename T>
  StageSpec& output(Output<T>& port, std::string name, std::string description = {}) {
    return add_output(port, {std::move(name), T::kTypeName, std::move(description)});
  }
  template <typename T>
  StageSpec& per_camera_output(PerCameraOutput<T>& port, std::string name, std::string description = {}) {
    return add_output(port, {std::move(name), T::kTypeName, std::move(description), PortMultiplicity::kPerCamera});
  }

  // A parameter bound to a field of Options, reached by a path of member pointers (or callables
  // returning a reference): param("theta", &Options::rf, &RobustHinfTuning::theta).
  template <typename... Path>
  ParamDoc param(const std::string& name, Path... path) {
    using V = std::remove_cvref_t<decltype(spec_detail::field_at(std::declval<Options&>(), path...))>;
    if (info_) {
      nlohmann::json s = ParamTraits<V>::schema();
      if (const auto d = spec_detail::default_json(spec_detail::field_at(defaults_, path...))) s["default"] = *d;
      return ParamDoc(&add_schema(name, std::move(s)));
    }
    if (const nlohmann::json* v = value_of(name)) {
      try {
        ParamTraits<V>::from_json(*v, spec_detail::field_at(options_, path...));
      } catch (const std::exception& e) {
        problems_.push_back({"", "/" + name, "= " + spec_detail::describe_value(*v) + ". " + e.what()});
      }
    }
    return ParamDoc(nullptr);
  }

  // A string parameter that selects an enum value.
  template <typename E, typename... Path>
  ParamDoc choice(const std::string& name, const Choices<E>& choices, Path... path) {
    if (info_) {
      nlohmann::json names = nlohmann::json::array();
      std::optional<std::string> def;
      const E& d = spec_detail::field_at(defaults_, path...);
      for (const auto& [n, e] : choices) {
        names.push_back(n);
        if (e == d && !def) def = n;
      }
      nlohmann::json s = {{"type", "string"}, {"enum", names}};
      if (def) s["default"] = *def;
      return ParamDoc(&add_schema(name, std::move(s)));
    }
    if (const nlohmann::json* v = value_of(name)) {
      bool found = false;
      for (const auto& [n, e] : choices) {
        if (v->is_string() && v->get<std::string>() == n) {
          spec_detail::field_at(options_, path...) = e;
          found = true;
        }
      }
      if (!found)
        problems_.push_back({"", "/" + name, "= " + spec_detail::describe_value(*v) + ". Not one of the choices"});
    }
    return ParamDoc(nullptr);
  }

  // A rule over several parameters: `ok(options)` must hold; `pointer` names the parameter to blame
  // ("/gate"), `constraint` says what was expected ("gate = 0 or gate >= 1").
  StageSpec& rule(std::string pointer, std::string constraint, std::function<bool(const Options&)> ok) {
    rules_.push_back({std::move(pointer), std::move(constraint), std::move(ok)});
    return *this;
  }

  bool has_rules() const { return !rules_.empty(); }
  const Options& options() const { return options_; }

  // The broken rules (check and configure modes), each with its pointer and a message in the
  // validator's form ("= 0.5. Violated constraint: ...").
  std::vector<ParamRuleViolation> rule_violations() const {
    std::vector<ParamRuleViolation> out;
    if (!problems_.empty()) return out;  // the values could not be read: the schema reports them
    for (const auto& r : rules_) {
      if (r.ok(options_)) continue;
      std::string value;
      if (params_) {
        const nlohmann::json::json_pointer p(r.pointer);
        if (params_->contains(p)) value = "= " + spec_detail::describe_value(params_->at(p)) + ". ";
      }
      out.push_back({r.pointer, value + "Violated constraint: " + r.constraint});
    }
    return out;
  }

  // Configure mode: throws InputError for values that could not be read or broken rules.
  void throw_if_invalid() const {
    std::vector<Problem> problems = problems_;
    for (auto& v : rule_violations()) problems.push_back({"", "/params" + v.pointer, v.message});
    if (problems.empty()) return;
    for (auto& p : problems) {
      if (!p.pointer.starts_with("/params")) p.pointer = "/params" + p.pointer;
      p.file = "node " + node_id_;
      p.message += " (stage " + name_ + ")";
    }
    throw InputError(std::move(problems));
  }

  // Describe mode: every rule must name a declared parameter.
  void check_declaration() const {
    if (!info_) return;
    if (info_->name.empty()) throw std::logic_error("a stage's declare() must call stage(name, summary)");
    for (const auto& r : rules_) {
      const std::string top = r.pointer.substr(
          1, r.pointer.find('/', 1) == std::string::npos ? std::string::npos : r.pointer.find('/', 1) - 1);
      if (!r.pointer.starts_with("/") || !info_->params_schema["properties"].contains(top))
        throw std::logic_error("stage " + info_->name + ": rule '" + r.constraint + "' names " + r.pointer +
                               ", which is not a declared parameter");
    }
  }

 private:
  struct Rule {
    std::string pointer, constraint;
    std::function<bool(const Options&)> ok;
  };

  template <typename H>
  StageSpec& add_input(H& port, PortSpec spec) {
    port.index_ = inputs_++;
    if (info_) info_->inputs.push_back(std::move(spec));
    return *this;
  }
  template <typename H>
  StageSpec& add_output(H& port, PortSpec spec) {
    port.index_ = outputs_++;
    if (info_) info_->outputs.push_back(std::move(spec));
    return *this;
  }
  nlohmann::json& add_schema(const std::string& name, nlohmann::json schema) {
    auto& props = info_->params_schema["properties"];
    if (props.contains(name))
      throw std::logic_error("stage " + info_->name + ": parameter '" + name + "' declared twice");
    props[name] = std::move(schema);
    return props[name];
  }
  const nlohmann::json* value_of(const std::string& name) const {
    if (!params_ || !params_->is_object()) return nullptr;
    const auto it = params_->find(name);
    return it == params_->end() ? nullptr : &*it;
  }

  SpecMode mode_;
  StageInfo* info_ = nullptr;
  const nlohmann::json* params_ = nullptr;
  std::string node_id_;
  std::string name_;
  Options defaults_{};
  Options options_{};
  std::vector<Rule> rules_;
  std::vector<Problem> problems_;
  std::size_t inputs_ = 0, outputs_ = 0;
};

// The base of a stage declared with StageSpec; see the top of this file.
template <typename Options = NoOptions>
class StageOf : public Stage {
 public:
  using OptionsType = Options;

  // Names the stage and binds its ports, parameters and rules; see StageSpec.
  virtual void declare(StageSpec<Options>& spec) = 0;
  // Called once before the first tick with the parameters read into Options.
  virtual void configure(const Options& options, const StageContext& context) {}

 private:
  void configure(const nlohmann::json& params, const StageContext& context) final {
    StageSpec<Options> spec(SpecMode::kConfigure, params, context.node_id);
    declare(spec);
    spec.throw_if_invalid();
    configure(spec.options(), context);
  }
};

// The StageInfo of a stage declared with StageSpec (what the registry and `rgbdflow plugins` see).
template <typename S>
StageInfo describe_stage() {
  using Options = typename S::OptionsType;
  StageInfo info("", "");
  {
    S stage;
    StageSpec<Options> spec(info);
    stage.declare(spec);
    spec.check_declaration();
    if (!spec.has_rules()) return info;
  }
  info.check_rules = [](const nlohmann::json& params) {
    S stage;
    StageSpec<Options> spec(SpecMode::kCheck, params);
    stage.declare(spec);
    return spec.rule_violations();
  };
  return info;
}

// The StageInfo of any stage class: declared with StageSpec, or a raw Stage with a static info().
template <typename S>
StageInfo stage_info_of() {
  if constexpr (requires { typename S::OptionsType; }) {
    return describe_stage<S>();
  } else {
    return S::info();
  }
}

}  // namespace rgbdflow

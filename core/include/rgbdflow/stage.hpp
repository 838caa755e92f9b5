// rgbdflow/stage.hpp: the stage SDK, what a plugin author writes.
//
// A stage is one step of a graph: a capture source, a per-pixel depth step, a filter, a sink.
//
// Contract
//   - A stage describes itself with a StageInfo: its name (`family.name`), a one-line summary, its
//     typed input and output ports, the JSON Schema of its parameters (types, defaults, ranges,
//     enums, descriptions), its cross-parameter rules and whether it is stateful. The same
//     description drives `rgbdflow plugins`, graph validation and `rgbdflow dot`. Stages derive
//     from StageOf<Options> (stage_spec.hpp), whose declare() produces the StageInfo and binds the
//     ports and parameters in one place; the raw form below (a static `StageInfo info()` and
//     ports by position) remains for the framework's own tests.
//   - configure(params, context) is called once, before the first tick, with the parameters
//     already validated against the schema and the rules and completed with their defaults.
//     Allocate buffers here. Throw InputError (or std::invalid_argument) for a configuration that
//     validation could not rule out (one that depends on the rig); the run does not start.
//   - process(io) is called once per tick with one message on every connected input port (for
//     a per-camera port, one per camera). It must emit exactly one message on every output port
//     (one per camera on a per-camera output), also when it has nothing to say: then it emits a
//     message whose `valid` flag is false, so that joins by tick downstream never starve.
//     Messages are immutable once emitted.
//   - finish() is called once after the last tick, also when the run was cancelled or stopped:
//     flush and close files here, so that everything written so far is complete.
//
// Threading
//   - A stateful stage (`stateful()` in its info) gets its ticks one at a time, in tick order.
//   - A stateless stage may be called concurrently for different ticks: process() must then only
//     read members set in configure().
//   - Sources (stages without inputs) are always run serially, in tick order.
//
// Failure
//   - An exception from process() cancels the run: the executor stops issuing ticks, drains the
//     ticks in flight without calling further stages on the failed tick, calls finish() on every
//     stage and reports the node, the stage and the tick. A node may instead be configured with
//     "on_error": "drop_tick" to skip the failing tick and go on (counted as a drop).
//
// Example: see docs/writing-a-stage.md and the stages in plugins/ (e.g. plugins/io/src/csv_stage.cpp).
#pragma once

#include <rgbdflow/error.hpp>
#include <rgbdflow/export.hpp>
#include <rgbdflow/message.hpp>
#include <rgbdflow/ports.hpp>
#include <rgbdflow/rig.hpp>

#include <nlohmann/json.hpp>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

namespace rgbdflow {

enum class PortMultiplicity : std::uint8_t {
  kSingle,     // one message per tick
  kPerCamera,  // one message per camera of the rig per tick; edges name the camera
};

struct PortSpec {
  std::string name;
  std::string type;  // a message kTypeName
  std::string description;
  PortMultiplicity multiplicity = PortMultiplicity::kSingle;
  bool optional = false;  // inputs only: may be left unconnected (then null)
  // Inputs only: the stage reads only regions of the message's images and accepts a message whose
  // images are computed on demand (a DepthFrame with `regions` and no bgr/xyz: the stage asks for
  // the pixels it needs). A producer whose every consumer reads regions may leave its full-frame
  // images out (StageContext::output_read_whole). Declared with StageSpec::region_input().
  bool reads_regions = false;
};

// How the graph uses one output port of a node: whether any edge leaves it, and whether every
// input it feeds reads regions only (PortSpec::reads_regions). Computed by the graph
// (output_uses() in graph.hpp) and handed to the stage in its StageContext.
struct OutputUse {
  bool connected = true;
  bool regions_only = false;  // connected, and every consumer reads regions only
};

// Builder for one parameter's JSON Schema, e.g. Param::number(0.6).exclusive_minimum(0).
class RGBDFLOW_API Param {
 public:
  static Param number(double default_value);
  static Param integer(std::int64_t default_value);
  static Param boolean(bool default_value);
  static Param string(std::string default_value);
  static Param string_enum(std::vector<std::string> values, std::string default_value);
  // An array of numbers with a default value.
  static Param number_array(std::vector<double> default_value);
  // Any JSON value validated by the given schema (objects, arrays of objects, ...).
  static Param schema(nlohmann::json schema);

  Param& minimum(double v);
  Param& maximum(double v);
  Param& exclusive_minimum(double v);
  Param& exclusive_maximum(double v);
  Param& describe(std::string text);
  // An input file or folder that must exist; relative values resolve against the graph's folder.
  Param& input_path();

  const nlohmann::json& json() const { return schema_; }

 private:
  nlohmann::json schema_;
};

// A broken rule that spans several parameters: where (a JSON pointer into the node's params, e.g.
// "/noise_update_ratio") and what was expected.
struct ParamRuleViolation {
  std::string pointer;
  std::string message;
};

struct RGBDFLOW_API StageInfo {
  std::string name;
  std::string summary;
  std::vector<PortSpec> inputs;
  std::vector<PortSpec> outputs;
  nlohmann::json params_schema = {
      {"type", "object"}, {"properties", nlohmann::json::object()}, {"additionalProperties", false}};
  bool is_stateful = false;
  // The stage works on one camera of the rig (its intrinsics, lens, depth model): a node of it that
  // is not per camera must name its camera ("camera") unless the rig has exactly one.
  bool needs_camera = false;
  // Cross-parameter rules, checked by graph validation (`rgbdflow validate`) after the schema,
  // on the parameters with their defaults filled in. Empty when the stage has none.
  std::function<std::vector<ParamRuleViolation>(const nlohmann::json& params)> check_rules;

  StageInfo(std::string stage_name, std::string one_line_summary);

  template <typename T>
  StageInfo& input(std::string port, std::string description = {}) {
    inputs.push_back({std::move(port), T::kTypeName, std::move(description)});
    return *this;
  }
  template <typename T>
  StageInfo& optional_input(std::string port, std::string description = {}) {
    inputs.push_back({std::move(port), T::kTypeName, std::move(description), PortMultiplicity::kSingle, true});
    return *this;
  }
  template <typename T>
  StageInfo& per_camera_input(std::string port, std::string description = {}) {
    inputs.push_back({std::move(port), T::kTypeName, std::move(description), PortMultiplicity::kPerCamera, true});
    return *this;
  }
  // An input of any message type (generic sinks).
  StageInfo& any_input(std::string port, std::string description = {}) {
    inputs.push_back({std::move(port), kAnyType, std::move(description)});
    return *this;
  }
  template <typename T>
  StageInfo& output(std::string port, std::string description = {}) {
    outputs.push_back({std::move(port), T::kTypeName, std::move(description)});
    return *this;
  }
  template <typename T>
  StageInfo& per_camera_output(std::string port, std::string description = {}) {
    outputs.push_back({std::move(port), T::kTypeName, std::move(description), PortMultiplicity::kPerCamera});
    return *this;
  }
  StageInfo& param(const std::string& name, const Param& p);
  StageInfo& stateful(bool value = true) {
    is_stateful = value;
    return *this;
  }
  StageInfo& camera_required(bool value = true) {
    needs_camera = value;
    return *this;
  }
  bool is_source() const { return inputs.empty(); }
  // Index of a port by name, or -1.
  int input_index(const std::string& port) const;
  int output_index(const std::string& port) const;
  // The parameter object with every default filled in (what configure() gets for "{}").
  nlohmann::json default_params() const;
  // JSON description (for `rgbdflow plugins --json`).
  nlohmann::json to_json() const;
};

// What a stage knows of where it runs.
struct RGBDFLOW_API StageContext {
  std::string node_id;               // expanded node id, e.g. "rf_k2"
  std::shared_ptr<const Rig> rig;    // never null (an empty rig when the graph has none)
  // The rig camera the node runs with: a per-camera node's camera; for a node that is not per
  // camera, the one it names ("camera") or the rig's only camera; else -1.
  int camera = -1;
  std::filesystem::path graph_dir;   // folder of the graph file
  std::filesystem::path output_dir;  // --out folder (created before configure)
  std::uint64_t max_ticks = 0;       // ticks requested for the run (0 = until the sources end)
  bool realtime = false;             // sources pace themselves to their frame rate
  // Set when the run is asked to stop (Ctrl-C, SIGTERM, SIGHUP); null outside a run. Appended
  // last, so the layout of the fields above is unchanged.
  const std::atomic<bool>* stop = nullptr;

  bool stop_requested() const { return stop != nullptr && stop->load(); }
  // Sleeps until `due` or until a stop is requested, whichever comes first (a stop is seen within
  // about 20 ms); false when it returned because of a stop. Every wait of a stage (pacing, a
  // capture device's frame) goes through this or polls stop_requested().
  bool sleep_until(std::chrono::steady_clock::time_point due) const;

  // Per output port, by position: how the graph uses it. Empty (a stage made by hand, a test):
  // every output counts as connected and read whole, so a stage produces everything.
  std::vector<OutputUse> outputs;

  // Whether any edge leaves the output port: a stage may skip the work of an unconnected output
  // (it must still emit a message on it every tick).
  bool output_connected(const port_detail::Handle& port) const;
  // Whether some consumer of the output reads its message whole: when false, the stage may leave
  // out the full-frame images that its consumers compute per region on demand.
  bool output_read_whole(const port_detail::Handle& port) const;

  const CameraSpec& camera_spec() const;  // throws when camera < 0
  // An absolute path for a parameter value: relative values resolve against graph_dir.
  std::filesystem::path resolve(const std::filesystem::path& p) const;
  // An absolute path for an output file: relative values resolve against output_dir.
  std::filesystem::path output_path(const std::filesystem::path& p) const;
};

// The inputs and outputs of one process() call, reached through the stage's port handles
// (ports.hpp). The graph checked every edge's message type before the run, so a handle's type is
// the type of the message it reads.
class RGBDFLOW_API StageIO {
 public:
  std::uint64_t tick() const { return tick_; }
  std::size_t camera_count() const { return camera_count_; }

  // The message on an input port (null when an optional port, or a camera of a per-camera port,
  // is unconnected).
  template <typename T>
  std::shared_ptr<const T> get(const Input<T>& port) const {
    return std::static_pointer_cast<const T>(raw_input(index_of(port), 0));
  }
  template <typename T>
  std::shared_ptr<const T> get(const PerCameraInput<T>& port, std::size_t camera) const {
    return std::static_pointer_cast<const T>(raw_input(index_of(port), camera));
  }
  const MessagePtr& get(const AnyInput& port) const { return raw_input(index_of(port), 0); }
  template <typename T>
  bool connected(const Input<T>& port) const {
    return connected(index_of(port), 0);
  }
  template <typename T>
  bool connected(const PerCameraInput<T>& port, std::size_t camera) const {
    return connected(index_of(port), camera);
  }

  // Emits the message of an output port for this tick (exactly once per port and camera).
  // The tick and camera header fields are set by emit().
  template <typename T, typename M>
  void emit(const Output<T>& port, std::shared_ptr<M> message) {
    static_assert(std::is_base_of_v<T, M>, "rgbdflow: emit(Output<T>, message) takes a std::shared_ptr<T>");
    emit(index_of(port), 0, std::shared_ptr<Message>(std::move(message)));
  }
  template <typename T, typename M>
  void emit(const PerCameraOutput<T>& port, std::size_t camera, std::shared_ptr<M> message) {
    static_assert(std::is_base_of_v<T, M>,
                  "rgbdflow: emit(PerCameraOutput<T>, camera, message) takes a std::shared_ptr<T>");
    emit(index_of(port), camera, std::shared_ptr<Message>(std::move(message)));
  }

  // By position, for stages written against the raw Stage interface (positions follow the order
  // of the stage's info()). Stages declared with StageSpec use the handles above.
  const MessagePtr& raw_input(std::size_t port, std::size_t camera = 0) const;
  // The message on an input port as T; a message of another type throws std::logic_error.
  template <typename T>
  std::shared_ptr<const T> input(std::size_t port, std::size_t camera = 0) const {
    const MessagePtr& m = raw_input(port, camera);
    if (m && m->type_name() != T::kTypeName) wrong_type(port, T::kTypeName, m->type_name());
    return std::static_pointer_cast<const T>(m);
  }
  bool connected(std::size_t port, std::size_t camera = 0) const;
  void emit(std::size_t port, std::shared_ptr<Message> message) { emit(port, 0, std::move(message)); }
  void emit(std::size_t port, std::size_t camera, std::shared_ptr<Message> message);

  // Set by the executor; stage code does not construct StageIO.
  struct Layout {
    std::vector<std::size_t> input_offset, output_offset;  // first slot of each port
    std::vector<bool> input_per_camera, output_per_camera;
    std::size_t input_slots = 0, output_slots = 0;
    int node_camera = -1;  // camera of a per-camera node instance, else -1

    // The slots of a stage's ports for a rig of `cameras` cameras.
    static Layout of(const StageInfo& info, std::size_t cameras, int node_camera);
  };
  StageIO(const Layout* layout, std::uint64_t tick, std::size_t camera_count, std::vector<MessagePtr>* inputs,
          std::vector<MessagePtr>* outputs)
      : layout_(layout), tick_(tick), camera_count_(camera_count), inputs_(inputs), outputs_(outputs) {}

 private:
  static std::size_t index_of(const port_detail::Handle& port) {
    if (!port.bound()) unbound_port();
    return port.index_;
  }
  [[noreturn]] static void unbound_port();
  [[noreturn]] static void wrong_type(std::size_t port, std::string_view want, std::string_view got);
  std::size_t input_slot(std::size_t port, std::size_t camera) const;
  std::size_t output_slot(std::size_t port, std::size_t camera) const;
  const Layout* layout_;
  std::uint64_t tick_;
  std::size_t camera_count_;
  std::vector<MessagePtr>* inputs_;
  std::vector<MessagePtr>* outputs_;
};

class RGBDFLOW_API Stage {
 public:
  virtual ~Stage();
  virtual void configure(const nlohmann::json& params, const StageContext& context) = 0;
  virtual void process(StageIO& io) = 0;
  virtual void finish() {}
  // Called once after every stage of the graph is configured and before the first tick, stages
  // in parallel on the executor's threads: a stage makes here what its first tick would otherwise
  // make (buffers of the frame size, touched; one-time tables of the libraries it calls), so that
  // the first tick costs what the next ones do and a real-time run's first outputs are not late.
  // It must not change what the stage computes or emits. Default: nothing.
  virtual void warm_up() {}
  // Sources: how many ticks they can deliver (playback of a recording), or nullopt (live,
  // simulator: as many as asked).
  virtual std::optional<std::uint64_t> frames_available() const { return std::nullopt; }
  // Sources: false once the stream has ended (live device unplugged, end of file); checked
  // before each tick is issued.
  virtual bool more() const { return true; }
};

}  // namespace rgbdflow

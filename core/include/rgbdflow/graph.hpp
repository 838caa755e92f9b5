// rgbdflow/graph.hpp: graph files (docs/graph-format.md), their expansion and validation.
//
// A graph file names its nodes (id, stage, params), its edges and the rig it runs on. Nodes and
// edges under "per_camera" are written once and instantiated for each camera of the rig, with
// ${camera} (the camera id) and ${camera_index} substituted in ids, edge ends and string
// parameters; a top-level "cameras" restricts that expansion to the cameras a host owns, and the
// string "${cameras}" in a parameter becomes the list of those camera ids. A graph may "extends"
// another and override parts of it; "--set node.param=value"
// and "--set node.stage=name" override on the command line. Graph files are JSON with comments
// (`//` to the end of the line and `/* ... */`).
//
// load_graph() checks everything before anything runs and reports every problem at once
// (InputError): JSON syntax (file:line:column), unknown fields, unknown stages (with the nearest
// known name), parameter errors (JSON pointer, value, violated rule, stage and node), unknown
// nodes and ports, type mismatches between the two ends of an edge, inputs connected twice,
// required inputs left unconnected, cycles, duplicate node ids and missing files.
#pragma once

#include <rgbdflow/export.hpp>
#include <rgbdflow/registry.hpp>
#include <rgbdflow/rig.hpp>
#include <rgbdflow/stage.hpp>

#include <nlohmann/json.hpp>

#include <cstdint>
#include <filesystem>
#include <iosfwd>
#include <map>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace rgbdflow {

// Where something was written: the file (as the user named it) and the JSON pointer in it.
struct Origin {
  std::string file;
  std::string pointer;
};

struct NodeSpec {
  std::string id;  // may contain ${camera} (per-camera nodes must)
  std::string stage;
  nlohmann::json params = nlohmann::json::object();
  std::string on_error = "cancel";  // or "drop_tick"
  bool per_camera = false;
  std::string camera;                           // "camera": the rig camera of a node outside per_camera
  Origin camera_origin;                         // where "camera" was set
  Origin origin;                                // the node object that defined it
  Origin stage_origin;                          // where its stage was last set
  std::map<std::string, Origin> param_origins;  // per top-level parameter
};

struct EdgeSpec {
  std::string from, to;  // "node.port" or "node.port[camera]"
  bool per_camera = false;
  Origin origin;
};

// A graph file after "extends" is resolved (nothing expanded or validated against stages yet).
struct GraphDocument {
  std::filesystem::path file;  // absolute
  std::string label;           // as the user named it, for messages
  std::string description;
  std::optional<std::filesystem::path> rig;  // absolute
  Origin rig_origin;
  std::optional<std::uint64_t> frames;  // default tick count
  std::size_t in_flight = 4;            // ticks in the graph at once
  // "cameras": the rig cameras this graph runs (camera ownership of a distributed rig: the
  // per_camera section is instantiated for these only; the rig stays whole, so camera indices
  // and extrinsics do not change). nullopt: every camera of the rig.
  std::optional<std::vector<std::string>> cameras;
  Origin cameras_origin;  // "/cameras" in a file, "--set cameras" on the command line
  std::vector<NodeSpec> nodes;
  std::vector<EdgeSpec> edges;
  std::vector<std::pair<std::string, nlohmann::json>> sets;  // "node.key" = value, in order
  std::vector<Origin> set_origins;
};

// Which cameras of the rig a node or an edge end stands for:
//   none()   a node instantiated once, or a port that is not per-camera;
//   one(i)   camera i of the rig (a per-camera node's copy, or a per-camera port with its camera
//            named: "sim.frames[k2]", or implied inside "per_camera");
//   all()    every camera, element-wise: two per-camera ports joined without naming a camera.
class CameraScope {
 public:
  enum class Kind : std::uint8_t { kNone, kOne, kAll };

  constexpr CameraScope() = default;  // none()
  static constexpr CameraScope none() { return {}; }
  static constexpr CameraScope one(std::size_t index) { return CameraScope(Kind::kOne, index); }
  static constexpr CameraScope all() { return CameraScope(Kind::kAll, 0); }

  constexpr Kind kind() const { return kind_; }
  constexpr bool is_none() const { return kind_ == Kind::kNone; }
  constexpr bool is_one() const { return kind_ == Kind::kOne; }
  constexpr bool is_all() const { return kind_ == Kind::kAll; }
  // The camera index of one(i); throws std::logic_error for none() and all().
  std::size_t index() const {
    if (kind_ != Kind::kOne) throw std::logic_error("CameraScope::index() of a scope that is not one camera");
    return index_;
  }
  // The camera index of one(i), else `otherwise` (StageContext::camera takes -1 for "no camera").
  constexpr int index_or(int otherwise) const { return kind_ == Kind::kOne ? static_cast<int>(index_) : otherwise; }

  constexpr bool operator==(const CameraScope&) const = default;

 private:
  constexpr CameraScope(Kind kind, std::size_t index) : kind_(kind), index_(index) {}
  Kind kind_ = Kind::kNone;
  std::size_t index_ = 0;
};
// "none", "all", "camera 2".
RGBDFLOW_API std::ostream& operator<<(std::ostream& os, CameraScope scope);

// One node of the expanded graph.
struct GraphNode {
  std::string id;           // expanded
  std::string template_id;  // as written (with ${camera})
  std::string stage;
  const StageInfo* info = nullptr;
  nlohmann::json params;  // validated, defaults filled, input paths absolute
  CameraScope camera;     // one(i) for camera i's copy of a per-camera node, else none()
  // The rig camera a node that is not per camera runs with (StageContext::camera): the one it
  // names, or the rig's only camera; -1 when neither (a stage that needs a camera is then refused).
  int rig_camera = -1;
  std::string named_camera;  // its "camera" as written (empty: none)
  Origin camera_origin;
  std::string on_error = "cancel";
  Origin origin;
  StageIO::Layout layout;
  std::filesystem::path graph_dir;  // folder of the file that defined the node
};

struct GraphEdge {
  std::size_t from_node = 0, from_slot = 0;
  std::size_t to_node = 0, to_slot = 0;
  std::string from_label, to_label;  // "sim.frames[k0]"
};

struct RGBDFLOW_API Graph {
  GraphDocument doc;
  std::shared_ptr<const Rig> rig;  // never null
  std::vector<GraphNode> nodes;    // in topological order (sources first)
  std::vector<GraphEdge> edges;
  std::vector<std::size_t> cameras;  // the rig cameras the graph runs (its "cameras"; all by default), rig order

  int find(const std::string& id) const;  // node index or -1
};

// How the graph uses each output port of node `node` (by port position): connected when an edge
// leaves it, regions_only when every input it feeds reads regions only (PortSpec::reads_regions).
// The executor hands these to the stage (StageContext::outputs), so a stage can skip the work of
// an unconnected output or leave out full-frame images nobody reads whole.
RGBDFLOW_API std::vector<OutputUse> output_uses(const Graph& g, std::size_t node);

// Reads a graph file and everything it extends. Throws InputError.
RGBDFLOW_API GraphDocument load_graph_document(const std::filesystem::path& file);
// Adds command-line overrides ("node.param=value", "node.stage=name"); values are JSON when they
// parse as JSON, else strings. "cameras=[...]" replaces the document's "cameras" (a JSON array of
// camera ids, or the ids separated by commas, brackets optional: "cameras=k0,k1").
RGBDFLOW_API void add_overrides(GraphDocument& doc, const std::vector<std::string>& sets);
// Expands and validates a document against the registry. Throws InputError listing every problem.
// It runs the phases declared in core/src/graph_phases.hpp: the rig, the overrides, the node
// instances per camera (overrides, stages, parameters, slot layouts), the edges (ports, types,
// cameras), the connections, and the topology (sources, cycles, topological order).
RGBDFLOW_API Graph build_graph(GraphDocument doc, const Registry& registry);
// load_graph_document + add_overrides + build_graph.
RGBDFLOW_API Graph load_graph(const std::filesystem::path& file, const std::vector<std::string>& sets,
                              const Registry& registry);

// Validates one node's parameters against its stage's schema (used by build_graph and the stage
// test runner). Returns the parameters with defaults filled in; appends problems.
RGBDFLOW_API nlohmann::json validate_params(const StageInfo& info, const nlohmann::json& params,
                                            const std::string& node_id,
                                            const std::map<std::string, Origin>& param_origins,
                                            const Origin& node_origin, std::vector<Problem>& problems);

// Graphviz DOT of the expanded graph; with `stats` (executor JSON), nodes show count and p50.
RGBDFLOW_API std::string to_dot(const Graph& g, const nlohmann::json* stats = nullptr);

}  // namespace rgbdflow

// The phases of build_graph() (core/src/graph.cpp), in the order it runs them. Internal to the
// core library (not installed); exported so that tests/core/graph_phases_test.cpp can test each.
//
// Every phase appends what is wrong to `problems` (file, JSON pointer, message) and goes on with
// what it can, so that one run reports every problem of a graph. Messages and their order are
// those that `rgbdflow validate` prints (docs/graph-format.md, "Validation").
#pragma once

#include <rgbdflow/graph.hpp>

#include <nlohmann/json.hpp>

#include <cstddef>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <utility>
#include <vector>

namespace rgbdflow::detail {

// ${camera} -> camera id and ${camera_index} -> index, in a string and in every string inside a
// JSON value.
RGBDFLOW_API std::string substitute_camera(std::string s, const std::string& camera, std::size_t index);
RGBDFLOW_API nlohmann::json substitute_camera(const nlohmann::json& j, const std::string& camera, std::size_t index);
// Every string of a JSON value that is exactly "${cameras}" -> the array of `ids` (the cameras the
// graph runs), e.g. {"cameras": "${cameras}"} -> {"cameras": ["k0", "k1"]}.
RGBDFLOW_API nlohmann::json substitute_cameras(const nlohmann::json& j, const std::vector<std::string>& ids);

// 1. The rig the document names, loaded; an empty rig when it names none or when it cannot be
//    loaded. Problems: the rig file is missing or invalid; the document has per-camera nodes but
//    names no rig.
RGBDFLOW_API std::shared_ptr<const Rig> load_document_rig(const GraphDocument& doc, std::vector<Problem>& problems);

// 1b. The rig cameras the graph runs, as rig indices in rig order: the document's "cameras", or
//     every camera of the rig when it has none. Problems (the camera is then left out): an id
//     that is not in the rig (with the nearest id), an id listed twice, an empty list, "cameras"
//     in a graph without a rig.
RGBDFLOW_API std::vector<std::size_t> select_cameras(const GraphDocument& doc, const Rig& rig,
                                                     std::vector<Problem>& problems);
// The ids of those cameras, in that order.
RGBDFLOW_API std::vector<std::string> camera_ids(const Rig& rig, const std::vector<std::size_t>& cameras);

// One "set" entry (the file's "set" or --set): `node` is a template id ("rf_${camera}") or an
// expanded id ("rf_k2"); `key` is "stage", "on_error", "param" or "param.field.sub".
struct Override {
  std::string node, key;
  nlohmann::json value;
  Origin origin;
};
// 2. The document's "set" entries, in order, split at the first '.'. Problems: a key without '.'
//    (that entry is left out).
RGBDFLOW_API std::vector<Override> parse_overrides(const GraphDocument& doc, std::vector<Problem>& problems);

// A node of the expanded graph before its stage is resolved.
struct NodeInstance {
  GraphNode node;                               // id, template_id, camera, stage, on_error, origin, graph_dir
  nlohmann::json params;                        // as written, ${camera} substituted; no defaults yet
  std::map<std::string, Origin> param_origins;  // per top-level parameter (spec's, then overrides')
  Origin stage_origin;                          // where the stage was last set
};
// One copy of an edge: a per-camera edge has one copy per camera, with `camera` = one(i) and its
// ends substituted; any other edge has one copy, with `camera` = none().
struct EdgeInstance {
  std::string from, to;  // "node.port" or "node.port[camera]"
  CameraScope camera;
  std::size_t spec_index = 0;  // the edge spec this is a copy of
  Origin origin;
};
// 3. Expansion per camera. Nodes and edges that are not per-camera come out once, as written;
//    per-camera ones once per camera of `cameras` (select_cameras; null: every camera of the
//    rig), in rig order, with ${camera} and ${camera_index} (the rig index, whatever cameras are
//    selected) substituted in ids, edge ends and string parameters. "${cameras}" in any node's
//    parameters becomes the selected cameras' ids (substitute_cameras). The order is the specs'
//    (each spec's copies together). Nothing is checked here.
RGBDFLOW_API std::vector<NodeInstance> expand_per_camera(const std::vector<NodeSpec>& nodes, const Rig& rig,
                                                         const std::vector<std::size_t>* cameras = nullptr);
RGBDFLOW_API std::vector<EdgeInstance> expand_per_camera(const std::vector<EdgeSpec>& edges, const Rig& rig,
                                                         const std::vector<std::size_t>* cameras = nullptr);

// 4. Applies, in order, the overrides whose `node` is the instance's template id or expanded id:
//    "stage" swaps the stage, "on_error" sets the policy, "param=null" removes a parameter,
//    "param=v" sets it and "param.a.b=v" sets a field inside it; each parameter override becomes
//    that parameter's origin. Problems (the override is then left out): a stage that is not a
//    string, an on_error other than "cancel" and "drop_tick", a field set inside a parameter
//    whose value has no fields (a number, a string, a boolean).
RGBDFLOW_API void apply_overrides(NodeInstance& instance, const std::vector<Override>& overrides,
                                  std::vector<Problem>& problems);

// 5. The stage from the registry, the parameters validated (validate_params: schema, then the
//    stage's cross-parameter rules) with defaults filled in and ${camera} substituted in them,
//    and input-path parameters made absolute (against the file that set them, or the current
//    folder for --set). Returns the node; `info` is null when the stage is unknown. Problems: an
//    unknown stage (with the nearest name), every parameter problem, input files that do not
//    exist.
RGBDFLOW_API GraphNode resolve_stage_and_params(NodeInstance instance, const Registry& registry, const Rig& rig,
                                                std::vector<Problem>& problems);

// 6. The slots of a node's ports: one per single port, one per camera per per-camera port, in
//    port order (inputs and outputs apart); node_camera is the node's camera index or -1.
RGBDFLOW_API StageIO::Layout compute_layout(const StageInfo& info, CameraScope node_camera, std::size_t cameras);

// 3-6 for every instance, in order: overrides, a unique id (a second instance with an id already
// taken is reported and left out), stage and parameters, layout (when the stage is known).
RGBDFLOW_API std::vector<GraphNode> resolve_nodes(std::vector<NodeInstance> instances,
                                                  const std::vector<Override>& overrides, const Registry& registry,
                                                  const Rig& rig, std::vector<Problem>& problems);

// 6b. The rig camera of each node that is not per camera (GraphNode::rig_camera): the one its
//     "camera" names, else the rig's only camera, else none. Problems: a "camera" that is not in
//     the rig (with the nearest id); a node whose stage needs a camera (StageInfo::needs_camera)
//     and has none: the rig has several cameras and the node names none, or the graph has no rig
//     (not reported again when `rig_reported`: the rig's own problem was).
RGBDFLOW_API void assign_node_cameras(std::vector<GraphNode>& nodes, const Rig& rig, bool rig_reported,
                                      std::vector<Problem>& problems);

// 7. Problems: each override that names no node of the graph (by template or expanded id).
RGBDFLOW_API void check_overrides_used(const std::vector<Override>& overrides, const std::vector<GraphNode>& nodes,
                                       std::vector<Problem>& problems);

// One end of an edge as written: "node.port" or "node.port[camera]".
struct Endpoint {
  std::string node, port, camera;  // camera: "" when none is given
  bool has_camera = false;
};
RGBDFLOW_API std::optional<Endpoint> parse_endpoint(const std::string& s);

// The cameras that one edge end stands for: none() for a port that is not per-camera; for a
// per-camera port the camera named in brackets, else the edge copy's camera (inside
// "per_camera"), else all(). nullopt after a problem: a camera named on a port that is not
// per-camera, or a camera that is not in the rig. `side` is "from" or "to" (for the pointer).
RGBDFLOW_API std::optional<CameraScope> endpoint_camera(const Endpoint& end, const PortSpec& port,
                                                        const EdgeInstance& edge, const Rig& rig,
                                                        const std::string& side, std::vector<Problem>& problems);

// The (from, to) camera pairs that one edge connects: all() on both ends pairs camera i with
// camera i for every camera of `cameras` (null: every camera of the rig); otherwise the one pair
// as given. nullopt when only one end is all() (a per-camera port needs its camera named; the
// problem is appended).
RGBDFLOW_API std::optional<std::vector<std::pair<CameraScope, CameraScope>>> camera_pairs(
    CameraScope from, CameraScope to, const EdgeInstance& edge, const Rig& rig, std::vector<Problem>& problems,
    const std::vector<std::size_t>* cameras = nullptr);

struct ResolvedEdges {
  std::vector<GraphEdge> edges;  // slot to slot, in the order of the edge instances
  std::map<std::pair<std::size_t, std::size_t>, std::string> input_taken;  // (node, input slot) -> edge origin
  std::set<std::pair<std::string, std::string>> attempted;                 // (node, input port) named by any edge
};
// 8. Every edge instance to slot-level edges: ends parsed, nodes and ports found, types equal
//    (or the input takes any type), cameras of both ends (endpoint_camera, camera_pairs). An
//    input slot connected a second time is reported and that connection left out. After a problem
//    the remaining copies of the same edge spec are skipped, so a per-camera edge reports once.
//    An edge copy touching a node whose stage is unknown (reported already) is left out silently;
//    the spec's other copies are still resolved. `cameras` as for camera_pairs.
RGBDFLOW_API ResolvedEdges resolve_edges(const std::vector<EdgeInstance>& edges, const std::vector<GraphNode>& nodes,
                                         const Rig& rig, std::vector<Problem>& problems,
                                         const std::vector<std::size_t>* cameras = nullptr);

// 9. Problems: every required input (not optional, not per-camera) of a node with a known stage
//    that no edge connects, unless some edge named it and failed (reported already).
RGBDFLOW_API void check_connections(const std::vector<GraphNode>& nodes, const ResolvedEdges& resolved,
                                    std::vector<Problem>& problems);

// 10. For a graph whose stages are all known: a topological order of its nodes (sources first;
//     Kahn's algorithm, ties in node order). nullopt with a problem against `label` when there is
//     no source node or when there is a cycle (one cycle named: "a -> b -> a").
RGBDFLOW_API std::optional<std::vector<std::size_t>> check_topology(const std::vector<GraphNode>& nodes,
                                                                    const std::vector<GraphEdge>& edges,
                                                                    const std::string& label,
                                                                    std::vector<Problem>& problems);
// Reorders the nodes into `order` (a permutation: order[k] is the node that goes to position k)
// and renumbers the edges' ends.
RGBDFLOW_API void reorder_nodes(std::vector<GraphNode>& nodes, std::vector<GraphEdge>& edges,
                                const std::vector<std::size_t>& order);

}  // namespace rgbdflow::detail

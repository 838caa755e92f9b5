#include <rgbdflow/graph.hpp>

#include "graph_phases.hpp"
#include "json_util.hpp"

#include <rgbdflow/json_file.hpp>

#include <fmt/format.h>
#include <valijson/adapters/nlohmann_json_adapter.hpp>
#include <valijson/schema.hpp>
#include <valijson/schema_parser.hpp>
#include <valijson/validator.hpp>

#include <algorithm>
#include <functional>
#include <optional>
#include <ostream>
#include <regex>
#include <set>
#include <sstream>

namespace rgbdflow {

namespace fs = std::filesystem;
using detail::nearest_name;
using detail::short_dump;
using nlohmann::json;

int Graph::find(const std::string& id) const {
  for (std::size_t i = 0; i < nodes.size(); ++i)
    if (nodes[i].id == id) return static_cast<int>(i);
  return -1;
}

namespace {

// The port of a slot: the last port whose first slot is at or before it.
std::size_t port_of_slot(const std::vector<std::size_t>& offsets, std::size_t slot) {
  std::size_t port = 0;
  for (std::size_t p = 0; p < offsets.size(); ++p)
    if (offsets[p] <= slot) port = p;
  return port;
}

}  // namespace

std::vector<OutputUse> output_uses(const Graph& g, std::size_t node) {
  const GraphNode& n = g.nodes.at(node);
  std::vector<OutputUse> uses(n.info->outputs.size(), OutputUse{false, false});
  std::vector<bool> whole(uses.size(), false);
  for (const auto& e : g.edges) {
    if (e.from_node != node) continue;
    const std::size_t port = port_of_slot(n.layout.output_offset, e.from_slot);
    const GraphNode& to = g.nodes[e.to_node];
    const PortSpec& in = to.info->inputs[port_of_slot(to.layout.input_offset, e.to_slot)];
    uses[port].connected = true;
    if (!in.reads_regions) whole[port] = true;
  }
  for (std::size_t p = 0; p < uses.size(); ++p) uses[p].regions_only = uses[p].connected && !whole[p];
  return uses;
}

namespace {

const std::vector<std::string> kTopLevelKeys = {"description", "extends", "rig",   "cameras",    "frames",
                                                "in_flight",   "nodes",   "edges", "per_camera", "set"};
const std::vector<std::string> kNodeKeys = {"id", "stage", "params", "on_error", "camera", "remove"};

std::string did_you_mean(const std::string& name, const std::vector<std::string>& candidates) {
  const std::string n = nearest_name(name, candidates);
  return n.empty() ? std::string{} : fmt::format("; did you mean '{}'?", n);
}

// An override (a graph file's "set" entry, "/set/node.key", or "--set node.key") points at
// itself; a node origin is the node object, and what it sets lies below it ("/params/theta").
bool is_override(const Origin& o) { return o.pointer.starts_with("--set") || o.pointer.starts_with("/set/"); }
std::string pointer_below(const Origin& o, const std::string& sub) {
  return is_override(o) ? o.pointer : o.pointer + sub;
}

// A "cameras" value: an array of camera id strings. A string is read as ids separated by commas
// (brackets and spaces optional), for --set cameras=k0,k1. nullopt when it is neither.
std::optional<std::vector<std::string>> camera_list(const json& v) {
  std::vector<std::string> ids;
  if (v.is_string()) {
    std::string text = v.get<std::string>();
    if (text.size() >= 2 && text.front() == '[' && text.back() == ']') text = text.substr(1, text.size() - 2);
    std::string id;
    std::stringstream in(text);
    while (std::getline(in, id, ',')) {
      id.erase(0, id.find_first_not_of(" \t\"'"));
      id.erase(id.find_last_not_of(" \t\"'") + 1);
      if (id.empty()) return std::nullopt;
      ids.push_back(id);
    }
    return ids;
  }
  if (!v.is_array()) return std::nullopt;
  for (const auto& x : v) {
    if (!x.is_string() || x.get<std::string>().empty()) return std::nullopt;
    ids.push_back(x);
  }
  return ids;
}

std::string format_value(const json& v) {
  if (v.is_number_float()) return fmt::format("{}", v.get<double>());
  return short_dump(v);
}

// ---------------------------------------------------------------------------------------------
// Reading one file (and what it extends).

struct Loader {
  std::vector<Problem> problems;
  std::vector<fs::path> stack;  // extends chain, for cycle detection
  // Each level of "extends" is one recursion of load(): a bound keeps a generated chain of
  // thousands of files from overflowing the stack (SIGSEGV); real graphs use one or two levels.
  static constexpr std::size_t kMaxExtendsDepth = 64;

  void problem(const std::string& file, const std::string& pointer, std::string message) {
    problems.push_back({file, pointer, std::move(message)});
  }

  static std::string label_for(const fs::path& p) {
    std::error_code ec;
    const fs::path rel = fs::relative(p, fs::current_path(ec), ec);
    if (!ec && !rel.empty() && rel.native().find("..") != 0) return rel.string();
    return p.string();
  }

  NodeSpec* find_node(GraphDocument& doc, const std::string& id) {
    for (auto& n : doc.nodes)
      if (n.id == id) return &n;
    return nullptr;
  }

  void read_nodes(GraphDocument& doc, const json& arr, const std::string& label, const std::string& base,
                  bool per_camera, std::map<std::string, std::string>& ids_in_file) {
    if (!arr.is_array()) {
      problem(label, base, "expected an array of nodes, got " + short_dump(arr));
      return;
    }
    for (std::size_t i = 0; i < arr.size(); ++i) {
      const std::string ptr = fmt::format("{}/{}", base, i);
      const json& n = arr[i];
      if (!n.is_object()) {
        problem(label, ptr, "expected a node object {\"id\": ..., \"stage\": ..., \"params\": {...}}");
        continue;
      }
      for (const auto& [k, v] : n.items())
        if (std::find(kNodeKeys.begin(), kNodeKeys.end(), k) == kNodeKeys.end())
          problem(label, ptr + "/" + k, fmt::format("unknown node field '{}'{}", k, did_you_mean(k, kNodeKeys)));
      if (!n.contains("id") || !n["id"].is_string() || n["id"].get<std::string>().empty()) {
        problem(label, ptr + "/id", "every node needs a non-empty string \"id\"");
        continue;
      }
      const std::string id = n["id"];
      if (auto it = ids_in_file.find(id); it != ids_in_file.end()) {
        problem(label, ptr + "/id", fmt::format("duplicate node id '{}' (first defined at {})", id, it->second));
        continue;
      }
      ids_in_file[id] = ptr;
      if (per_camera && id.find("${camera}") == std::string::npos && id.find("${camera_index}") == std::string::npos)
        problem(label, ptr + "/id",
                fmt::format(
                    "per-camera node id '{}' must contain ${{camera}} so that each camera's copy has its own id", id));
      if (n.contains("remove") && n["remove"] == true) {
        remove_node(doc, id, label, ptr);
        continue;
      }
      NodeSpec* spec = find_node(doc, id);
      const bool is_new = spec == nullptr;
      if (is_new) {
        doc.nodes.push_back({});
        spec = &doc.nodes.back();
        spec->id = id;
        spec->per_camera = per_camera;
        spec->origin = {label, ptr};
      } else if (spec->per_camera != per_camera) {
        problem(label, ptr + "/id",
                fmt::format("node '{}' is {} in the graph it extends", id,
                            spec->per_camera ? "per-camera" : "not per-camera"));
        continue;
      }
      merge_node(*spec, n, is_new, label, ptr);
    }
  }

  // {"id": ..., "remove": true}: the node and every edge that touches it go.
  void remove_node(GraphDocument& doc, const std::string& id, const std::string& label, const std::string& ptr) {
    auto& v = doc.nodes;
    const auto before = v.size();
    v.erase(std::remove_if(v.begin(), v.end(), [&](const NodeSpec& s) { return s.id == id; }), v.end());
    if (v.size() == before) problem(label, ptr + "/id", fmt::format("cannot remove node '{}': no such node", id));
    auto touches = [&](const EdgeSpec& e) { return e.from.rfind(id + ".", 0) == 0 || e.to.rfind(id + ".", 0) == 0; };
    doc.edges.erase(std::remove_if(doc.edges.begin(), doc.edges.end(), touches), doc.edges.end());
  }

  // A node object's stage, params and on_error into its spec (new, or the one it extends).
  void merge_node(NodeSpec& spec, const json& n, bool is_new, const std::string& label, const std::string& ptr) {
    if (n.contains("stage")) {
      if (!n["stage"].is_string()) {
        problem(label, ptr + "/stage", "expected a stage name string, got " + short_dump(n["stage"]));
      } else {
        spec.stage = n["stage"];
        spec.stage_origin = {label, ptr};
      }
    } else if (is_new) {
      problem(label, ptr, fmt::format("node '{}' has no \"stage\"", spec.id));
    }
    if (n.contains("params")) {
      if (!n["params"].is_object()) {
        problem(label, ptr + "/params", "expected an object of parameters, got " + short_dump(n["params"]));
      } else {
        for (const auto& [k, v] : n["params"].items()) {
          if (v.is_null()) {  // merge-patch style: null removes an inherited parameter
            spec.params.erase(k);
            spec.param_origins.erase(k);
            continue;
          }
          spec.params[k] = v;
          spec.param_origins[k] = {label, ptr};
        }
      }
    }
    if (n.contains("on_error")) {
      if (n["on_error"] != "cancel" && n["on_error"] != "drop_tick")
        problem(label, ptr + "/on_error", "= " + short_dump(n["on_error"]) + ". Expected \"cancel\" or \"drop_tick\"");
      else
        spec.on_error = n["on_error"];
    }
    if (n.contains("camera")) {
      if (spec.per_camera)
        problem(label, ptr + "/camera",
                "a per-camera node runs on each camera of the rig; \"camera\" names the camera of a node outside "
                "per_camera");
      else if (!n["camera"].is_string() || n["camera"].get<std::string>().empty())
        problem(label, ptr + "/camera", "expected the id of a rig camera (a string), got " + short_dump(n["camera"]));
      else {
        spec.camera = n["camera"];
        spec.camera_origin = {label, ptr + "/camera"};
      }
    }
  }

  void read_edges(GraphDocument& doc, const json& arr, const std::string& label, const std::string& base,
                  bool per_camera) {
    if (!arr.is_array()) {
      problem(label, base, "expected an array of edges, got " + short_dump(arr));
      return;
    }
    static const std::regex kArrow(R"(^\s*(\S+)\s*->\s*(\S+)\s*$)");
    for (std::size_t i = 0; i < arr.size(); ++i) {
      const std::string ptr = fmt::format("{}/{}", base, i);
      const json& e = arr[i];
      EdgeSpec spec;
      spec.per_camera = per_camera;
      spec.origin = {label, ptr};
      std::smatch m;
      std::string text;
      if (e.is_string() && std::regex_match(text = e.get<std::string>(), m, kArrow)) {
        spec.from = m[1];
        spec.to = m[2];
      } else if (e.is_object() && e.contains("from") && e.contains("to") && e["from"].is_string() &&
                 e["to"].is_string()) {
        spec.from = e["from"];
        spec.to = e["to"];
      } else {
        problem(
            label, ptr,
            "expected an edge \"node.port -> node.port\" or {\"from\": \"node.port\", \"to\": \"node.port\"}, got " +
                short_dump(e));
        continue;
      }
      doc.edges.push_back(std::move(spec));
    }
  }

  void load(GraphDocument& doc, const fs::path& file_in, bool is_root) {
    const fs::path file = fs::absolute(file_in).lexically_normal();
    const std::string label = label_for(file);
    if (std::find(stack.begin(), stack.end(), file) != stack.end()) {
      problem(label, "/extends", "circular \"extends\": the file extends itself");
      return;
    }
    json j;
    try {
      j = detail::read_json_file(file);
    } catch (const InputError& e) {
      for (auto p : e.problems()) {
        if (p.file == file.string())
          p.file = label;
        else if (p.file.rfind(file.string() + ":", 0) == 0)
          p.file = label + p.file.substr(file.string().size());
        problems.push_back(p);
      }
      return;
    }
    if (!j.is_object()) {
      problem(label, "", "a graph file must be a JSON object");
      return;
    }
    stack.push_back(file);
    const fs::path dir = file.parent_path();
    for (const auto& [k, v] : j.items())
      if (std::find(kTopLevelKeys.begin(), kTopLevelKeys.end(), k) == kTopLevelKeys.end())
        problem(label, "/" + k, fmt::format("unknown field '{}'{}", k, did_you_mean(k, kTopLevelKeys)));
    if (j.contains("extends")) {
      if (!j["extends"].is_string()) {
        problem(label, "/extends", "expected a file name, got " + short_dump(j["extends"]));
      } else {
        const fs::path parent = dir / j["extends"].get<std::string>();
        if (!fs::exists(parent))
          problem(label, "/extends", fmt::format("file not found: {}", parent.lexically_normal().string()));
        else if (stack.size() >= kMaxExtendsDepth)
          problem(label, "/extends",
                  fmt::format("an \"extends\" chain deeper than {} files (a generated chain?)", kMaxExtendsDepth));
        else
          load(doc, parent, false);
      }
    }
    if (is_root) {
      doc.file = file;
      doc.label = label;
    }
    if (j.contains("description") && j["description"].is_string()) doc.description = j["description"];
    if (j.contains("rig")) {
      if (!j["rig"].is_string()) {
        problem(label, "/rig", "expected a rig file name, got " + short_dump(j["rig"]));
      } else {
        doc.rig = (dir / j["rig"].get<std::string>()).lexically_normal();
        doc.rig_origin = {label, "/rig"};
      }
    }
    if (j.contains("cameras")) {
      const auto ids = j["cameras"].is_array() ? camera_list(j["cameras"]) : std::nullopt;
      if (!ids) {
        problem(
            label, "/cameras",
            "= " + short_dump(j["cameras"]) + ". Expected an array of camera ids of the rig, e.g. [\"k0\", \"k1\"]");
      } else {
        doc.cameras = *ids;
        doc.cameras_origin = {label, "/cameras"};
      }
    }
    if (j.contains("frames")) {
      if (!j["frames"].is_number_unsigned())
        problem(label, "/frames", "= " + short_dump(j["frames"]) + ". Expected an integer >= 0");
      else
        doc.frames = j["frames"].get<std::uint64_t>();
    }
    if (j.contains("in_flight")) {
      if (!j["in_flight"].is_number_unsigned() || j["in_flight"].get<std::uint64_t>() < 1 ||
          j["in_flight"].get<std::uint64_t>() > 256)
        problem(label, "/in_flight", "= " + short_dump(j["in_flight"]) + ". Expected an integer in [1, 256]");
      else
        doc.in_flight = j["in_flight"].get<std::size_t>();
    }
    std::map<std::string, std::string> ids_in_file;
    if (j.contains("nodes")) read_nodes(doc, j["nodes"], label, "/nodes", false, ids_in_file);
    if (j.contains("per_camera")) {
      const json& pc = j["per_camera"];
      if (!pc.is_object()) {
        problem(label, "/per_camera", "expected an object {\"nodes\": [...], \"edges\": [...]}");
      } else {
        for (const auto& [k, v] : pc.items())
          if (k != "nodes" && k != "edges")
            problem(label, "/per_camera/" + k, fmt::format("unknown field '{}' (expected nodes, edges)", k));
        if (pc.contains("nodes")) read_nodes(doc, pc["nodes"], label, "/per_camera/nodes", true, ids_in_file);
        if (pc.contains("edges")) read_edges(doc, pc["edges"], label, "/per_camera/edges", true);
      }
    }
    if (j.contains("edges")) read_edges(doc, j["edges"], label, "/edges", false);
    if (j.contains("set")) {
      if (!j["set"].is_object()) {
        problem(label, "/set", "expected an object {\"node.param\": value}");
      } else {
        for (const auto& [k, v] : j["set"].items()) {
          doc.sets.emplace_back(k, v);
          doc.set_origins.push_back({label, "/set/" + k});
        }
      }
    }
    stack.pop_back();
  }
};

// Schema checks of one parameter, with the messages users see; nested structure is then checked
// by valijson against the full property schema.
void check_param(const json& schema, const std::string& key, const json& v, std::vector<std::string>& violations) {
  const std::string type = schema.value("type", "");
  auto expect = [&](const std::string& what) {
    violations.push_back(fmt::format("= {}. Expected {}", format_value(v), what));
  };
  if (type == "number" && !v.is_number()) return expect("a number");
  if (type == "integer" && !v.is_number_integer()) return expect("an integer");
  if (type == "boolean" && !v.is_boolean()) return expect("true or false");
  if (type == "string" && !v.is_string()) return expect("a string");
  if (type == "array" && !v.is_array()) return expect("an array");
  if (type == "object" && !v.is_object()) return expect("an object");
  if (v.is_number()) {
    const double x = v.get<double>();
    auto bound = [&](const char* kw, const char* op, auto ok) {
      if (schema.contains(kw) && !ok(x, schema[kw].get<double>()))
        violations.push_back(
            fmt::format("= {}. Violated constraint: {} {} {}", format_value(v), key, op, format_value(schema[kw])));
    };
    bound("minimum", ">=", [](double a, double b) { return a >= b; });
    bound("maximum", "<=", [](double a, double b) { return a <= b; });
    bound("exclusiveMinimum", ">", [](double a, double b) { return a > b; });
    bound("exclusiveMaximum", "<", [](double a, double b) { return a < b; });
  }
  if (schema.contains("enum") && std::find(schema["enum"].begin(), schema["enum"].end(), v) == schema["enum"].end()) {
    std::vector<std::string> opts;
    for (const auto& o : schema["enum"]) opts.push_back(o.dump());
    violations.push_back(fmt::format("= {}. Expected one of {}", format_value(v), fmt::join(opts, ", ")));
  }
  if (!violations.empty()) return;
  // Full check (items of arrays, nested objects, ...).
  valijson::Schema vs;
  valijson::SchemaParser parser;
  json s = schema;
  s.erase("x-input-path");
  valijson::adapters::NlohmannJsonAdapter schema_adapter(s);
  try {
    parser.populateSchema(schema_adapter, vs);
  } catch (const std::exception& e) {
    violations.push_back(
        fmt::format("has a schema the validator cannot read ({}); this is a bug in the stage", e.what()));
    return;
  }
  valijson::Validator validator;
  valijson::ValidationResults results;
  valijson::adapters::NlohmannJsonAdapter value_adapter(v);
  if (!validator.validate(vs, value_adapter, &results)) {
    // Report the innermost (deepest) error; valijson prints numbers with std::to_string.
    valijson::ValidationResults::Error err;
    std::string best;
    std::size_t depth = 0;
    while (results.popError(err)) {
      if (!best.empty() && err.context.size() <= depth) continue;
      depth = err.context.size();
      std::string path;
      for (std::size_t i = 1; i < err.context.size(); ++i) path += err.context[i];
      best = fmt::format("= {}. Violated constraint{}: {}", format_value(v), path.empty() ? "" : " at " + path,
                         err.description);
    }
    violations.push_back(std::regex_replace(best, std::regex(R"((\.\d*?[1-9])0+\b|\.0+\b)"), "$1"));
  }
}

}  // namespace

json validate_params(const StageInfo& info, const json& params, const std::string& node_id,
                     const std::map<std::string, Origin>& param_origins, const Origin& node_origin,
                     std::vector<Problem>& problems) {
  const std::size_t problems_before = problems.size();
  json merged = info.default_params();
  const json& props = info.params_schema["properties"];
  std::vector<std::string> known;
  for (const auto& [k, v] : props.items()) known.push_back(k);
  for (const auto& [k, v] : params.items()) {
    const auto it = param_origins.find(k);
    const Origin o = it != param_origins.end() ? it->second : node_origin;
    const std::string ptr = pointer_below(o, "/params/" + k);
    if (!props.contains(k)) {
      problems.push_back({o.file, ptr,
                          fmt::format("unknown parameter '{}' of stage {}{} (node {})", k, info.name,
                                      did_you_mean(k, known), node_id)});
      continue;
    }
    std::vector<std::string> violations;
    check_param(props[k], k, v, violations);
    for (const auto& msg : violations)
      problems.push_back({o.file, ptr, fmt::format("{} (stage {}, node {}).", msg, info.name, node_id)});
    merged[k] = v;
  }
  if (info.check_rules && problems.size() == problems_before) {
    for (const auto& rule : info.check_rules(merged)) {
      const std::string top = rule.pointer.substr(1, rule.pointer.find('/', 1) - 1);
      const auto it = param_origins.find(top);
      const Origin o = it != param_origins.end() ? it->second : node_origin;
      const std::string ptr = pointer_below(o, "/params" + rule.pointer);
      problems.push_back({o.file, ptr, fmt::format("{} (stage {}, node {}).", rule.message, info.name, node_id)});
    }
  }
  return merged;
}

GraphDocument load_graph_document(const fs::path& file) {
  Loader loader;
  GraphDocument doc;
  if (!fs::exists(file)) throw InputError(file.string(), "", "file not found");
  loader.load(doc, file, true);
  if (!loader.problems.empty()) throw InputError(std::move(loader.problems));
  return doc;
}

namespace {

// The value of "--set key=TEXT": JSON when TEXT is JSON, else the text itself (a string). JSON
// that a document must not hold (too deep, duplicate keys, 1e400) is a problem, as in a file.
json override_value(const std::string& text, const std::string& where, std::vector<Problem>& problems) {
  try {
    return parse_json(text, "command line");
  } catch (const InputError& e) {
    // A syntax error ("command line:1:3") means the value is text, such as sim.mode=fast.
    if (e.problems().size() == 1 && e.problems()[0].file != "command line") return text;
    for (const auto& p : e.problems())
      problems.push_back({"command line", where, (p.pointer.empty() ? "" : "value" + p.pointer + ": ") + p.message});
    return nullptr;
  }
}

}  // namespace

void add_overrides(GraphDocument& doc, const std::vector<std::string>& sets) {
  std::vector<Problem> problems;
  for (const auto& s : sets) {
    const auto eq = s.find('=');
    const auto dot = s.find('.');
    if (eq != std::string::npos && s.substr(0, eq) == "cameras") {  // the top-level "cameras"
      const std::string text = s.substr(eq + 1);
      json value = override_value(text, "--set cameras", problems);  // k0,k1 or [k0, k1] stay text
      if (const auto ids = value.is_array() || value.is_string() ? camera_list(value) : std::nullopt) {
        doc.cameras = *ids;
        doc.cameras_origin = {"command line", "--set cameras"};
      } else {
        problems.push_back({"command line", "--set " + s,
                            "expected cameras=[\"k0\",\"k1\"] or cameras=k0,k1 (camera ids of the rig)"});
      }
      continue;
    }
    if (eq != std::string::npos && s.substr(0, eq) == "rig") {  // the top-level "rig", from the working folder
      const std::string text = s.substr(eq + 1);
      if (text.empty()) {
        problems.push_back({"command line", "--set " + s, "expected rig=FILE (a rig file, docs/rig-format.md)"});
      } else {
        doc.rig = fs::absolute(text).lexically_normal();
        doc.rig_origin = {"command line", "--set rig"};
      }
      continue;
    }
    if (eq == std::string::npos || dot == std::string::npos || dot > eq || dot == 0 || dot + 1 == eq) {
      problems.push_back({"command line", "--set " + s, "expected node.param=value or node.stage=name"});
      continue;
    }
    const std::string key = s.substr(0, eq);
    const std::string text = s.substr(eq + 1);
    json value = override_value(text, "--set " + key, problems);
    doc.sets.emplace_back(key, value);
    doc.set_origins.push_back({"command line", "--set " + key});
  }
  if (!problems.empty()) throw InputError(std::move(problems));
}

// ---------------------------------------------------------------------------------------------
// The phases of build_graph (graph_phases.hpp).

std::ostream& operator<<(std::ostream& os, CameraScope scope) {
  switch (scope.kind()) {
    case CameraScope::Kind::kNone:
      return os << "none";
    case CameraScope::Kind::kAll:
      return os << "all";
    case CameraScope::Kind::kOne:
      break;
  }
  return os << "camera " << scope.index();
}

namespace detail {

std::string substitute_camera(std::string s, const std::string& camera, std::size_t index) {
  auto rep = [&](const std::string& key, const std::string& value) {
    for (std::size_t pos; (pos = s.find(key)) != std::string::npos;) s.replace(pos, key.size(), value);
  };
  rep("${camera}", camera);
  rep("${camera_index}", std::to_string(index));
  return s;
}

json substitute_camera(const json& j, const std::string& camera, std::size_t index) {
  if (j.is_string()) return substitute_camera(j.get<std::string>(), camera, index);
  if (j.is_array() || j.is_object()) {
    json out = j;
    for (auto it = out.begin(); it != out.end(); ++it) *it = substitute_camera(*it, camera, index);
    return out;
  }
  return j;
}

json substitute_cameras(const json& j, const std::vector<std::string>& ids) {
  if (j.is_string()) return j.get<std::string>() == "${cameras}" ? json(ids) : j;
  if (j.is_array() || j.is_object()) {
    json out = j;
    for (auto it = out.begin(); it != out.end(); ++it) *it = substitute_cameras(*it, ids);
    return out;
  }
  return j;
}

std::vector<std::size_t> select_cameras(const GraphDocument& doc, const Rig& rig, std::vector<Problem>& problems) {
  std::vector<std::size_t> all(rig.cameras.size());
  for (std::size_t c = 0; c < all.size(); ++c) all[c] = c;
  if (!doc.cameras) return all;
  const Origin& o = doc.cameras_origin;
  const bool from_command_line = o.pointer.starts_with("--set");
  if (!doc.rig) {
    problems.push_back({o.file, o.pointer, "\"cameras\" selects cameras of the rig, but the graph names no rig"});
    return all;
  }
  if (rig.cameras.empty()) return all;  // the rig did not load (reported already)
  if (doc.cameras->empty()) {
    problems.push_back({o.file, o.pointer, "lists no camera; leave \"cameras\" out to run every camera of the rig"});
    return all;
  }
  std::vector<std::string> rig_ids;
  for (const auto& cs : rig.cameras) rig_ids.push_back(cs.id);
  std::vector<bool> selected(rig.cameras.size(), false);
  for (std::size_t i = 0; i < doc.cameras->size(); ++i) {
    const std::string& id = (*doc.cameras)[i];
    const std::string ptr = from_command_line ? o.pointer : fmt::format("{}/{}", o.pointer, i);
    const int c = rig.index_of(id);
    if (c < 0) {
      problems.push_back({o.file, ptr,
                          fmt::format("no camera '{}' in the rig {}{} (cameras: {})", id, doc.rig->filename().string(),
                                      did_you_mean(id, rig_ids), fmt::join(rig_ids, ", "))});
      continue;
    }
    if (selected[static_cast<std::size_t>(c)]) {
      problems.push_back({o.file, ptr, fmt::format("camera '{}' is listed twice", id)});
      continue;
    }
    selected[static_cast<std::size_t>(c)] = true;
  }
  std::vector<std::size_t> out;
  for (std::size_t c = 0; c < selected.size(); ++c)
    if (selected[c]) out.push_back(c);
  return out;
}

std::vector<std::string> camera_ids(const Rig& rig, const std::vector<std::size_t>& cameras) {
  std::vector<std::string> ids;
  for (auto c : cameras) ids.push_back(rig.cameras.at(c).id);
  return ids;
}

namespace {

// The cameras a phase runs over: `cameras`, or every camera of the rig.
std::vector<std::size_t> cameras_or_all(const Rig& rig, const std::vector<std::size_t>* cameras) {
  if (cameras) return *cameras;
  std::vector<std::size_t> all(rig.cameras.size());
  for (std::size_t c = 0; c < all.size(); ++c) all[c] = c;
  return all;
}

}  // namespace

std::shared_ptr<const Rig> load_document_rig(const GraphDocument& doc, std::vector<Problem>& problems) {
  auto rig = std::make_shared<Rig>();
  if (doc.rig) {
    if (!fs::exists(*doc.rig)) {
      problems.push_back(
          {doc.rig_origin.file, doc.rig_origin.pointer, fmt::format("file not found: {}", doc.rig->string())});
    } else {
      try {
        *rig = load_rig(*doc.rig);
      } catch (const InputError& e) {
        problems.insert(problems.end(), e.problems().begin(), e.problems().end());
      }
    }
  }
  const bool has_per_camera =
      std::any_of(doc.nodes.begin(), doc.nodes.end(), [](const NodeSpec& n) { return n.per_camera; });
  if (has_per_camera && !doc.rig)
    problems.push_back({doc.label, "/rig", "the graph has per-camera nodes but names no rig"});
  return rig;
}

std::vector<Override> parse_overrides(const GraphDocument& doc, std::vector<Problem>& problems) {
  std::vector<Override> overrides;
  for (std::size_t i = 0; i < doc.sets.size(); ++i) {
    const auto& [key, value] = doc.sets[i];
    const Origin& origin = doc.set_origins[i];
    const auto dot = key.find('.');
    if (dot == std::string::npos) {
      problems.push_back({origin.file, origin.pointer, "expected node.param or node.stage"});
      continue;
    }
    overrides.push_back({key.substr(0, dot), key.substr(dot + 1), value, origin});
  }
  return overrides;
}

std::vector<NodeInstance> expand_per_camera(const std::vector<NodeSpec>& specs, const Rig& rig,
                                            const std::vector<std::size_t>* cameras) {
  const std::vector<std::size_t> selected = cameras_or_all(rig, cameras);
  const std::vector<std::string> ids = camera_ids(rig, selected);
  std::vector<NodeInstance> instances;
  for (const auto& spec : specs) {
    auto add = [&](CameraScope camera) {
      NodeInstance in;
      GraphNode& n = in.node;
      n.template_id = spec.id;
      n.id = spec.id;
      n.camera = camera;
      n.stage = spec.stage;
      n.on_error = spec.on_error;
      n.named_camera = spec.camera;
      n.camera_origin = spec.camera_origin;
      n.origin = spec.origin;
      n.graph_dir = fs::absolute(spec.origin.file).parent_path();
      in.params = substitute_cameras(spec.params, ids);
      in.param_origins = spec.param_origins;
      in.stage_origin = spec.stage_origin;
      if (camera.is_one()) {
        const std::string& cam = rig.cameras[camera.index()].id;
        n.id = substitute_camera(spec.id, cam, camera.index());
        in.params = substitute_camera(in.params, cam, camera.index());
      }
      instances.push_back(std::move(in));
    };
    if (!spec.per_camera)
      add(CameraScope::none());
    else
      for (const std::size_t c : selected) add(CameraScope::one(c));
  }
  return instances;
}

std::vector<EdgeInstance> expand_per_camera(const std::vector<EdgeSpec>& specs, const Rig& rig,
                                            const std::vector<std::size_t>* cameras) {
  const std::vector<std::size_t> selected = cameras_or_all(rig, cameras);
  std::vector<EdgeInstance> instances;
  for (std::size_t i = 0; i < specs.size(); ++i) {
    const EdgeSpec& spec = specs[i];
    if (!spec.per_camera) {
      instances.push_back({spec.from, spec.to, CameraScope::none(), i, spec.origin});
      continue;
    }
    for (const std::size_t c : selected) {
      const std::string& cam = rig.cameras[c].id;
      instances.push_back({substitute_camera(spec.from, cam, c), substitute_camera(spec.to, cam, c),
                           CameraScope::one(c), i, spec.origin});
    }
  }
  return instances;
}

void apply_overrides(NodeInstance& instance, const std::vector<Override>& overrides, std::vector<Problem>& problems) {
  GraphNode& node = instance.node;
  json& params = instance.params;
  for (const auto& s : overrides) {
    if (s.node != node.template_id && s.node != node.id) continue;
    if (s.key == "stage") {
      if (!s.value.is_string()) {
        problems.push_back({s.origin.file, s.origin.pointer, "= " + short_dump(s.value) + ". Expected a stage name"});
      } else {
        node.stage = s.value;
        instance.stage_origin = s.origin;
      }
    } else if (s.key == "on_error") {
      if (s.value != "cancel" && s.value != "drop_tick")
        problems.push_back(
            {s.origin.file, s.origin.pointer, "= " + short_dump(s.value) + ". Expected \"cancel\" or \"drop_tick\""});
      else
        node.on_error = s.value;
    } else {
      const auto dot = s.key.find('.');
      if (dot == std::string::npos && s.value.is_null()) {
        params.erase(s.key);  // "node.param=null" removes a parameter (e.g. after a stage swap)
      } else if (dot == std::string::npos) {
        params[s.key] = s.value;
      } else {
        // node.param.sub=value: a field inside an object parameter (or an element of an array).
        const std::string name = s.key.substr(0, dot);
        const bool had = params.contains(name);
        json& target = params[name];
        try {
          target[json::json_pointer("/" + std::regex_replace(s.key.substr(dot + 1), std::regex("\\."), "/"))] = s.value;
        } catch (const json::exception&) {  // a number, string or boolean, or an array with a name
          problems.push_back({s.origin.file, s.origin.pointer,
                              fmt::format("cannot set '{}' inside parameter '{}' = {}", s.key.substr(dot + 1), name,
                                          short_dump(target))});
          if (!had) params.erase(name);
          continue;
        }
      }
      instance.param_origins[s.key.substr(0, dot)] = s.origin;
    }
  }
}

namespace {

// Input-path parameters: made absolute against the file that set them (the node's file for
// defaults, the current folder for --set); each must exist.
void resolve_input_paths(GraphNode& node, const std::map<std::string, Origin>& origins,
                         std::vector<Problem>& problems) {
  for (const auto& [k, schema] : node.info->params_schema["properties"].items()) {
    if (!schema.value("x-input-path", false) || !node.params.contains(k) || !node.params[k].is_string()) continue;
    const std::string v = node.params[k];
    if (v.empty()) continue;
    const auto oit = origins.find(k);
    const Origin o = oit != origins.end() ? oit->second : node.origin;
    const bool from_command_line = o.pointer.starts_with("--set");
    fs::path base = node.graph_dir;
    if (oit != origins.end() && !from_command_line) base = fs::absolute(o.file).parent_path();
    if (from_command_line) base = fs::current_path();
    const fs::path p = fs::path(v).is_absolute() ? fs::path(v) : (base / v).lexically_normal();
    if (!fs::exists(p))
      problems.push_back({o.file, pointer_below(o, "/params/" + k),
                          fmt::format("file not found: {} (parameter '{}' of node {})", p.string(), k, node.id)});
    node.params[k] = p.string();
  }
}

}  // namespace

GraphNode resolve_stage_and_params(NodeInstance instance, const Registry& registry, const Rig& rig,
                                   std::vector<Problem>& problems) {
  GraphNode node = std::move(instance.node);
  const Registry::Entry* entry = registry.find(node.stage);
  if (!entry) {
    const Origin& so = instance.stage_origin;
    problems.push_back({so.file, pointer_below(so, "/stage"),
                        fmt::format("no stage '{}'{}", node.stage, did_you_mean(node.stage, registry.names()))});
    return node;
  }
  node.info = &entry->info;
  node.params = validate_params(entry->info, instance.params, node.id, instance.param_origins, node.origin, problems);
  // Defaults may name the camera too ("track_${camera}.csv").
  if (node.camera.is_one())
    node.params = substitute_camera(node.params, rig.cameras[node.camera.index()].id, node.camera.index());
  resolve_input_paths(node, instance.param_origins, problems);
  return node;
}

StageIO::Layout compute_layout(const StageInfo& info, CameraScope node_camera, std::size_t cameras) {
  return StageIO::Layout::of(info, cameras, node_camera.index_or(-1));
}

std::vector<GraphNode> resolve_nodes(std::vector<NodeInstance> instances, const std::vector<Override>& overrides,
                                     const Registry& registry, const Rig& rig, std::vector<Problem>& problems) {
  std::vector<GraphNode> nodes;
  std::map<std::string, std::size_t> first_id;
  for (auto& instance : instances) {
    apply_overrides(instance, overrides, problems);
    if (auto it = first_id.find(instance.node.id); it != first_id.end()) {
      const Origin& first = nodes[it->second].origin;
      problems.push_back(
          {instance.node.origin.file, instance.node.origin.pointer + "/id",
           fmt::format("duplicate node id '{}' (also {} {})", instance.node.id, first.file, first.pointer)});
      continue;
    }
    GraphNode node = resolve_stage_and_params(std::move(instance), registry, rig, problems);
    if (node.info) node.layout = compute_layout(*node.info, node.camera, rig.cameras.size());
    first_id[node.id] = nodes.size();
    nodes.push_back(std::move(node));
  }
  return nodes;
}

void assign_node_cameras(std::vector<GraphNode>& nodes, const Rig& rig, bool rig_reported,
                         std::vector<Problem>& problems) {
  std::vector<std::string> ids;
  for (const auto& c : rig.cameras) ids.push_back(c.id);
  for (GraphNode& n : nodes) {
    if (!n.camera.is_none()) continue;
    n.rig_camera = -1;
    if (!n.named_camera.empty()) {
      const auto it = std::find(ids.begin(), ids.end(), n.named_camera);
      if (it != ids.end()) {
        n.rig_camera = static_cast<int>(it - ids.begin());
      } else if (!rig_reported) {
        problems.push_back({n.camera_origin.file, n.camera_origin.pointer,
                            fmt::format("node '{}' names camera '{}', which the rig does not have{}", n.id,
                                        n.named_camera, did_you_mean(n.named_camera, ids))});
      }
      continue;
    }
    if (rig.cameras.size() == 1) {
      n.rig_camera = 0;
      continue;
    }
    if (!n.info || !n.info->needs_camera || rig_reported) continue;
    if (rig.cameras.empty())
      problems.push_back({n.origin.file, n.origin.pointer,
                          fmt::format("node '{}' ({}) works on a camera of the rig, but the graph names no rig", n.id,
                                      n.stage)});
    else
      problems.push_back(
          {n.origin.file, n.origin.pointer + "/camera",
           fmt::format("node '{}' ({}) works on one camera, and the rig has {}: name one (\"camera\": one of {}) or "
                       "put the node under per_camera",
                       n.id, n.stage, rig.cameras.size(), fmt::join(ids, ", "))});
  }
}

void check_overrides_used(const std::vector<Override>& overrides, const std::vector<GraphNode>& nodes,
                          std::vector<Problem>& problems) {
  for (const auto& s : overrides) {
    const bool hit = std::any_of(nodes.begin(), nodes.end(),
                                 [&](const GraphNode& n) { return n.id == s.node || n.template_id == s.node; });
    if (hit) continue;
    std::vector<std::string> ids;
    for (const auto& n : nodes) ids.push_back(n.id);
    problems.push_back(
        {s.origin.file, s.origin.pointer, fmt::format("no node '{}'{}", s.node, did_you_mean(s.node, ids))});
  }
}

std::optional<Endpoint> parse_endpoint(const std::string& s) {
  static const std::regex kEnd(R"(^([A-Za-z0-9_\-]+)\.([A-Za-z0-9_]+)(?:\[([A-Za-z0-9_\-]+)\])?$)");
  std::smatch m;
  if (!std::regex_match(s, m, kEnd)) return std::nullopt;
  Endpoint e{m[1], m[2], m[3], m[3].matched};
  return e;
}

std::optional<CameraScope> endpoint_camera(const Endpoint& end, const PortSpec& port, const EdgeInstance& edge,
                                           const Rig& rig, const std::string& side, std::vector<Problem>& problems) {
  auto problem = [&](std::string message) {
    problems.push_back({edge.origin.file, edge.origin.pointer + "/" + side, std::move(message)});
  };
  if (port.multiplicity != PortMultiplicity::kPerCamera) {
    // Reported, but the edge still connects the single port.
    if (end.has_camera) problem(fmt::format("port '{}' is not per-camera; remove [{}]", port.name, end.camera));
    return CameraScope::none();
  }
  if (end.has_camera) {
    const int idx = rig.index_of(end.camera);
    if (idx < 0) {
      std::vector<std::string> ids;
      for (const auto& cs : rig.cameras) ids.push_back(cs.id);
      problem(fmt::format("no camera '{}' in the rig{}", end.camera, did_you_mean(end.camera, ids)));
      return std::nullopt;
    }
    return CameraScope::one(static_cast<std::size_t>(idx));
  }
  if (edge.camera.is_one()) return edge.camera;
  return CameraScope::all();
}

std::optional<std::vector<std::pair<CameraScope, CameraScope>>> camera_pairs(CameraScope from, CameraScope to,
                                                                             const EdgeInstance& edge, const Rig& rig,
                                                                             std::vector<Problem>& problems,
                                                                             const std::vector<std::size_t>* cameras) {
  std::vector<std::pair<CameraScope, CameraScope>> pairs;
  if (from.is_all() && to.is_all()) {
    for (const std::size_t k : cameras_or_all(rig, cameras))
      pairs.emplace_back(CameraScope::one(k), CameraScope::one(k));
  } else if (from.is_all() || to.is_all()) {
    problems.push_back(
        {edge.origin.file, edge.origin.pointer,
         fmt::format("'{} -> {}': a per-camera port needs a camera here, e.g. {}[{}]", edge.from, edge.to,
                     from.is_all() ? edge.from : edge.to, rig.cameras.empty() ? "k0" : rig.cameras[0].id)});
    return std::nullopt;
  } else {
    pairs.emplace_back(from, to);
  }
  return pairs;
}

namespace {

int find_node(const std::vector<GraphNode>& nodes, const std::string& id) {
  for (std::size_t i = 0; i < nodes.size(); ++i)
    if (nodes[i].id == id) return static_cast<int>(i);
  return -1;
}

std::vector<std::string> port_names(const std::vector<PortSpec>& ports) {
  std::vector<std::string> names;
  for (const auto& p : ports) names.push_back(p.name);
  return names;
}

// The nodes and ports of one edge copy's two ends.
struct EdgeEnds {
  Endpoint from, to;
  std::size_t from_node = 0, to_node = 0;
  std::size_t from_port = 0, to_port = 0;
};

// Parses both ends and finds their nodes and ports, and checks that the types agree; records
// the input named in `attempted`. nullopt after a problem, or, with `unknown_stage` set and
// nothing reported, when a node's stage is unknown (reported already).
std::optional<EdgeEnds> find_edge_ends(const EdgeInstance& e, const std::vector<GraphNode>& nodes, ResolvedEdges& r,
                                       bool& unknown_stage, std::vector<Problem>& problems) {
  auto problem = [&](const std::string& sub, std::string message) {
    problems.push_back({e.origin.file, e.origin.pointer + sub, std::move(message)});
  };
  const auto from = parse_endpoint(e.from);
  const auto to = parse_endpoint(e.to);
  if (!from) problem("/from", fmt::format("'{}' is not node.port or node.port[camera]", e.from));
  if (!to) problem("/to", fmt::format("'{}' is not node.port or node.port[camera]", e.to));
  if (!from || !to) return std::nullopt;
  r.attempted.insert({to->node, to->port});
  const int fi = find_node(nodes, from->node);
  const int ti = find_node(nodes, to->node);
  if (fi < 0 || ti < 0) {
    std::vector<std::string> ids;
    for (const auto& n : nodes) ids.push_back(n.id);
    if (fi < 0) problem("/from", fmt::format("no node '{}'{}", from->node, did_you_mean(from->node, ids)));
    if (ti < 0) problem("/to", fmt::format("no node '{}'{}", to->node, did_you_mean(to->node, ids)));
    return std::nullopt;
  }
  const GraphNode& fn = nodes[static_cast<std::size_t>(fi)];
  const GraphNode& tn = nodes[static_cast<std::size_t>(ti)];
  if (!fn.info || !tn.info) {
    unknown_stage = true;
    return std::nullopt;
  }
  const int fp = fn.info->output_index(from->port);
  const int tp = tn.info->input_index(to->port);
  if (fp < 0)
    problem("/from", fmt::format("node '{}' (stage {}) has no output port '{}'{} (outputs: {})", fn.id, fn.stage,
                                 from->port, did_you_mean(from->port, port_names(fn.info->outputs)),
                                 fmt::join(port_names(fn.info->outputs), ", ")));
  if (tp < 0)
    problem("/to", fmt::format("node '{}' (stage {}) has no input port '{}'{} (inputs: {})", tn.id, tn.stage, to->port,
                               did_you_mean(to->port, port_names(tn.info->inputs)),
                               fmt::join(port_names(tn.info->inputs), ", ")));
  if (fp < 0 || tp < 0) return std::nullopt;
  const PortSpec& op = fn.info->outputs[static_cast<std::size_t>(fp)];
  const PortSpec& ip = tn.info->inputs[static_cast<std::size_t>(tp)];
  if (op.type != ip.type && ip.type != kAnyType) {
    problem("", fmt::format("type mismatch: {}.{} sends {} but {}.{} expects {}", fn.id, op.name, op.type, tn.id,
                            ip.name, ip.type));
    return std::nullopt;
  }
  return EdgeEnds{*from,
                  *to,
                  static_cast<std::size_t>(fi),
                  static_cast<std::size_t>(ti),
                  static_cast<std::size_t>(fp),
                  static_cast<std::size_t>(tp)};
}

// "node.port[k0]" for one camera of a per-camera port, else "node.port".
std::string slot_label(const GraphNode& n, const PortSpec& p, CameraScope camera, const Rig& rig) {
  return camera.is_one() && p.multiplicity == PortMultiplicity::kPerCamera
             ? fmt::format("{}.{}[{}]", n.id, p.name, rig.cameras[camera.index()].id)
             : fmt::format("{}.{}", n.id, p.name);
}

// One edge copy to its slot-level edges. False after a problem that ends the edge spec; a copy
// that touches a node of unknown stage is left out, and the spec's other copies are still tried.
bool resolve_edge(const EdgeInstance& e, const std::vector<GraphNode>& nodes, const Rig& rig, ResolvedEdges& r,
                  std::vector<Problem>& problems, const std::vector<std::size_t>* cameras) {
  bool unknown_stage = false;
  const auto ends = find_edge_ends(e, nodes, r, unknown_stage, problems);
  if (!ends) return unknown_stage;
  const GraphNode& fn = nodes[ends->from_node];
  const GraphNode& tn = nodes[ends->to_node];
  const PortSpec& op = fn.info->outputs[ends->from_port];
  const PortSpec& ip = tn.info->inputs[ends->to_port];
  const auto fc = endpoint_camera(ends->from, op, e, rig, "from", problems);
  const auto tc = endpoint_camera(ends->to, ip, e, rig, "to", problems);
  if (!fc || !tc) return false;
  const auto pairs = camera_pairs(*fc, *tc, e, rig, problems, cameras);
  if (!pairs) return false;
  for (const auto& [a, b] : *pairs) {
    GraphEdge ge;
    ge.from_node = ends->from_node;
    ge.to_node = ends->to_node;
    ge.from_slot = fn.layout.output_offset[ends->from_port] + (a.is_one() ? a.index() : 0);
    ge.to_slot = tn.layout.input_offset[ends->to_port] + (b.is_one() ? b.index() : 0);
    ge.from_label = slot_label(fn, op, a, rig);
    ge.to_label = slot_label(tn, ip, b, rig);
    const auto key = std::make_pair(ge.to_node, ge.to_slot);
    if (auto it = r.input_taken.find(key); it != r.input_taken.end()) {
      problems.push_back({e.origin.file, e.origin.pointer + "/to",
                          fmt::format("input {} is already connected (by {})", ge.to_label, it->second)});
      continue;
    }
    r.input_taken[key] = e.origin.file + " " + e.origin.pointer;
    r.edges.push_back(ge);
  }
  return true;
}

}  // namespace

ResolvedEdges resolve_edges(const std::vector<EdgeInstance>& edges, const std::vector<GraphNode>& nodes, const Rig& rig,
                            std::vector<Problem>& problems, const std::vector<std::size_t>* cameras) {
  ResolvedEdges r;
  std::set<std::size_t> failed;  // edge specs with a problem: their other copies are not tried
  for (const auto& e : edges) {
    if (failed.count(e.spec_index)) continue;
    if (!resolve_edge(e, nodes, rig, r, problems, cameras)) failed.insert(e.spec_index);
  }
  return r;
}

void check_connections(const std::vector<GraphNode>& nodes, const ResolvedEdges& resolved,
                       std::vector<Problem>& problems) {
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    const GraphNode& n = nodes[i];
    if (!n.info) continue;
    for (std::size_t p = 0; p < n.info->inputs.size(); ++p) {
      const PortSpec& port = n.info->inputs[p];
      if (port.optional || port.multiplicity == PortMultiplicity::kPerCamera) continue;
      // An edge meant for this input that failed was reported already.
      if (resolved.attempted.count({n.id, port.name})) continue;
      if (!resolved.input_taken.count({i, n.layout.input_offset[p]}))
        problems.push_back(
            {n.origin.file, n.origin.pointer,
             fmt::format("input '{}' of node '{}' (stage {}) is not connected", port.name, n.id, n.stage)});
    }
  }
}

namespace {

// One cycle among the nodes that Kahn's algorithm left with in-degree > 0, as node indices with
// the first repeated at the end.
std::vector<std::size_t> find_cycle(const std::vector<std::vector<std::size_t>>& succ,
                                    const std::vector<std::size_t>& indeg) {
  const std::size_t n = succ.size();
  std::vector<int> state(n, 0);  // 0 unseen, 1 on the path, 2 done
  std::vector<std::size_t> path, cycle;
  std::function<bool(std::size_t)> dfs = [&](std::size_t u) {
    state[u] = 1;
    path.push_back(u);
    for (auto v : succ[u]) {
      if (indeg[v] == 0) continue;
      if (state[v] == 1) {
        cycle.assign(std::find(path.begin(), path.end(), v), path.end());
        cycle.push_back(v);
        return true;
      }
      if (state[v] == 0 && dfs(v)) return true;
    }
    path.pop_back();
    state[u] = 2;
    return false;
  };
  for (std::size_t i = 0; i < n && cycle.empty(); ++i)
    if (indeg[i] > 0 && state[i] == 0) dfs(i);
  return cycle;
}

}  // namespace

std::optional<std::vector<std::size_t>> check_topology(const std::vector<GraphNode>& nodes,
                                                       const std::vector<GraphEdge>& edges, const std::string& label,
                                                       std::vector<Problem>& problems) {
  if (std::none_of(nodes.begin(), nodes.end(), [](const GraphNode& n) { return n.info && n.info->is_source(); })) {
    problems.push_back({label, "", "the graph has no source node (a stage without inputs, such as capture.simulator)"});
    return std::nullopt;
  }
  // Kahn's algorithm over node pairs (several edges between two nodes count once).
  const std::size_t n = nodes.size();
  std::vector<std::vector<std::size_t>> succ(n);
  std::vector<std::size_t> indeg(n, 0);
  std::set<std::pair<std::size_t, std::size_t>> seen;
  for (const auto& e : edges)
    if (seen.insert({e.from_node, e.to_node}).second) {
      succ[e.from_node].push_back(e.to_node);
      ++indeg[e.to_node];
    }
  std::vector<std::size_t> order;
  for (std::size_t i = 0; i < n; ++i)
    if (indeg[i] == 0) order.push_back(i);
  for (std::size_t q = 0; q < order.size(); ++q)
    for (auto s : succ[order[q]])
      if (--indeg[s] == 0) order.push_back(s);
  if (order.size() == n) return order;
  std::vector<std::string> names;
  for (auto i : find_cycle(succ, indeg)) names.push_back(nodes[i].id);
  problems.push_back({label, "", fmt::format("the graph has a cycle: {}", fmt::join(names, " -> "))});
  return std::nullopt;
}

void reorder_nodes(std::vector<GraphNode>& nodes, std::vector<GraphEdge>& edges,
                   const std::vector<std::size_t>& order) {
  std::vector<std::size_t> pos(nodes.size());
  for (std::size_t i = 0; i < order.size(); ++i) pos[order[i]] = i;
  std::vector<GraphNode> sorted;
  sorted.reserve(nodes.size());
  for (auto i : order) sorted.push_back(std::move(nodes[i]));
  nodes = std::move(sorted);
  for (auto& e : edges) {
    e.from_node = pos[e.from_node];
    e.to_node = pos[e.to_node];
  }
}

}  // namespace detail

Graph build_graph(GraphDocument doc, const Registry& registry) {
  std::vector<Problem> problems;
  Graph g;
  std::shared_ptr<const Rig> rig = detail::load_document_rig(doc, problems);
  g.cameras = detail::select_cameras(doc, *rig, problems);
  std::vector<detail::Override> overrides = detail::parse_overrides(doc, problems);
  const std::vector<std::string> ids = detail::camera_ids(*rig, g.cameras);
  for (auto& o : overrides) o.value = detail::substitute_cameras(o.value, ids);  // --set sim.cameras='${cameras}'
  g.nodes = detail::resolve_nodes(detail::expand_per_camera(doc.nodes, *rig, &g.cameras), overrides, registry, *rig,
                                  problems);
  detail::assign_node_cameras(g.nodes, *rig, doc.rig && rig->cameras.empty(), problems);
  // A rig that did not load (reported above) expands no per-camera node: overrides of those
  // nodes are not reported again as naming no node.
  std::vector<detail::Override> checked = overrides;
  if (doc.rig && rig->cameras.empty())
    std::erase_if(checked, [&](const detail::Override& o) {
      return std::any_of(doc.nodes.begin(), doc.nodes.end(),
                         [&](const NodeSpec& n) { return n.per_camera && n.id == o.node; });
    });
  detail::check_overrides_used(checked, g.nodes, problems);
  detail::ResolvedEdges resolved = detail::resolve_edges(detail::expand_per_camera(doc.edges, *rig, &g.cameras),
                                                         g.nodes, *rig, problems, &g.cameras);
  detail::check_connections(g.nodes, resolved, problems);
  g.edges = std::move(resolved.edges);
  if (problems.empty())
    if (const auto order = detail::check_topology(g.nodes, g.edges, doc.label, problems))
      detail::reorder_nodes(g.nodes, g.edges, *order);
  if (!problems.empty()) throw InputError(std::move(problems));
  g.rig = std::move(rig);
  g.doc = std::move(doc);
  return g;
}

Graph load_graph(const fs::path& file, const std::vector<std::string>& sets, const Registry& registry) {
  GraphDocument doc = load_graph_document(file);
  add_overrides(doc, sets);
  return build_graph(std::move(doc), registry);
}

std::string to_dot(const Graph& g, const json* stats) {
  std::string out = "digraph rgbdflow {\n  rankdir=LR;\n  node [shape=box, fontname=\"Helvetica\", fontsize=10];\n";
  auto node_line = [&](const GraphNode& n) {
    std::string label = fmt::format("{}\\n{}", n.id, n.stage);
    if (stats && stats->contains("nodes") && (*stats)["nodes"].contains(n.id)) {
      const auto& s = (*stats)["nodes"][n.id];
      label += fmt::format("\\n{} ticks, p50 {:.3f} ms", s.value("count", 0), s.value("p50_ms", 0.0));
    }
    return fmt::format("    \"{}\" [label=\"{}\"];\n", n.id, label);
  };
  for (std::size_t c = 0; c < g.rig->cameras.size(); ++c) {
    std::string body;
    for (const auto& n : g.nodes)
      if (n.camera == CameraScope::one(c)) body += node_line(n);
    if (!body.empty())
      out += fmt::format("  subgraph \"cluster_{0}\" {{\n    label=\"camera {0}\";\n{1}  }}\n", g.rig->cameras[c].id,
                         body);
  }
  for (const auto& n : g.nodes)
    if (n.camera.is_none()) out += node_line(n).substr(2);
  for (const auto& e : g.edges) {
    const std::string fp = e.from_label.substr(e.from_label.find('.') + 1);
    const std::string tp = e.to_label.substr(e.to_label.find('.') + 1);
    out += fmt::format("  \"{}\" -> \"{}\" [label=\"{} -> {}\", fontsize=8];\n", g.nodes[e.from_node].id,
                       g.nodes[e.to_node].id, fp, tp);
  }
  out += "}\n";
  return out;
}

}  // namespace rgbdflow

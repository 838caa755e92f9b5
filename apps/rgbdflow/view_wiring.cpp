// rgbdflow run --view: a view.server node added to the graph and wired to what the graph
// computes (docs/live-view.md, section on what --view connects).
#include "commands.hpp"

#include <fmt/format.h>

#include <arpa/inet.h>
#include <algorithm>
#include <cctype>
#include <filesystem>
#include <optional>
#include <set>

namespace rgbdflow::cli {

namespace {

constexpr const char* kViewStage = "view.server";
const Origin kViewOrigin{"command line", "--view"};

// One output slot of the expanded graph: "node.port" or "node.port[camera]", its type and camera.
struct Source {
  std::size_t node = 0;
  std::string label, type;
  int camera = -1;
};

std::vector<Source> sources_of(const Graph& g) {
  std::vector<Source> out;
  std::set<std::string> seen;
  for (const GraphEdge& e : g.edges) {
    if (!seen.insert(e.from_label).second) continue;
    const GraphNode& n = g.nodes[e.from_node];
    const auto dot = e.from_label.find('.');
    const auto bracket = e.from_label.find('[', dot);
    const std::string port =
        e.from_label.substr(dot + 1, bracket == std::string::npos ? std::string::npos : bracket - dot - 1);
    const int p = n.info->output_index(port);
    if (p < 0) continue;
    Source s{e.from_node, e.from_label, n.info->outputs[static_cast<std::size_t>(p)].type, n.camera.index_or(-1)};
    if (bracket != std::string::npos) {
      const std::string cam = e.from_label.substr(bracket + 1, e.from_label.size() - bracket - 2);
      s.camera = g.rig->index_of(cam);
    }
    out.push_back(std::move(s));
  }
  return out;
}

// Whether node `from` feeds node `to` directly.
bool feeds(const Graph& g, std::size_t from, std::size_t to) {
  return std::any_of(g.edges.begin(), g.edges.end(),
                     [&](const GraphEdge& e) { return e.from_node == from && e.to_node == to; });
}

}  // namespace

ViewAddress parse_view_address(const std::string& text) {
  auto bad = [&](const std::string& why) {
    return InputError(
        "command line", "--view",
        fmt::format("'{}' {}; expected ADDR:PORT, ADDR or PORT (e.g. 127.0.0.1:8765, 0.0.0.0:9000, :0)", text, why));
  };
  ViewAddress a;
  if (text.empty()) return a;
  std::string host = text, port;
  if (text.front() == '[') {  // [v6]:port
    const auto close = text.find(']');
    if (close == std::string::npos) throw bad("has no closing ']'");
    host = text.substr(1, close - 1);
    if (close + 1 < text.size()) {
      if (text[close + 1] != ':') throw bad("has text after ']' that is not :PORT");
      port = text.substr(close + 2);
      if (port.empty()) throw bad("has an empty port");
    }
  } else if (std::all_of(text.begin(), text.end(), [](unsigned char c) { return std::isdigit(c); })) {
    host.clear();
    port = text;
  } else if (const auto colon = text.rfind(':'); colon != std::string::npos && text.find(':') == colon) {
    host = text.substr(0, colon);
    port = text.substr(colon + 1);
    if (port.empty()) throw bad("has an empty port");
  }
  if (!host.empty()) {
    unsigned char buf[16];
    if (inet_pton(AF_INET, host.c_str(), buf) != 1 && inet_pton(AF_INET6, host.c_str(), buf) != 1)
      throw bad(fmt::format("has '{}', which is not an IP address", host));
    a.address = host;
  }
  if (!port.empty()) {
    if (port.size() > 5 || !std::all_of(port.begin(), port.end(), [](unsigned char c) { return std::isdigit(c); }))
      throw bad(fmt::format("has port '{}', which is not a number", port));
    const int p = std::stoi(port);
    if (p > 65535) throw bad(fmt::format("has port {}, above 65535", p));
    a.port = p;
  }
  return a;
}

std::vector<std::string> place_bare_view_flag(std::vector<std::string> args) {
  for (std::size_t i = 0; i + 1 < args.size(); ++i) {
    if (args[i] != "--view") continue;
    const std::string& next = args[i + 1];
    std::error_code ec;
    const bool graph_file = (next.size() > 5 && next.ends_with(".json")) || std::filesystem::is_regular_file(next, ec);
    if (!graph_file) break;
    args.erase(args.begin() + static_cast<std::ptrdiff_t>(i));
    args.push_back("--view");
    break;
  }
  return args;
}

void add_view_node(GraphDocument& doc, const Registry& registry, const ViewAddress& where) {
  for (const NodeSpec& n : doc.nodes)
    if (n.stage == kViewStage)
      throw InputError("command line", "--view",
                       fmt::format("the graph already has a {} node '{}': leave out --view (its address and port are "
                                   "its parameters, e.g. --set {}.port=0)",
                                   kViewStage, n.id, n.id));
  if (!registry.find(kViewStage))
    throw InputError("command line", "--view",
                     fmt::format("no stage {} (the plugin rgbdflow-view was not built or not found)", kViewStage));
  std::string id = "view";
  for (int i = 2; std::any_of(doc.nodes.begin(), doc.nodes.end(), [&](const NodeSpec& n) { return n.id == id; }); ++i)
    id = fmt::format("view{}", i);

  // The graph as it is (without overrides of the node that is not there yet), to find its sources.
  GraphDocument probe = doc;
  probe.sets.clear();
  probe.set_origins.clear();
  for (std::size_t i = 0; i < doc.sets.size(); ++i) {
    if (doc.sets[i].first.rfind(id + ".", 0) == 0) continue;
    probe.sets.push_back(doc.sets[i]);
    if (i < doc.set_origins.size()) probe.set_origins.push_back(doc.set_origins[i]);
  }
  const Graph g = build_graph(std::move(probe), registry);
  const std::vector<Source> src = sources_of(g);
  auto of_type = [&](const std::string& type) {
    std::vector<const Source*> v;
    for (const Source& s : src)
      if (s.type == type) v.push_back(&s);
    return v;
  };
  std::vector<std::string> edges;
  // The fused track: the first FusedEstimate that an eval.trajectory reads, else the first one.
  const Source* fused = nullptr;
  for (const Source* s : of_type("FusedEstimate")) {
    const bool to_trajectory = std::any_of(g.edges.begin(), g.edges.end(), [&](const GraphEdge& e) {
      return e.from_label == s->label && g.nodes[e.to_node].stage == "eval.trajectory";
    });
    if (to_trajectory) {
      fused = s;
      break;
    }
    if (!fused) fused = s;
  }
  if (fused) edges.push_back(fused->label + " -> " + id + ".fused");
  for (const Source* s : of_type("GroundTruth"))
    if (s->camera < 0) {
      edges.push_back(s->label + " -> " + id + ".truth");
      break;
    }
  // Per camera: the track that feeds the fusion (else the first), the markers that feed that
  // track, and the depth that feeds those markers.
  for (std::size_t c = 0; c < g.rig->cameras.size(); ++c) {
    const std::string cam = g.rig->cameras[c].id;
    auto pick = [&](const std::string& type, std::optional<std::size_t> consumer) -> const Source* {
      const Source* first = nullptr;
      for (const Source* s : of_type(type)) {
        if (s->camera != static_cast<int>(c)) continue;
        if (!first) first = s;
        if (consumer && feeds(g, s->node, *consumer)) return s;
      }
      return first;
    };
    const Source* est = pick("TrackEstimate", fused ? std::optional<std::size_t>(fused->node) : std::nullopt);
    const Source* pose = pick("PoseMeasurement", est ? std::optional<std::size_t>(est->node) : std::nullopt);
    const Source* depth = pick("DepthFrame", pose ? std::optional<std::size_t>(pose->node) : std::nullopt);
    if (est) edges.push_back(fmt::format("{} -> {}.estimates[{}]", est->label, id, cam));
    if (pose) edges.push_back(fmt::format("{} -> {}.poses[{}]", pose->label, id, cam));
    if (depth) edges.push_back(fmt::format("{} -> {}.depth[{}]", depth->label, id, cam));
  }
  if (edges.empty())
    throw InputError("command line", "--view",
                     "the graph computes nothing the view shows (no FusedEstimate, TrackEstimate, PoseMeasurement, "
                     "DepthFrame or GroundTruth)");
  NodeSpec n;
  n.id = id;
  n.stage = kViewStage;
  n.params = nlohmann::json::object();
  if (where.address) n.params["address"] = *where.address;
  if (where.port) n.params["port"] = *where.port;
  n.origin = kViewOrigin;
  n.stage_origin = kViewOrigin;
  for (const auto& [k, v] : n.params.items()) n.param_origins[k] = kViewOrigin;
  doc.nodes.push_back(std::move(n));
  for (std::string& e : edges) {
    EdgeSpec es;
    const auto arrow = e.find(" -> ");
    es.from = e.substr(0, arrow);
    es.to = e.substr(arrow + 4);
    es.origin = kViewOrigin;
    doc.edges.push_back(std::move(es));
  }
}

}  // namespace rgbdflow::cli

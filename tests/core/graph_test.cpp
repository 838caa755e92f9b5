// Graph files: one test per validation rule, pinning its exact message; expansion, extends and
// overrides.
#include "test_stages.hpp"
#include "test_util.hpp"

#include <rgbdflow/graph.hpp>

#include <algorithm>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace rgbdflow::testing {
namespace {

using ::testing::ElementsAre;

class GraphTest : public ::testing::Test {
 protected:
  GraphTest() {
    add_test_stages(registry_);
    dir_.write("rig3.json", rig_json(3));
  }
  std::string file(const std::string& name) const { return (dir_.path() / name).string(); }
  std::vector<std::string> problems(const std::string& name, const std::string& text,
                                    std::vector<std::string> sets = {}) {
    dir_.write(name, text);
    return problems_of([&] { load_graph(dir_.path() / name, sets, registry_); });
  }
  Graph load(const std::string& name, const std::string& text, std::vector<std::string> sets = {}) {
    dir_.write(name, text);
    return load_graph(dir_.path() / name, sets, registry_);
  }
  Registry registry_;
  TempDir dir_;
};

constexpr const char* kChain = R"({
  "nodes": [
    {"id": "src", "stage": "test.source"},
    {"id": "p", "stage": "test.params", "params": {"theta": 0.5}},
    {"id": "sink", "stage": "test.sink"}
  ],
  "edges": ["src.out -> p.in", {"from": "p.out", "to": "sink.in"}]
})";

TEST_F(GraphTest, ValidChainLoadsInTopologicalOrderWithDefaults) {
  Graph g = load("g.json", kChain);
  ASSERT_EQ(g.nodes.size(), 3u);
  EXPECT_EQ(g.nodes[0].id, "src");
  EXPECT_EQ(g.nodes[2].id, "sink");
  const auto& p = g.nodes[static_cast<std::size_t>(g.find("p"))].params;
  EXPECT_DOUBLE_EQ(p["theta"].get<double>(), 0.5);
  EXPECT_DOUBLE_EQ(p["gain"].get<double>(), 1.0);  // default filled in
  EXPECT_EQ(p["mode"], "fast");
  EXPECT_EQ(g.edges.size(), 2u);
}

TEST_F(GraphTest, OutputUsesSayWhichOutputsAreConnectedAndWhetherAnyConsumerReadsThemWhole) {
  Graph g = load("uses.json", R"({
    "nodes": [
      {"id": "src", "stage": "test.source"},
      {"id": "a", "stage": "test.pass"}, {"id": "b", "stage": "test.pass"}, {"id": "lone", "stage": "test.pass"},
      {"id": "r1", "stage": "test.region_sink"}, {"id": "r2", "stage": "test.region_sink"},
      {"id": "r3", "stage": "test.region_sink"}, {"id": "s", "stage": "test.sink"}
    ],
    "edges": ["src.out -> a.in", "src.out -> b.in", "src.out -> lone.in", "a.out -> r1.in", "a.out -> r3.in",
              "b.out -> r2.in", "b.out -> s.in"]
  })");
  auto uses = [&](const char* id) {
    const auto u = output_uses(g, static_cast<std::size_t>(g.find(id)));
    EXPECT_EQ(u.size(), 1u) << id;
    return std::make_pair(u.at(0).connected, u.at(0).regions_only);
  };
  EXPECT_EQ(uses("src"), std::make_pair(true, false));    // test.pass reads whole
  EXPECT_EQ(uses("a"), std::make_pair(true, true));       // only region readers
  EXPECT_EQ(uses("b"), std::make_pair(true, false));      // a region reader and a whole one
  EXPECT_EQ(uses("lone"), std::make_pair(false, false));  // nothing connected
}

TEST_F(GraphTest, JsonSyntaxErrorNamesLineAndColumn) {
  const auto p = problems("bad.json", "{\n  \"nodes\": [\n    {\"id\": \"a\",, }\n  ]\n}\n");
  ASSERT_EQ(p.size(), 1u);
  EXPECT_EQ(p[0].rfind(file("bad.json") + ":3:16: JSON syntax error: ", 0), 0u) << p[0];
}

// --- comments (JSON with comments) ------------------------------------------------------------

TEST_F(GraphTest, CommentsAreAllowedWhereWhitespaceIs) {
  Graph g = load("g.json", R"(// a chain of three
{
  /* the source
     emits the tick */
  "nodes": [
    {"id": "src", "stage": "test.source"},  // first
    {"id": "p", "stage": "test.params", "params": {"theta": /* inline */ 0.5}},
    {"id": "sink", "stage": "test.sink"}
  ],
  "edges": ["src.out -> p.in", {"from": "p.out", "to": "sink.in"}]  // trailing
}
// the end)");
  ASSERT_EQ(g.nodes.size(), 3u);
  EXPECT_EQ(g.nodes[0].id, "src");
  EXPECT_EQ(g.nodes[1].id, "p");
  EXPECT_EQ(g.nodes[2].id, "sink");
  EXPECT_DOUBLE_EQ(g.nodes[1].params["theta"].get<double>(), 0.5);
  EXPECT_EQ(g.edges.size(), 2u);
}

TEST_F(GraphTest, CommentMarkersInsideStringsAreText) {
  Graph g = load("g.json", R"({"description": "see http://example.org /* not a comment */",
    "nodes": [{"id": "src", "stage": "test.source"}, {"id": "sink", "stage": "test.sink"}], "edges": ["src.out -> sink.in"]})");
  EXPECT_EQ(g.doc.description, "see http://example.org /* not a comment */");
}

TEST_F(GraphTest, SyntaxErrorAfterCommentsNamesTheLineAndColumnInTheFile) {
  // Line 4, column 16 is the second ',' (the comments are counted as text of the file).
  const auto p = problems("bad.json", "// one\n/* two\n   three */ {\"nodes\": [\n    {\"id\": \"a\",, }\n]}\n");
  ASSERT_EQ(p.size(), 1u);
  EXPECT_EQ(p[0].rfind(file("bad.json") + ":4:16: JSON syntax error: ", 0), 0u) << p[0];
}

TEST_F(GraphTest, UnterminatedCommentIsASyntaxError) {
  const auto p = problems("bad.json", "{\"nodes\": []\n /* never closed\n");
  ASSERT_EQ(p.size(), 1u);
  EXPECT_EQ(p[0].rfind(file("bad.json") + ":", 0), 0u) << p[0];
  EXPECT_NE(p[0].find("JSON syntax error: "), std::string::npos) << p[0];
  EXPECT_NE(p[0].find("missing closing '*/'"), std::string::npos) << p[0];
}

TEST_F(GraphTest, RigFilesMayCarryCommentsToo) {
  dir_.write("rig_c.json", "// two cameras\n" + rig_json(2).insert(1, "/* name and cameras */ "));
  Graph g = load("g.json", R"({"rig": "rig_c.json", "nodes": [{"id": "src", "stage": "test.camera_source"},
    {"id": "join", "stage": "test.join"}, {"id": "sink", "stage": "test.sink"}],
    "edges": ["src.out -> join.in", "join.out -> sink.in"]})");
  EXPECT_EQ(g.rig->cameras.size(), 2u);
}

TEST_F(GraphTest, UnknownStageSuggestsNearest) {
  const auto p = problems("g.json", R"({"nodes": [{"id": "src", "stage": "test.sourse"}]})");
  EXPECT_THAT(p, ElementsAre(file("g.json") + ": /nodes/0/stage: no stage 'test.sourse'; did you mean 'test.source'?"));
}

TEST_F(GraphTest, ParameterBelowExclusiveMinimum) {
  const auto p = problems("g.json", R"({"nodes": [{"id": "src", "stage": "test.source"},
    {"id": "p", "stage": "test.params", "params": {"theta": -1}}, {"id": "sink", "stage": "test.sink"}],
    "edges": ["src.out -> p.in", "p.out -> sink.in"]})");
  EXPECT_THAT(p,
              ElementsAre(file("g.json") +
                          ": /nodes/1/params/theta = -1. Violated constraint: theta > 0 (stage test.params, node p)."));
}

TEST_F(GraphTest, ParameterWrongTypeEnumAndRange) {
  const auto p = problems("g.json", R"({"nodes": [{"id": "src", "stage": "test.source"},
    {"id": "p", "stage": "test.params", "params": {"gain": 11, "mode": "slow", "count": 1.5, "enabled": "yes"}},
    {"id": "sink", "stage": "test.sink"}], "edges": ["src.out -> p.in", "p.out -> sink.in"]})");
  const std::string f = file("g.json");
  EXPECT_THAT(
      p,
      ElementsAre(
          f + ": /nodes/1/params/count = 1.5. Expected an integer (stage test.params, node p).",
          f + ": /nodes/1/params/enabled = \"yes\". Expected true or false (stage test.params, node p).",
          f + ": /nodes/1/params/gain = 11. Violated constraint: gain <= 10 (stage test.params, node p).",
          f + ": /nodes/1/params/mode = \"slow\". Expected one of \"fast\", \"exact\" (stage test.params, node p)."));
}

TEST_F(GraphTest, ParameterArrayItemsCheckedByTheSchemaValidator) {
  const auto p = problems("g.json", R"({"nodes": [{"id": "src", "stage": "test.source"},
    {"id": "p", "stage": "test.params", "params": {"weights": [1, "x"]}},
    {"id": "sink", "stage": "test.sink"}], "edges": ["src.out -> p.in", "p.out -> sink.in"]})");
  ASSERT_EQ(p.size(), 1u);
  EXPECT_EQ(p[0].rfind(file("g.json") + ": /nodes/1/params/weights = [1,\"x\"]. Violated constraint at [1]: ", 0), 0u)
      << p[0];
}

// --- cross-parameter rules (StageInfo::check_rules) -------------------------------------------

constexpr const char* kRulesChain = R"({"nodes": [{"id": "src", "stage": "test.source"},
    {"id": "r", "stage": "test.rules", "params": {"lo": 2, "hi": 1}}, {"id": "sink", "stage": "test.sink"}],
    "edges": ["src.out -> r.in", "r.out -> sink.in"]})";

TEST_F(GraphTest, BrokenRuleNamesTheParameterByItsJsonPointer) {
  EXPECT_THAT(
      problems("g.json", kRulesChain),
      ElementsAre(file("g.json") + ": /nodes/1/params/hi: must be greater than lo (stage test.rules, node r)."));
}

TEST_F(GraphTest, BrokenRuleInsideAnObjectParameterPointsIntoIt) {
  const auto p = problems("g.json", R"({"nodes": [{"id": "src", "stage": "test.source"},
    {"id": "r", "stage": "test.rules", "params": {"window": {"size": 4}}}, {"id": "sink", "stage": "test.sink"}],
    "edges": ["src.out -> r.in", "r.out -> sink.in"]})");
  EXPECT_THAT(p,
              ElementsAre(file("g.json") + ": /nodes/1/params/window/size: must be odd (stage test.rules, node r)."));
}

TEST_F(GraphTest, RuleBrokenByADefaultPointsAtTheNodesParams) {
  // hi is not written: the default (1) breaks the rule with lo = 5.
  const auto p = problems("g.json", R"({"nodes": [{"id": "src", "stage": "test.source"},
    {"id": "r", "stage": "test.rules", "params": {"lo": 5}}, {"id": "sink", "stage": "test.sink"}],
    "edges": ["src.out -> r.in", "r.out -> sink.in"]})");
  EXPECT_THAT(
      p, ElementsAre(file("g.json") + ": /nodes/1/params/hi: must be greater than lo (stage test.rules, node r)."));
}

TEST_F(GraphTest, RuleBrokenOnTheCommandLineNamesTheSet) {
  dir_.write("base.json", R"({"nodes": [{"id": "src", "stage": "test.source"}, {"id": "r", "stage": "test.rules"},
    {"id": "sink", "stage": "test.sink"}], "edges": ["src.out -> r.in", "r.out -> sink.in"]})");
  EXPECT_THAT(problems("v.json", R"({"extends": "base.json"})", {"r.hi=-1"}),
              ElementsAre("command line: --set r.hi: must be greater than lo (stage test.rules, node r)."));
  // Fixed on the command line, the graph loads.
  EXPECT_TRUE(problems("v.json", R"({"extends": "base.json"})", {"r.hi=-1", "r.lo=-2"}).empty());
}

TEST_F(GraphTest, RulesAreNotCheckedWhileTheSchemaIsBroken) {
  const auto p = problems("g.json", R"({"nodes": [{"id": "src", "stage": "test.source"},
    {"id": "r", "stage": "test.rules", "params": {"lo": 2, "hi": "x"}}, {"id": "sink", "stage": "test.sink"}],
    "edges": ["src.out -> r.in", "r.out -> sink.in"]})");
  EXPECT_THAT(
      p, ElementsAre(file("g.json") + ": /nodes/1/params/hi = \"x\". Expected a number (stage test.rules, node r)."));
}

TEST_F(GraphTest, UnknownParameterSuggestsNearest) {
  const auto p = problems("g.json", R"({"nodes": [{"id": "src", "stage": "test.source"},
    {"id": "p", "stage": "test.params", "params": {"thetta": 1}}, {"id": "sink", "stage": "test.sink"}],
    "edges": ["src.out -> p.in", "p.out -> sink.in"]})");
  EXPECT_THAT(
      p,
      ElementsAre(
          file("g.json") +
          ": /nodes/1/params/thetta: unknown parameter 'thetta' of stage test.params; did you mean 'theta'? (node p)"));
}

TEST_F(GraphTest, UnknownPortNamesThePortsThereAre) {
  const auto p =
      problems("g.json", R"({"nodes": [{"id": "src", "stage": "test.source"}, {"id": "sink", "stage": "test.sink"}],
    "edges": ["src.output -> sink.in"]})");
  EXPECT_THAT(p, ElementsAre(file("g.json") + ": /edges/0/from: node 'src' (stage test.source) has no output port "
                                              "'output'; did you mean 'out'? (outputs: out)"));
}

TEST_F(GraphTest, TypeMismatchBetweenEdgeEnds) {
  const auto p =
      problems("g.json", R"({"nodes": [{"id": "src", "stage": "test.source"}, {"id": "o", "stage": "test.other_sink"}],
    "edges": ["src.out -> o.in"]})");
  EXPECT_THAT(p, ElementsAre(file("g.json") +
                             ": /edges/0: type mismatch: src.out sends TestValue but o.in expects OtherValue"));
}

TEST_F(GraphTest, RequiredInputLeftUnconnected) {
  const auto p =
      problems("g.json", R"({"nodes": [{"id": "src", "stage": "test.source"}, {"id": "sink", "stage": "test.sink"}]})");
  EXPECT_THAT(p,
              ElementsAre(file("g.json") + ": /nodes/1: input 'in' of node 'sink' (stage test.sink) is not connected"));
}

TEST_F(GraphTest, OptionalInputMayStayUnconnected) {
  EXPECT_NO_THROW(load("g.json", kChain));  // test.params has an optional "aux" input
}

TEST_F(GraphTest, CycleIsNamed) {
  const auto p = problems("g.json", R"({"nodes": [{"id": "src", "stage": "test.source"},
    {"id": "a", "stage": "test.params"}, {"id": "b", "stage": "test.params"}],
    "edges": ["src.out -> a.in", "a.out -> b.in", "b.out -> a.aux"]})");
  EXPECT_THAT(p, ElementsAre(file("g.json") + ": the graph has a cycle: a -> b -> a"));
}

TEST_F(GraphTest, DuplicateNodeId) {
  const auto p = problems(
      "g.json", R"({"nodes": [{"id": "src", "stage": "test.source"}, {"id": "src", "stage": "test.source"}]})");
  EXPECT_THAT(p, ElementsAre(file("g.json") + ": /nodes/1/id: duplicate node id 'src' (first defined at /nodes/0)"));
}

TEST_F(GraphTest, MissingFiles) {
  const auto p = problems("g.json", R"({"rig": "nowhere.json", "nodes": [{"id": "src", "stage": "test.source"},
    {"id": "p", "stage": "test.params", "params": {"data": "missing.csv"}}, {"id": "sink", "stage": "test.sink"}],
    "edges": ["src.out -> p.in", "p.out -> sink.in"]})");
  const std::string d = dir_.path().string();
  EXPECT_THAT(p, ElementsAre(file("g.json") + ": /rig: file not found: " + d + "/nowhere.json",
                             file("g.json") + ": /nodes/1/params/data: file not found: " + d +
                                 "/missing.csv (parameter 'data' of node p)"));
}

// A rig that does not load expands no per-camera node; a --set of one is not reported again as
// naming no node (the rig is the cause), while a --set of a node that exists nowhere still is.
TEST_F(GraphTest, MissingRigIsTheOneProblemOfItsPerCameraOverrides) {
  const auto p = problems("g.json", R"({"rig": "nowhere.json", "nodes": [{"id": "src", "stage": "test.source"}],
    "per_camera": {"nodes": [{"id": "p_${camera}", "stage": "test.params"}], "edges": ["src.out -> p_${camera}.in"]}})",
                          {"p_${camera}.gain=2", "nosuch.gain=2"});
  const std::string d = dir_.path().string();
  EXPECT_THAT(p, ElementsAre(file("g.json") + ": /rig: file not found: " + d + "/nowhere.json",
                             "command line: --set nosuch.gain: no node 'nosuch'"));
}

TEST_F(GraphTest, MissingExtendsFile) {
  const auto p = problems("g.json", R"({"extends": "base.json"})");
  EXPECT_THAT(p, ElementsAre(file("g.json") + ": /extends: file not found: " + dir_.path().string() + "/base.json"));
}

TEST_F(GraphTest, AnExtendsChainOf15000FilesIsOneProblemNotACrash) {
  // g0 extends g1 extends ... g14999: each level is one recursion of the loader. Bounded at 64.
  for (int i = 0; i < 15000; ++i)
    dir_.write("g" + std::to_string(i) + ".json", R"({"extends": "g)" + std::to_string(i + 1) + R"(.json"})");
  dir_.write("g15000.json", kChain);
  const auto p = problems_of([&] { load_graph(dir_.path() / "g0.json", {}, registry_); });
  EXPECT_THAT(p, ElementsAre(file("g63.json") +
                             ": /extends: an \"extends\" chain deeper than 64 files (a generated chain?)"));
  // 64 files are fine: h extends g2 ... g63 extends g64, the graph itself.
  dir_.write("g64.json", kChain);
  dir_.write("h.json", R"({"extends": "g2.json"})");
  EXPECT_NO_THROW(load_graph(dir_.path() / "h.json", {}, registry_));
}

TEST_F(GraphTest, UnknownNodeInEdge) {
  const auto p =
      problems("g.json", R"({"nodes": [{"id": "src", "stage": "test.source"}, {"id": "sink", "stage": "test.sink"}],
    "edges": ["src.out -> snk.in"]})");
  EXPECT_THAT(p,
              ElementsAre(file("g.json") + ": /edges/0/to: no node 'snk'; did you mean 'sink'?",
                          file("g.json") + ": /nodes/1: input 'in' of node 'sink' (stage test.sink) is not connected"));
}

TEST_F(GraphTest, FailedEdgeDoesNotAlsoReportItsInputUnconnected) {
  const auto p =
      problems("g.json", R"({"nodes": [{"id": "src", "stage": "test.source"}, {"id": "sink", "stage": "test.sink"}],
    "edges": ["src.nope -> sink.in"]})");
  ASSERT_EQ(p.size(), 1u);
}

TEST_F(GraphTest, InputConnectedTwice) {
  const auto p =
      problems("g.json", R"({"nodes": [{"id": "a", "stage": "test.source"}, {"id": "b", "stage": "test.source"},
    {"id": "sink", "stage": "test.sink"}], "edges": ["a.out -> sink.in", "b.out -> sink.in"]})");
  EXPECT_THAT(p, ElementsAre(file("g.json") + ": /edges/1/to: input sink.in is already connected (by " +
                             file("g.json") + " /edges/0)"));
}

TEST_F(GraphTest, UnknownTopLevelField) {
  const auto p = problems("g.json", R"({"node": []})");
  EXPECT_THAT(p, ElementsAre(file("g.json") + ": /node: unknown field 'node'; did you mean 'nodes'?"));
}

TEST_F(GraphTest, GraphWithoutSource) {
  const auto p = problems("g.json", R"({"nodes": []})");
  EXPECT_THAT(p, ElementsAre(file("g.json") +
                             ": the graph has no source node (a stage without inputs, such as capture.simulator)"));
}

TEST_F(GraphTest, ThreeMistakesReportedTogether) {
  const auto p = problems("g.json", R"({"nodes": [{"id": "src", "stage": "test.source"},
    {"id": "p", "stage": "test.params", "params": {"theta": 0}}, {"id": "x", "stage": "test.nope"},
    {"id": "sink", "stage": "test.sink"}], "edges": ["src.out -> p.in", "p.outt -> sink.in"]})");
  ASSERT_EQ(p.size(), 3u);
  EXPECT_NE(p[0].find("/nodes/1/params/theta = 0. Violated constraint: theta > 0"), std::string::npos);
  EXPECT_NE(p[1].find("/nodes/2/stage: no stage 'test.nope'"), std::string::npos);
  EXPECT_NE(p[2].find("/edges/1/from: node 'p' (stage test.params) has no output port 'outt'"), std::string::npos);
}

// --- per-camera expansion ------------------------------------------------------------------------

constexpr const char* kCameraGraph = R"({
  "rig": "rig3.json",
  "nodes": [{"id": "src", "stage": "test.camera_source"}, {"id": "join", "stage": "test.join"},
            {"id": "sink", "stage": "test.sink"}],
  "per_camera": {
    "nodes": [{"id": "pass_${camera}", "stage": "test.pass", "params": {"jitter_us": 0}}],
    "edges": ["src.out -> pass_${camera}.in", "pass_${camera}.out -> join.in"]
  },
  "edges": ["join.out -> sink.in"]
})";

TEST_F(GraphTest, PerCameraChainIsInstantiatedForEachCamera) {
  Graph g = load("g.json", kCameraGraph);
  EXPECT_EQ(g.nodes.size(), 6u);
  for (const char* id : {"pass_k0", "pass_k1", "pass_k2"}) {
    const int i = g.find(id);
    ASSERT_GE(i, 0) << id;
    EXPECT_EQ(g.nodes[static_cast<std::size_t>(i)].template_id, "pass_${camera}");
  }
  EXPECT_EQ(g.nodes[static_cast<std::size_t>(g.find("pass_k2"))].camera, CameraScope::one(2));
  EXPECT_EQ(g.nodes[static_cast<std::size_t>(g.find("join"))].camera, CameraScope::none());
  // 3 edges in, 3 into the join, 1 to the sink; the join's slot for camera 1 comes from pass_k1.
  EXPECT_EQ(g.edges.size(), 7u);
  bool found = false;
  for (const auto& e : g.edges)
    if (e.to_label == "join.in[k1]") {
      EXPECT_EQ(e.from_label, "pass_k1.out");
      found = true;
    }
  EXPECT_TRUE(found);
}

std::vector<std::string> node_ids(const Graph& g) {
  std::vector<std::string> ids;
  for (const auto& n : g.nodes) ids.push_back(n.id);
  std::sort(ids.begin(), ids.end());
  return ids;
}

TEST_F(GraphTest, CamerasRestrictThePerCameraExpansionAndKeepTheRig) {
  std::string text = kCameraGraph;
  text.insert(1, R"("cameras": ["k2", "k0"],)");
  Graph g = load("g.json", text);
  EXPECT_THAT(node_ids(g), ElementsAre("join", "pass_k0", "pass_k2", "sink", "src"));
  EXPECT_EQ(g.rig->cameras.size(), 3u);  // the whole rig: indices and extrinsics unchanged
  EXPECT_THAT(g.cameras, ElementsAre(0u, 2u));
  EXPECT_EQ(g.nodes[static_cast<std::size_t>(g.find("pass_k2"))].camera, CameraScope::one(2));
  std::vector<std::string> into_join;
  for (const auto& e : g.edges)
    if (e.to_label.starts_with("join.")) into_join.push_back(e.from_label + " -> " + e.to_label);
  EXPECT_THAT(into_join, ElementsAre("pass_k0.out -> join.in[k0]", "pass_k2.out -> join.in[k2]"));
}

TEST_F(GraphTest, CamerasSetOnTheCommandLine) {
  EXPECT_THAT(node_ids(load("g.json", kCameraGraph, {"cameras=k1"})), ElementsAre("join", "pass_k1", "sink", "src"));
  EXPECT_THAT(node_ids(load("g.json", kCameraGraph, {R"(cameras=["k0","k2"])"})),
              ElementsAre("join", "pass_k0", "pass_k2", "sink", "src"));
  EXPECT_THAT(node_ids(load("g.json", kCameraGraph, {"cameras=[k1, k2]"})),
              ElementsAre("join", "pass_k1", "pass_k2", "sink", "src"));
  // The command line replaces the file's list.
  std::string text = kCameraGraph;
  text.insert(1, R"("cameras": ["k0"],)");
  EXPECT_THAT(node_ids(load("h.json", text, {"cameras=k2"})), ElementsAre("join", "pass_k2", "sink", "src"));
}

TEST_F(GraphTest, CamerasNotInTheRigAreReportedWithTheirPointer) {
  std::string text = kCameraGraph;
  text.insert(1, R"("cameras": ["k0", "k7"],)");
  EXPECT_THAT(problems("g.json", text),
              ElementsAre(file("g.json") + ": /cameras/1: no camera 'k7' in the rig "
                                           "rig3.json; did you mean 'k0'? (cameras: k0, k1, k2)"));
  EXPECT_THAT(problems("g.json", kCameraGraph, {"cameras=k1,k5"}),
              ElementsAre("command line: --set cameras: no camera 'k5' in the rig rig3.json; did you mean 'k0'? "
                          "(cameras: k0, k1, k2)"));
  text = kCameraGraph;
  text.insert(1, R"("cameras": "k0",)");
  EXPECT_THAT(problems("g.json", text),
              ElementsAre(file("g.json") + ": /cameras = \"k0\". Expected an array of camera ids of the rig, e.g. "
                                           "[\"k0\", \"k1\"]"));
  EXPECT_THAT(problems("g.json", kCameraGraph, {"cameras={}"}),
              ElementsAre("command line: --set cameras={}: expected cameras=[\"k0\",\"k1\"] or cameras=k0,k1 (camera "
                          "ids of the rig)"));
}

TEST_F(GraphTest, CamerasPlaceholderInParametersListsTheSelectedCameras) {
  // test.sink's sample_ticks takes integers, so the substituted list is reported: it shows the ids.
  std::string text = kCameraGraph;
  text.insert(1, R"("cameras": ["k1", "k2"],)");
  const auto p = problems("g.json", text, {"sink.sample_ticks=${cameras}"});
  ASSERT_EQ(p.size(), 1u);
  EXPECT_THAT(p[0], ::testing::HasSubstr("--set sink.sample_ticks = [\"k1\",\"k2\"]. Violated constraint"));
}

TEST_F(GraphTest, PerCameraNodeNeedsCameraInItsId) {
  const auto p = problems("g.json", R"({"rig": "rig3.json", "nodes": [{"id": "src", "stage": "test.source"}],
    "per_camera": {"nodes": [{"id": "pass", "stage": "test.pass"}], "edges": ["src.out -> pass.in"]}})");
  ASSERT_GE(p.size(), 1u);
  EXPECT_EQ(p[0], file("g.json") +
                      ": /per_camera/nodes/0/id: per-camera node id 'pass' must contain ${camera} so that each "
                      "camera's copy has its own id");
}

TEST_F(GraphTest, ExtendsOverridesStageAndParamsAndSetOverridesFromCommandLine) {
  dir_.write("base.json", kChain);
  Graph g = load("variant.json", R"({"extends": "base.json", "nodes": [{"id": "p", "params": {"gain": 2}}]})",
                 {"p.theta=0.25", "p.mode=exact"});
  const auto& p = g.nodes[static_cast<std::size_t>(g.find("p"))].params;
  EXPECT_DOUBLE_EQ(p["gain"].get<double>(), 2.0);
  EXPECT_DOUBLE_EQ(p["theta"].get<double>(), 0.25);
  EXPECT_EQ(p["mode"], "exact");
}

TEST_F(GraphTest, SetStageSwapsTheStageAndBadSetIsReported) {
  dir_.write("base.json", kChain);
  const auto p = problems("v.json", R"({"extends": "base.json"})", {"p.theta=-2", "q.theta=1"});
  EXPECT_THAT(
      p, ElementsAre("command line: --set p.theta = -2. Violated constraint: theta > 0 (stage test.params, node p).",
                     "command line: --set q.theta: no node 'q'; did you mean 'p'?"));
  // Swapping the stage keeps the node's parameters, which the new stage must accept.
  EXPECT_THAT(problems("v2.json", R"({"extends": "base.json"})", {"p.stage=test.pass"}),
              ElementsAre(file("base.json") +
                          ": /nodes/1/params/theta: unknown parameter 'theta' of stage test.pass (node p)"));
  Graph g = load("v3.json", R"({"extends": "base.json", "nodes": [{"id": "p", "params": {"theta": null}}]})",
                 {"p.stage=test.pass"});
  EXPECT_EQ(g.nodes[static_cast<std::size_t>(g.find("p"))].stage, "test.pass");
}

TEST_F(GraphTest, ProblemsOfAGraphFilesSetPointAtTheSetEntry) {
  dir_.write("base.json", kChain);
  dir_.write("r.json", R"({"nodes": [{"id": "src", "stage": "test.source"}, {"id": "r", "stage": "test.rules"},
    {"id": "sink", "stage": "test.sink"}], "edges": ["src.out -> r.in", "r.out -> sink.in"]})");
  EXPECT_THAT(
      problems("v.json", R"({"extends": "base.json", "set": {"p.theta": -1, "p.data": "none.csv"}})"),
      ElementsAre(file("v.json") + ": /set/p.theta = -1. Violated constraint: theta > 0 (stage test.params, node p).",
                  file("v.json") + ": /set/p.data: file not found: " + (dir_.path() / "none.csv").string() +
                      " (parameter 'data' of node p)"));
  EXPECT_THAT(problems("v2.json", R"({"extends": "base.json", "set": {"p.stage": "test.pas"}})"),
              ElementsAre(file("v2.json") + ": /set/p.stage: no stage 'test.pas'; did you mean 'test.pass'?"));
  EXPECT_THAT(problems("v3.json", R"({"extends": "r.json", "set": {"r.hi": -1}})"),
              ElementsAre(file("v3.json") + ": /set/r.hi: must be greater than lo (stage test.rules, node r)."));
}

TEST_F(GraphTest, SetOnErrorMustBeCancelOrDropTick) {
  EXPECT_THAT(problems("g.json", kChain, {"p.on_error=skip"}),
              ElementsAre("command line: --set p.on_error = \"skip\". Expected \"cancel\" or \"drop_tick\""));
  Graph g = load("g.json", kChain, {"p.on_error=drop_tick"});
  EXPECT_EQ(g.nodes[static_cast<std::size_t>(g.find("p"))].on_error, "drop_tick");
}

TEST_F(GraphTest, SetInsideAParameterWithoutFieldsIsReported) {
  EXPECT_THAT(problems("g.json", kChain, {"p.theta.x=1"}),
              ElementsAre("command line: --set p.theta.x: cannot set 'x' inside parameter 'theta' = 0.5"));
}

TEST_F(GraphTest, UnknownStageOfOneCamerasCopyIsTheOnlyProblem) {
  // pass_k1's edges are left out; pass_k2's are still made, so nothing else is reported.
  EXPECT_THAT(problems("g.json", kCameraGraph, {"pass_k1.stage=test.pas"}),
              ElementsAre("command line: --set pass_k1.stage: no stage 'test.pas'; did you mean 'test.pass'?"));
}

TEST_F(GraphTest, RelativePathsResolveAgainstTheDefiningFile) {
  dir_.write("sub/data.csv", "x\n");
  dir_.write("sub/base.json", R"({"nodes": [{"id": "src", "stage": "test.source"},
    {"id": "p", "stage": "test.params", "params": {"data": "data.csv"}}, {"id": "sink", "stage": "test.sink"}],
    "edges": ["src.out -> p.in", "p.out -> sink.in"]})");
  Graph g = load("top.json", R"({"extends": "sub/base.json"})");
  EXPECT_EQ(g.nodes[static_cast<std::size_t>(g.find("p"))].params["data"], (dir_.path() / "sub" / "data.csv").string());
}

TEST_F(GraphTest, RemovingANodeRemovesItsEdges) {
  dir_.write("base.json", kChain);
  const auto p = problems("v.json", R"({"extends": "base.json", "nodes": [{"id": "p", "remove": true}],
    "edges": ["src.out -> sink.in"]})");
  EXPECT_TRUE(p.empty()) << (p.empty() ? "" : p[0]);
}

TEST_F(GraphTest, DotListsNodesAndCameraClusters) {
  Graph g = load("g.json", kCameraGraph);
  const std::string dot = to_dot(g);
  EXPECT_NE(dot.find("subgraph \"cluster_k1\""), std::string::npos);
  EXPECT_NE(dot.find("\"pass_k1\" -> \"join\" [label=\"out -> in[k1]\""), std::string::npos) << dot;
}

}  // namespace
}  // namespace rgbdflow::testing

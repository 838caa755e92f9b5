// libFuzzer target: the graph loader and validator (load_graph: JSON with comments, extends,
// per-camera expansion, overrides, parameter schemas and rules, edges, topology) on an arbitrary
// graph file, with the core test stages as the registry and a one-camera rig beside it
// ("rig": "rig.json"). Only InputError may come out; anything else (another exception, a crash,
// a sanitizer report, a hang) is a finding.
#include "fuzz_util.hpp"

#include "test_stages.hpp"

#include <rgbdflow/error.hpp>
#include <rgbdflow/graph.hpp>
#include <rgbdflow/registry.hpp>

namespace {

const rgbdflow::Registry& registry() {
  static rgbdflow::Registry r;
  static const bool added = (rgbdflow::testing::add_test_stages(r), true);
  (void)added;
  return r;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace rgbdflow;
  const auto& dir = fuzz::scratch_dir();
  static const bool rig_written = (fuzz::write_file(dir / "rig.json", fuzz::kTwoCameraRig), true);
  (void)rig_written;
  const auto parts = fuzz::split_input(data, size, 2);  // the graph, then a base graph it may extend
  fuzz::write_file(dir / "graph.json", parts[0]);
  fuzz::write_file(dir / "base.json", parts[1]);
  try {
    const Graph g = load_graph(dir / "graph.json", {}, registry());
    (void)to_dot(g);
  } catch (const InputError&) {}
  return 0;
}

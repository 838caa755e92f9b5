// Registry: loading plugin libraries, and rejecting non-plugins, wrong ABI versions and
// duplicate stage names with the reason.
#include "test_stages.hpp"

#include <rgbdflow/registry.hpp>

#include <gtest/gtest.h>

namespace rgbdflow::testing {
namespace {

namespace fs = std::filesystem;
const fs::path kFixtures = RGBDFLOW_TEST_FIXTURE_DIR;

TEST(Registry, LoadsAPluginAndCreatesItsStage) {
  Registry r;
  ASSERT_TRUE(r.load_library(kFixtures / "librgbdflow_fixture_a.so"));
  const auto* e = r.find("test.fixture_a");
  ASSERT_NE(e, nullptr);
  EXPECT_EQ(e->origin, fs::weakly_canonical(kFixtures / "librgbdflow_fixture_a.so").string());
  EXPECT_TRUE(e->info.is_stateful);
  EXPECT_EQ(e->info.outputs.at(0).type, "GroundTruth");
  std::shared_ptr<Stage> s = r.create("test.fixture_a");
  EXPECT_NE(s, nullptr);
}

TEST(Registry, StageKeepsItsLibraryLoadedAfterTheRegistryIsGone) {
  std::shared_ptr<Stage> s;
  {
    Registry r;
    ASSERT_TRUE(r.load_library(kFixtures / "librgbdflow_fixture_a.so"));
    s = r.create("test.fixture_a");
  }
  // Calling into the stage's code after the registry died must still work.
  std::vector<MessagePtr> in, out(1);
  StageIO::Layout layout;
  layout.output_offset = {0};
  layout.output_per_camera = {false};
  layout.output_slots = 1;
  StageIO io(&layout, 3, 0, &in, &out);
  s->process(io);
  ASSERT_NE(out[0], nullptr);
  EXPECT_EQ(out[0]->tick, 3u);
  EXPECT_EQ(out[0]->type_name(), "GroundTruth");
}

TEST(Registry, RejectsALibraryThatIsNotAPlugin) {
  Registry r;
  EXPECT_FALSE(r.load_library(kFixtures / "librgbdflow_not_a_plugin.so"));
  ASSERT_EQ(r.rejections().size(), 1u);
  EXPECT_EQ(r.rejections()[0].reason,
            "not an rgbdflow plugin (no rgbdflow_plugin_abi / rgbdflow_plugin_manifest symbol)");
}

TEST(Registry, RejectsAWrongAbiVersion) {
  Registry r;
  EXPECT_FALSE(r.load_library(kFixtures / "librgbdflow_fixture_wrong_abi.so"));
  ASSERT_EQ(r.rejections().size(), 1u);
  EXPECT_EQ(r.rejections()[0].reason, "ABI mismatch: built for rgbdflow ABI 999, this rgbdflow has ABI " +
                                          std::to_string(kAbiVersion) + "; rebuild the plugin");
  EXPECT_EQ(r.find("test.fixture_wrong_abi"), nullptr);
}

TEST(Registry, ALibraryWithABrokenDeclarationIsOneRejectionAndTheRestLoads) {
  Registry r;
  EXPECT_FALSE(r.load_library(kFixtures / "librgbdflow_fixture_broken.so"));
  ASSERT_EQ(r.rejections().size(), 1u);
  EXPECT_EQ(r.rejections()[0].reason,
            "a stage's declaration is broken: stage test.fixture_broken: rule at '/x' names no declared parameter");
  EXPECT_EQ(r.find("test.fixture_broken"), nullptr);
  // The same folder's good library still loads, before and after it.
  Registry all;
  all.load_directory(kFixtures);
  EXPECT_NE(all.find("test.fixture_a"), nullptr);
  EXPECT_EQ(all.find("test.fixture_broken"), nullptr);
}

TEST(Registry, RejectsADuplicateStageNameNamingBothLibraries) {
  Registry r;
  r.load_directory(kFixtures);
  // Loaded in name order: fixture_a, fixture_dup (defines test.fixture_a again), ...
  const auto a = fs::weakly_canonical(kFixtures / "librgbdflow_fixture_a.so").string();
  bool found = false;
  for (const auto& rej : r.rejections()) {
    if (rej.library.filename() == "librgbdflow_fixture_dup.so") {
      EXPECT_EQ(rej.reason, "stage 'test.fixture_a' is defined twice: already by " + a);
      found = true;
    }
  }
  EXPECT_TRUE(found);
  EXPECT_EQ(r.rejections().size(), 4u);  // broken, dup, not_a_plugin, wrong_abi
  EXPECT_EQ(r.find("test.fixture_a")->origin, a);
}

TEST(Registry, DirectAddRefusesDuplicates) {
  Registry r;
  add_test_stages(r);
  EXPECT_THROW(add_test_stages(r), std::invalid_argument);
}

TEST(Registry, ShippedPluginsAllLoad) {
  // Every library the build put in the plugin folder is a valid plugin.
  Registry r;
  r.load_directory(RGBDFLOW_BUILD_PLUGIN_DIR);
  for (const auto& rej : r.rejections()) ADD_FAILURE() << rej.library << ": " << rej.reason;
}

}  // namespace
}  // namespace rgbdflow::testing

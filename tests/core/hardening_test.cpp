// Hostile input to the core (issue 15): the JSON reader's limits (depth, duplicate keys, number
// range), plugin files checked before dlopen, rig ids and depth scales, and waits that wake on a
// stop request.
#include "test_util.hpp"

#include <rgbdflow/error.hpp>
#include <rgbdflow/json_file.hpp>
#include <rgbdflow/registry.hpp>
#include <rgbdflow/rig.hpp>
#include <rgbdflow/stage.hpp>

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <thread>

namespace rgbdflow {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// The one problem of parse_json(text), as "file: /pointer: message" text.
std::string problem_of(const std::string& text) {
  try {
    parse_json(text, "doc.json");
  } catch (const InputError& e) {
    EXPECT_EQ(e.problems().size(), 1u);
    return e.problems().at(0).to_string();
  }
  return "no problem";
}

std::string nested(int depth) {
  return std::string(static_cast<std::size_t>(depth), '[') + std::string(static_cast<std::size_t>(depth), ']');
}

TEST(JsonFile, NestingUpToTheLimitParsesOneLevelMoreIsRefused) {
  EXPECT_EQ(parse_json(nested(static_cast<int>(kMaxJsonDepth)), "doc.json").dump(),
            nested(static_cast<int>(kMaxJsonDepth)));
  std::string pointer;
  for (std::size_t i = 0; i < kMaxJsonDepth; ++i) pointer += "/0";
  EXPECT_EQ(problem_of(nested(static_cast<int>(kMaxJsonDepth) + 1)),
            "doc.json: " + pointer +
                ": nested deeper than 100 levels of objects and arrays (the limit for any JSON document)");
}

TEST(JsonFile, EightyFiveThousandLevelsAreRefusedWithoutRecursion) {
  const std::string p = problem_of(R"({"a": {"b c": [1, )" + nested(85000) + "]}}");
  EXPECT_EQ(p.rfind("doc.json: /a/b c/1/0/0/", 0), 0u) << p.substr(0, 200);
  EXPECT_NE(p.find("nested deeper than 100 levels"), std::string::npos);
}

TEST(JsonFile, DuplicateKeysAreRefusedWithTheirPointer) {
  EXPECT_EQ(problem_of(R"({"a": 1, "b/~": [{"c": 1, "c": 2}]})"),
            "doc.json: /b~1~0/0/c: duplicate key \"c\": the object already has this field (remove one of them)");
  // The same key in different objects is fine.
  EXPECT_EQ(parse_json(R"({"a": {"c": 1}, "b": {"c": 2}})", "doc.json")["b"]["c"], 2);
}

TEST(JsonFile, NumbersOutsideTheRangeOfADoubleAreRefusedWithTheirValue) {
  EXPECT_EQ(problem_of(R"({"x": [0, -1e400]})"),
            "doc.json: /x/1 = -1e400. Expected a number within the range of a double (magnitude below 1.8e308)");
  EXPECT_EQ(problem_of("1E+999"),
            "doc.json: = 1E+999. Expected a number within the range of a double (magnitude below 1.8e308)");
  // The largest double and integers beyond 64 bits (read as doubles) are numbers.
  EXPECT_EQ(parse_json("[1.7976931348623157e308]", "doc.json")[0].get<double>(), 1.7976931348623157e308);
  EXPECT_EQ(parse_json("[18446744073709551616]", "doc.json")[0].get<double>(), 18446744073709551616.0);
  // NaN and Infinity are not JSON at all.
  EXPECT_NE(problem_of("[NaN]").find("doc.json:1:2: JSON syntax error"), std::string::npos);
}

TEST(JsonFile, CommentsAreAllowedAndSyntaxErrorsKeepLineAndColumn) {
  EXPECT_EQ(parse_json("// c\n{\"a\": /* x */ 1}", "doc.json")["a"], 1);
  EXPECT_NE(problem_of("{\n  \"a\": 1,,\n}").find("doc.json:2:10: JSON syntax error"), std::string::npos)
      << problem_of("{\n  \"a\": 1,,\n}");
}

TEST(JsonFile, AFileThatIsNotRegularIsRefused) {
  try {
    read_json_file("/dev/zero");
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.problems().at(0).to_string(), "/dev/zero: not a regular file (expected a JSON file)");
  }
}

// --- plugin files ---------------------------------------------------------------------------

class PluginFiles : public ::testing::Test {
 protected:
  PluginFiles() : dir_(fs::temp_directory_path() / ("rgbdflow_plugin_files_" + std::to_string(::getpid()))) {
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    fs::copy_file(fs::path(RGBDFLOW_TEST_FIXTURE_DIR) / "librgbdflow_fixture_a.so", dir_ / "libgood.so");
  }
  ~PluginFiles() override { fs::remove_all(dir_); }
  // The reason the registry gave for `name`, after loading the folder ("" when not rejected).
  std::string reason(const Registry& r, const std::string& name) const {
    for (const auto& rej : r.rejections())
      if (rej.library == dir_ / name) return rej.reason;
    return "";
  }
  fs::path dir_;
};

TEST_F(PluginFiles, BrokenFilesAreSkippedWithTheirReasonAndTheGoodOneLoads) {
  fs::copy_file(dir_ / "libgood.so", dir_ / "libcut.so");
  fs::resize_file(dir_ / "libcut.so", fs::file_size(dir_ / "libgood.so") - 100);  // the section headers cut
  fs::copy_file(dir_ / "libgood.so", dir_ / "libhalf.so");
  fs::resize_file(dir_ / "libhalf.so", 4096 + 64);  // a loadable segment cut
  fs::create_symlink("b.so", dir_ / "a.so");
  fs::create_symlink("a.so", dir_ / "b.so");
  fs::create_symlink("nowhere.so", dir_ / "dangling.so");
  std::ofstream(dir_ / "text.so") << "hello\n";
  std::ofstream(dir_ / "zeros.so") << std::string(100, '\0');
  fs::create_directories(dir_ / "folder.so");
  Registry r;
  r.load_directory(dir_);
  EXPECT_NE(r.find("test.fixture_a"), nullptr);
  EXPECT_EQ(reason(r, "libgood.so"), "");
  EXPECT_EQ(reason(r, "libcut.so").rfind("truncated: its section headers lie past the end of the file", 0), 0u)
      << reason(r, "libcut.so");
  EXPECT_EQ(reason(r, "libhalf.so").rfind("truncated", 0), 0u) << reason(r, "libhalf.so");
  EXPECT_EQ(reason(r, "a.so").rfind("cannot be examined: Too many levels of symbolic links", 0), 0u)
      << reason(r, "a.so");
  EXPECT_EQ(reason(r, "dangling.so").rfind("cannot be examined: No such file", 0), 0u) << reason(r, "dangling.so");
  EXPECT_EQ(reason(r, "text.so"), "not a shared library: 6 bytes, shorter than an ELF header");
  EXPECT_EQ(reason(r, "zeros.so"), "not a shared library (no ELF header)");
  EXPECT_EQ(reason(r, "folder.so"), "not a regular file (after following symlinks)");
  EXPECT_EQ(r.rejections().size(), 8u);
}

// --- rigs -----------------------------------------------------------------------------------

TEST(RigHardening, EmptyOrUnusableCameraIdsAndNegativeDepthScaleAreProblems) {
  const auto problems = [](const std::string& id, double scale) {
    const json doc = {{"cameras",
                       {{{"id", id},
                         {"ir", {{"fx", 580}, {"fy", 580}, {"cx", 320}, {"cy", 240}}},
                         {"depth_scale", scale},
                         {"camera_to_world", {{"R", {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}}, {"T", {0, 0, 0}}}}}}}};
    std::vector<std::string> out;
    try {
      parse_rig(doc, "rig.json");
    } catch (const InputError& e) {
      for (const auto& p : e.problems()) out.push_back(p.to_string());
    }
    return out;
  };
  EXPECT_EQ(problems("k0", 5000), std::vector<std::string>{});
  EXPECT_EQ(problems("", 0),
            std::vector<std::string>{"rig.json: /cameras/0/id = \"\". Expected a non-empty camera id such as \"k0\""});
  const auto dot = problems("k0.rgb", 0);
  ASSERT_EQ(dot.size(), 1u);
  EXPECT_EQ(dot[0].rfind("rig.json: /cameras/0/id = \"k0.rgb\". Expected a camera id without '.'", 0), 0u) << dot[0];
  EXPECT_EQ(problems("k0", -1),
            std::vector<std::string>{"rig.json: /cameras/0/depth_scale = -1. Expected a number >= 0"});
}

// --- waits ----------------------------------------------------------------------------------

TEST(StageContextWait, SleepUntilReturnsAtTheDueTimeOrSoonAfterAStop) {
  using Clock = std::chrono::steady_clock;
  StageContext ctx;
  std::atomic<bool> stop{false};
  ctx.stop = &stop;
  auto t0 = Clock::now();
  EXPECT_TRUE(ctx.sleep_until(t0 + std::chrono::milliseconds(30)));
  EXPECT_GE(Clock::now() - t0, std::chrono::milliseconds(30));
  // A wait of an hour ends within a fraction of a second of the stop request.
  std::thread stopper([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    stop = true;
  });
  t0 = Clock::now();
  EXPECT_FALSE(ctx.sleep_until(t0 + std::chrono::hours(1)));
  const auto waited = Clock::now() - t0;
  stopper.join();
  EXPECT_GE(waited, std::chrono::milliseconds(100));
  EXPECT_LT(waited, std::chrono::milliseconds(600));
  // Without a stop flag (outside a run) it is a plain sleep.
  StageContext plain;
  t0 = Clock::now();
  EXPECT_TRUE(plain.sleep_until(t0 + std::chrono::milliseconds(20)));
  EXPECT_GE(Clock::now() - t0, std::chrono::milliseconds(20));
}

}  // namespace
}  // namespace rgbdflow

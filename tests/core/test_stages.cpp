#include "test_stages.hpp"

#include <unistd.h>
#include <chrono>
#include <fstream>
#include <thread>

namespace rgbdflow::testing {

Observations& observations() {
  static Observations o;
  return o;
}

long current_rss_kb() {
  std::ifstream statm("/proc/self/statm");
  long pages = 0, resident = 0;
  statm >> pages >> resident;
  return resident * (sysconf(_SC_PAGESIZE) / 1024);
}

namespace {

// test.source: emits the tick number; throws at fail_at.
class SourceStage final : public Stage {
 public:
  static StageInfo info() {
    return StageInfo("test.source", "emits the tick number")
        .output<TestValue>("out")
        .param("fail_at", Param::integer(-1).describe("throw at this tick (-1: never)"))
        .stateful();
  }
  void configure(const nlohmann::json& p, const StageContext&) override { fail_at_ = p["fail_at"]; }
  void process(StageIO& io) override {
    if (static_cast<std::int64_t>(io.tick()) == fail_at_) throw std::runtime_error("boom");
    auto v = std::make_shared<TestValue>();
    v->value = static_cast<std::int64_t>(io.tick());
    io.emit(0, v);
  }
  void finish() override { ++observations().finished; }

 private:
  std::int64_t fail_at_ = -1;
};

// test.camera_source: one value per camera; camera c has no measurement on ticks where
// (tick + c) % missing_every == 0.
class CameraSourceStage final : public Stage {
 public:
  static StageInfo info() {
    return StageInfo("test.camera_source", "one value per camera, some marked invalid")
        .per_camera_output<TestValue>("out")
        .param("missing_every", Param::integer(3).minimum(1))
        .stateful();
  }
  void configure(const nlohmann::json& p, const StageContext&) override { every_ = p["missing_every"]; }
  void process(StageIO& io) override {
    for (std::size_t c = 0; c < io.camera_count(); ++c) {
      auto v = std::make_shared<TestValue>();
      v->value = static_cast<std::int64_t>(io.tick());
      v->valid = (io.tick() + c) % static_cast<std::uint64_t>(every_) != 0;
      io.emit(0, c, v);
    }
  }

 private:
  std::int64_t every_ = 3;
};

// test.pass: stateless copy with a random-ish delay so ticks overtake each other.
class PassStage final : public Stage {
 public:
  static StageInfo info() {
    return StageInfo("test.pass", "copies its input")
        .input<TestValue>("in")
        .output<TestValue>("out")
        .param("jitter_us", Param::integer(0).minimum(0))
        .param("fail_at", Param::integer(-1))
        .param("fail_warm_up", Param::boolean(false));
  }
  void configure(const nlohmann::json& p, const StageContext&) override {
    jitter_ = p["jitter_us"];
    fail_at_ = p["fail_at"];
    fail_warm_up_ = p["fail_warm_up"];
    ++observations().configured;
  }
  void warm_up() override {
    auto& o = observations();
    std::lock_guard lock(o.mutex);
    o.warm_ups.push_back({o.configured.load(), o.processed.load()});
    if (fail_warm_up_) throw std::runtime_error("warm-up failed on purpose");
  }
  void process(StageIO& io) override {
    ++observations().processed;
    if (static_cast<std::int64_t>(io.tick()) == fail_at_) throw std::runtime_error("pass failed on purpose");
    if (jitter_ > 0)
      std::this_thread::sleep_for(std::chrono::microseconds((io.tick() * 7919) % static_cast<std::uint64_t>(jitter_)));
    auto in = io.input<TestValue>(0);
    auto v = std::make_shared<TestValue>(*in);
    io.emit(0, v);
  }
  void finish() override { ++observations().finished; }

 private:
  std::int64_t jitter_ = 0, fail_at_ = -1;
  bool fail_warm_up_ = false;
};

// test.sink: stateful; records the order of ticks.
class SinkStage final : public Stage {
 public:
  static StageInfo info() {
    return StageInfo("test.sink", "records ticks")
        .input<TestValue>("in")
        .stateful()
        .param("stop_at", Param::integer(-1))
        .param(
            "sample_ticks",
            Param::schema({{"type", "array"}, {"items", {{"type", "integer"}}}, {"default", nlohmann::json::array()}}))
        .param("record", Param::boolean(true));
  }
  void configure(const nlohmann::json& p, const StageContext&) override {
    stop_at_ = p["stop_at"];
    samples_ = p["sample_ticks"].get<std::vector<std::int64_t>>();
    record_ = p["record"];
  }
  void process(StageIO& io) override {
    auto& o = observations();
    const auto t = static_cast<std::int64_t>(io.tick());
    if (record_) {
      std::lock_guard lock(o.mutex);
      o.sink_ticks.push_back(io.tick());
      o.sink_values.push_back(io.input<TestValue>(0)->value);
    }
    for (auto s : samples_)
      if (s == t) {
        std::lock_guard lock(o.mutex);
        o.rss_kb.push_back(current_rss_kb());
      }
    if (t == stop_at_ && o.stop_flag) o.stop_flag->store(true);
  }
  void finish() override { ++observations().finished; }

 private:
  std::int64_t stop_at_ = -1;
  std::vector<std::int64_t> samples_;
  bool record_ = true;
};

// test.join: counts valid values over all cameras for each tick.
class JoinStage final : public Stage {
 public:
  static StageInfo info() {
    return StageInfo("test.join", "joins all cameras by tick")
        .per_camera_input<TestValue>("in")
        .output<TestValue>("out")
        .stateful();
  }
  void configure(const nlohmann::json&, const StageContext&) override {}
  void process(StageIO& io) override {
    int valid = 0;
    for (std::size_t c = 0; c < io.camera_count(); ++c) {
      auto v = io.input<TestValue>(0, c);
      if (!v) throw std::runtime_error("camera input missing");
      if (v->value != static_cast<std::int64_t>(io.tick()))
        throw std::runtime_error("joined values of different ticks");
      valid += v->valid ? 1 : 0;
    }
    {
      auto& o = observations();
      std::lock_guard lock(o.mutex);
      o.join_valid_counts.push_back(valid);
    }
    auto out = std::make_shared<TestValue>();
    out->value = valid;
    io.emit(0, out);
  }
};

// test.params: a stage with one parameter of each kind, for validation tests.
class ParamsStage final : public Stage {
 public:
  static StageInfo info() {
    return StageInfo("test.params", "parameters of every kind")
        .input<TestValue>("in")
        .optional_input<TestValue>("aux")
        .output<TestValue>("out")
        .param("theta", Param::number(0.6).exclusive_minimum(0).describe("H-infinity bound"))
        .param("gain", Param::number(1.0).minimum(0).maximum(10))
        .param("count", Param::integer(3).minimum(1))
        .param("mode", Param::string_enum({"fast", "exact"}, "fast"))
        .param("enabled", Param::boolean(true))
        .param("data", Param::string("").input_path())
        .param("weights", Param::number_array({1.0, 2.0}));
  }
  void configure(const nlohmann::json&, const StageContext&) override {}
  void process(StageIO& io) override { io.emit(0, std::make_shared<TestValue>(*io.input<TestValue>(0))); }
};

// test.rules: a rule across two parameters (lo < hi) and one inside an object parameter
// (window.size odd), checked by graph validation after the schema.
class RulesStage final : public Stage {
 public:
  static StageInfo info() {
    StageInfo i = StageInfo("test.rules", "parameters with rules across them")
                      .input<TestValue>("in")
                      .output<TestValue>("out")
                      .param("lo", Param::number(0.0))
                      .param("hi", Param::number(1.0))
                      .param("window", Param::schema({{"type", "object"}, {"default", {{"size", 3}}}}));
    i.check_rules = [](const nlohmann::json& p) {
      std::vector<ParamRuleViolation> broken;
      if (!(p["lo"].get<double>() < p["hi"].get<double>())) broken.push_back({"/hi", "must be greater than lo"});
      if (p["window"].contains("size") && p["window"]["size"].is_number_integer() &&
          p["window"]["size"].get<int>() % 2 == 0)
        broken.push_back({"/window/size", "must be odd"});
      return broken;
    };
    return i;
  }
  void configure(const nlohmann::json&, const StageContext&) override {}
  void process(StageIO& io) override { io.emit(0, std::make_shared<TestValue>(*io.input<TestValue>(0))); }
};

// test.region_sink: an input that reads regions only (PortSpec::reads_regions).
class RegionSink final : public Stage {
 public:
  static StageInfo info() {
    StageInfo i = StageInfo("test.region_sink", "reads regions of its input").input<TestValue>("in");
    i.inputs.back().reads_regions = true;
    return i;
  }
  void configure(const nlohmann::json&, const StageContext&) override {}
  void process(StageIO&) override {}
};

class OtherSink final : public Stage {
 public:
  static StageInfo info() { return StageInfo("test.other_sink", "takes another type").input<OtherValue>("in"); }
  void configure(const nlohmann::json&, const StageContext&) override {}
  void process(StageIO&) override {}
};

}  // namespace

void add_test_stages(Registry& r) {
  r.add<SourceStage>();
  r.add<CameraSourceStage>();
  r.add<PassStage>();
  r.add<SinkStage>();
  r.add<JoinStage>();
  r.add<ParamsStage>();
  r.add<OtherSink>();
  r.add<RegionSink>();
  r.add<RulesStage>();
}

}  // namespace rgbdflow::testing

// rgbdflow filter-replay | calibrate-depth | ablate: tools around the graph runner.
#include "commands.hpp"

#include <rgbdflow/output_file.hpp>

#include <rgbdflow/depth/depth_calibration.hpp>
#include <rgbdflow/executor.hpp>
#include <rgbdflow/filters/filter_replay.hpp>
#include <rgbdflow/graph.hpp>
#include <rgbdflow/json_file.hpp>
#include <rgbdflow/rig.hpp>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <fstream>
#include <iostream>
#include <regex>
#include <set>

namespace rgbdflow::cli {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// The algorithm libraries throw std::invalid_argument "file: /pointer: message" or
// "file:line: message"; user input errors exit with code 2.
template <typename F>
int input_errors_as_exit_2(F&& f) {
  try {
    return f();
  } catch (const std::invalid_argument& e) {
    throw InputError("", "", e.what());
  }
}

// --- calibrate-depth ---------------------------------------------------------------------------

struct CalibrateArgs {
  std::string pairs, out, rig;
  int degree = 8;
  double lo = 0.8, hi = 4.5;
};

int calibrate_depth(const CalibrateArgs& a) {
  const auto pairs = depth::read_depth_pairs(fs::path(a.pairs));
  depth::DepthFitOptions opt;
  opt.degree = a.degree;
  opt.domain_lo = a.lo;
  opt.domain_hi = a.hi;
  json rig_doc;
  std::optional<Rig> rig;
  if (!a.rig.empty()) {
    rig = load_rig(a.rig);
    rig_doc = read_json(a.rig);
  }
  // Fit per camera, with that camera's IR intrinsics for K_n when the rig is known.
  std::vector<depth::DepthFitResult> results;
  if (rig) {
    std::vector<std::string> order;
    for (const auto& p : pairs)
      if (std::find(order.begin(), order.end(), p.camera) == order.end()) order.push_back(p.camera);
    for (const auto& cam : order) {
      const int idx = rig->index_of(cam);
      if (idx < 0)
        throw InputError(a.pairs, "", fmt::format("camera '{}' of the pairs file is not in the rig {}", cam, a.rig));
      std::vector<depth::DepthPair> mine;
      for (const auto& p : pairs)
        if (p.camera == cam) mine.push_back(p);
      auto o = opt;
      o.ir = rig->cameras[static_cast<std::size_t>(idx)].ir;
      auto r = depth::fit_depth_correction(mine, o);
      r.camera = cam;
      results.push_back(std::move(r));
    }
  } else {
    results = depth::fit_depth_corrections(pairs, opt);
  }
  std::cout << "RMS error in metre before and after the correction model (paper Table 2):\n\n"
            << depth::format_table2(results) << '\n';
  for (const auto& r : results)
    std::cout << fmt::format("{}: degree {}, {} pairs used, {} outside [{}, {}] m left out\n",
                             r.camera.empty() ? "camera" : r.camera, a.degree, r.used, r.left_out, a.lo, a.hi);
  auto model_json = [](const DepthCorrection& c) {
    return json{{"coefficients", c.coefficients},
                {"domain", {c.domain_lo, c.domain_hi}},
                {"residual_covariance", to_json(c.residual_covariance)}};
  };
  json out;
  if (rig) {
    out = rig_doc;
    for (const auto& r : results) {
      const int idx = rig->index_of(r.camera);
      out["cameras"][static_cast<std::size_t>(idx)]["depth_correction"] = model_json(r.correction);
    }
  } else {
    out = json::object();
    for (const auto& r : results)
      out["depth_correction"][r.camera.empty() ? "camera" : r.camera] = model_json(r.correction);
  }
  write_file_atomically(a.out, out.dump(2) + '\n');  // the rig it read stays whole until this succeeds
  std::cout << fmt::format("wrote {}{}\n", a.out,
                           rig ? " (the rig with the fitted depth_correction of each camera)" : "");
  return kExitOk;
}

// --- ablate --------------------------------------------------------------------------------------

struct AblateArgs {
  std::string spec, out = "out/ablation";
  std::uint64_t frames = 0;
  std::vector<std::string> sets;
};

// A value of an eval.accuracy result file ({"results": {"k0": {"rms_x": ...}, "fused": {...}}});
// NaN where the series or value is missing (null: no estimate at all).
double metric(const json& accuracy, const std::string& series, const std::string& key) {
  const json& r = accuracy.contains("results") ? accuracy["results"] : json::object();
  if (!r.contains(series) || !r[series].contains(key) || !r[series][key].is_number()) return std::nan("");
  return r[series][key].get<double>();
}

std::string cell(double v, int decimals) { return std::isnan(v) ? "-" : fmt::format("{:.{}f}", v, decimals); }

int ablate(const GlobalOptions& g, const AblateArgs& a) {
  const fs::path spec_path = fs::absolute(a.spec);
  const json spec = read_json(spec_path);
  const std::string label = a.spec;
  if (!spec.contains("runs") || !spec["runs"].is_array() || spec["runs"].empty())
    throw InputError(label, "/runs",
                     "expected a non-empty array of runs {\"name\": ..., \"graph\": ..., \"set\": [...]}");
  auto registry = make_registry(g);
  // Validate every run before running any.
  struct Run {
    std::string name;
    Graph graph;
  };
  std::vector<Run> runs;
  std::vector<Problem> problems;
  std::set<std::string> declared;  // run names, also of runs whose graph has problems (reported once, above)
  for (std::size_t i = 0; i < spec["runs"].size(); ++i) {
    const json& r = spec["runs"][i];
    const std::string ptr = fmt::format("/runs/{}", i);
    if (!r.is_object() || !r.contains("name") || !r["name"].is_string() || !r.contains("graph") ||
        !r["graph"].is_string()) {
      problems.push_back(
          {label, ptr, "expected {\"name\": \"...\", \"graph\": \"file.json\", \"set\": [\"node.param=value\", ...]}"});
      continue;
    }
    declared.insert(r["name"].get<std::string>());
    // The run's own overrides first, then the command line's, which win.
    std::vector<std::string> sets;
    if (r.contains("set")) {
      if (!r["set"].is_array() ||
          !std::all_of(r["set"].begin(), r["set"].end(), [](const json& s) { return s.is_string(); })) {
        problems.push_back({label, ptr + "/set", "expected an array of \"node.param=value\" strings"});
        continue;
      }
      for (const auto& s : r["set"]) sets.push_back(s.get<std::string>());
    }
    sets.insert(sets.end(), a.sets.begin(), a.sets.end());
    try {
      runs.push_back({r["name"], load_graph(spec_path.parent_path() / r["graph"].get<std::string>(), sets, *registry)});
    } catch (const InputError& e) {
      // A problem every run shares (a --set of the command line) is reported once.
      for (const auto& p : e.problems())
        if (std::none_of(problems.begin(), problems.end(), [&](const Problem& q) {
              return q.file == p.file && q.pointer == p.pointer && q.message == p.message;
            }))
          problems.push_back(p);
    }
  }
  // Tables: every row names "run/label" of a run above.
  const json tables = spec.value("tables", json::array());
  if (!tables.is_array()) problems.push_back({label, "/tables", "expected an array of tables"});
  for (std::size_t t = 0; tables.is_array() && t < tables.size(); ++t) {
    const json& tb = tables[t];
    const std::string ptr = fmt::format("/tables/{}", t);
    if (!tb.is_object() || !tb.contains("rows") || !tb["rows"].is_array()) {
      problems.push_back(
          {label, ptr,
           "expected {\"title\": ..., \"kind\": \"per_camera\"|\"fused\", \"rows\": [[name, \"run/label\"], ...]}"});
      continue;
    }
    const std::string kind = tb.value("kind", "per_camera");
    if (kind != "per_camera" && kind != "fused")
      problems.push_back({label, ptr + "/kind", fmt::format("= \"{}\". Expected \"per_camera\" or \"fused\"", kind)});
    const std::string ax = tb.value("axis", "overall");
    if (ax != "x" && ax != "y" && ax != "z" && ax != "overall")
      problems.push_back(
          {label, ptr + "/axis", fmt::format("= \"{}\". Expected one of \"x\", \"y\", \"z\", \"overall\"", ax)});
    for (std::size_t r = 0; r < tb["rows"].size(); ++r) {
      const json& row = tb["rows"][r];
      const std::string rptr = fmt::format("{}/rows/{}", ptr, r);
      if (!row.is_array() || row.size() != 2 || !row[0].is_string() || !row[1].is_string()) {
        problems.push_back({label, rptr, "expected [\"row name\", \"run/label\"]"});
        continue;
      }
      const std::string src = row[1];
      const std::string run_name = src.substr(0, src.find('/'));
      if (src.find('/') == std::string::npos || !declared.count(run_name))
        problems.push_back(
            {label, rptr + "/1", fmt::format("'{}' names no run of this spec (expected \"run/label\")", src)});
    }
  }
  if (!problems.empty()) throw InputError(std::move(problems));

  std::map<std::string, json> accuracy;  // "run/label" -> accuracy_<label>.json
  for (auto& run : runs) {
    RunOptions opt;
    opt.output_dir = fs::path(a.out) / run.name;
    opt.max_ticks = a.frames ? a.frames : spec.value("frames", std::uint64_t{0});
    std::cerr << fmt::format("ablate: run '{}' ({} nodes) -> {}\n", run.name, run.graph.nodes.size(),
                             opt.output_dir.string());
    Executor exec(run.graph, *registry, opt);
    const RunResult res = exec.run();
    if (res.failed) {
      std::cerr << "error: " << res.error << '\n';
      return kExitRunFailed;
    }
    for (const auto& entry : fs::directory_iterator(opt.output_dir)) {
      const std::string f = entry.path().filename().string();
      if (f.rfind("accuracy_", 0) == 0 && entry.path().extension() == ".json")
        accuracy[run.name + "/" + f.substr(9, f.size() - 9 - 5)] = read_json(entry.path());
    }
  }

  // Tables in the format of the paper's Tables 3-9.
  std::string md;
  json tables_json = json::array();
  const std::vector<std::string> axis_keys = {"rms_x", "rms_y", "rms_z", "rms_overall"};
  for (const auto& t : tables) {
    const std::string title = t.value("title", "");
    const std::string kind = t.value("kind", "per_camera");
    json tj = {{"title", title}, {"rows", json::array()}};
    if (kind == "per_camera") {
      const std::string key = "rms_" + t.value("axis", std::string("overall"));
      // Columns: the cameras of the first series.
      std::vector<std::string> cams;
      for (const auto& row : t["rows"]) {
        const std::string src = row[1];
        if (accuracy.count(src) && accuracy[src].contains("results"))
          for (const auto& [k, v] : accuracy[src]["results"].items())
            if (k != "fused") cams.push_back(k);
        break;
      }
      md += fmt::format("| {} | {} |\n|---|{}\n", t.value("header", "series"), fmt::join(cams, " | "), [&] {
        std::string s;
        for (std::size_t i = 0; i < cams.size(); ++i) s += "---|";
        return s;
      }());
      for (const auto& row : t["rows"]) {
        const std::string name = row[0], src = row[1];
        std::vector<std::string> cells;
        json rj = {{"name", name}, {"values", json::object()}};
        for (const auto& c : cams) {
          const double v = accuracy.count(src) ? metric(accuracy[src], c, key) : std::nan("");
          cells.push_back(cell(v, 4));
          rj["values"][c] = std::isnan(v) ? json(nullptr) : json(v);
        }
        md += fmt::format("| {} | {} |\n", name, fmt::join(cells, " | "));
        tj["rows"].push_back(rj);
      }
    } else {  // fused: rows of series, columns X Y Z Overall
      md += "| filters | X | Y | Z | Overall (X,Y,Z) | tracked |\n|---|---|---|---|---|---|\n";
      for (const auto& row : t["rows"]) {
        const std::string name = row[0], src = row[1];
        std::vector<std::string> cells;
        json rj = {{"name", name}, {"values", json::object()}};
        for (const auto& k : axis_keys) {
          const double v = accuracy.count(src) ? metric(accuracy[src], "fused", k) : std::nan("");
          cells.push_back(cell(v, 4));
          rj["values"][k] = std::isnan(v) ? json(nullptr) : json(v);
        }
        const double tr = accuracy.count(src) ? metric(accuracy[src], "fused", "tracked_fraction") : std::nan("");
        cells.push_back(std::isnan(tr) ? "-" : fmt::format("{:.1f}%", 100 * tr));
        md += fmt::format("| {} | {} |\n", name, fmt::join(cells, " | "));
        tj["rows"].push_back(rj);
      }
    }
    md += fmt::format("\n{}\n\n", title);
    tables_json.push_back(tj);
  }
  std::cout << md;
  fs::create_directories(a.out);
  write_file_atomically(fs::path(a.out) / "tables.md", md);
  write_file_atomically(fs::path(a.out) / "tables.json",
                        json{{"spec", a.spec}, {"tables", tables_json}}.dump(2) + '\n');
  std::cerr << fmt::format("ablate: tables written to {}/tables.md and tables.json\n", a.out);
  return kExitOk;
}

}  // namespace

nlohmann::json read_json(const std::filesystem::path& p) {
  return read_json_file(p);  // like graph and rig files: comments, bounded depth, no duplicate keys
}

void register_tool_commands(CLI::App& app, GlobalOptions& g) {
  // filter-replay --------------------------------------------------------------------------------
  struct ReplayArgs {
    std::string filter, config, measurements, out;
    bool allow_empty = false;
  };
  auto ra = std::make_shared<ReplayArgs>();
  auto* replay = app.add_subcommand(
      "filter-replay",
      "Run a filter of the library on a measurement sequence (offline tuning, checks against other implementations).\n"
      "Config JSON: F, H, Q, R (rf also M1, M2, N, L, theta, alpha, eps, S1, S2), x0; matrices as arrays of rows.\n"
      "Measurements CSV: t, y1..ym per row; empty fields = no measurement (prediction only).\n"
      "Output CSV: t,x1..xn (rf also g<i>_<j> gains and p1..pn = diag P). rf rows are the one-step prediction\n"
      "after y_k; kf rows the filtered state at step k.");
  replay->add_option("--filter", ra->filter, "rf (robust Kalman/H-infinity) or kf (Kalman)")
      ->required()
      ->check(CLI::IsMember({"rf", "kf"}));
  replay->add_option("--config", ra->config, "JSON file with the filter's matrices")
      ->required()
      ->check(CLI::ExistingFile);
  replay->add_option("--measurements", ra->measurements, "CSV of measurements")->required()->check(CLI::ExistingFile);
  replay->add_option("--out", ra->out, "CSV to write")->required();
  replay->add_flag("--allow-empty", ra->allow_empty,
                   "A measurements file without rows is not an error (the output has only its header)");
  replay->callback([&g, ra] {
    g.exit_code = guarded([&] {
      return input_errors_as_exit_2([&] {
        const std::string warning =
            filters::run_filter_replay(ra->filter, ra->config, ra->measurements, ra->out, ra->allow_empty);
        if (!warning.empty()) std::cerr << "warning: " << warning << '\n';
        return kExitOk;
      });
    });
  });

  // calibrate-depth ------------------------------------------------------------------------------
  auto ca = std::make_shared<CalibrateArgs>();
  auto* cal = app.add_subcommand(
      "calibrate-depth",
      "Fit each sensor's depth correction f(z) = z_measured - z_true (Chebyshev least squares, paper IV.A)\n"
      "from (measured, true) depth pairs, print RMS before/after as in the paper's Table 2, and write the\n"
      "model with its residual covariance K_n into the rig (or, without --rig, into a JSON of corrections).");
  cal->add_option("--pairs", ca->pairs,
                  "CSV with columns z_measured,z_true (optional camera, raw); e.g. the simulator's calibration_csv")
      ->required()
      ->check(CLI::ExistingFile);
  cal->add_option("--degree", ca->degree, "Polynomial degree")->capture_default_str()->check(CLI::Range(0, 20));
  cal->add_option("--rig", ca->rig, "Rig to update (cameras matched by the pairs' camera column)")
      ->check(CLI::ExistingFile);
  cal->add_option("--out", ca->out, "Where to write the updated rig (may equal --rig) or the corrections")->required();
  cal->add_option("--min-depth", ca->lo, "Fit domain, lower end (m)")->capture_default_str();
  cal->add_option("--max-depth", ca->hi, "Fit domain, upper end (m)")->capture_default_str();
  cal->callback([&g, ca] {
    g.exit_code = guarded([&] { return input_errors_as_exit_2([&] { return calibrate_depth(*ca); }); });
  });

  // ablate ---------------------------------------------------------------------------------------
  auto aa = std::make_shared<AblateArgs>();
  auto* abl = app.add_subcommand(
      "ablate",
      "Run the graph variants of an ablation spec and print the results as tables in the format of the\n"
      "paper's Tables 3-9 (also written to OUT/tables.md and tables.json). See docs/ablation.md.");
  abl->add_option("spec", aa->spec, "Ablation spec (JSON), e.g. graphs/ablation/paper.json")
      ->required()
      ->check(CLI::ExistingFile);
  abl->add_option("--out", aa->out, "Output folder (one subfolder per run)")->capture_default_str();
  abl->add_option("--frames", aa->frames, "Ticks per run (default: the spec's \"frames\", else the graph's)");
  abl->add_option("--set", aa->sets, "Override applied to every run (node.param=value)")->type_name("K=V");
  abl->callback([&g, aa] { g.exit_code = guarded([&] { return ablate(g, *aa); }); });
}

}  // namespace rgbdflow::cli

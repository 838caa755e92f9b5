// rgbdflow calibrate-rig: every camera's camera-to-world transform from the robot's markers
// (rgbdflow/calib/rig_calibration.hpp; the recipe in docs/rig-format.md "Calibrating a rig").
#include "commands.hpp"

#include <rgbdflow/output_file.hpp>

#include <rgbdflow/calib/observations.hpp>
#include <rgbdflow/calib/rig_calibration.hpp>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <chrono>
#include <cmath>
#include <fstream>
#include <iostream>

namespace rgbdflow::cli {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr double kDeg = M_PI / 180.0;

struct CalibrateRigArgs {
  std::string graph, observations, rig, out, report, work_dir = "out/calibrate_rig";
  std::vector<std::string> sets;
  std::uint64_t frames = 0;
  std::string world = "rig", camera;
  double marker_height = 0.0, axis_length = 1.0, inlier_threshold = 0.03, robust_scale = 0.01;
  int min_shared = 10;
  bool depth_scale = false, quiet = false;
};

// z_new = s z_corrected = s (z - f(z)) as a correction of the same form: f'(z) = (1 - s) z + s f(z),
// where z = (hi - lo) / 2 t + (lo + hi) / 2 adds to the Chebyshev coefficients c0 and c1.
json scaled_correction(const DepthCorrection& c, double s) {
  std::vector<double> k = c.coefficients;
  if (k.size() < 2) k.resize(2, 0.0);
  for (double& v : k) v *= s;
  k[0] += (1.0 - s) * (c.domain_lo + c.domain_hi) / 2.0;
  k[1] += (1.0 - s) * (c.domain_hi - c.domain_lo) / 2.0;
  return {{"coefficients", k},
          {"domain", {c.domain_lo, c.domain_hi}},
          {"residual_covariance", to_json(Eigen::Matrix3d(s * s * c.residual_covariance))}};
}

std::string mm(double m) { return std::isnan(m) ? "-" : fmt::format("{:.2f}", 1000.0 * m); }

int calibrate_rig_command(const GlobalOptions& g, const CalibrateRigArgs& a) {
  using clock = std::chrono::steady_clock;
  calib::CalibrationOptions opt;
  const std::map<std::string, calib::WorldFrame> worlds = {{"rig", calib::WorldFrame::kRig},
                                                           {"camera", calib::WorldFrame::kCamera},
                                                           {"floor", calib::WorldFrame::kFloor},
                                                           {"reference", calib::WorldFrame::kReference}};
  opt.world = worlds.at(a.world);
  opt.reference_camera = a.camera;
  opt.marker_height = a.marker_height;
  opt.floor_axis_length = a.axis_length;
  opt.refine_depth_scale = a.depth_scale;
  opt.inlier_threshold = a.inlier_threshold;
  opt.robust_scale = a.robust_scale;
  opt.min_shared_ticks = a.min_shared;
  if (opt.world == calib::WorldFrame::kCamera && a.camera.empty())
    throw InputError("command line", "--world camera", "needs --camera ID, the camera that keeps its transform");

  // The observations: a file, or what the calibration graph writes.
  fs::path rig_file = a.rig, observations = a.observations;
  double graph_seconds = 0.0;
  if (observations.empty()) {
    auto registry = make_registry(g);
    std::vector<std::string> sets = a.sets;
    if (!a.rig.empty()) sets.push_back("rig=" + a.rig);
    Graph graph = load_graph(a.graph, sets, *registry);
    const GraphNode* sink = nullptr;
    for (const auto& n : graph.nodes)
      if (n.stage == "calib.observations") {
        if (sink) throw InputError(a.graph, "", "has two calib.observations nodes; calibrate-rig needs exactly one");
        sink = &n;
      }
    if (!sink)
      throw InputError(a.graph, "",
                       "has no calib.observations node (graphs/calibrate_rig.json shows one: the per-camera poses "
                       "of markers.detect into calib.observations)");
    rig_file = graph.rig->file;
    observations = fs::path(a.work_dir) / sink->params.value("path", std::string("marker_observations.csv"));
    RunOptions ro;
    ro.output_dir = a.work_dir;
    ro.max_ticks = a.frames;
    std::cerr << fmt::format("calibrate-rig: running {} ({} cameras) -> {}\n", a.graph, graph.cameras.size(),
                             a.work_dir);
    const auto t0 = clock::now();
    int stop_signal = 0;
    const RunResult r = run_graph(graph, *registry, ro, !a.quiet, stop_signal);
    graph_seconds = std::chrono::duration<double>(clock::now() - t0).count();
    if (r.failed) {
      std::cerr << "error: " << r.error << '\n';
      return kExitRunFailed;
    }
    if (stop_signal) {
      std::cerr << fmt::format("calibrate-rig: stopped ({}) after {} ticks; no rig written\n", strsignal(stop_signal),
                               r.ticks);
      return 128 + stop_signal;
    }
    std::cerr << fmt::format("calibrate-rig: {} ticks in {:.1f} s\n", r.ticks, graph_seconds);
  } else if (rig_file.empty()) {
    throw InputError("command line", "--observations", "needs --rig RIG, the rig the observations were made with");
  }
  const Rig rig = load_rig(rig_file);
  json rig_doc = read_json(rig_file);
  std::vector<std::string> ids;
  std::vector<RigidTransform> initial;
  for (const auto& c : rig.cameras) {
    ids.push_back(c.id);
    initial.push_back(c.camera_to_world);
  }
  std::vector<calib::ObservationRow> rows;
  try {
    rows = calib::read_observations(observations);
  } catch (const std::invalid_argument& e) {
    throw InputError("", "", e.what());
  }
  const calib::ObservationSet set = calib::to_views(rows, ids);
  if (set.unknown_rows)
    std::cerr << fmt::format("calibrate-rig: {} rows of {} name cameras that are not in {}; left out\n",
                             set.unknown_rows, observations.string(), rig_file.string());
  const auto t1 = clock::now();
  calib::RigCalibrationResult res;
  try {
    res = calib::calibrate_rig(ids, initial, set.views, set.reference, opt);
  } catch (const std::invalid_argument& e) {
    throw InputError(observations.string(), "", e.what());
  }
  const double solve_seconds = std::chrono::duration<double>(clock::now() - t1).count();

  // The rig: the same document with the calibrated transforms (and depth scales).
  json report_cams = json::array();
  std::string table =
      fmt::format("{:<8} {:>6} {:>7} {:>8} {:>11} {:>10} {:>9} {:>10} {:>9} {:>9}\n", "camera", "views", "shared",
                  "outliers", "before mm", "after mm", "sigma mm", "sigma deg", "moved mm", "moved deg");
  std::vector<Eigen::Matrix<double, 6, 6>> input_cov;
  for (const CameraSpec& c : rig.cameras) input_cov.push_back(c.camera_to_world_covariance);
  const auto world_cov = calib::world_covariances(res, input_cov, opt.world);
  const auto matrix6 = [](const Eigen::Matrix<double, 6, 6>& m) {
    json a = json::array();
    for (int r = 0; r < 6; ++r) a.push_back({m(r, 0), m(r, 1), m(r, 2), m(r, 3), m(r, 4), m(r, 5)});
    return a;
  };
  for (std::size_t i = 0; i < res.cameras.size(); ++i) {
    const auto& c = res.cameras[i];
    const RigidTransform& old = initial[i];
    const double moved_t = (c.camera_to_world.T - old.T).norm();
    const double moved_r = Eigen::AngleAxisd(old.R.transpose() * c.camera_to_world.R).angle() / kDeg;
    json& cam = rig_doc["cameras"][i];
    if (c.calibrated) {
      // A simulated camera whose truth defaulted to camera_to_world keeps that truth.
      if (cam.contains("simulation") && cam["simulation"].is_object() &&
          !cam["simulation"].contains("true_camera_to_world"))
        cam["simulation"]["true_camera_to_world"] = to_json(old);
      cam["camera_to_world"] = to_json(c.camera_to_world);
      cam["camera_to_world_uncertainty"] = {{"covariance", matrix6(world_cov[i])}};
      if (opt.refine_depth_scale && c.depth_scale != 1.0)
        cam["depth_correction"] = scaled_correction(rig.cameras[i].correction, c.depth_scale);
    }
    table +=
        fmt::format("{:<8} {:>6} {:>7} {:>8} {:>11} {:>10} {:>9} {:>10} {:>9} {:>9}\n", c.id, c.views, c.shared_views,
                    c.outliers, mm(c.rms_before), mm(c.rms_after), c.calibrated ? mm(c.sigma_translation()) : "-",
                    c.calibrated ? fmt::format("{:.4f}", c.sigma_rotation() / kDeg) : "-",
                    c.calibrated ? mm(moved_t) : "-", c.calibrated ? fmt::format("{:.3f}", moved_r) : "-");
    const auto num = [](double v) { return std::isnan(v) ? json(nullptr) : json(v); };
    report_cams.push_back({{"id", c.id},
                           {"calibrated", c.calibrated},
                           {"note", c.note},
                           {"views", c.views},
                           {"shared_views", c.shared_views},
                           {"outliers", c.outliers},
                           {"neighbours", c.neighbours},
                           {"rms_before_m", num(c.rms_before)},
                           {"rms_after_m", num(c.rms_after)},
                           {"sigma_translation_m", c.sigma_translation()},
                           {"sigma_rotation_deg", c.sigma_rotation() / kDeg},
                           {"covariance_rotation_translation", matrix6(c.covariance)},
                           {"covariance_in_world", matrix6(world_cov[i])},
                           {"moved_m", moved_t},
                           {"moved_deg", moved_r},
                           {"depth_scale", c.depth_scale},
                           {"camera_to_world", to_json(c.camera_to_world)}});
  }
  rig_doc["calibration"] = {{"by", "rgbdflow calibrate-rig"},
                            {"rig", fs::proximate(rig_file).string()},
                            {"observations", observations.string()},
                            {"world", a.world},
                            {"anchor", res.anchor}};
  if (!a.graph.empty()) rig_doc["calibration"]["graph"] = a.graph;
  write_file_atomically(a.out, rig_doc.dump(2) + '\n');
  const fs::path report = a.report.empty() ? fs::path(a.out).replace_extension(".report.json") : fs::path(a.report);
  const json rj = {{"rig", rig_file.string()},
                   {"out", a.out},
                   {"observations", observations.string()},
                   {"rows", rows.size()},
                   {"world", a.world},
                   {"anchor", res.anchor},
                   {"ticks_shared", res.ticks_shared},
                   {"iterations", res.iterations},
                   {"seconds_graph", graph_seconds},
                   {"seconds_solve", solve_seconds},
                   {"cameras", report_cams}};
  write_file_atomically(report, rj.dump(2) + '\n');

  std::cout << fmt::format(
                   "Rig calibration from {} ({} rows, {} ticks seen by two or more cameras), world frame '{}', "
                   "anchor {}:\n\n",
                   observations.string(), rows.size(), res.ticks_shared, a.world, res.anchor)
            << table << '\n'
            << "before/after: RMS distance of a camera's markers from the other cameras' mean at the same tick;\n"
               "sigma: 1-sigma uncertainty of the transform relative to the anchor; moved: change from the rig.\n";
  int left = 0;
  for (const auto& c : res.cameras)
    if (!c.calibrated) {
      ++left;
      std::cout << fmt::format("{}: NOT calibrated: {}\n", c.id, c.note);
    }
  std::cout << fmt::format("wrote {} ({} of {} cameras calibrated) and {}; solve {:.1f} s\n", a.out,
                           res.cameras.size() - static_cast<std::size_t>(left), res.cameras.size(), report.string(),
                           solve_seconds);
  return kExitOk;
}

}  // namespace

void register_calibrate_rig_command(CLI::App& app, GlobalOptions& g) {
  auto a = std::make_shared<CalibrateRigArgs>();
  auto* cmd = app.add_subcommand(
      "calibrate-rig",
      "Estimate every camera's camera-to-world transform from the robot's marker triangles seen by several\n"
      "cameras at the same ticks: pairwise absolute orientation, chained over the cameras that share views,\n"
      "refined jointly with Ceres under a robust loss. Writes the rig with the new transforms (other fields\n"
      "kept) and a per-camera report. Either runs a calibration graph (--graph, e.g. graphs/calibrate_rig.json\n"
      "on a recording of the robot driving through the room) or reads its observations file (--observations).\n"
      "Recipe: docs/rig-format.md \"Calibrating a rig\".");
  auto* graph = cmd->add_option("--graph", a->graph, "Calibration graph to run (it has a calib.observations node)")
                    ->check(CLI::ExistingFile);
  auto* obs = cmd->add_option("--observations", a->observations,
                              "Marker observations CSV written by calib.observations, instead of running a graph")
                  ->check(CLI::ExistingFile);
  graph->excludes(obs);
  cmd->add_option("--rig", a->rig, "The rig to calibrate (default with --graph: the graph's rig)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--out", a->out, "Where to write the calibrated rig (JSON)")->required();
  cmd->add_option("--report", a->report, "Per-camera report (JSON; default OUT with .report.json)");
  cmd->add_option("--work-dir", a->work_dir, "Output folder of the calibration graph's run")->capture_default_str();
  cmd->add_option("--set", a->sets, "Override for the graph, as for run")->type_name("K=V");
  cmd->add_option("--frames", a->frames, "Ticks to run the graph (default: the graph's)")
      ->check(CLI::Range(std::uint64_t{0}, std::uint64_t{1} << 53, "TICKS"));
  cmd->add_option("--world", a->world,
                  "World frame: rig (the existing rig's frame, refined), camera (--camera keeps its transform),\n"
                  "floor (z up from the floor the robot drives on, origin below the start of the path, x along\n"
                  "its first --axis-length metres), reference (the frame of reference marker positions in the\n"
                  "observations: a motion-capture system, the simulator's ground truth)")
      ->check(CLI::IsMember({"rig", "camera", "floor", "reference"}))
      ->capture_default_str();
  cmd->add_option("--camera", a->camera,
                  "Reference camera: kept as it is with --world camera; else held fixed in the solve (default: the "
                  "camera that shares the most views)");
  cmd->add_option("--marker-height", a->marker_height, "--world floor: height of the markers above the floor, m")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_option("--axis-length", a->axis_length, "--world floor: path length that defines the x axis, m")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_flag("--depth-scale", a->depth_scale,
                "Also fit a depth scale per camera (the anchor keeps 1), folded into its depth_correction");
  cmd->add_option("--inlier-threshold", a->inlier_threshold,
                  "A marker further than this from the other cameras' is an outlier, m")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--robust-scale", a->robust_scale, "Scale of the Cauchy loss of the robust solve, m")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--min-shared", a->min_shared, "Agreeing ticks for two cameras to count as sharing a view")
      ->check(CLI::Range(3, 1000000))
      ->capture_default_str();
  cmd->add_flag("-q,--quiet", a->quiet, "No progress line while the graph runs");
  cmd->callback([&g, a, graph, obs] {
    g.exit_code = guarded([&] {
      if (graph->count() == 0 && obs->count() == 0)
        throw InputError("command line", "", "calibrate-rig needs --graph GRAPH or --observations FILE");
      return calibrate_rig_command(g, *a);
    });
  });
}

}  // namespace rgbdflow::cli

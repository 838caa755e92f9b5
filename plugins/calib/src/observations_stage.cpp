// calib.observations: the marker triangles every camera sees, tick by tick, for
// `rgbdflow calibrate-rig` (docs/rig-format.md "Calibrating a rig").
// Inputs:  poses  PoseMeasurement per camera (camera frame; markers[0] the front marker)
// Outputs: none; in the output folder the file `path` (default marker_observations.csv, format
//          in rgbdflow/calib/observations.hpp and docs/recording-format.md): one row per camera
//          and tick with a valid pose, with the ground-truth markers (world) when the source
//          knows them. Written as `path`.partial and renamed when the run finishes, so a
//          crashed run leaves no file that looks complete; every write is checked.
// Params:  path string, default "marker_observations.csv" (relative to the output folder)
// Example: {"id": "observations", "stage": "calib.observations"}
#include <rgbdflow/calib/observations.hpp>
#include <rgbdflow/messages.hpp>
#include <rgbdflow/plugin.hpp>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>
#include <system_error>

namespace rgbdflow::calib {
namespace {

struct ObservationsOptions {
  std::string path = "marker_observations.csv";
};

struct FileCloser {
  void operator()(std::FILE* f) const {
    if (f) std::fclose(f);
  }
};

class ObservationsStage final : public StageOf<ObservationsOptions> {
 public:
  void declare(StageSpec<ObservationsOptions>& s) override {
    s.stage("calib.observations", "writes the marker triangles each camera sees, per tick, for calibrate-rig");
    s.per_camera_input(poses_, "poses", "each camera's marker triangle (camera frame)");
    s.param("path", &ObservationsOptions::path).describe("CSV file, relative to the output folder");
    s.rule("/path", "a non-empty file name", [](const ObservationsOptions& o) { return !o.path.empty(); });
    s.stateful();
  }

  void configure(const ObservationsOptions& options, const StageContext& ctx) override {
    rig_ = ctx.rig;
    file_ = ctx.output_path(options.path);
    partial_ = file_;
    partial_ += ".partial";
    if (file_.has_parent_path()) std::filesystem::create_directories(file_.parent_path());
    out_.reset(std::fopen(partial_.c_str(), "w"));
    if (!out_) fail("cannot create");
    write(std::string(kObservationsHeader) + '\n');
  }

  void process(StageIO& io) override {
    for (std::size_t c = 0; c < rig_->cameras.size(); ++c) {
      const auto p = io.get(poses_, c);
      if (!p || !p->valid || p->markers.size() < 3) continue;
      ObservationRow row;
      row.tick = io.tick();
      row.camera = rig_->cameras[c].id;
      for (int m = 0; m < 3; ++m) row.markers[m] = p->markers[static_cast<std::size_t>(m)].point;
      if (p->truth && p->truth->valid && !p->truth->markers[0].isZero()) row.reference = p->truth->markers;
      write(format_observation(row));
    }
  }

  void finish() override {
    if (!out_) return;
    if (std::fflush(out_.get()) != 0) fail("cannot write");
    if (std::fclose(out_.release()) != 0) fail("cannot close");
    std::error_code ec;
    std::filesystem::rename(partial_, file_, ec);
    if (ec)
      throw std::runtime_error("calib.observations: cannot rename " + partial_.string() + " to " + file_.string() +
                               ": " + ec.message());
  }

 private:
  [[noreturn]] void fail(const char* what) const {
    throw std::runtime_error(std::string("calib.observations: ") + what + " " + partial_.string() + ": " +
                             std::strerror(errno));
  }
  void write(const std::string& s) {
    if (std::fwrite(s.data(), 1, s.size(), out_.get()) != s.size()) fail("cannot write");
  }

  PerCameraInput<PoseMeasurement> poses_;
  std::shared_ptr<const Rig> rig_;
  std::filesystem::path file_, partial_;
  std::unique_ptr<std::FILE, FileCloser> out_;
};

RGBDFLOW_REGISTER_STAGE(ObservationsStage);

}  // namespace
}  // namespace rgbdflow::calib

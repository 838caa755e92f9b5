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
#include <rgbdflow/output_file.hpp>
#include <rgbdflow/plugin.hpp>

#include <memory>
#include <optional>

namespace rgbdflow::calib {
namespace {

struct ObservationsOptions {
  std::string path = "marker_observations.csv";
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
    out_.emplace(ctx.output_path(options.path), /*partial=*/true);
    out_->write(std::string(kObservationsHeader) + '\n');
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
      out_->write(format_observation(row));
    }
  }

  void finish() override {
    if (out_) out_->close();
  }

 private:
  PerCameraInput<PoseMeasurement> poses_;
  std::shared_ptr<const Rig> rig_;
  std::optional<OutputFile> out_;
};

RGBDFLOW_REGISTER_STAGE(ObservationsStage);

}  // namespace
}  // namespace rgbdflow::calib

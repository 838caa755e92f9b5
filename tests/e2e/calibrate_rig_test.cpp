// End-to-end: `rgbdflow calibrate-rig` on the simulator, as a user runs it. The truth is the
// simulator's own camera poses (the rig's simulation.true_camera_to_world), which the
// calibration never reads: it sees only the markers the cameras detect.
#include "cli_util.hpp"

#include <nlohmann/json.hpp>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include <cmath>
#include <random>

namespace {

using namespace e2e;
using nlohmann::json;

constexpr double kDeg = M_PI / 180.0;

struct Pose {
  Eigen::Matrix3d R;
  Eigen::Vector3d T;
  Pose inverse() const { return {R.transpose(), -(R.transpose() * T)}; }
  Pose operator*(const Pose& o) const { return {R * o.R, R * o.T + T}; }
};

Pose pose_of(const json& j) {
  Pose p;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) p.R(r, c) = j["R"][r][c].get<double>();
    p.T[r] = j["T"][r].get<double>();
  }
  return p;
}

json read_json(const fs::path& p) { return json::parse(read_file(p), nullptr, true, true); }

struct Errors {
  double max_mm = 0, max_deg = 0;
};

// Each camera's calibrated transform against the simulator's truth. The markers fix the cameras
// relative to each other, not the world (the gauge), so with `align` both rigs are first brought
// into one gauge: the least-squares rigid motion of the calibrated rig onto the true one, fitted
// on points where each camera looks (its optical axis at 2 and 3 m, +-0.5 m to the sides).
Errors errors(const json& rig, bool align) {
  std::vector<Pose> est, truth;
  for (const auto& c : rig["cameras"]) {
    est.push_back(pose_of(c["camera_to_world"]));
    truth.push_back(pose_of(c["simulation"]["true_camera_to_world"]));
  }
  Pose gauge{Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero()};
  if (align) {
    Eigen::Matrix3Xd a(3, 8 * est.size()), b(3, 8 * est.size());
    int n = 0;
    for (std::size_t i = 0; i < est.size(); ++i)
      for (double z : {2.0, 3.0})
        for (double x : {-0.5, 0.5})
          for (double y : {-0.5, 0.5}) {
            a.col(n) = est[i].R * Eigen::Vector3d(x, y, z) + est[i].T;
            b.col(n) = truth[i].R * Eigen::Vector3d(x, y, z) + truth[i].T;
            ++n;
          }
    const Eigen::Matrix4d m = Eigen::umeyama(a, b, false);
    gauge = {m.topLeftCorner<3, 3>(), m.topRightCorner<3, 1>()};
  }
  Errors e;
  for (std::size_t i = 0; i < est.size(); ++i) {
    const Pose p = gauge * est[i];
    e.max_mm = std::max(e.max_mm, 1000.0 * (p.T - truth[i].T).norm());
    e.max_deg = std::max(e.max_deg, Eigen::AngleAxisd(p.R.transpose() * truth[i].R).angle() / kDeg);
  }
  return e;
}

double fused_rms(const fs::path& out) {
  return read_json(out / "accuracy_rf.json")["results"]["fused"]["rms_overall"].get<double>();
}

// The calibration graph runs once (60 s of five cameras), in the CTest fixture
// e2e.calibrate_rig_setup (tests/e2e/CMakeLists.txt); the tests share what it wrote in
// RGBDFLOW_CALIBRATE_RIG_DIR: obs/marker_observations.csv, lab5_calibrated.json (world frame
// "reference"), its report and calibrate.log, the command's output.
class CalibrateRigCommand : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_TRUE(fs::exists(dir_ / "lab5_calibrated.json"))
        << "no calibration in " << dir_ << ": run through ctest, whose fixture e2e.calibrate_rig_setup makes it";
    log_ = read_file(dir_ / "calibrate.log");
  }
  static fs::path observations() { return dir_ / "obs" / "marker_observations.csv"; }
  static inline const fs::path dir_ = RGBDFLOW_CALIBRATE_RIG_DIR;
  std::string log_;
};

TEST_F(CalibrateRigCommand, RecoversEveryCameraWithinTwoMillimetresAndAFiftiethOfADegree) {
  const json before = read_json(kSource / "graphs/rigs/lab5.json");
  const json after = read_json(dir_ / "lab5_calibrated.json");
  const Errors e0 = errors(before, true), e1 = errors(after, true);
  EXPECT_GT(e0.max_mm, 9.0);  // the shipped rig is 1 cm and 0.3 degrees off
  EXPECT_GT(e0.max_deg, 0.25);
  EXPECT_LT(e1.max_mm, 2.0) << log_;
  EXPECT_LT(e1.max_deg, 0.05) << log_;
  // In the reference frame as it is, the world frame fitted to the ground-truth markers adds
  // the detections' common bias (a few millimetres, a few hundredths of a degree).
  const Errors abs = errors(after, false);
  EXPECT_LT(abs.max_mm, 6.0) << log_;
  EXPECT_LT(abs.max_deg, 0.1) << log_;
  // Everything but the transforms and their uncertainty is kept; the uncertainty is the solve's
  // covariance in the world frame (6 x 6, variances >= 0; the reference frame adds nothing).
  for (std::size_t i = 0; i < before["cameras"].size(); ++i) {
    json b = before["cameras"][i], a = after["cameras"][i];
    const json cov = a["camera_to_world_uncertainty"]["covariance"];
    ASSERT_EQ(cov.size(), 6u) << i;
    for (int k = 0; k < 6; ++k) EXPECT_GE(cov[k][k].get<double>(), 0.0) << i;
    for (const char* key : {"camera_to_world", "camera_to_world_uncertainty"}) {
      b.erase(key);
      a.erase(key);
    }
    EXPECT_EQ(a, b) << i;
  }
  // The report: residuals fall to the detection noise, and every camera is calibrated.
  const json report = read_json(dir_ / "lab5_calibrated.report.json");
  ASSERT_EQ(report["cameras"].size(), 5u);
  for (const auto& c : report["cameras"]) {
    SCOPED_TRACE(c["id"].get<std::string>());
    EXPECT_TRUE(c["calibrated"].get<bool>());
    EXPECT_GT(c["shared_views"].get<int>(), 300);
    EXPECT_GT(c["rms_before_m"].get<double>(), 2.0 * c["rms_after_m"].get<double>());
    EXPECT_LT(c["rms_after_m"].get<double>(), 0.015);
    EXPECT_LT(c["sigma_translation_m"].get<double>(), 0.002);
  }
  EXPECT_NE(log_.find("5 of 5 cameras calibrated"), std::string::npos) << log_;
}

TEST_F(CalibrateRigCommand, RigFrameGivesTheSameGeometry) {
  // In the rig's own frame the world is only as good as the hand-measured rig on average, but the
  // cameras' poses relative to each other are what the markers determine.
  const fs::path out = dir_ / "rig_frame.json";
  const Result r = rgbdflow("calibrate-rig --observations '" + observations().string() +
                            "' --rig graphs/rigs/lab5.json --world rig --out '" + out.string() + "'");
  ASSERT_EQ(r.code, 0) << r.output;
  const Errors e = errors(read_json(out), true);
  EXPECT_LT(e.max_mm, 2.0) << r.output;
  EXPECT_LT(e.max_deg, 0.05) << r.output;
  // ... and its world is the hand-measured one's: within the rig's errors of the truth.
  const Errors abs = errors(read_json(out), false);
  EXPECT_LT(abs.max_mm, 10.0) << r.output;
  EXPECT_LT(abs.max_deg, 0.3) << r.output;
}

TEST_F(CalibrateRigCommand, FivePercentWrongBlobsChangeNothing) {
  // Replace one marker of 5% of the rows by a wrong blob 10-50 cm away.
  std::ifstream in(observations());
  std::string header, line, text;
  std::getline(in, header);
  text = header + "\n";
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  int rows = 0, injected = 0;
  while (std::getline(in, line)) {
    if (rows++ % 20 == 0) {
      std::vector<std::string> f;
      std::stringstream ss(line);
      for (std::string x; std::getline(ss, x, ',');) f.push_back(x);
      while (f.size() < 21) f.emplace_back();
      const int m = rows % 3;
      Eigen::Vector3d d;
      do d = Eigen::Vector3d(u(rng), u(rng), u(rng));
      while (d.norm() < 0.1);
      for (int k = 0; k < 3; ++k) f[2 + 3 * m + k] = std::to_string(std::stod(f[2 + 3 * m + k]) + d[k]);
      line.clear();
      for (std::size_t i = 0; i < f.size(); ++i) line += (i ? "," : "") + f[i];
      ++injected;
    }
    text += line + "\n";
  }
  const fs::path bad = dir_ / "with_outliers.csv";
  std::ofstream(bad) << text;
  const fs::path out = dir_ / "outliers.json";
  const Result r = rgbdflow("calibrate-rig --observations '" + bad.string() +
                            "' --rig graphs/rigs/lab5.json --world reference --out '" + out.string() + "'");
  ASSERT_EQ(r.code, 0) << r.output;
  const Errors e = errors(read_json(out), true);
  EXPECT_LT(e.max_mm, 2.0) << r.output;
  EXPECT_LT(e.max_deg, 0.05) << r.output;
  int outliers = 0;
  const json report = read_json(dir_ / "outliers.report.json");
  for (const auto& c : report["cameras"]) outliers += c["outliers"].get<int>();
  EXPECT_GE(outliers, injected * 9 / 10) << r.output;  // a wrong blob at a tick only one camera saw adds nothing
}

// graphs/rigs/lab5_calibrated.json, the main job's rig, is the calibration this command makes
// now (the fixture ran the command that made it): a change to the detection or the solve that
// moves a camera by more than a tenth of its 1-sigma (about 50 microns, 1e-3 degrees) makes the
// committed rig stale. (Not exact: the per-pixel stages' instruction set is chosen by the CPU.)
TEST_F(CalibrateRigCommand, TheMainJobsCommittedRigIsWhatThisCalibrationGives) {
  const json fresh = read_json(dir_ / "lab5_calibrated.json");
  const json committed = read_json(kSource / "graphs/rigs/lab5_calibrated.json");
  const std::string redo =
      "graphs/rigs/lab5_calibrated.json is stale: rgbdflow calibrate-rig --graph graphs/calibrate_rig.json --world "
      "reference --out graphs/rigs/lab5_calibrated.json";
  ASSERT_EQ(fresh["cameras"].size(), committed["cameras"].size());
  for (std::size_t i = 0; i < fresh["cameras"].size(); ++i) {
    const Pose a = pose_of(fresh["cameras"][i]["camera_to_world"]);
    const Pose b = pose_of(committed["cameras"][i]["camera_to_world"]);
    EXPECT_LT((a.T - b.T).norm(), 5e-5) << "camera " << i << ": " << redo;
    EXPECT_LT(Eigen::AngleAxisd(a.R.transpose() * b.R).angle() / kDeg, 1e-3) << "camera " << i << ": " << redo;
  }
  EXPECT_EQ(fresh["calibration"]["anchor"], committed["calibration"]["anchor"]) << redo;
}

TEST_F(CalibrateRigCommand, MainJobWithTheCalibratedRigIsWithinFourMillimetres) {
  const fs::path a = dir_ / "main_before", b = dir_ / "main_after";
  // The main job on the hand-measured rig, then on the one calibrated here (five_kinect.json's
  // own rig, graphs/rigs/lab5_calibrated.json, is the same calibration, committed).
  Result r = rgbdflow("run graphs/five_kinect.json -q --set 'trajectory.plots=false' --set 'rig=" +
                      (kSource / "graphs/rigs/lab5.json").string() + "' --out '" + a.string() + "'");
  ASSERT_EQ(r.code, 0) << r.output;
  r = rgbdflow("run graphs/five_kinect.json -q --set 'trajectory.plots=false' --set 'rig=" +
               (dir_ / "lab5_calibrated.json").string() + "' --out '" + b.string() + "'");
  ASSERT_EQ(r.code, 0) << r.output;
  const double before = fused_rms(a), after = fused_rms(b);
  EXPECT_GT(before, 0.006);
  EXPECT_LT(after, 0.004) << "before " << before;
  const json ja = read_json(a / "accuracy_rf.json")["results"], jb = read_json(b / "accuracy_rf.json")["results"];
  for (const char* cam : {"k0", "k1", "k2", "k3", "k4"})
    EXPECT_LT(jb[cam]["rms_overall"].get<double>(), ja[cam]["rms_overall"].get<double>()) << cam;
}

TEST_F(CalibrateRigCommand, CameraThatNeverSeesTheRobotIsReportedAndKept) {
  // lab5 plus a camera that looks at the ceiling.
  json rig = read_json(kSource / "graphs/rigs/lab5.json");
  json k5 = rig["cameras"][0];
  k5["id"] = "k5";
  k5["camera_to_world"] = {{"position", {2.0, 2.0, 2.5}}, {"look_at", {2.5, 2.0, 3.0}}};
  k5["simulation"]["true_camera_to_world"] = k5["camera_to_world"];
  k5["simulation"]["seed_offset"] = 1005;
  rig["cameras"].push_back(k5);
  const fs::path rig_file = dir_ / "lab5_ceiling.json";
  std::ofstream(rig_file) << rig.dump(2);
  const fs::path out = dir_ / "ceiling_calibrated.json";
  const Result r =
      rgbdflow("calibrate-rig -q --graph graphs/calibrate_rig.json --frames 300 --rig '" + rig_file.string() +
               "' --work-dir '" + (dir_ / "ceiling").string() + "' --out '" + out.string() + "'");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("k5: NOT calibrated: never saw the marker triangle"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("5 of 6 cameras calibrated"), std::string::npos) << r.output;
  const json written = read_json(out);
  EXPECT_EQ(written["cameras"][5]["camera_to_world"], k5["camera_to_world"]);
}

TEST_F(CalibrateRigCommand, CalibratesFromARecording) {
  // The recipe for a real rig: record, then calibrate from the recording (5 s of the simulator
  // here, so only the cameras that share enough views in it are calibrated).
  const fs::path rec = dir_ / "rec", out = dir_ / "from_recording.json";
  Result r =
      rgbdflow("run graphs/sim_record.json -q --frames 150 --set sim.motion=figure_eight --out '" + rec.string() + "'");
  ASSERT_EQ(r.code, 0) << r.output;
  r = rgbdflow(
      "calibrate-rig -q --graph graphs/calibrate_rig_recording.json --set 'play.path=" + (rec / "recording").string() +
      "' --work-dir '" + (dir_ / "rec_obs").string() + "' --out '" + out.string() + "'");
  ASSERT_EQ(r.code, 0) << r.output;
  const json report = read_json(dir_ / "from_recording.report.json");
  int calibrated = 0;
  for (const auto& c : report["cameras"]) calibrated += c["calibrated"].get<bool>();
  EXPECT_GE(calibrated, 3) << r.output;
  EXPECT_EQ(report["rows"].get<int>() > 0, true);
  fs::remove_all(rec);
}

TEST_F(CalibrateRigCommand, BadInputIsExplained) {
  Result r = rgbdflow("calibrate-rig --observations '" + observations().string() + "' --out /tmp/x.json");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("needs --rig RIG"), std::string::npos) << r.output;
  r = rgbdflow("calibrate-rig --observations '" + observations().string() +
               "' --rig graphs/rigs/lab5.json --world camera --out /tmp/x.json");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("needs --camera ID"), std::string::npos) << r.output;
  r = rgbdflow("calibrate-rig --graph graphs/five_kinect.json --out /tmp/x.json");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("has no calib.observations node"), std::string::npos) << r.output;
  r = rgbdflow("calibrate-rig --out /tmp/x.json");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("needs --graph GRAPH or --observations FILE"), std::string::npos) << r.output;
  r = rgbdflow("calibrate-rig --observations '" + observations().string() +
               "' --rig graphs/rigs/single.json --out /tmp/x.json");
  EXPECT_EQ(r.code, 2);  // one camera: nothing to share a view with
  EXPECT_NE(r.output.find("not in"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists("/tmp/x.json"));
}

}  // namespace

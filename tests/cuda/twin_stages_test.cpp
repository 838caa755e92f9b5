// The GPU stages against their CPU twins, made from the built plugins: identical ports and
// parameter schemas (runs everywhere), the no-device error (runs where there is no GPU), and
// on a GPU the chains depth.pipeline -> markers.detect and depth.pipeline_cuda ->
// markers.detect_cuda on simulated frames, search window included.
#include "plugin_registry.hpp"

#include <rgbdflow/testing/stage_runner.hpp>

#include <rgbdflow/capture/sim/lab_layout.hpp>
#include <rgbdflow/capture/sim/simulator.hpp>
#include <rgbdflow/cuda/device.hpp>
#include <rgbdflow/error.hpp>
#include <rgbdflow/messages.hpp>
#include <rgbdflow/registry.hpp>
#include <rgbdflow/stage.hpp>

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

namespace rgbdflow::cuda {
namespace {

Registry& registry() {
  return testing::plugin_registry({"librgbdflow-depth.so", "librgbdflow-markers.so", "librgbdflow-cuda.so"});
}

std::shared_ptr<const Rig> lab_rig() { return testing::make_rig(capture::sim::default_lab_cameras()); }

// One stage run by hand from this test's registry (the CPU and the GPU plugins).
std::unique_ptr<testing::StageRunner> runner(const std::string& stage, std::shared_ptr<const Rig> rig, int camera) {
  return std::make_unique<testing::StageRunner>(registry(), stage, nlohmann::json::object(), std::move(rig), camera);
}

void expect_same_ports(const std::vector<PortSpec>& a, const std::vector<PortSpec>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].name, b[i].name);
    EXPECT_EQ(a[i].type, b[i].type);
    EXPECT_EQ(a[i].multiplicity, b[i].multiplicity);
    EXPECT_EQ(a[i].optional, b[i].optional);
  }
}

TEST(TwinSchema, GpuStagesHaveTheCpuStagesPortsAndParameters) {
  for (const auto& [cpu, gpu] : {std::pair<std::string, std::string>{"depth.pipeline", "depth.pipeline_cuda"},
                                 {"markers.detect", "markers.detect_cuda"}}) {
    SCOPED_TRACE(gpu);
    const auto* a = registry().find(cpu);
    const auto* b = registry().find(gpu);
    ASSERT_NE(a, nullptr);
    ASSERT_NE(b, nullptr);
    EXPECT_EQ(a->info.params_schema, b->info.params_schema);
    EXPECT_EQ(a->info.default_params(), b->info.default_params());
    EXPECT_EQ(a->info.is_stateful, b->info.is_stateful);
    expect_same_ports(a->info.inputs, b->info.inputs);
    expect_same_ports(a->info.outputs, b->info.outputs);
  }
}

TEST(NoDevice, ConfigureNamesTheCpuTwin) {
  std::string error;
  if (device_count(&error) > 0) GTEST_SKIP() << "a CUDA device is present";
  for (const auto& [gpu, cpu] : {std::pair<std::string, std::string>{"depth.pipeline_cuda", "depth.pipeline"},
                                 {"markers.detect_cuda", "markers.detect"}}) {
    try {
      const auto r = runner(gpu, lab_rig(), 0);
      ADD_FAILURE() << gpu << " configured without a device";
    } catch (const std::runtime_error& e) {
      EXPECT_EQ(std::string(e.what()), gpu + ": no CUDA device (cudaGetDeviceCount: " + error + "); use " + cpu);
    }
  }
}

// The GPU kernels have pinhole rays only: a camera with lens distortion is refused at configure
// with the rig file, the camera's distortion pointer and the CPU twin named, before the device is
// looked for (so this runs everywhere); a pinhole camera of the same rig is not refused for it.
TEST(GpuStages, LensDistortionIsRefusedWithItsPointer) {
  auto rig = std::make_shared<Rig>();
  rig->file = "rigs/lens.json";
  rig->cameras = capture::sim::default_lab_cameras();
  rig->cameras[1].rgb.distortion = {0.1, -0.2, 0.0, 0.0, 0.0};
  rig->cameras[2].ir.distortion = {0.0, 0.0, 0.001, 0.0, 0.0};
  const std::shared_ptr<const Rig> r = rig;
  for (const auto& [camera, what] : {std::pair<int, std::string>{1, "rgb"}, {2, "ir"}}) {
    try {
      const auto stage = runner("depth.pipeline_cuda", r, camera);
      ADD_FAILURE() << "camera " << camera << " with a lens configured";
    } catch (const InputError& e) {
      EXPECT_EQ(std::string(e.what()), "rigs/lens.json: /cameras/" + std::to_string(camera) + "/" + what +
                                           "/distortion: depth.pipeline_cuda does not support lens distortion "
                                           "(camera 'k" +
                                           std::to_string(camera) + "', " + what + " camera); use depth.pipeline");
    }
  }
  try {
    const auto stage = runner("depth.pipeline_cuda", r, 0);
  } catch (const InputError& e) {
    ADD_FAILURE() << "pinhole camera refused: " << e.what();
  } catch (const std::runtime_error&) {
    // no device
  }
}

TEST(GpuStages, ChainsEqualTheCpuChainsOnSimulatedFrames) {
  std::string error;
  if (device_count(&error) == 0) GTEST_SKIP() << "no CUDA device (" << error << ")";
  const auto rig = lab_rig();
  capture::sim::SimConfig config;
  config.parallel = false;
  capture::sim::MultiKinectSimulator sim(config, rig->cameras);
  const int n = static_cast<int>(rig->cameras.size());
  std::vector<std::unique_ptr<testing::StageRunner>> cpu_depth, gpu_depth, cpu_markers, gpu_markers;
  for (int c = 0; c < n; ++c) {
    cpu_depth.push_back(runner("depth.pipeline", rig, c));
    gpu_depth.push_back(runner("depth.pipeline_cuda", rig, c));
    cpu_markers.push_back(runner("markers.detect", rig, c));
    gpu_markers.push_back(runner("markers.detect_cuda", rig, c));
  }
  std::vector<capture::sim::SimFrame> frames;
  int poses = 0;
  for (std::uint64_t tick = 0; tick < 30; ++tick) {
    sim.render(tick, frames);
    for (int c = 0; c < n; ++c) {
      auto f = std::make_shared<RgbdFrame>();
      f->delivered = frames[c].delivered;
      f->depth = frames[c].raw_disparity.clone();
      f->bgr = frames[c].bgr.clone();
      const auto da = cpu_depth[c]->run<DepthFrame>(tick, {f});
      const auto db = gpu_depth[c]->run<DepthFrame>(tick, {f});
      SCOPED_TRACE("camera " + std::to_string(c) + " tick " + std::to_string(tick));
      ASSERT_EQ(da->valid, db->valid);
      if (da->valid) {
        EXPECT_EQ(cv::norm(da->depth, db->depth, cv::NORM_INF), 0.0);
        EXPECT_LE(cv::norm(da->xyz, db->xyz, cv::NORM_INF), 1e-6);
        EXPECT_EQ(cv::norm(da->bgr, db->bgr, cv::NORM_INF), 0.0);
      }
      const auto pa = cpu_markers[c]->run<PoseMeasurement>(tick, {da});
      const auto pb = gpu_markers[c]->run<PoseMeasurement>(tick, {db});
      ASSERT_EQ(pa->valid, pb->valid);
      if (!pa->valid) continue;
      ++poses;
      EXPECT_LE((pa->position - pb->position).norm(), 1e-9);
      ASSERT_EQ(pa->markers.size(), pb->markers.size());
      for (std::size_t i = 0; i < pa->markers.size(); ++i)
        EXPECT_LE((pa->markers[i].centroid - pb->markers[i].centroid).norm(), 0.01);
    }
  }
  EXPECT_GT(poses, 10);
}

}  // namespace
}  // namespace rgbdflow::cuda

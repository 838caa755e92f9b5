// Five default lab cameras, depth (raw + metres) and colour at 640 x 480 per tick;
// items/s = five-camera ticks/s. Arg: 1 = cameras in parallel (tbb), 0 = serial.
#include <rgbdflow/capture/sim/lab_layout.hpp>
#include <rgbdflow/capture/sim/simulator.hpp>

#include <benchmark/benchmark.h>

namespace {

using namespace rgbdflow::capture::sim;

void BM_SimulatorFiveCameras(benchmark::State& state) {
  SimConfig cfg;
  cfg.parallel = state.range(0) != 0;
  MultiKinectSimulator sim(cfg, default_lab_cameras());
  std::vector<SimFrame> out;
  std::uint64_t tick = 0;
  sim.render(tick++, out);
  for (auto _ : state) {
    sim.render(tick++, out);
    benchmark::DoNotOptimize(out[0].raw_disparity.data);
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["camera_frames/s"] = benchmark::Counter(5.0 * state.iterations(), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_SimulatorFiveCameras)->Arg(1)->Arg(0)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();

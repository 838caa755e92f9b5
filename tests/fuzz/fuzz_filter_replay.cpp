// libFuzzer target: filter-replay's inputs (run_filter_replay: the JSON configuration with its
// matrices and constraints, the measurements CSV) and the filters behind it. The input is the
// configuration, "\n@@\n", the measurements; its first byte chooses rf (even) or kf (odd). Only
// std::invalid_argument (exit 2 in the CLI) may come out; a non-finite output is refused by
// run_filter_replay itself.
#include "fuzz_util.hpp"

#include <rgbdflow/filters/filter_replay.hpp>

#include <stdexcept>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace rgbdflow;
  if (size == 0) return 0;
  const auto& dir = fuzz::scratch_dir();
  const auto parts = fuzz::split_input(data + 1, size - 1, 2);
  fuzz::write_file(dir / "config.json", parts[0]);
  fuzz::write_file(dir / "y.csv", parts[1]);
  try {
    (void)filters::run_filter_replay(data[0] % 2 ? "kf" : "rf", dir / "config.json", dir / "y.csv", dir / "x.csv",
                                     /*allow_empty=*/true);
  } catch (const std::invalid_argument&) {}
  return 0;
}

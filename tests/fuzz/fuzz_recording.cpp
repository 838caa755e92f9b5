// libFuzzer target: the rgbdflow recording reader (RecordingReader: frames.csv and
// ground_truth.csv; docs/recording-format.md) on arbitrary files, beside a fixed two-camera
// rig.json. The input is frames.csv, then "\n@@\n", then ground_truth.csv. Only InputError may
// come out.
#include "fuzz_util.hpp"

#include <rgbdflow/capture/recording.hpp>
#include <rgbdflow/error.hpp>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace rgbdflow;
  const auto dir = fuzz::scratch_dir() / "recording";
  static const bool made =
      (std::filesystem::create_directories(dir), fuzz::write_file(dir / "rig.json", fuzz::kTwoCameraRig), true);
  (void)made;
  const auto parts = fuzz::split_input(data, size, 2);
  fuzz::write_file(dir / "frames.csv", parts[0]);
  fuzz::write_file(dir / "ground_truth.csv", parts[1]);
  try {
    const capture::RecordingReader r(dir);
    for (std::size_t i = 0; i < r.ticks().size(); ++i) {
      (void)r.stamp(i);
      for (int c = 0; c < static_cast<int>(r.rig().cameras.size()); ++c) (void)r.frame(i, c);
      (void)r.truth(i)->fields();
    }
  } catch (const InputError&) {}
  return 0;
}

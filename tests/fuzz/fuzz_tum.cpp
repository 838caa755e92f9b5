// libFuzzer target: the TUM RGB-D sequence reader (TumSequence: associations.txt, or rgb.txt and
// depth.txt matched by stamp, and groundtruth.txt interpolated at each frame). The input is
// associations.txt (or, when it starts with "#lists", rgb.txt), "\n@@\n", depth.txt, "\n@@\n",
// groundtruth.txt. Only InputError may come out.
#include "fuzz_util.hpp"

#include <rgbdflow/capture/tum.hpp>
#include <rgbdflow/error.hpp>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace rgbdflow;
  const auto dir = fuzz::scratch_dir() / "tum";
  std::filesystem::create_directories(dir);
  const auto parts = fuzz::split_input(data, size, 3);
  const bool lists = parts[0].rfind("#lists", 0) == 0;
  std::filesystem::remove(dir / "associations.txt");
  fuzz::write_file(dir / (lists ? "rgb.txt" : "associations.txt"), parts[0]);
  fuzz::write_file(dir / "depth.txt", parts[1]);
  fuzz::write_file(dir / "groundtruth.txt", parts[2]);
  try {
    const capture::TumSequence seq(dir);
    for (const auto& f : seq.frames()) (void)seq.truth_at(f.stamp).fields();
  } catch (const InputError&) {}
  return 0;
}

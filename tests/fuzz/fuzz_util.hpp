// Shared helpers of the libFuzzer targets: a scratch folder per process and the input split into
// the files a reader takes.
#pragma once

#include <unistd.h>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>
#include <vector>

namespace rgbdflow::fuzz {

// A small two-camera rig (64 x 48 images) that the targets write beside their input.
inline constexpr const char* kTwoCameraRig =
    R"({"cameras": [{"id": "k0", "ir": {"width": 64, "height": 48, "fx": 60, "fy": 60, "cx": 32, "cy": 24},
  "camera_to_world": {"R": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "T": [0, 0, 2]}},
  {"id": "k1", "ir": {"width": 64, "height": 48, "fx": 60, "fy": 60, "cx": 32, "cy": 24},
  "camera_to_world": {"R": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "T": [1, 0, 2]}}]})";

// A folder of this process (on /dev/shm when there is one: the targets write files every run).
inline const std::filesystem::path& scratch_dir() {
  static const std::filesystem::path dir = [] {
    const std::filesystem::path base = std::filesystem::is_directory("/dev/shm") ? "/dev/shm" : "/tmp";
    std::filesystem::path d = base / ("rgbdflow-fuzz-" + std::to_string(::getpid()));
    std::filesystem::create_directories(d);
    return d;
  }();
  return dir;
}

inline void write_file(const std::filesystem::path& p, std::string_view text) {
  std::ofstream(p, std::ios::binary | std::ios::trunc).write(text.data(), static_cast<std::streamsize>(text.size()));
}

// The input cut at each "\n@@\n" into at most `parts` pieces (missing pieces are empty), so one
// input holds several files and the corpus stays readable.
inline std::vector<std::string> split_input(const std::uint8_t* data, std::size_t size, std::size_t parts) {
  std::string_view in(reinterpret_cast<const char*>(data), size);
  std::vector<std::string> out;
  constexpr std::string_view kSep = "\n@@\n";
  while (out.size() + 1 < parts) {
    const auto at = in.find(kSep);
    if (at == std::string_view::npos) break;
    out.emplace_back(in.substr(0, at + 1));
    in.remove_prefix(at + kSep.size());
  }
  out.emplace_back(in);
  out.resize(parts);
  return out;
}

}  // namespace rgbdflow::fuzz

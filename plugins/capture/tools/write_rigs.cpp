// rgbdflow_write_rigs DIR: writes the shipped rig files (rgbdflow/capture/rig_files.hpp) into DIR
// (graphs/rigs). Run it after changing the layout functions, then commit the files.
#include <rgbdflow/capture/rig_files.hpp>

#include <filesystem>
#include <fstream>
#include <iostream>

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: rgbdflow_write_rigs DIR\n";
    return 2;
  }
  const std::filesystem::path dir = argv[1];
  std::filesystem::create_directories(dir);
  for (const auto& [name, doc] : rgbdflow::capture::shipped_rigs()) {
    std::ofstream(dir / (name + ".json")) << doc.dump(2) << '\n';
    std::cout << (dir / (name + ".json")).string() << '\n';
  }
  return 0;
}

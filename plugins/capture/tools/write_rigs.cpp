// rgbdflow_write_rigs DIR: writes the shipped rig files (rgbdflow/capture/rig_files.hpp) into DIR
// (graphs/rigs). Run it after changing the layout functions, then commit the files.
#include <rgbdflow/capture/rig_files.hpp>

#include <filesystem>
#include <fstream>
#include <iostream>
#include <string>

namespace {

// JSON as people edit it: arrays of numbers (vectors, matrix rows) on one line.
void write_compact(std::ostream& os, const nlohmann::json& j, int indent) {
  const std::string pad(static_cast<std::size_t>(indent), ' ');
  const std::string inner(static_cast<std::size_t>(indent + 2), ' ');
  auto all_numbers = [](const nlohmann::json& a) {
    for (const auto& x : a)
      if (!x.is_number()) return false;
    return true;
  };
  if (j.is_array() && all_numbers(j)) {
    os << '[';
    for (std::size_t i = 0; i < j.size(); ++i) os << (i ? ", " : "") << j[i].dump();
    os << ']';
  } else if (j.is_array() && !j.empty()) {
    os << "[\n";
    for (std::size_t i = 0; i < j.size(); ++i) {
      os << inner;
      write_compact(os, j[i], indent + 2);
      os << (i + 1 < j.size() ? ",\n" : "\n");
    }
    os << pad << ']';
  } else if (j.is_object() && !j.empty()) {
    os << "{\n";
    std::size_t i = 0;
    for (const auto& [k, v] : j.items()) {
      os << inner << nlohmann::json(k).dump() << ": ";
      write_compact(os, v, indent + 2);
      os << (++i < j.size() ? ",\n" : "\n");
    }
    os << pad << '}';
  } else {
    os << j.dump();
  }
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: rgbdflow_write_rigs DIR\n";
    return 2;
  }
  const std::filesystem::path dir = argv[1];
  std::filesystem::create_directories(dir);
  for (const auto& [name, doc] : rgbdflow::capture::shipped_rigs()) {
    std::ofstream out(dir / (name + ".json"));
    write_compact(out, doc, 0);
    out << '\n';
    std::cout << (dir / (name + ".json")).string() << '\n';
  }
  return 0;
}

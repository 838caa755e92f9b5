// libFuzzer target: the JSON reader (parse_json: depth limit, duplicate keys, number range) and
// the rig reader (parse_rig: intrinsics, lens distortion, extrinsics, depth correction) on
// arbitrary text. Only InputError may come out.
#include <rgbdflow/error.hpp>
#include <rgbdflow/json_file.hpp>
#include <rgbdflow/rig.hpp>

#include <cstdint>
#include <string>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace rgbdflow;
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const nlohmann::json doc = parse_json(text, "rig.json");
    const Rig rig = parse_rig(doc, "rig.json");
    for (const auto& c : rig.cameras) (void)rig.index_of(c.id);
  } catch (const InputError&) {}
  return 0;
}

// rgbdflow/json_file.hpp: reading JSON documents (graphs, rigs, configurations, specs) that may be
// hostile: bounded nesting, no duplicate keys, no numbers outside the range of a double.
#pragma once

#include <rgbdflow/error.hpp>
#include <rgbdflow/export.hpp>

#include <nlohmann/json.hpp>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>

namespace rgbdflow {

// Objects and arrays nested deeper than this are refused (graphs and rigs need fewer than 10
// levels); so no code that walks a document, formats it or destroys it can run out of stack.
inline constexpr std::size_t kMaxJsonDepth = 100;
// A JSON file larger than this is refused before it is read (rigs and graphs are a few kB).
inline constexpr std::uintmax_t kMaxJsonFileBytes = std::uintmax_t{64} << 20;

// Parses JSON text, comments allowed (`//` and `/* */`). Throws InputError naming `label`:
// "label:LINE:COL" for a syntax error; "label" with the JSON pointer of the value for nesting
// deeper than kMaxJsonDepth, a key that the object already has, or a number that overflows a
// double (1e400; NaN and Infinity are not JSON and are syntax errors).
RGBDFLOW_API nlohmann::json parse_json(const std::string& text, const std::string& label);

// The same for a file; InputError "file: ..." when it cannot be read, is not a regular file (a
// device or a FIFO would be read forever) or is larger than kMaxJsonFileBytes.
RGBDFLOW_API nlohmann::json read_json_file(const std::filesystem::path& file);

}  // namespace rgbdflow

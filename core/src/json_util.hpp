// Internal helpers: reading JSON files with precise syntax errors, and reading fields of a JSON
// object while collecting problems with their JSON pointers.
#pragma once

#include <rgbdflow/error.hpp>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include <filesystem>
#include <string>
#include <vector>

namespace rgbdflow::detail {

// rgbdflow::read_json_file (json_file.hpp): comments allowed, bounded depth, no duplicate keys, no
// overflowing numbers; throws InputError "file:LINE:COL: JSON syntax error: ...", "file: /pointer:
// ..." or "file: cannot read".
nlohmann::json read_json_file(const std::filesystem::path& file);
// Line and column (1-based) of a byte offset in a text.
std::pair<std::size_t, std::size_t> line_column(const std::string& text, std::size_t offset);

// A view of one JSON object at a pointer; every accessor records a problem (and returns a
// default) instead of throwing, so that all problems of a document are reported together.
class JsonFields {
 public:
  JsonFields(const nlohmann::json& j, std::string file, std::string pointer, std::vector<Problem>& problems);

  bool ok() const { return ok_; }
  bool has(const std::string& key) const;
  std::vector<std::string> keys() const;  // the object's field names (none when not an object)
  void problem(const std::string& sub_pointer, const std::string& message);

  std::string string(const std::string& key);  // required
  std::string string(const std::string& key, const std::string& def);
  double number(const std::string& key);  // required
  double number(const std::string& key, double def);
  double positive(const std::string& key);
  double positive(const std::string& key, double def);
  double non_negative(const std::string& key, double def);
  double number_in(const std::string& key, double def, double lo, double hi);
  long long integer(const std::string& key, long long def, long long lo, long long hi);
  bool boolean(const std::string& key, bool def);
  std::vector<double> numbers(const std::string& key, std::vector<double> def);
  Eigen::Vector3d vector3(const std::string& key);
  Eigen::Matrix3d matrix3(const std::string& key);
  Eigen::MatrixXd matrix(const std::string& key, int rows, int cols);  // required, rows of numbers
  JsonFields object(const std::string& key);                           // required object
  const nlohmann::json* array(const std::string& key);                 // required array, null on problem

  std::string pointer(const std::string& key) const { return pointer_ + "/" + key; }

 private:
  const nlohmann::json* get(const std::string& key, bool required);
  const nlohmann::json& j_;
  std::string file_, pointer_;
  std::vector<Problem>* problems_;
  bool ok_ = true;
};

// "value" as JSON text shortened for messages.
std::string short_dump(const nlohmann::json& v);

// Levenshtein distance, and the nearest candidate (empty when none is close).
std::size_t edit_distance(const std::string& a, const std::string& b);
std::string nearest_name(const std::string& name, const std::vector<std::string>& candidates);

}  // namespace rgbdflow::detail

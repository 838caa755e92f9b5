#include "json_util.hpp"

#include <rgbdflow/json_file.hpp>

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

namespace rgbdflow::detail {

using nlohmann::json;

std::pair<std::size_t, std::size_t> line_column(const std::string& text, std::size_t offset) {
  std::size_t line = 1, col = 1;
  for (std::size_t i = 0; i < offset && i < text.size(); ++i) {
    if (text[i] == '\n') {
      ++line;
      col = 1;
    } else {
      ++col;
    }
  }
  return {line, col};
}

namespace {

// RFC 6901: "~" -> "~0", "/" -> "~1".
std::string pointer_token(const std::string& key) {
  std::string t;
  for (char c : key) {
    if (c == '~')
      t += "~0";
    else if (c == '/')
      t += "~1";
    else
      t += c;
  }
  return t;
}

// Builds the document like nlohmann's own DOM parser, and stops at the first value that a
// document must not hold (too deep, a duplicate key, an overflowing number), with its pointer.
class CheckedDomBuilder {
 public:
  json root;
  std::string error_pointer, error_message;  // a semantic problem
  bool syntax_error = false;
  std::size_t syntax_byte = 0;
  std::string syntax_what;

  bool null() { return put(nullptr); }
  bool boolean(bool b) { return put(b); }
  bool number_integer(json::number_integer_t v) { return put(v); }
  bool number_unsigned(json::number_unsigned_t v) { return put(v); }
  bool number_float(json::number_float_t v, const std::string& text) {
    prepare();
    if (!std::isfinite(v))
      return fail(fmt::format("= {}. Expected a number within the range of a double (magnitude below 1.8e308)", text));
    return put(v);
  }
  bool string(std::string& s) { return put(std::move(s)); }
  bool binary(json::binary_t& b) { return put(std::move(b)); }
  bool start_object(std::size_t) { return open(json::object()); }
  bool start_array(std::size_t) { return open(json::array()); }
  bool key(std::string& k) {
    tokens_.back() = pointer_token(k);
    if (stack_.back()->contains(k))
      return fail(fmt::format("duplicate key \"{}\": the object already has this field (remove one of them)", k));
    key_ = std::move(k);
    return true;
  }
  bool end_object() { return close(); }
  bool end_array() { return close(); }
  bool parse_error(std::size_t byte, const std::string& token, const nlohmann::detail::exception& e) {
    if (e.id == 406) {  // out_of_range.406: the parser found a number that overflows a double
      prepare();
      return fail(fmt::format("= {}. Expected a number within the range of a double (magnitude below 1.8e308)", token));
    }
    syntax_error = true;
    syntax_byte = byte;
    syntax_what = e.what();
    return false;
  }

 private:
  // The pointer of the value about to be added (an array's next index is its size).
  void prepare() {
    if (!stack_.empty() && stack_.back()->is_array()) tokens_.back() = std::to_string(stack_.back()->size());
  }
  std::string pointer() const {
    std::string p;
    for (const auto& t : tokens_) p += "/" + t;
    return p;
  }
  bool fail(std::string message) {
    error_pointer = pointer();
    error_message = std::move(message);
    return false;
  }
  json* insert(json v) {
    if (stack_.empty()) {
      root = std::move(v);
      return &root;
    }
    json& top = *stack_.back();
    if (top.is_array()) {
      top.push_back(std::move(v));
      return &top.back();
    }
    json& slot = top[key_];
    slot = std::move(v);
    return &slot;
  }
  bool put(json v) {
    prepare();
    insert(std::move(v));
    return true;
  }
  bool open(json container) {
    prepare();
    if (stack_.size() >= kMaxJsonDepth)
      return fail(fmt::format("nested deeper than {} levels of objects and arrays (the limit for any JSON document)",
                              kMaxJsonDepth));
    stack_.push_back(insert(std::move(container)));
    tokens_.emplace_back();
    return true;
  }
  bool close() {
    stack_.pop_back();
    tokens_.pop_back();
    return true;
  }

  std::vector<json*> stack_;         // the open containers, outermost first
  std::vector<std::string> tokens_;  // per open container, the pointer token of its current element
  std::string key_;
};

}  // namespace

json read_json_file(const std::filesystem::path& file) { return rgbdflow::read_json_file(file); }

}  // namespace rgbdflow::detail

namespace rgbdflow {

using nlohmann::json;

json parse_json(const std::string& text, const std::string& label) {
  detail::CheckedDomBuilder builder;
  // JSON with comments: `//` to the end of the line and `/* ... */` count as whitespace. The
  // parser's byte offsets still count them, so positions are those of the file as written.
  if (json::sax_parse(text, &builder, json::input_format_t::json, /*strict=*/true, /*ignore_comments=*/true))
    return std::move(builder.root);
  if (!builder.syntax_error) throw InputError(label, builder.error_pointer, builder.error_message);
  // nlohmann reports the byte just past the offending token; point at the token itself.
  const std::size_t at = builder.syntax_byte > 0 ? builder.syntax_byte - 1 : 0;
  const auto [line, col] = detail::line_column(text, at);
  std::string what = builder.syntax_what;
  // "[json.exception.parse_error.101] parse error at line 3, column 5: syntax error while
  // parsing object - ..." -> keep the part after the location.
  if (auto pos = what.find(": "); pos != std::string::npos) what = what.substr(pos + 2);
  if (what.starts_with("syntax error while parsing "))
    what = what.substr(std::string("syntax error while parsing ").size());
  throw InputError(fmt::format("{}:{}:{}", label, line, col), "", "JSON syntax error: " + what);
}

json read_json_file(const std::filesystem::path& file) {
  // A device or a pipe (/dev/zero, a FIFO) would be read forever; a JSON document is a file.
  std::error_code ec;
  const auto st = std::filesystem::status(file, ec);
  if (!ec && std::filesystem::exists(st) && !std::filesystem::is_regular_file(st))
    throw InputError(file.string(), "", "not a regular file (expected a JSON file)");
  if (!ec && std::filesystem::is_regular_file(st) && std::filesystem::file_size(file, ec) > kMaxJsonFileBytes)
    throw InputError(file.string(), "",
                     fmt::format("larger than {} MiB (the limit for a JSON document)", kMaxJsonFileBytes >> 20));
  std::ifstream in(file, std::ios::binary);
  if (!in) throw InputError(file.string(), "", "cannot read the file (does it exist?)");
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_json(ss.str(), file.string());
}

}  // namespace rgbdflow

namespace rgbdflow::detail {

std::string short_dump(const json& v) {
  std::string s = v.dump();
  if (s.size() > 60) s = s.substr(0, 57) + "...";
  return s;
}

JsonFields::JsonFields(const json& j, std::string file, std::string pointer, std::vector<Problem>& problems)
    : j_(j), file_(std::move(file)), pointer_(std::move(pointer)), problems_(&problems) {
  if (!j_.is_object()) {
    problem("", "expected an object, got " + short_dump(j_));
  }
}

bool JsonFields::has(const std::string& key) const { return j_.is_object() && j_.contains(key); }

std::vector<std::string> JsonFields::keys() const {
  std::vector<std::string> k;
  if (j_.is_object())
    for (auto it = j_.begin(); it != j_.end(); ++it) k.push_back(it.key());
  return k;
}

void JsonFields::problem(const std::string& sub, const std::string& message) {
  ok_ = false;
  problems_->push_back({file_, pointer_ + sub, message});
}

const json* JsonFields::get(const std::string& key, bool required) {
  if (!j_.is_object()) return nullptr;
  auto it = j_.find(key);
  if (it == j_.end()) {
    if (required) problem("", fmt::format("missing required field '{}'", key));
    return nullptr;
  }
  return &*it;
}

std::string JsonFields::string(const std::string& key) {
  const json* v = get(key, true);
  if (!v) return {};
  if (!v->is_string()) {
    problem("/" + key, "expected a string, got " + short_dump(*v));
    return {};
  }
  return v->get<std::string>();
}
std::string JsonFields::string(const std::string& key, const std::string& def) { return has(key) ? string(key) : def; }
double JsonFields::number(const std::string& key) {
  const json* v = get(key, true);
  if (!v) return 0.0;
  if (!v->is_number()) {
    problem("/" + key, "expected a number, got " + short_dump(*v));
    return 0.0;
  }
  return v->get<double>();
}
double JsonFields::number(const std::string& key, double def) { return has(key) ? number(key) : def; }
double JsonFields::positive(const std::string& key) {
  const double x = number(key);
  if (has(key) && j_[key].is_number() && !(x > 0)) problem("/" + key, fmt::format("= {}. Expected a number > 0", x));
  return x;
}
double JsonFields::positive(const std::string& key, double def) { return has(key) ? positive(key) : def; }
double JsonFields::non_negative(const std::string& key, double def) {
  if (!has(key)) return def;
  const double x = number(key);
  if (j_[key].is_number() && !(x >= 0)) problem("/" + key, fmt::format("= {}. Expected a number >= 0", x));
  return x;
}
double JsonFields::number_in(const std::string& key, double def, double lo, double hi) {
  if (!has(key)) return def;
  const double x = number(key);
  if (j_[key].is_number() && !(x >= lo && x <= hi))
    problem("/" + key, fmt::format("= {}. Expected a number in [{}, {}]", x, lo, hi));
  return x;
}
long long JsonFields::integer(const std::string& key, long long def, long long lo, long long hi) {
  const json* v = get(key, false);
  if (!v) return def;
  if (!v->is_number_integer()) {
    problem("/" + key, "expected an integer, got " + short_dump(*v));
    return def;
  }
  const auto x = v->get<long long>();
  if (x < lo || x > hi) problem("/" + key, fmt::format("= {}. Expected an integer in [{}, {}]", x, lo, hi));
  return x;
}
bool JsonFields::boolean(const std::string& key, bool def) {
  const json* v = get(key, false);
  if (!v) return def;
  if (!v->is_boolean()) {
    problem("/" + key, "expected true or false, got " + short_dump(*v));
    return def;
  }
  return v->get<bool>();
}
std::vector<double> JsonFields::numbers(const std::string& key, std::vector<double> def) {
  const json* v = get(key, false);
  if (!v) return def;
  if (!v->is_array() || !std::all_of(v->begin(), v->end(), [](const json& x) { return x.is_number(); })) {
    problem("/" + key, "expected an array of numbers, got " + short_dump(*v));
    return def;
  }
  return v->get<std::vector<double>>();
}
Eigen::Vector3d JsonFields::vector3(const std::string& key) {
  const json* v = get(key, true);
  if (!v) return Eigen::Vector3d::Zero();
  if (!v->is_array() || v->size() != 3 ||
      !std::all_of(v->begin(), v->end(), [](const json& x) { return x.is_number(); })) {
    problem("/" + key, "expected an array of 3 numbers, got " + short_dump(*v));
    return Eigen::Vector3d::Zero();
  }
  return {(*v)[0].get<double>(), (*v)[1].get<double>(), (*v)[2].get<double>()};
}
Eigen::MatrixXd JsonFields::matrix(const std::string& key, int rows, int cols) {
  const json* v = get(key, true);
  if (!v) return Eigen::MatrixXd::Identity(rows, cols);
  bool good = v->is_array() && v->size() == static_cast<std::size_t>(rows);
  for (std::size_t r = 0; good && r < static_cast<std::size_t>(rows); ++r) {
    const json& row = (*v)[r];
    good = row.is_array() && row.size() == static_cast<std::size_t>(cols) &&
           std::all_of(row.begin(), row.end(), [](const json& x) { return x.is_number(); });
  }
  if (!good) {
    problem("/" + key,
            fmt::format("expected a {0}x{1} matrix ({0} rows of {1} numbers), got {2}", rows, cols, short_dump(*v)));
    return Eigen::MatrixXd::Identity(rows, cols);
  }
  Eigen::MatrixXd m(rows, cols);
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c)
      m(r, c) = (*v)[static_cast<std::size_t>(r)][static_cast<std::size_t>(c)].get<double>();
  return m;
}
Eigen::Matrix3d JsonFields::matrix3(const std::string& key) { return matrix(key, 3, 3); }
JsonFields JsonFields::object(const std::string& key) {
  static const json kEmpty = json::object();
  const json* v = get(key, true);
  if (!v) return JsonFields(kEmpty, file_, pointer(key), *problems_);
  return JsonFields(*v, file_, pointer(key), *problems_);
}
const json* JsonFields::array(const std::string& key) {
  const json* v = get(key, true);
  if (!v) return nullptr;
  if (!v->is_array()) {
    problem("/" + key, "expected an array, got " + short_dump(*v));
    return nullptr;
  }
  return v;
}

std::size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<std::size_t> prev(b.size() + 1), cur(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) prev[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    cur[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j)
      cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (a[i - 1] == b[j - 1] ? 0 : 1)});
    std::swap(prev, cur);
  }
  return prev[b.size()];
}

std::string nearest_name(const std::string& name, const std::vector<std::string>& candidates) {
  std::string best;
  std::size_t best_d = std::string::npos;
  for (const auto& c : candidates) {
    std::size_t d = edit_distance(name, c);
    // A prefix/suffix relation ("robust_hinfinity" vs "robust_hinf") counts as close.
    if (c.find(name) != std::string::npos || name.find(c) != std::string::npos)
      d = std::min(d, std::max(name.size(), c.size()) - std::min(name.size(), c.size()));
    if (d < best_d) {
      best_d = d;
      best = c;
    }
  }
  const std::size_t limit = std::max<std::size_t>(3, name.size() / 2);
  return best_d <= limit ? best : std::string{};
}

}  // namespace rgbdflow::detail

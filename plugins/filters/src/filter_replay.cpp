// Filter replay over recorded measurements; file formats in filter_replay.hpp.
#include <rgbdflow/filters/filter_replay.hpp>
#include <rgbdflow/filters/kalman_filter.hpp>
#include <rgbdflow/filters/robust_hinf_filter.hpp>

#include <rgbdflow/json_file.hpp>
#include <rgbdflow/output_file.hpp>

#include <nlohmann/json.hpp>

#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace rgbdflow::filters {
namespace {

using nlohmann::json;

const std::set<std::string>& known_keys() {
  static const std::set<std::string> k{"F",     "H",     "Q",   "R",  "M1", "M2", "N",  "L",
                                       "theta", "alpha", "eps", "S1", "S2", "x0", "P0", "pt_bound_fraction",
                                       "theta_fraction"};
  return k;
}

std::string type_name(const json& j) {
  switch (j.type()) {
    case json::value_t::null:
      return "null";
    case json::value_t::boolean:
      return "a boolean";
    case json::value_t::string:
      return "a string";
    case json::value_t::array:
      return "an array";
    case json::value_t::object:
      return "an object";
    default:
      return "a number";
  }
}

class ConfigReader {
 public:
  ConfigReader(std::string file, json root) : file_(std::move(file)), root_(std::move(root)) {}

  [[noreturn]] void fail(const std::string& pointer, const std::string& message) const {
    throw std::invalid_argument(file_ + ": " + pointer + ": " + message);
  }
  [[noreturn]] void fail_file(const std::string& message) const { throw std::invalid_argument(file_ + ": " + message); }

  bool has(const std::string& key) const { return root_.contains(key); }

  // A rows x cols matrix under key; rows or cols < 0 means "any" (then named by rname/cname),
  // square: cols must equal rows. A number s stands for s I when the size is known and square.
  std::optional<Eigen::MatrixXd> matrix(const std::string& key, long rows, long cols, const char* rname,
                                        const char* cname, bool required, const std::string& why = "") const {
    const std::string ptr = "/" + key;
    if (!root_.contains(key)) {
      if (required) fail(ptr, "missing" + why);
      return std::nullopt;
    }
    const json& j = root_.at(key);
    const std::string rs = rows >= 0 ? std::to_string(rows) : rname;
    const std::string cs = cols >= 0 ? std::to_string(cols) : cname;
    const std::string expected =
        "expected a " + rs + "x" + cs + " matrix (array of " + rs + " rows of " + cs + " numbers)";
    if (j.is_number() && rows < 0 && cols < 0 && std::string_view(rname) == cname) {
      return Eigen::MatrixXd::Constant(1, 1, j.get<double>());  // a 1-state system
    }
    if (j.is_number() && rows >= 0 && rows == cols) {
      const double s = j.get<double>();
      if (!std::isfinite(s)) fail(ptr, "expected a finite number");
      return Eigen::MatrixXd(s * Eigen::MatrixXd::Identity(rows, rows));
    }
    if (!j.is_array()) fail(ptr, expected + ", got " + type_name(j));
    const long got_rows = static_cast<long>(j.size());
    if ((rows >= 0 && got_rows != rows) || got_rows == 0) {
      fail(ptr, expected + ", got " + std::to_string(got_rows) + " rows");
    }
    long ncols = cols;
    Eigen::MatrixXd m;
    for (long r = 0; r < got_rows; ++r) {
      const json& row = j[static_cast<std::size_t>(r)];
      const std::string rptr = ptr + "/" + std::to_string(r);
      if (!row.is_array()) {
        fail(rptr,
             "expected a row of " + (ncols >= 0 ? std::to_string(ncols) : cs) + " numbers, got " + type_name(row));
      }
      const long got_cols = static_cast<long>(row.size());
      if (ncols < 0) {
        if (got_cols == 0) fail(rptr, "expected a row of " + cs + " numbers, got 0");
        ncols = got_cols;
      }
      if (got_cols != ncols) {
        fail(rptr, "expected a row of " + std::to_string(ncols) + " numbers, got " + std::to_string(got_cols));
      }
      if (r == 0) m.resize(got_rows, ncols);
      for (long c = 0; c < ncols; ++c) {
        const json& v = row[static_cast<std::size_t>(c)];
        if (!v.is_number()) {
          fail(rptr + "/" + std::to_string(c), "expected a number, got " + type_name(v));
        }
        m(r, c) = v.get<double>();
      }
    }
    return m;
  }

  std::optional<Eigen::VectorXd> vector(const std::string& key, long size) const {
    const std::string ptr = "/" + key;
    if (!root_.contains(key)) return std::nullopt;
    const json& j = root_.at(key);
    const std::string expected = "expected an array of " + std::to_string(size) + " numbers";
    if (!j.is_array()) fail(ptr, expected + ", got " + type_name(j));
    if (static_cast<long>(j.size()) != size) {
      fail(ptr, expected + ", got " + std::to_string(j.size()));
    }
    Eigen::VectorXd v(size);
    for (long i = 0; i < size; ++i) {
      const json& e = j[static_cast<std::size_t>(i)];
      if (!e.is_number()) fail(ptr + "/" + std::to_string(i), "expected a number, got " + type_name(e));
      v(i) = e.get<double>();
    }
    return v;
  }

  // A number under key; rule: "> 0", ">= 0" or "in [0, 1)".
  std::optional<double> scalar(const std::string& key, const std::string& rule, bool required,
                               const std::string& why = "") const {
    const std::string ptr = "/" + key;
    if (!root_.contains(key)) {
      if (required) fail(ptr, "missing" + why);
      return std::nullopt;
    }
    const json& j = root_.at(key);
    if (!j.is_number()) fail(ptr, "expected a number " + rule + ", got " + type_name(j));
    const double v = j.get<double>();
    const bool ok = rule == "> 0" ? v > 0 : rule == ">= 0" ? v >= 0 : (v >= 0 && v < 1);
    if (!ok || !std::isfinite(v)) {
      fail(ptr, "= " + j.dump() + ". Violated constraint: " + key + " " + rule);
    }
    return v;
  }

  void check_keys() const {
    if (!root_.is_object()) fail_file("expected a JSON object, got " + type_name(root_));
    for (const auto& [k, v] : root_.items()) {
      if (!known_keys().count(k)) {
        fail("/" + k,
             "unknown key; known keys: F, H, Q, R, x0, M1, M2, N, L, theta, theta_fraction, alpha, eps, "
             "S1, S2, pt_bound_fraction, P0");
      }
    }
  }

 private:
  std::string file_;
  json root_;
};

struct Row {
  long line = 0;  // in the measurements file
  double t = 0;
  bool has_y = false;
  Eigen::VectorXd y;
};

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

bool parse_number(std::string_view s, double& v) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  return ec == std::errc{} && end == s.data() + s.size() && std::isfinite(v);
}

std::vector<std::string_view> split(std::string_view line) {
  std::vector<std::string_view> out;
  std::size_t start = 0;
  for (;;) {
    const std::size_t comma = line.find(',', start);
    out.push_back(trim(line.substr(start, comma == std::string_view::npos ? comma : comma - start)));
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  return out;
}

std::vector<Row> read_measurements(const std::filesystem::path& path, int m) {
  const std::string file = path.string();
  std::ifstream in(path);
  if (!in) throw std::invalid_argument(file + ": cannot open for reading");
  const std::string fields_text = std::to_string(m + 1) + " fields (t, y1.." + "y" + std::to_string(m) + ")";
  std::vector<Row> rows;
  std::string line;
  long line_no = 0;
  bool first = true;
  while (std::getline(in, line)) {
    ++line_no;
    const std::string where = file + ":" + std::to_string(line_no) + ": ";
    if (trim(line).empty()) continue;
    const auto f = split(line);
    double t = 0;
    if (first) {
      first = false;
      if (!parse_number(f[0], t)) {  // header
        if (static_cast<int>(f.size()) != m + 1) {
          throw std::invalid_argument(where + "header has " + std::to_string(f.size()) + " fields, expected " +
                                      fields_text);
        }
        continue;
      }
    }
    if (static_cast<int>(f.size()) != m + 1) {
      throw std::invalid_argument(where + "expected " + fields_text + ", got " + std::to_string(f.size()));
    }
    if (!parse_number(f[0], t)) {
      throw std::invalid_argument(where + "field 1 (t): expected a number, got '" + std::string(f[0]) + "'");
    }
    Row row;
    row.line = line_no;
    row.t = t;
    int empty = 0;
    for (int i = 1; i <= m; ++i) empty += f[i].empty() ? 1 : 0;
    if (empty != 0 && empty != m) {
      throw std::invalid_argument(where + std::to_string(empty) + " of " + std::to_string(m) +
                                  " measurement fields are empty; a row has all of y1..y" + std::to_string(m) +
                                  " or none");
    }
    if (empty == 0) {
      row.has_y = true;
      row.y.resize(m);
      for (int i = 1; i <= m; ++i) {
        if (!parse_number(f[i], row.y(i - 1))) {
          throw std::invalid_argument(where + "field " + std::to_string(i + 1) + " (y" + std::to_string(i) +
                                      "): expected a number, got '" + std::string(f[i]) + "'");
        }
      }
    }
    rows.push_back(std::move(row));
  }
  return rows;
}

// "%.17g" of each value, comma first.
void append_numbers(std::string& out, const double* v, long count) {
  char buf[32];
  for (long i = 0; i < count; ++i) {
    std::snprintf(buf, sizeof buf, ",%.17g", v[i]);
    out += buf;
  }
}

}  // namespace

std::string run_filter_replay(const std::string& filter, const std::filesystem::path& config,
                              const std::filesystem::path& measurements, const std::filesystem::path& out,
                              bool allow_empty) {
  if (filter != "rf" && filter != "kf") {
    throw std::invalid_argument("unknown filter '" + filter + "'; expected 'rf' or 'kf'");
  }
  const bool rf = filter == "rf";
  const std::string cfile = config.string();

  json root;
  try {
    // Bounded depth, no duplicate keys, no overflowing numbers (rgbdflow/json_file.hpp).
    root = read_json_file(config);
  } catch (const InputError& e) {
    std::string what;
    for (const auto& p : e.problems()) what += (what.empty() ? "" : "; ") + p.to_string();
    throw std::invalid_argument(what);
  }
  const ConfigReader c(cfile, root);
  c.check_keys();

  const Eigen::MatrixXd F = *c.matrix("F", -1, -1, "n", "n", true);
  const long n = F.rows();
  if (F.cols() != n) {
    c.fail("/F", "expected a square matrix (array of n rows of n numbers), got " + std::to_string(n) + "x" +
                     std::to_string(F.cols()));
  }
  const Eigen::MatrixXd H = *c.matrix("H", -1, n, "m", "", true);
  const long m = H.rows();
  const Eigen::MatrixXd Q = *c.matrix("Q", n, n, "", "", true);
  const Eigen::MatrixXd R = *c.matrix("R", m, m, "", "", true);
  const Eigen::VectorXd x0 = c.vector("x0", n).value_or(Eigen::VectorXd::Zero(n));
  const auto S1 = c.matrix("S1", n, n, "", "", false);
  const Eigen::MatrixXd big = 1e4 * Eigen::MatrixXd::Identity(n, n);

  std::unique_ptr<RobustHinfFilter> rhf;
  std::unique_ptr<KalmanFilter> kf;
  const auto set_model = [&](auto& p) {  // what both filters take from the configuration
    p.F = F;
    p.H = H;
    p.Q = Q;
    p.R = R;
    p.x0 = x0;
  };
  try {
    if (rf) {
      const std::string why = " (required for filter 'rf')";
      RobustHinfParams p;
      set_model(p);
      p.M1 = *c.matrix("M1", n, -1, "", "p", true, why);
      const long pc = p.M1.cols();
      p.M2 = c.matrix("M2", m, pc, "", "", false).value_or(Eigen::MatrixXd::Zero(m, pc));
      p.N = *c.matrix("N", -1, n, "q", "", true, why);
      p.L = c.matrix("L", -1, n, "l", "", false).value_or(Eigen::MatrixXd::Identity(n, n));
      p.theta = *c.scalar("theta", "> 0", true, why);
      p.alpha = *c.scalar("alpha", "> 0", true, why);
      p.eps = c.scalar("eps", ">= 0", false).value_or(p.eps);  // defaults: RobustHinfParams'
      p.pt_bound_fraction = c.scalar("pt_bound_fraction", "in [0, 1)", false).value_or(p.pt_bound_fraction);
      p.theta_fraction = c.scalar("theta_fraction", "in [0, 1)", false).value_or(p.theta_fraction);
      p.S1 = S1.value_or(big);
      p.S2 = c.matrix("S2", n, n, "", "", false).value_or(big);
      rhf = std::make_unique<RobustHinfFilter>(std::move(p));
    } else {
      KalmanParams p;
      set_model(p);
      p.P0 = c.matrix("P0", n, n, "", "", false).value_or(S1.value_or(big));
      kf = std::make_unique<KalmanFilter>(std::move(p));
    }
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    if (what.rfind(cfile + ":", 0) == 0) throw;
    c.fail_file(what);
  }

  const std::vector<Row> rows = read_measurements(measurements, static_cast<int>(m));

  if (rows.empty() && !allow_empty)
    throw std::invalid_argument(measurements.string() +
                                ": no measurement rows (the file is empty or holds only a header); pass "
                                "--allow-empty if an empty output is what you want");

  // The whole output is built first and written atomically: a failed step leaves no output.
  std::string text = "t";
  for (long i = 1; i <= n; ++i) text += ",x" + std::to_string(i);
  if (rf) {
    for (long i = 1; i <= n; ++i)
      for (long j = 1; j <= m; ++j) text += ",g" + std::to_string(i) + "_" + std::to_string(j);
    for (long i = 1; i <= n; ++i) text += ",p" + std::to_string(i);
  }
  text += '\n';

  const auto step_label = [&](std::size_t k, const Row& r) {
    char t[32];
    std::snprintf(t, sizeof t, "%.17g", r.t);
    return measurements.string() + ":" + std::to_string(r.line) + ": step " + std::to_string(k + 1) + " (t = " + t +
           ")";
  };
  char tbuf[32];
  for (std::size_t k = 0; k < rows.size(); ++k) {
    const Row& r = rows[k];
    std::snprintf(tbuf, sizeof tbuf, "%.17g", r.t);
    text += tbuf;
    if (rf) {
      const RobustHinfStatus& st = r.has_y ? rhf->step(r.y) : rhf->predict_only();
      const auto& x = rhf->state();
      const auto& G = rhf->gain();
      const auto& P = rhf->covariance();
      if (!x.allFinite() || !G.allFinite() || !P.allFinite()) {
        // Not even the fallback stayed finite: the configuration's magnitudes overflow doubles.
        throw std::invalid_argument(step_label(k, r) + ": the robust filter's " +
                                    (!x.allFinite()   ? "state"
                                     : !G.allFinite() ? "gain"
                                                      : "P") +
                                    " is not finite (overflow; are the magnitudes in " + cfile +
                                    " plausible?); conditions failed at this step: " + describe_conditions(st.failed) +
                                    "; nothing was written");
      }
      append_numbers(text, x.data(), n);
      const Eigen::MatrixXd Gr = G;  // column-major: write row by row
      for (long i = 0; i < n; ++i)
        for (long j = 0; j < m; ++j) append_numbers(text, &Gr(i, j), 1);
      for (long i = 0; i < n; ++i) append_numbers(text, &P(i, i), 1);
    } else {
      if (k > 0) kf->predict();
      if (r.has_y) kf->update(r.y);
      const auto& x = kf->state();
      if (!x.allFinite() || !kf->covariance().allFinite())
        throw std::invalid_argument(
            step_label(k, r) + ": the Kalman filter's " + (!x.allFinite() ? "state" : "covariance") +
            " is not finite (overflow; are the magnitudes in " + cfile + " plausible?); nothing was written");
      append_numbers(text, x.data(), n);
    }
    text += '\n';
  }
  try {
    write_file_atomically(out, text);
  } catch (const std::runtime_error& e) {
    throw std::invalid_argument(e.what());
  }
  if (!rf || rhf->report().failed_steps == 0) return {};
  const RobustHinfReport& rep = rhf->report();
  const Row& first = rows[rep.first_failed_step - 1];
  return "robust filter conditions failed at " + std::to_string(rep.failed_steps) + " of " + std::to_string(rep.steps) +
         " steps, first at " + step_label(rep.first_failed_step - 1, first) + " (" +
         describe_conditions(rep.first_failed) + "); all failed conditions: " + describe_conditions(rep.failed_any) +
         "; those steps used the Kalman fallback";
}

}  // namespace rgbdflow::filters

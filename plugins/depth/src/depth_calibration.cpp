#include <rgbdflow/depth/depth_calibration.hpp>

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <map>
#include <sstream>
#include <stdexcept>

namespace rgbdflow::depth {
namespace {

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t\r");
  return s.substr(b, e - b + 1);
}

std::vector<std::string> split_csv(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream ss(line);
  std::string cell;
  while (std::getline(ss, cell, ',')) out.push_back(trim(cell));
  if (!line.empty() && line.back() == ',') out.emplace_back();
  return out;
}

[[noreturn]] void fail(const std::string& name, std::size_t line, const std::string& msg) {
  throw std::invalid_argument(name + ":" + std::to_string(line) + ": " + msg);
}

constexpr double kMaxDepthM = 1000.0;

double parse_number(const std::string& cell, const std::string& column, const std::string& name, std::size_t line) {
  std::size_t used = 0;
  double x = 0;
  try {
    x = std::stod(cell, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != cell.size() || !std::isfinite(x))
    fail(name, line, "column " + column + " = '" + cell + "' is not a finite number");
  return x;
}

// T_0..T_degree at t (three-term recurrence).
void chebyshev_row(double t, int degree, double* out) {
  out[0] = 1.0;
  if (degree >= 1) out[1] = t;
  for (int i = 2; i <= degree; ++i) out[i] = 2.0 * t * out[i - 1] - out[i - 2];
}

// E[r r^T] for r = ((u - cx)/fx, (v - cy)/fy, 1), u, v uniform over the pixel grid.
Eigen::Matrix3d ray_second_moment(const Intrinsics& k) {
  auto moments = [](int n, double c, double f, double& m1, double& m2) {
    const double mean = (n - 1) / 2.0 - c;                         // E[u - c]
    const double var = (static_cast<double>(n) * n - 1.0) / 12.0;  // Var[u]
    m1 = mean / f;
    m2 = (var + mean * mean) / (f * f);
  };
  double ax1, ax2, by1, by2;
  moments(k.width, k.cx, k.fx, ax1, ax2);
  moments(k.height, k.cy, k.fy, by1, by2);
  Eigen::Matrix3d m;
  m << ax2, ax1 * by1, ax1, ax1 * by1, by2, by1, ax1, by1, 1.0;
  return m;
}

}  // namespace

std::vector<DepthPair> read_depth_pairs(std::istream& in, const std::string& name) {
  std::string line;
  std::size_t line_no = 0;
  std::vector<std::string> header;
  while (std::getline(in, line)) {
    ++line_no;
    const std::string t = trim(line);
    if (t.empty() || t[0] == '#') continue;
    header = split_csv(t);
    break;
  }
  if (header.empty()) fail(name, line_no, "empty file; expected a header with z_measured,z_true");
  int c_meas = -1, c_true = -1, c_cam = -1, c_raw = -1;
  for (int i = 0; i < static_cast<int>(header.size()); ++i) {
    if (header[i] == "z_measured")
      c_meas = i;
    else if (header[i] == "z_true")
      c_true = i;
    else if (header[i] == "camera")
      c_cam = i;
    else if (header[i] == "raw")
      c_raw = i;
  }
  if (c_meas < 0 || c_true < 0)
    fail(name, line_no, "header must name the columns z_measured and z_true (got '" + trim(line) + "')");
  const std::size_t needed = static_cast<std::size_t>(std::max(std::max(c_meas, c_true), std::max(c_cam, c_raw))) + 1;
  std::vector<DepthPair> pairs;
  while (std::getline(in, line)) {
    ++line_no;
    const std::string t = trim(line);
    if (t.empty() || t[0] == '#') continue;
    const auto cells = split_csv(t);
    if (cells.size() < needed)
      fail(name, line_no,
           "expected at least " + std::to_string(needed) + " columns, got " + std::to_string(cells.size()));
    DepthPair p;
    p.z_measured = parse_number(cells[c_meas], "z_measured", name, line_no);
    p.z_true = parse_number(cells[c_true], "z_true", name, line_no);
    // Depths in metres: a value outside [0, 1000] is a unit or file error, and squares of values
    // like 1e308 would overflow the fit.
    const auto check_depth = [&](double value, const char* column, const std::string& cell) {
      if (!(value >= 0.0 && value <= kMaxDepthM))
        fail(name, line_no,
             std::string("column ") + column + " = " + cell + " is not a depth in metres (expected 0 to 1000)");
    };
    check_depth(p.z_measured, "z_measured", cells[c_meas]);
    check_depth(p.z_true, "z_true", cells[c_true]);
    if (c_cam >= 0) p.camera = cells[c_cam];
    if (c_raw >= 0) {
      const double raw = parse_number(cells[c_raw], "raw", name, line_no);
      if (!(raw >= -1.0 && raw <= 65535.0 && raw == std::floor(raw)))
        fail(name, line_no, "column raw = " + cells[c_raw] + " is not a raw level (an integer 0 to 65535, -1: none)");
      p.raw = static_cast<int>(raw);
    }
    pairs.push_back(std::move(p));
  }
  if (pairs.empty()) fail(name, line_no, "no data rows after the header");
  return pairs;
}

std::vector<DepthPair> read_depth_pairs(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) throw std::invalid_argument(file.string() + ": cannot open the pairs file");
  return read_depth_pairs(in, file.string());
}

DepthFitResult fit_depth_correction(std::span<const DepthPair> pairs, const DepthFitOptions& o) {
  if (o.degree < 0 || o.degree > 20)
    throw std::invalid_argument("depth fit: degree = " + std::to_string(o.degree) +
                                ". Violated constraint: 0 <= degree <= 20");
  if (!(o.domain_lo < o.domain_hi))
    throw std::invalid_argument("depth fit: domain [" + std::to_string(o.domain_lo) + ", " +
                                std::to_string(o.domain_hi) + "]. Violated constraint: lo < hi");
  DepthFitResult res;
  res.correction.domain_lo = o.domain_lo;
  res.correction.domain_hi = o.domain_hi;
  std::vector<const DepthPair*> used;
  for (const auto& p : pairs) {
    if (p.z_measured >= o.domain_lo && p.z_measured <= o.domain_hi)
      used.push_back(&p);
    else
      ++res.left_out;
  }
  const int ncoef = o.degree + 1;
  const auto n = static_cast<Eigen::Index>(used.size());
  if (n < ncoef + 1)
    throw std::invalid_argument("depth fit: " + std::to_string(n) + " pairs in the domain [" +
                                std::to_string(o.domain_lo) + ", " + std::to_string(o.domain_hi) + "]; a degree-" +
                                std::to_string(o.degree) + " fit needs at least " + std::to_string(ncoef + 1));
  // Each coefficient needs its own depth: with fewer distinct measured depths than ncoef + 1 the
  // system is rank deficient (fifty pairs at one depth fit any polynomial through that point)
  // and the residual variance has no degree of freedom left.
  std::vector<double> depths;
  for (const auto* p : used) depths.push_back(p->z_measured);
  std::sort(depths.begin(), depths.end());
  const auto distinct = static_cast<int>(std::unique(depths.begin(), depths.end()) - depths.begin());
  if (distinct < ncoef + 1)
    throw std::invalid_argument("depth fit: degenerate data: the " + std::to_string(n) +
                                " pairs in the domain have only " + std::to_string(distinct) +
                                " distinct measured depths; a degree-" + std::to_string(o.degree) +
                                " fit needs at least " + std::to_string(ncoef + 1) +
                                " (spread the pairs over the depth range or lower --degree)");
  Eigen::MatrixXd A(n, ncoef);
  Eigen::VectorXd e(n);
  std::vector<double> row(ncoef);
  double before = 0.0;
  for (Eigen::Index k = 0; k < n; ++k) {
    const double z = used[k]->z_measured;
    const double t = (2.0 * z - (o.domain_lo + o.domain_hi)) / (o.domain_hi - o.domain_lo);
    chebyshev_row(t, o.degree, row.data());
    for (int i = 0; i < ncoef; ++i) A(k, i) = row[i];
    e(k) = z - used[k]->z_true;  // f(z) = z_measured - z_true
    before += e(k) * e(k);
  }
  const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(A);
  if (qr.rank() < ncoef)
    throw std::invalid_argument("depth fit: degenerate data: the least-squares system has rank " +
                                std::to_string(qr.rank()) + " < " + std::to_string(ncoef) +
                                " coefficients (depths too close together for a degree-" + std::to_string(o.degree) +
                                " fit; lower --degree or add pairs across the domain)");
  const Eigen::VectorXd c = qr.solve(e);
  res.correction.coefficients.assign(c.data(), c.data() + c.size());
  double after = 0.0;
  for (Eigen::Index k = 0; k < n; ++k) {
    const double r = res.correction.corrected(used[k]->z_measured) - used[k]->z_true;
    after += r * r;
  }
  res.used = static_cast<std::size_t>(n);
  res.rms_before = std::sqrt(before / static_cast<double>(n));
  res.rms_after = std::sqrt(after / static_cast<double>(n));
  const double s2 = after / static_cast<double>(n - ncoef);
  res.correction.residual_covariance = s2 * ray_second_moment(o.ir);
  if (!c.allFinite() || !std::isfinite(res.rms_before) || !std::isfinite(s2) ||
      !res.correction.residual_covariance.allFinite())
    throw std::invalid_argument("depth fit: the fit is not finite (overflow); nothing is written");
  return res;
}

std::vector<DepthFitResult> fit_depth_corrections(std::span<const DepthPair> pairs, const DepthFitOptions& options) {
  std::vector<std::string> order;
  std::map<std::string, std::vector<DepthPair>> by_camera;
  for (const auto& p : pairs) {
    auto [it, inserted] = by_camera.try_emplace(p.camera);
    if (inserted) order.push_back(p.camera);
    it->second.push_back(p);
  }
  std::vector<DepthFitResult> out;
  for (const auto& cam : order) {
    try {
      out.push_back(fit_depth_correction(by_camera[cam], options));
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument("camera '" + cam + "': " + e.what());
    }
    out.back().camera = cam;
  }
  return out;
}

std::string format_table2(std::span<const DepthFitResult> results) {
  std::ostringstream os;
  os << "|  |";
  for (const auto& r : results) os << ' ' << (r.camera.empty() ? "camera" : r.camera) << " |";
  os << "\n|---|";
  for (std::size_t i = 0; i < results.size(); ++i) os << "---|";
  os << std::fixed << std::setprecision(4) << "\n| Before |";
  for (const auto& r : results) os << ' ' << r.rms_before << " |";
  os << "\n| After |";
  for (const auto& r : results) os << ' ' << r.rms_after << " |";
  os << '\n';
  return os.str();
}

}  // namespace rgbdflow::depth

// Grid-search tuning of the tracking filters; the procedure is described in tuning.hpp.
#include "tuning.hpp"

#include <rgbdflow/chi_square.hpp>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>

namespace rgbdflow::filters {

IncidenceFit fit_incidence_exponent(std::span<const TuningSample> samples) {
  IncidenceFit fit;
  std::vector<Eigen::Vector3d> x;  // regressors [1, log z, log(1 / cos i)]
  std::vector<double> e2;          // squared axial errors
  double lo = 90, hi = 0;
  for (const TuningSample& s : samples) {
    if (!s.measured || !s.has_truth || !(s.up.squaredNorm() > 0) || !(s.measurement.z() > 0)) continue;
    const Eigen::Vector3d u = s.measurement.normalized();
    const double cos_i = std::abs(u.dot(s.up.normalized()));
    if (!(cos_i > 0.1)) continue;
    const double ea = (s.measurement - s.truth).dot(u);
    x.emplace_back(1.0, std::log(s.measurement.z()), -std::log(cos_i));
    e2.push_back(ea * ea + 1e-8);
    const double deg = std::acos(std::min(cos_i, 1.0)) * 180.0 / std::numbers::pi;
    lo = std::min(lo, deg);
    hi = std::max(hi, deg);
  }
  fit.ticks = x.size();
  if (fit.ticks < 30) return fit;
  Eigen::Matrix3d XtX = Eigen::Matrix3d::Zero();
  for (const auto& xi : x) XtX.noalias() += xi * xi.transpose();
  const Eigen::LDLT<Eigen::Matrix3d> ldlt(XtX);
  if (ldlt.info() != Eigen::Success || !(ldlt.vectorD().cwiseAbs().minCoeff() > 1e-9 * XtX.trace())) return fit;
  // Start: least squares on log e^2; then the maximum likelihood of e ~ N(0, exp(x . c)) by
  // Fisher scoring (a gamma GLM with log link on e^2: working response x . c + e^2 / mu - 1).
  Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < x.size(); ++i) rhs += x[i] * std::log(e2[i]);
  Eigen::Vector3d c = ldlt.solve(rhs);
  for (int it = 0; it < 50 && c.allFinite(); ++it) {
    rhs.setZero();
    for (std::size_t i = 0; i < x.size(); ++i) {
      const double eta = x[i].dot(c);
      rhs += x[i] * (eta + e2[i] * std::exp(-eta) - 1.0);
    }
    const Eigen::Vector3d next = ldlt.solve(rhs);
    const bool done = (next - c).cwiseAbs().maxCoeff() < 1e-10;
    c = next;
    if (done) break;
  }
  if (!c.allFinite()) return fit;
  fit.exponent = std::clamp(0.5 * c(2), 0.0, 3.0);
  fit.depth_exponent = 0.5 * c(1);
  fit.min_deg = lo;
  fit.max_deg = hi;
  return fit;
}

TuningPoint evaluate_filter(const TrackFilterConfig& config, std::span<const TuningSample> samples) {
  TrackFilter f(config);
  double sum = 0;
  TuningPoint p;
  for (const TuningSample& s : samples) {
    f.set_up(s.up);
    const TrackOutput& o = f.step(s.measured ? &s.measurement : nullptr, s.axial_factor);
    if (o.valid && s.has_truth) {
      sum += (o.x.head<3>() - s.truth).squaredNorm();
      ++p.ticks_estimated;
    }
  }
  p.motion_model = config.motion_model;
  const bool ca = config.motion_model == MotionModelKind::kConstantAcceleration;
  const bool imm = config.motion_model == MotionModelKind::kImm;
  p.accel_psd = ca ? 0.0 : config.accel_psd;
  p.jerk_psd = ca ? config.jerk_psd : 0.0;
  p.manoeuvre_psd = imm ? config.manoeuvre_psd : 0.0;
  p.switch_probability = imm ? config.switch_probability : 0.0;
  p.measurement_scale = config.measurement_scale;
  p.theta = config.rf.theta;
  p.alpha = config.rf.alpha;
  p.rms = p.ticks_estimated > 0 ? std::sqrt(sum / static_cast<double>(p.ticks_estimated))
                                : std::numeric_limits<double>::infinity();
  return p;
}

double consistent_covariance_scale(const TrackFilterConfig& config, std::span<const TuningSample> samples) {
  TrackFilterConfig c = config;
  c.covariance_scale = 1.0;
  TrackFilter f(c);
  // Per tick: the error, the filters' part A of the position covariance and the IMM's spread D
  // (zero for one model): the reported covariance is s A + D.
  std::vector<Eigen::Vector3d> errors;
  std::vector<Eigen::Matrix3d> parts, spreads;
  bool spread = false;
  for (const TuningSample& s : samples) {
    f.set_up(s.up);
    const TrackOutput& o = f.step(s.measured ? &s.measurement : nullptr, s.axial_factor);
    if (!o.valid || !s.has_truth) continue;
    const Eigen::Matrix3d D = o.P_spread.topLeftCorner<3, 3>();
    const Eigen::Matrix3d A = o.P.topLeftCorner<3, 3>() - D;
    if (Eigen::LLT<Eigen::Matrix3d>(A).info() != Eigen::Success) continue;
    errors.push_back(o.x.head<3>() - s.truth);
    parts.push_back(A);
    spreads.push_back(D);
    spread = spread || !D.isZero(0.0);
  }
  if (errors.empty()) return 1.0;
  // At least ceil(0.95 n) ticks within the 95% bound of chi-square with 3 dof (nearest rank).
  const auto need = static_cast<std::size_t>(std::ceil(0.95 * static_cast<double>(errors.size())));
  if (!spread) {
    // NEES scales as 1/s: the 95th percentile of the NEES at s = 1 onto the bound.
    std::vector<double> nees(errors.size());
    for (std::size_t k = 0; k < errors.size(); ++k) nees[k] = errors[k].dot(parts[k].llt().solve(errors[k]));
    const auto q = nees.begin() + static_cast<std::ptrdiff_t>(need - 1);
    std::nth_element(nees.begin(), q, nees.end());
    return std::max(*q / kChi2Dof3P95, 1e-6);
  }
  // With the spread, the share within grows with s: bisection (in log s) for the smallest s.
  const auto within = [&](double s) {
    std::size_t n = 0;
    for (std::size_t k = 0; k < errors.size(); ++k) {
      const Eigen::Matrix3d P = s * parts[k] + spreads[k];
      n += errors[k].dot(P.llt().solve(errors[k])) <= kChi2Dof3P95;
    }
    return n >= need;
  };
  double lo = std::log(1e-6), hi = std::log(1e6);
  if (within(std::exp(lo))) return 1e-6;
  if (!within(std::exp(hi))) return 1e6;
  for (int i = 0; i < 60; ++i) {
    const double mid = 0.5 * (lo + hi);
    (within(std::exp(mid)) ? hi : lo) = mid;
  }
  return std::exp(hi);
}

CoastStudy study_coasting(const TrackFilterConfig& config, std::span<const TuningSample> samples, int period,
                          int offsets) {
  const int max_d = std::max(config.max_coast, 1);
  const int gap = max_d + 1;
  if (period <= gap || offsets < 1) throw std::invalid_argument("study_coasting: period must exceed max_coast + 1");
  CoastStudy st;
  st.dt = config.dt;
  st.ticks.assign(static_cast<std::size_t>(max_d), 0);
  st.beyond.assign(static_cast<std::size_t>(max_d), 0);
  st.sigmas.assign(static_cast<std::size_t>(max_d), {});
  for (int o = 0; o < offsets; ++o) {
    const std::size_t phase = static_cast<std::size_t>(o) * static_cast<std::size_t>(period) / offsets;
    TrackFilter f(config);
    int since = 0;  // ticks since the last measurement
    for (std::size_t k = 0; k < samples.size(); ++k) {
      const TuningSample& s = samples[k];
      const bool occluded = (k + phase) % static_cast<std::size_t>(period) >= static_cast<std::size_t>(period - gap);
      const bool measured = s.measured && !occluded;
      f.set_up(s.up);
      const TrackOutput& out = f.step(measured ? &s.measurement : nullptr, s.axial_factor);
      since = measured ? 0 : since + 1;
      if (!out.valid || out.measured || !s.has_truth || since < 1 || since > max_d) continue;
      const Eigen::Matrix3d P = out.P.topLeftCorner<3, 3>();
      const auto d = static_cast<std::size_t>(since - 1);
      ++st.ticks[d];
      st.beyond[d] += beyond_three_sigma(out.x.head<3>() - s.truth, P);
      const double l = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(P, Eigen::EigenvaluesOnly).eigenvalues()(2);
      st.sigmas[d].push_back(std::sqrt(std::max(l, 0.0)));
    }
  }
  return st;
}

CoastBounds choose_coast_bounds(const CoastStudy& study, double max_exceed_rate, double required_sigma_m) {
  CoastBounds b;
  std::uint64_t ticks = 0, beyond = 0;
  for (std::size_t d = 0; d < study.ticks.size(); ++d) {
    ticks += study.ticks[d];
    beyond += study.beyond[d];
    if (study.ticks[d] == 0) continue;  // nothing learned at this duration
    if (static_cast<double>(beyond) <= max_exceed_rate * static_cast<double>(ticks)) {
      b.max_coast_ticks = static_cast<int>(d + 1);
      b.ticks = ticks;
      b.beyond = beyond;
    }
  }
  if (b.max_coast_ticks == 0) return b;
  // Half a tick more, so that the D-th tick is reported whatever the rounding of the stamps.
  b.max_coast_s = (b.max_coast_ticks + 0.5) * study.dt;
  std::vector<double> sigmas;
  for (int d = 0; d < b.max_coast_ticks && d < static_cast<int>(study.sigmas.size()); ++d)
    sigmas.insert(sigmas.end(), study.sigmas[static_cast<std::size_t>(d)].begin(),
                  study.sigmas[static_cast<std::size_t>(d)].end());
  double p99 = 0.0;
  if (!sigmas.empty()) {  // nearest rank
    const auto q =
        sigmas.begin() + static_cast<std::ptrdiff_t>(std::ceil(0.99 * static_cast<double>(sigmas.size())) - 1);
    std::nth_element(sigmas.begin(), q, sigmas.end());
    p99 = *q;
  }
  b.sigma_p99 = p99;
  b.max_sigma_m = std::min(p99, required_sigma_m);
  return b;
}

TuningResult tune_filter(const TrackFilterConfig& base, std::span<const TuningSample> samples, const TuningGrid& grid) {
  const bool rf = base.kind == FilterKind::kRobustHinf;
  if (samples.empty()) throw std::invalid_argument("tune_filter: empty sequence");
  const bool ca = base.motion_model == MotionModelKind::kConstantAcceleration;
  const bool imm = base.motion_model == MotionModelKind::kImm;
  const auto& psds = ca ? grid.jerk_psd : grid.accel_psd;
  if (psds.empty() || grid.measurement_scale.empty() ||
      (rf && !imm && (grid.theta.empty() || grid.alpha.empty() || grid.n_scale.empty())) ||
      (imm && (grid.manoeuvre_psd.empty() || grid.switch_probability.empty()))) {
    throw std::invalid_argument("tune_filter: every grid axis needs at least one value");
  }
  const std::vector<double> one{0.0};
  // The IMM keeps the base's robust-filter values (its modes are the tuned CV filter's).
  const bool rf_axes = rf && !imm;
  const auto& thetas = rf_axes ? grid.theta : one;
  const auto& alphas = rf_axes ? grid.alpha : one;
  const auto& nscales = rf_axes ? grid.n_scale : one;
  const auto& manoeuvres = imm ? grid.manoeuvre_psd : one;
  const auto& switches = imm ? grid.switch_probability : one;
  TuningResult r;
  r.best_point.rms = std::numeric_limits<double>::infinity();
  r.best = base;
  for (double q : psds) {
    for (double qm : manoeuvres) {
      if (imm && !(qm > q)) continue;  // the manoeuvre mode is the noisier one
      for (double sw : switches) {
        for (double scale : grid.measurement_scale) {
          for (double theta : thetas) {
            for (double alpha : alphas) {
              for (double ns : nscales) {
                TrackFilterConfig c = base;
                (ca ? c.jerk_psd : c.accel_psd) = q;
                c.measurement_scale = scale;
                if (imm) {
                  c.manoeuvre_psd = qm;
                  c.switch_probability = sw;
                }
                if (rf_axes) {
                  c.rf.theta = theta;
                  c.rf.alpha = alpha;
                  c.rf.n = base.rf.n * ns;
                }
                TuningPoint p = evaluate_filter(c, samples);
                p.n_scale = rf ? (rf_axes ? ns : base.rf.n / RobustHinfTuning{}.n) : 0.0;
                if (!rf) p.theta = p.alpha = 0.0;
                r.points.push_back(p);
                if (p.rms < r.best_point.rms) {
                  r.best_point = p;
                  r.best = c;
                }
              }
            }
          }
        }
      }
    }
  }
  return r;
}

}  // namespace rgbdflow::filters

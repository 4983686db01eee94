#include "axisid/ident/residual_analysis.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace axisid::ident {

std::string CorrelationOptions::check() const {
  auto fail = [](const char* m) { return std::string(m); };
  if (max_lag < 1) return fail("max_lag must be at least 1");
  if (!(z > 0.0 && std::isfinite(z))) return fail("z must be positive");
  if (!(max_fraction_outside >= 0.0 && max_fraction_outside <= 1.0)) {
    return fail("max_fraction_outside must lie in [0, 1]");
  }
  if (!(strong_factor >= 1.0)) return fail("strong_factor must be at least 1");
  return {};
}

namespace {

void check(const CorrelationOptions& o, Eigen::Index n, const char* what) {
  if (const std::string why = o.check(); !why.empty()) {
    throw std::invalid_argument(std::string(what) + ": " + why);
  }
  if (n < o.max_lag + 2) {
    throw std::invalid_argument(std::string(what) + ": " + std::to_string(n) +
                                " samples are too few for " + std::to_string(o.max_lag) + " lags");
  }
}

Eigen::VectorXd centred(const Eigen::VectorXd& x, bool subtract) {
  return subtract ? Eigen::VectorXd(x.array() - x.mean()) : x;
}

void verdict(CorrelationResult& r, Eigen::Index first_tested, const CorrelationOptions& o) {
  r.lags_tested = 0;
  r.lags_outside = 0;
  r.peak_value = 0.0;
  for (Eigen::Index i = first_tested; i < r.values.size(); ++i) {
    ++r.lags_tested;
    const double v = r.values[i];
    if (std::abs(v) > r.bound) ++r.lags_outside;
    if (r.lags_tested == 1 || std::abs(v) > std::abs(r.peak_value)) {
      r.peak_value = v;
      r.peak_lag = r.lags[i];
    }
  }
  r.fraction_outside = static_cast<double>(r.lags_outside) / r.lags_tested;
  r.passed = r.fraction_outside <= o.max_fraction_outside &&
             std::abs(r.peak_value) <= o.strong_factor * r.bound;
}

}  // namespace

CorrelationResult residual_autocorrelation(const Eigen::VectorXd& e_in,
                                           const CorrelationOptions& o) {
  check(o, e_in.size(), "residual_autocorrelation");
  const Eigen::VectorXd e = centred(e_in, o.subtract_mean);
  const Eigen::Index n = e.size();
  const double r0 = e.squaredNorm();
  if (!(r0 > 0.0)) throw std::invalid_argument("residual_autocorrelation: zero residual");
  CorrelationResult r;
  r.lags = Eigen::VectorXi::LinSpaced(o.max_lag + 1, 0, o.max_lag);
  r.values.resize(o.max_lag + 1);
  for (int k = 0; k <= o.max_lag; ++k) {
    r.values[k] = e.tail(n - k).dot(e.head(n - k)) / r0;
  }
  r.bound = o.z / std::sqrt(static_cast<double>(n));
  verdict(r, 1, o);
  return r;
}

CorrelationResult input_residual_crosscorrelation(const Eigen::VectorXd& u_in,
                                                  const Eigen::VectorXd& e_in,
                                                  const CorrelationOptions& o) {
  if (u_in.size() != e_in.size()) {
    throw std::invalid_argument("input_residual_crosscorrelation: input has " +
                                std::to_string(u_in.size()) + " samples, residual " +
                                std::to_string(e_in.size()));
  }
  check(o, e_in.size(), "input_residual_crosscorrelation");
  const Eigen::VectorXd u = centred(u_in, o.subtract_mean);
  const Eigen::VectorXd e = centred(e_in, o.subtract_mean);
  const Eigen::Index n = e.size();
  const double den = std::sqrt(u.squaredNorm() * e.squaredNorm());
  if (!(den > 0.0)) {
    throw std::invalid_argument("input_residual_crosscorrelation: zero input or residual");
  }
  CorrelationResult r;
  const int m = o.max_lag;
  r.lags = Eigen::VectorXi::LinSpaced(2 * m + 1, -m, m);
  r.values.resize(2 * m + 1);
  for (int k = -m; k <= m; ++k) {
    // sum_t e(t+k) u(t) over the samples where both exist.
    const Eigen::Index len = n - std::abs(k);
    const double s = k >= 0 ? e.tail(len).dot(u.head(len)) : e.head(len).dot(u.tail(len));
    r.values[k + m] = s / den;
  }
  r.bound = o.z / std::sqrt(static_cast<double>(n));
  verdict(r, 0, o);
  return r;
}

}  // namespace axisid::ident

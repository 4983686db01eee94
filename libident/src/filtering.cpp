#include "axisid/ident/filtering.hpp"

#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

namespace axisid::ident {

SosFilter butterworth_lowpass(int order, double cutoff_hz, double Ts) {
  if (order < 1 || order > 16) {
    throw std::invalid_argument("butterworth_lowpass: order must be in 1..16");
  }
  if (!(Ts > 0.0 && std::isfinite(Ts))) {
    throw std::invalid_argument("butterworth_lowpass: sample time must be positive");
  }
  if (!(cutoff_hz > 0.0 && cutoff_hz < 0.5 / Ts)) {
    throw std::invalid_argument("butterworth_lowpass: cutoff must lie in (0, Nyquist = " +
                                std::to_string(0.5 / Ts) + " Hz)");
  }
  using std::numbers::pi;
  // K = wc Ts / 2 with the pre-warped analog cutoff wc = 2/Ts tan(pi fc Ts).
  const double K = std::tan(pi * cutoff_hz * Ts);
  const double K2 = K * K;
  SosFilter f;
  // Analog poles in conjugate pairs: s^2 + 2 zeta wc s + wc^2, zeta = sin((2k-1) pi / (2n)).
  for (int k = 1; k <= order / 2; ++k) {
    const double zeta = std::sin((2.0 * k - 1.0) * pi / (2.0 * order));
    const double a0 = 1.0 + 2.0 * zeta * K + K2;
    f.sections.push_back(Biquad{K2 / a0, 2.0 * K2 / a0, K2 / a0, (2.0 * K2 - 2.0) / a0,
                                (1.0 - 2.0 * zeta * K + K2) / a0});
  }
  if (order % 2 == 1) {  // real pole s = -wc: wc / (s + wc)
    const double a0 = 1.0 + K;
    f.sections.push_back(Biquad{K / a0, K / a0, 0.0, (K - 1.0) / a0, 0.0});
  }
  return f;
}

std::complex<double> frequency_response(const SosFilter& filter, double f_hz, double Ts) {
  const std::complex<double> zinv = std::polar(1.0, -2.0 * std::numbers::pi * f_hz * Ts);
  std::complex<double> h = 1.0;
  for (const auto& s : filter.sections) {
    h *= (s.b0 + zinv * (s.b1 + zinv * s.b2)) / (1.0 + zinv * (s.a1 + zinv * s.a2));
  }
  return h;
}

namespace {

// Transposed direct form II, in place, from the state (z1, z2) of each section.
void run(const SosFilter& f, Eigen::VectorXd& x, bool steady_start) {
  for (const auto& s : f.sections) {
    double z1 = 0.0, z2 = 0.0;
    if (steady_start && x.size() > 0) {
      // State for which a constant input x(0) gives the constant output (DC gain) * x(0).
      const double dc = (s.b0 + s.b1 + s.b2) / (1.0 + s.a1 + s.a2);
      z2 = (s.b2 - s.a2 * dc) * x[0];
      z1 = (s.b1 - s.a1 * dc) * x[0] + z2;
    }
    for (Eigen::Index k = 0; k < x.size(); ++k) {
      const double in = x[k];
      const double out = s.b0 * in + z1;
      z1 = s.b1 * in - s.a1 * out + z2;
      z2 = s.b2 * in - s.a2 * out;
      x[k] = out;
    }
  }
}

int filter_order(const SosFilter& f) {
  int n = 0;
  for (const auto& s : f.sections) n += (s.b2 != 0.0 || s.a2 != 0.0) ? 2 : 1;
  return n;
}

}  // namespace

Eigen::VectorXd filter_forward(const SosFilter& filter, const Eigen::VectorXd& x) {
  Eigen::VectorXd y = x;
  run(filter, y, false);
  return y;
}

Eigen::VectorXd filtfilt(const SosFilter& filter, const Eigen::VectorXd& x) {
  const Eigen::Index nfact = 3 * filter_order(filter);
  const Eigen::Index n = x.size();
  if (n <= nfact) {
    throw std::invalid_argument("filtfilt: the signal needs more than " + std::to_string(nfact) +
                                " samples, it has " + std::to_string(n));
  }
  Eigen::VectorXd y(n + 2 * nfact);
  for (Eigen::Index k = 0; k < nfact; ++k) {
    y[k] = 2.0 * x[0] - x[nfact - k];
    y[n + nfact + k] = 2.0 * x[n - 1] - x[n - 2 - k];
  }
  y.segment(nfact, n) = x;
  run(filter, y, true);
  y.reverseInPlace();
  run(filter, y, true);
  y.reverseInPlace();
  return y.segment(nfact, n);
}

Eigen::VectorXd central_difference(const Eigen::VectorXd& x, double Ts) {
  if (!(Ts > 0.0)) throw std::invalid_argument("central_difference: Ts must be positive");
  const Eigen::Index n = x.size();
  if (n < 2) throw std::invalid_argument("central_difference: needs at least 2 samples");
  Eigen::VectorXd d(n);
  d[0] = (x[1] - x[0]) / Ts;
  d[n - 1] = (x[n - 1] - x[n - 2]) / Ts;
  for (Eigen::Index k = 1; k + 1 < n; ++k) d[k] = (x[k + 1] - x[k - 1]) / (2.0 * Ts);
  return d;
}

}  // namespace axisid::ident

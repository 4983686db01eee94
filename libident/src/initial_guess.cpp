#include "initial_guess.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <complex>

#include "axisid/ident/filtering.hpp"

namespace axisid::ident::detail {

std::optional<ElectronicGuess> guess_electronic(const std::vector<Eigen::VectorXd>& u,
                                                const std::vector<Eigen::VectorXd>& i,
                                                const std::vector<double>& Ts) {
  // i(k) = -a1 i(k-1) - a2 i(k-2) + b1 u(k-1) + b2 u(k-2), pooled over the logs (same Ts).
  Eigen::Index rows = 0;
  for (const auto& v : u) rows += std::max<Eigen::Index>(0, v.size() - 2);
  if (rows < 10) return std::nullopt;
  Eigen::MatrixXd A(rows, 4);
  Eigen::VectorXd b(rows);
  Eigen::Index r = 0;
  for (std::size_t e = 0; e < u.size(); ++e) {
    for (Eigen::Index k = 2; k < u[e].size(); ++k, ++r) {
      A(r, 0) = -i[e](k - 1);
      A(r, 1) = -i[e](k - 2);
      A(r, 2) = u[e](k - 1);
      A(r, 3) = u[e](k - 2);
      b(r) = i[e](k);
    }
  }
  const Eigen::Vector4d th = A.colPivHouseholderQr().solve(b);
  const double a1 = th(0), a2 = th(1);
  const std::complex<double> disc = std::sqrt(std::complex<double>(a1 * a1 - 4 * a2));
  const std::complex<double> z = (-a1 + disc) / 2.0;
  if (std::abs(z) >= 1.0 || std::abs(z) == 0.0) return std::nullopt;
  const std::complex<double> s = std::log(z) / Ts.front();
  const double w0 = std::abs(s);
  const double xi = -s.real() / w0;
  const double K = (th(2) + th(3)) / (1 + a1 + a2);
  if (!(w0 > 0) || !(xi > 0) || !std::isfinite(K) || K == 0) return std::nullopt;
  return ElectronicGuess{K, w0, std::min(xi, 2.0)};
}

namespace {

// Play (backlash) of total width h then dead zone of total width d, sample by sample.
void play_deadzone(const Eigen::VectorXd& i, double h, double d, Eigen::VectorXd& e) {
  e.resize(i.size());
  double p = 0;
  for (Eigen::Index k = 0; k < i.size(); ++k) {
    if (i(k) - p > h / 2) p = i(k) - h / 2;
    if (i(k) - p < -h / 2) p = i(k) + h / 2;
    e(k) = p > d / 2 ? p - d / 2 : (p < -d / 2 ? p + d / 2 : 0.0);
  }
}

}  // namespace

std::optional<DeadzoneGuess> guess_deadzone(const std::vector<Eigen::VectorXd>& i,
                                            const std::vector<Eigen::VectorXd>& w,
                                            const std::vector<double>& Ts) {
  double range = 0;
  for (const auto& v : i) {
    Eigen::VectorXd a = v.cwiseAbs();
    std::sort(a.data(), a.data() + a.size());
    if (a.size() > 0) range = std::max(range, a(static_cast<Eigen::Index>(0.95 * (a.size() - 1))));
  }
  if (!(range > 0)) return std::nullopt;
  std::optional<DeadzoneGuess> best;
  double best_sse = std::numeric_limits<double>::infinity();
  Eigen::VectorXd e;
  for (int hi = 0; hi <= 8; ++hi) {
    for (int di = 0; di <= 10; ++di) {
      const double h = 0.6 * range * hi / 8, d = 0.8 * range * di / 10;
      // w(k) = a w(k-1) + b e(k-1), pooled.
      Eigen::Matrix2d AtA = Eigen::Matrix2d::Zero();
      Eigen::Vector2d Atb = Eigen::Vector2d::Zero();
      std::vector<Eigen::VectorXd> es;
      for (std::size_t x = 0; x < i.size(); ++x) {
        play_deadzone(i[x], h, d, e);
        for (Eigen::Index k = 1; k < e.size(); ++k) {
          const Eigen::Vector2d row(w[x](k - 1), e(k - 1));
          AtA += row * row.transpose();
          Atb += row * w[x](k);
        }
        es.push_back(e);
      }
      if (std::abs(AtA.determinant()) < 1e-300) continue;
      const Eigen::Vector2d th = AtA.ldlt().solve(Atb);
      const double a = th(0), b = th(1);
      if (!(a > 0 && a < 1) || b == 0) continue;
      double sse = 0;
      for (std::size_t x = 0; x < i.size(); ++x) {
        for (Eigen::Index k = 1; k < es[x].size(); ++k) {
          const double r = w[x](k) - a * w[x](k - 1) - b * es[x](k - 1);
          sse += r * r;
        }
      }
      if (sse < best_sse) {
        best_sse = sse;
        best = DeadzoneGuess{h, d, b / (1 - a), -Ts.front() / std::log(a)};
      }
    }
  }
  return best;
}

std::optional<FrictionGuess> guess_friction(const std::vector<Eigen::VectorXd>& force,
                                            const std::vector<Eigen::VectorXd>& q,
                                            const std::vector<double>& Ts, bool asymmetric,
                                            double cutoff_hz) {
  std::vector<Eigen::RowVectorXd> rows;
  std::vector<double> rhs;
  double wmax = 0;
  std::vector<Eigen::VectorXd> ws, as;
  for (std::size_t e = 0; e < q.size(); ++e) {
    const double fc = std::min(cutoff_hz, 0.2 / Ts[e]);
    const auto filt = butterworth_lowpass(4, fc, Ts[e]);
    const Eigen::VectorXd qf = filtfilt(filt, q[e]);
    ws.push_back(central_difference(qf, Ts[e]));
    as.push_back(central_difference(ws.back(), Ts[e]));
    wmax = std::max(wmax, ws.back().cwiseAbs().maxCoeff());
  }
  if (!(wmax > 0)) return std::nullopt;
  // Asymmetric: no offset column. While moving, sign(w) > 0 and sign(w) < 0 add up to the
  // constant, so an offset and the two Coulomb levels are not separable (the EMPS authors'
  // asymmetric IDIM-LS has none either): the offset is 0 and Fc_pos, Fc_neg absorb it.
  const int n = asymmetric ? 5 : 4;
  // Fixed capacity: a row per sample on the heap cost more than the sums (tens of thousands of
  // allocations on a 25 s log).
  using Row = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 5, 1>;
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 5, 5> AtA = Eigen::MatrixXd::Zero(n, n);
  Row Atb = Row::Zero(n);
  for (std::size_t e = 0; e < q.size(); ++e) {
    for (Eigen::Index k = 2; k + 2 < q[e].size(); ++k) {
      const double w = ws[e](k), a = as[e](k);
      if (std::abs(w) < 0.02 * wmax) continue;  // leave out the stiction region
      Row row(n);
      if (asymmetric) {
        const bool pos = w > 0;
        row << a, pos ? w : 0.0, pos ? 0.0 : w, pos ? 1.0 : 0.0, pos ? 0.0 : -1.0;
      } else {
        row << a, w, w > 0 ? 1.0 : -1.0, 1.0;
      }
      AtA += row * row.transpose();
      Atb += row * force[e](k);
    }
  }
  const Eigen::VectorXd th = Eigen::MatrixXd(AtA).colPivHouseholderQr().solve(Eigen::VectorXd(Atb));
  if (!th.allFinite()) return std::nullopt;
  FrictionGuess g;
  g.M = th(0);
  if (asymmetric) {
    g.Fv_pos = th(1);
    g.Fv_neg = th(2);
    g.Fc_pos = th(3);
    g.Fc_neg = th(4);
    g.offset = 0.0;
  } else {
    g.Fv_pos = g.Fv_neg = th(1);
    g.Fc_pos = g.Fc_neg = th(2);
    g.offset = th(3);  // force = M a + Fv w + Fc sign(w) + offset
  }
  if (!(g.M > 0)) return std::nullopt;
  g.Fv_pos = std::max(g.Fv_pos, 0.0);
  g.Fv_neg = std::max(g.Fv_neg, 0.0);
  g.Fc_pos = std::max(g.Fc_pos, 0.0);
  g.Fc_neg = std::max(g.Fc_neg, 0.0);
  return g;
}

}  // namespace axisid::ident::detail

#include "initial_state.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>

namespace axisid::ident::detail {
namespace {

// Standard deviation (the RMS when the signal is constant up to rounding).
double spread(const Eigen::VectorXd& y) {
  if (y.size() == 0) return 0.0;
  const double m = y.mean();
  const double sd = std::sqrt((y.array() - m).square().mean());
  const double rms = std::sqrt(y.array().square().mean());
  return sd > 1e-12 * std::max(1.0, rms) ? sd : rms;
}

}  // namespace

InitialStateGuess guess_initial_state(const Eigen::VectorXd* q, const Eigen::VectorXd* w,
                                      double Ts) {
  InitialStateGuess g;
  if (q && q->size() > 0) {
    g.has_q = true;
    g.q0 = (*q)(0);
    g.q_span = std::max(1e-3, 0.1 * spread(*q));
  }
  double w_scale = 0.0;
  if (q && q->size() >= 3 && Ts > 0) {
    g.has_w = true;
    // q(t) ~ a + b t + c t^2 on the first samples (t from the log's start, in units of Ts for
    // conditioning): w0 = b.
    const Eigen::Index m = std::min<Eigen::Index>(q->size(), 20);
    Eigen::MatrixXd A(m, 3);
    for (Eigen::Index k = 0; k < m; ++k) {
      const double s = static_cast<double>(k);
      A(k, 0) = 1.0;
      A(k, 1) = s;
      A(k, 2) = s * s;
    }
    const Eigen::Vector3d c = A.colPivHouseholderQr().solve(q->head(m));
    g.w0 = c(1) / Ts;
    const Eigen::Index n = q->size();
    w_scale = spread(Eigen::VectorXd((q->tail(n - 1) - q->head(n - 1)) / Ts));
  } else if (w && w->size() > 0) {
    g.has_w = true;
    g.w0 = (*w)(0);
  }
  if (w && w->size() > 0) w_scale = spread(*w);
  if (g.has_w) g.w_span = std::max({1e-3, 0.25 * w_scale, 0.5 * std::abs(g.w0)});
  return g;
}

}  // namespace axisid::ident::detail

// Boost.Odeint back-end: Dormand-Prince 5(4) with dense output; a guard's sign change over a
// step is located by bisection on the dense output (odeint has no root finding of its own).
#include <boost/numeric/odeint/stepper/generation.hpp>
#include <boost/numeric/odeint/stepper/runge_kutta_dopri5.hpp>

#include <array>
#include <cmath>

#include "integrator.hpp"

namespace axisid::axis::detail {
namespace {

namespace odeint = boost::numeric::odeint;
using State = std::array<double, kStates>;

class OdeintIntegrator final : public Integrator {
 public:
  OdeintIntegrator(const HybridPlant& plant, const SimulationOptions& opt)
      : plant_(plant),
        stepper_(
            odeint::make_dense_output(opt.atol, opt.rtol, odeint::runge_kutta_dopri5<State>())) {}

  void integrate(Vec& z, Mode& m, double t0, double dt, long* n_events,
                 std::vector<SwitchEvent>* events, TrajectoryObserver*) override {
    const double t_end = t0 + dt;
    double t = t0;
    State x = to_state(z);
    const ModeData* d = &plant_.data(m);
    auto sys = [&d](const State& s, State& ds, double) {
      for (int r = 0; r < kStates; ++r) {
        double v = d->M(r, ONE);
        for (int c = 0; c < kStates; ++c) v += d->M(r, c) * s[c];
        ds[r] = v;
      }
    };
    stepper_.initialize(x, t, std::min(h_, dt));
    for (int n = 0; n < 1000000; ++n) {
      const auto [ta, tb_full] = stepper_.do_step(sys);
      ++steps_;
      const double tb = std::min(tb_full, t_end);
      h_ = stepper_.current_time_step();
      // Scan the step for the earliest guard crossing (8 points on the dense output).
      int gi = -1;
      double lo = ta, hi = tb;
      State xs;
      constexpr int kScan = 8;
      for (int q = 1; q <= kScan && gi < 0; ++q) {
        const double tq = ta + (tb - ta) * q / kScan;
        stepper_.calc_state(tq, xs);
        for (std::size_t j = 0; j < d->guards.size(); ++j) {
          if (d->guards[j].flow_invariant) continue;  // see HybridPlant::project
          if (guard(d->guards[j], xs) < 0) {
            gi = static_cast<int>(j);
            lo = ta + (tb - ta) * (q - 1) / kScan;
            hi = tq;
            break;
          }
        }
      }
      if (gi >= 0) {
        // Earliest crossing among the guards negative at `hi`: bisect each, keep the first.
        double t_ev = hi;
        int g_ev = gi;
        stepper_.calc_state(hi, xs);
        for (std::size_t j = 0; j < d->guards.size(); ++j) {
          if (d->guards[j].flow_invariant || guard(d->guards[j], xs) >= 0) continue;
          double a = lo, b = hi;
          State xa;
          stepper_.calc_state(a, xa);
          if (guard(d->guards[j], xa) < 0) {
            b = a;
          } else {
            for (int it = 0; it < 200 && (b - a) > 1e-15 * std::max(1.0, std::abs(b)); ++it) {
              const double c = 0.5 * (a + b);
              stepper_.calc_state(c, xa);
              (guard(d->guards[j], xa) < 0 ? b : a) = c;
            }
          }
          if (b < t_ev || (b == t_ev && static_cast<int>(j) < g_ev)) {
            t_ev = b;
            g_ev = static_cast<int>(j);
          }
        }
        stepper_.calc_state(t_ev, x);
        z = to_vec(x);
        plant_.project(z, m);
        t = t_ev;
        const Guard g = d->guards[g_ev];
        handle_event(plant_, z, m, g, t, n_events, events);
        d = &plant_.data(m);
        if (t_end - t <= 1e-15 * std::max(1.0, std::abs(t_end))) return;
        x = to_state(z);
        stepper_.initialize(x, t, std::min(h_, t_end - t));
        continue;
      }
      if (tb_full >= t_end) {
        stepper_.calc_state(t_end, x);
        z = to_vec(x);
        plant_.project(z, m);
        return;
      }
      if (!std::isfinite(stepper_.current_state()[W])) {
        throw NumericalError("Odeint: the state is not finite");
      }
    }
    throw NumericalError("Odeint: too many steps in one sample");
  }

  long steps() const noexcept override { return steps_; }

 private:
  static State to_state(const Vec& z) {
    State s;
    for (int k = 0; k < kStates; ++k) s[k] = z(k);
    return s;
  }
  static Vec to_vec(const State& s) {
    Vec z;
    for (int k = 0; k < kStates; ++k) z(k) = s[k];
    z(ONE) = 1.0;
    return z;
  }
  static double guard(const Guard& g, const State& s) {
    double v = g.row(ONE);
    for (int c = 0; c < kStates; ++c) v += g.row(c) * s[c];
    return v;
  }

  const HybridPlant& plant_;
  odeint::result_of::make_dense_output<odeint::runge_kutta_dopri5<State>>::type stepper_;
  double h_ = 1e-5;
  long steps_ = 0;
};

}  // namespace

std::unique_ptr<Integrator> make_odeint_integrator(const HybridPlant& plant,
                                                   const SimulationOptions& opt) {
  return std::make_unique<OdeintIntegrator>(plant, opt);
}

}  // namespace axisid::axis::detail

// The exact path: between switching events the plant is affine, so a sample is one product with
// the cached matrix exponential of the mode. Events are detected from the guards at the end of
// the step (and a cubic Hermite test for a guard dipping below zero and back within the step),
// then located on the Taylor polynomial of the exact solution.
#include <algorithm>
#include <cmath>

#include "integrator.hpp"

namespace axisid::axis::detail {

void handle_event(const HybridPlant& plant, Vec& z, Mode& m, const Guard& g, double t,
                  long* n_events, std::vector<SwitchEvent>* events) {
  ++*n_events;
  if (events) events->push_back({t, g.kind});
  m = plant.apply_transition(z, m, g.transition);
  const long before = events ? static_cast<long>(events->size()) : 0;
  plant.make_consistent(z, m, t, events);
  if (events) *n_events += static_cast<long>(events->size()) - before;
}

namespace {

constexpr int kTaylorTerms = 22;
constexpr int kSamplesPerPiece = 8;

class ExactIntegrator final : public Integrator {
 public:
  explicit ExactIntegrator(const HybridPlant& plant) : plant_(plant) {}

  void integrate(Vec& z, Mode& m, double t0, double dt, long* n_events,
                 std::vector<SwitchEvent>* events) override {
    // Events are detected from the ends of a step: keep each step short against the fastest
    // dynamics (||M|| dt <= 2.5, i.e. well under half an oscillation of the current loop).
    const double norm = plant_.data(m).norm;
    const int chunks = std::max(1, static_cast<int>(std::ceil(norm * dt / 2.5)));
    const double h = dt / chunks;
    for (int c = 0; c < chunks; ++c) {
      integrate_chunk(z, m, t0 + c * h, c + 1 == chunks ? dt - c * h : h, n_events, events);
    }
  }

 private:
  void integrate_chunk(Vec& z, Mode& m, double t0, double dt, long* n_events,
                       std::vector<SwitchEvent>* events) {
    double t = t0;
    double remaining = dt;
    bool full_step = true;  // the whole nominal step is still ahead
    for (int guard_count = 0; remaining > 0; ++guard_count) {
      if (guard_count > 100000) {
        throw NumericalError("exact integrator: too many switching events in one sample");
      }
      const ModeData& d = plant_.data(m);
      Vec z1;
      if (full_step) {
        z1 = step_nominal(m, z, remaining);
      } else {
        z1 = propagate_taylor(d.M, z, remaining);
      }
      if (!suspect_event(d, z, z1, remaining)) {
        z = z1;
        return;
      }
      double tau;
      int gi;
      Vec ze;
      if (!locate(d, z, remaining, &tau, &gi, &ze)) {
        z = z1;  // the Hermite test was a false alarm
        return;
      }
      z = ze;
      t += tau;
      remaining -= tau;
      if (remaining < 1e-15 * dt) remaining = 0;
      full_step = false;
      handle_event(plant_, z, m, d.guards[gi], t, n_events, events);
    }
  }

  Vec step_nominal(const Mode& m, const Vec& z, double dt) {
    // A cached propagator for the first dt seen in this mode; a slightly different dt (a
    // jittering log clock) is corrected by a short Taylor step.
    const ModeData& d = plant_.data(m);
    if (d.phi_dt < 0) plant_.phi(m, dt);
    const double eps = dt - d.phi_dt;
    if (eps == 0) {
      // Rows U, S and the constant of exp(M dt) are trivial (u rises at the slope S).
      Vec r = z;
      r.head<5>() = d.phi.topRows<5>().lazyProduct(z);
      r(U) += z(S) * dt;
      return r;
    }
    const double norm = d.norm;
    if (std::abs(eps) * norm < 1e-3) {
      Vec term = z, sum = z;
      for (int k = 1; k <= 6; ++k) {
        term = (d.M * term) * (eps / k);
        sum += term;
      }
      return d.phi * sum;
    }
    return propagate_taylor(d.M, z, dt);
  }

  // True when a guard may have crossed zero within the step: negative at the end, or with an
  // interior minimum (decreasing at the start, increasing at the end) that the curvature
  // could bring below zero. The curvature bound uses g'' at both ends with a safety factor;
  // over a step ||M dt|| <= 2.5 the second derivative of an affine guard varies smoothly.
  static bool suspect_event(const ModeData& d, const Vec& z0, const Vec& z1, double dt) {
    for (const Guard& g : d.guards) {
      const double g1 = g.row.dot(z1);
      if (g1 < 0) return true;
      const double s0 = g.row_d.dot(z0);
      if (s0 >= 0) continue;
      const double s1 = g.row_d.dot(z1);
      if (s1 > 0) {
        const double g0 = g.row.dot(z0);
        const double curv = std::max(std::abs(g.row_dd.dot(z0)), std::abs(g.row_dd.dot(z1)));
        // Largest dip below the chord of a function with |g''| <= curv: curv dt^2 / 8.
        if (std::min(g0, g1) - 4.0 * curv * dt * dt / 8.0 < 0) return true;
      }
    }
    return false;
  }

  // Earliest guard crossing in (0, span]. On success: *tau, *gi and the state *ze there.
  bool locate(const ModeData& d, const Vec& z0, double span, double* tau, int* gi, Vec* ze) const {
    const double norm = d.norm;
    const int pieces = std::max(1, static_cast<int>(std::ceil(norm * span / 1.0)));
    const double h = span / pieces;
    const int ng = static_cast<int>(d.guards.size());
    std::array<Vec, kTaylorTerms + 1> v;
    std::vector<std::array<double, kTaylorTerms + 1>> c(ng);
    Vec x = z0;
    for (int p = 0; p < pieces; ++p) {
      // z(t_p + s h) = sum_k v_k s^k, s in [0, 1].
      v[0] = x;
      int nk = kTaylorTerms;
      for (int k = 1; k <= kTaylorTerms; ++k) {
        v[k] = d.M.lazyProduct(v[k - 1]) * (h / k);
        if (v[k].cwiseAbs().maxCoeff() <= 1e-19 * x.cwiseAbs().maxCoeff()) {
          nk = k;
          break;
        }
      }
      for (int j = 0; j < ng; ++j)
        for (int k = 0; k <= nk; ++k) c[j][k] = d.guards[j].row.dot(v[k]);
      auto poly = [&](int j, double s) {
        double r = 0;
        for (int k = nk; k >= 0; --k) r = r * s + c[j][k];
        return r;
      };
      double s_prev = 0.0;
      for (int q = 1; q <= kSamplesPerPiece; ++q) {
        const double s = static_cast<double>(q) / kSamplesPerPiece;
        double best = 2.0;
        int best_j = -1;
        for (int j = 0; j < ng; ++j) {
          if (poly(j, s) >= 0) continue;
          // Bracketed in [s_prev, s]: Illinois (regula falsi) iterations.
          double a = s_prev, b = s, fa = poly(j, a), fb = poly(j, b);
          double root;
          if (fa <= 0) {
            root = a;
          } else {
            int side = 0;
            root = b;
            for (int it = 0; it < 100 && (b - a) > 1e-15; ++it) {
              const double m = (a * fb - b * fa) / (fb - fa);
              const double fm = poly(j, m);
              if (fm < 0) {
                b = m;
                fb = fm;
                if (side == -1) fa /= 2;
                side = -1;
              } else {
                a = m;
                fa = fm;
                if (side == 1) fb /= 2;
                side = 1;
              }
              root = b;
              if (fm == 0) {
                root = m;
                break;
              }
            }
          }
          if (root < best) {
            best = root;
            best_j = j;
          }
        }
        if (best_j >= 0) {
          Vec r = v[nk];
          for (int k = nk - 1; k >= 0; --k) r = r * best + v[k];
          *ze = r;
          *tau = p * h + best * h;
          *gi = best_j;
          return true;
        }
        s_prev = s;
      }
      Vec r = v[0];
      for (int k = 1; k <= nk; ++k) r += v[k];
      x = r;
    }
    return false;
  }

  const HybridPlant& plant_;
};

}  // namespace

std::unique_ptr<Integrator> make_exact_integrator(const HybridPlant& plant,
                                                  const SimulationOptions&) {
  return std::make_unique<ExactIntegrator>(plant);
}

}  // namespace axisid::axis::detail

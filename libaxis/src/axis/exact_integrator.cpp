// The exact path: between switching events the plant is affine, so a sample is one product with
// the cached matrix exponential of the mode. Events are detected from the guards at the end of
// the step (and a cubic Hermite test for a guard dipping below zero and back within the step),
// then located on the Taylor polynomial of the exact solution.
#include <algorithm>
#include <cmath>
#include <cstring>

#include "integrator.hpp"

namespace axisid::axis::detail {

void handle_event(const HybridPlant& plant, Vec& z, Mode& m, const Guard& g, double t,
                  long* n_events, std::vector<SwitchEvent>* events, TrajectoryObserver* observer) {
  ++*n_events;
  if (events) events->push_back({t, g.kind});
  if (observer) {
    observer->event_begin(m, z, g);
    observer->transition(m, z, g.transition);
  }
  m = plant.apply_transition(z, m, g.transition);
  const long before = events ? static_cast<long>(events->size()) : 0;
  plant.make_consistent(z, m, t, events, observer);
  if (events) *n_events += static_cast<long>(events->size()) - before;
  if (observer) observer->event_end(m, z);
}

// The event test of one guard over a step of length h, from its value g, slope s and curvature
// c at both ends: an event when the guard is negative at the end, or when it has an interior
// minimum (decreasing at the start, increasing at the end) that the curvature could bring below
// zero. The curvature bound is 4 max(|c0|, |c1|); the largest dip below the chord of a function
// with |g''| <= C is C h^2 / 8. Over a step with ||M h|| <= 2.5 the curvature of a guard (a
// combination of the mode's exponentials) varies smoothly. Not covered: a guard with more than
// one interior extremum in the step (slope pattern -,+,- or +,-,+) dipping below zero and back.
inline bool guard_suspect_inline(double g0, double s0, double c0, double g1, double s1, double c1,
                                 double h) {
  if (g1 < 0) return true;
  if (s0 >= 0 || s1 <= 0) return false;
  const double bend = 4.0 * std::max(std::abs(c0), std::abs(c1)) * h * h / 8.0;
  return std::min(g0, g1) - bend < 0;
}

bool guard_suspect(double g0, double s0, double c0, double g1, double s1, double c1, double h) {
  return guard_suspect_inline(g0, s0, c0, g1, s1, c1, h);
}

ExactFastStep::ExactFastStep(const HybridPlant& plant, double nominal_dt)
    : plant_(plant), nominal_dt_(nominal_dt) {}

// A step within 1e-3 relative of the cached one, short against the mode (|M eps| <= 1e-3).
inline bool near_step(double cached, double norm, double dt) noexcept {
  const double eps = std::abs(dt - cached);
  return eps <= 1e-3 * cached && eps * norm <= 1e-3;
}

const ExactFastStep::Fast* ExactFastStep::fast(const Mode& m, double dt) {
  auto& slot = cache_[m.key()];
  if (slot && same_step(slot->dt, dt)) [[likely]]
    return slot->ok ? slot.get() : nullptr;
  if (slot && slot->ok && near_step(slot->dt, slot->mode->norm, dt)) return slot.get();
  ++rebuilds_;
  if (!slot) slot = std::make_unique<Fast>();
  Fast& f = *slot;
  const ModeData& d = plant_.data(m);
  // The propagator of the log's nominal step when dt is a jittering sample of it, so that the
  // jitter of every sample is measured from the same step (else from the first one seen).
  if (nominal_dt_ > 0 && near_step(nominal_dt_, d.norm, dt)) dt = nominal_dt_;
  f.dt = dt;
  f.ok = d.norm * dt <= 2.5 && d.guards.size() <= static_cast<std::size_t>(kMaxGuards);
  if (!f.ok) return nullptr;
  const Mat& phi = plant_.phi(m, dt);
  if (!same_step(d.phi_dt, dt)) {
    f.ok = false;
    return nullptr;
  }
  const Mat phim = phi * d.M;
  std::memset(f.phi, 0, sizeof f.phi);
  std::memset(f.phim, 0, sizeof f.phim);
  std::memset(f.g, 0, sizeof f.g);
  f.ncol_phi = f.ncol_g = 0;
  f.ng = static_cast<int>(d.guards.size());
  f.mode = &d;
  f.nrow = 0;
  for (int r = 0; r < 5; ++r) {
    bool moves = false;
    for (int c = 0; c < kAug; ++c)
      moves = moves || phi(r, c) != (r == c ? 1.0 : 0.0) || phim(r, c) != 0.0;
    if (moves) f.rows[f.nrow++] = r;
  }
  for (int c = 0; c < kAug; ++c) {
    bool nz = false;
    for (int k = 0; k < f.nrow; ++k) {
      const int r = f.rows[k];
      f.phi[c][k] = phi(r, c);
      f.phim[c][k] = phim(r, c);
      nz = nz || phi(r, c) != 0 || phim(r, c) != 0;
    }
    if (nz) f.col_phi[f.ncol_phi++] = c;
    nz = false;
    for (int j = 0; j < f.ng; ++j) {
      const Guard& g = d.guards[j];
      f.g[c][j] = g.row(c);
      f.g[c][kMaxGuards + j] = g.row_d(c);
      f.g[c][2 * kMaxGuards + j] = g.row_dd(c);
      nz = nz || g.row(c) != 0 || g.row_d(c) != 0 || g.row_dd(c) != 0;
    }
    if (nz) f.col_g[f.ncol_g++] = c;
    f.row_i[c] = d.row_i(c);
  }
  return &f;
}

template <bool kCheckStart>
int ExactFastStep::run(Vec& z, const Fast& f, double dt, double* i0) {
  switch (f.ng) {
    case 0: return run_ng<kCheckStart, 0>(z, f, dt, i0);
    case 1: return run_ng<kCheckStart, 1>(z, f, dt, i0);
    case 2: return run_ng<kCheckStart, 2>(z, f, dt, i0);
    case 3: return run_ng<kCheckStart, 3>(z, f, dt, i0);
    default: return run_ng<kCheckStart, kMaxGuards>(z, f, dt, i0);  // fast() checked ng
  }
}

template <bool kCheckStart, int kNG>
int ExactFastStep::run_ng(Vec& z, const Fast& f, double dt, double* i0) {
  return f.nrow <= 4 ? run_rows<kCheckStart, kNG, 4>(z, f, dt, i0)
                     : run_rows<kCheckStart, kNG, 6>(z, f, dt, i0);
}

template <bool kCheckStart, int kNG, int kR>
int ExactFastStep::run_rows(Vec& z, const Fast& f, double dt, double* i0) {
  // Rows of f.g: values of the guards in [0, kMaxGuards), slopes in [kMaxGuards, 2 kMaxGuards),
  // curvatures after; the curvatures are only needed for a guard with an interior minimum.
  // Only the first kNG rows of each block are the mode's guards.
  static_assert(kNG <= kMaxGuards);
  constexpr int kVS = 2 * kMaxGuards;
  const double* x = z.data();
  // A jittering step, eps = dt - f.dt. When |M eps| <= 1e-7 (a log's clock: DATA_EMPS's is off
  // its grid by about 1.6e-8 s, |M eps| ~ 5e-8) it is folded into the propagator at first order,
  // exp(M (dt + eps)) = exp(M dt) (I + eps M), from the cached Phi M (the second-order term,
  // below 5e-15 of the sample's step, is left out; the sensitivity run folds it the same way).
  // A larger jitter applies the cached propagator to exp(M eps) z, by its series on the
  // non-zero entries of M to the first term below 1e-17 relative (|M eps| <= 1e-3 here, so at
  // most four terms).
  const double* xp = x;
  double fold = 0.0;
  alignas(64) double zc[kAug];
  if (f.dt != dt && !same_step(f.dt, dt)) {
    const double eps = dt - f.dt;
    const double norm = x[S] == 0.0 ? f.mode->norm_held : f.mode->norm;
    const double a = norm * std::abs(eps);
    if (a <= 1e-7) {
      fold = eps;
    } else {
      double term[kAug], next[kAug];
      for (int c = 0; c < kAug; ++c) zc[c] = term[c] = x[c];
      double bound = 1.0;
      for (int k = 1; k <= 4; ++k) {
        bound *= a / k;
        if (bound <= 1e-17) break;
        for (int c = 0; c < kAug; ++c) next[c] = 0.0;
        for (const MatEntry& e : f.mode->m_nz) next[e.r] += e.v * term[e.c];
        for (int c = 0; c < kAug; ++c) {
          term[c] = next[c] * (eps / k);
          zc[c] += term[c];
        }
      }
      xp = zc;
    }
  }
  alignas(64) double a0[kVS] = {}, a1[kVS] = {};
  for (int k = 0; k < f.ncol_g; ++k) {
    const int c = f.col_g[k];
    const double xc = x[c];
    for (int r = 0; r < kNG; ++r) {
      a0[r] += f.g[c][r] * xc;
      a0[kMaxGuards + r] += f.g[c][kMaxGuards + r] * xc;
    }
  }
  if constexpr (kCheckStart) {
    for (int j = 0; j < kNG; ++j)
      if (a0[j] < 0) return 1;
    double i = 0;
    for (int c = 0; c < kAug; ++c) i += f.row_i[c] * x[c];
    *i0 = i;
  }
  alignas(64) double x1[kAug];
  {
    double v[kR] = {};
    if (fold == 0.0) {
      for (int k = 0; k < f.ncol_phi; ++k) {
        const int c = f.col_phi[k];
        const double xc = xp[c];
        for (int r = 0; r < kR; ++r) v[r] += f.phi[c][r] * xc;
      }
    } else {
      for (int k = 0; k < f.ncol_phi; ++k) {
        const int c = f.col_phi[k];
        const double xc = x[c];
        for (int r = 0; r < kR; ++r) v[r] += (f.phi[c][r] + fold * f.phim[c][r]) * xc;
      }
    }
    for (int r = 0; r < 5; ++r) x1[r] = x[r];  // the rows that do not move (M's row is zero)
    for (int k = 0; k < f.nrow; ++k) x1[f.rows[k]] = v[k];
  }
  x1[U] = x[U] + x[S] * dt;  // rows U, S and the constant of exp(M dt) are trivial
  x1[S] = x[S];
  x1[ONE] = 1.0;
  for (int k = 0; k < f.ncol_g; ++k) {
    const int c = f.col_g[k];
    const double xc = x1[c];
    for (int r = 0; r < kNG; ++r) {
      a1[r] += f.g[c][r] * xc;
      a1[kMaxGuards + r] += f.g[c][kMaxGuards + r] * xc;
    }
  }
  for (int j = 0; j < kNG; ++j) {
    const double s0 = a0[kMaxGuards + j], s1 = a1[kMaxGuards + j];
    if (a1[j] < 0) return 2;
    if (s0 >= 0 || s1 <= 0) continue;
    double c0 = 0, c1 = 0;
    for (int k = 0; k < f.ncol_g; ++k) {
      const int c = f.col_g[k];
      c0 += f.g[c][kVS + j] * x[c];
      c1 += f.g[c][kVS + j] * x1[c];
    }
    if (guard_suspect_inline(a0[j], s0, c0, a1[j], s1, c1, dt)) return 2;
  }
  for (int k = 0; k < kAug; ++k) z(k) = x1[k];
  return 0;
}

bool ExactFastStep::step(Vec& z, const Mode& m, double dt) {
  const Fast* f = fast(m, dt);
  return f && run<false>(z, *f, dt, nullptr) == 0;
}

int ExactFastStep::sample(Vec& z, const Mode& m, double dt, double* i0) {
  const Fast* f = fast(m, dt);
  if (!f) {
    for (const Guard& g : plant_.data(m).guards)
      if (g.row.dot(z) < 0) return 1;
    *i0 = plant_.current(z, m);
    return 2;
  }
  return run<true>(z, *f, dt, i0);
}

namespace {

constexpr int kTaylorTerms = 22;
constexpr int kSamplesPerPiece = 8;

class ExactIntegrator final : public Integrator {
 public:
  ExactIntegrator(const HybridPlant& plant, double nominal_dt)
      : plant_(plant), fast_(plant, nominal_dt) {}

  void integrate(Vec& z, Mode& m, double t0, double dt, long* n_events,
                 std::vector<SwitchEvent>* events, TrajectoryObserver* observer) override {
    if (observer) {
      const Vec z0 = z;
      if (fast_.step(z, m, dt)) {
        observer->flow(m, z0, dt);
        return;
      }
    } else if (fast_.step(z, m, dt)) {
      return;
    }
    // Events are detected from the ends of a step: keep each step short against the fastest
    // dynamics (||M|| dt <= 2.5, i.e. well under half an oscillation of the current loop).
    const double norm = plant_.data(m).norm;
    const int chunks = std::max(1, static_cast<int>(std::ceil(norm * dt / 2.5)));
    const double h = dt / chunks;
    for (int c = 0; c < chunks; ++c) {
      integrate_chunk(z, m, t0 + c * h, c + 1 == chunks ? dt - c * h : h, n_events, events,
                      observer);
    }
  }

 private:
  void integrate_chunk(Vec& z, Mode& m, double t0, double dt, long* n_events,
                       std::vector<SwitchEvent>* events, TrajectoryObserver* observer) {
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
        if (observer) observer->flow(m, z, remaining);
        z = z1;
        return;
      }
      double tau;
      int gi;
      Vec ze;
      if (!locate(d, z, remaining, &tau, &gi, &ze)) {
        if (observer) observer->flow(m, z, remaining);
        z = z1;  // the Hermite test was a false alarm
        return;
      }
      if (observer) observer->flow(m, z, tau);
      z = ze;
      t += tau;
      remaining -= tau;
      if (remaining < 1e-15 * dt) remaining = 0;
      full_step = false;
      handle_event(plant_, z, m, d.guards[gi], t, n_events, events, observer);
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
        term = (d.M.lazyProduct(term) * (eps / k)).eval();
        sum += term;
      }
      return d.phi.lazyProduct(sum);
    }
    return propagate_taylor(d.M, z, dt);
  }

  static bool suspect_event(const ModeData& d, const Vec& z0, const Vec& z1, double dt) {
    for (const Guard& g : d.guards) {
      if (guard_suspect(g.row.dot(z0), g.row_d.dot(z0), g.row_dd.dot(z0), g.row.dot(z1),
                        g.row_d.dot(z1), g.row_dd.dot(z1), dt))
        return true;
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
  ExactFastStep fast_;
};

}  // namespace

std::unique_ptr<Integrator> make_exact_integrator(const HybridPlant& plant,
                                                  const SimulationOptions&, double nominal_dt) {
  return std::make_unique<ExactIntegrator>(plant, nominal_dt);
}

}  // namespace axisid::axis::detail

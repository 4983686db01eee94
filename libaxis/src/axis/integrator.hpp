// Integrator back-ends of the hybrid plant: advance the state over one interval with a held
// input, locating every switching event. Private to libaxis.
#pragma once

#include <array>
#include <memory>
#include <vector>

#include "axisid/axis/errors.hpp"
#include "axisid/axis/simulator.hpp"
#include "hybrid_plant.hpp"

namespace axisid::axis::detail {

class Integrator {
 public:
  virtual ~Integrator() = default;
  // Integrates z (mode m) from t0 to t0 + dt. On return z, m hold the state at t0 + dt.
  // Each located event is counted in *n_events and, if `events` is non-null, logged.
  // `observer` sees every flow, event and transition (exact path only; CVODE and Odeint ignore it).
  virtual void integrate(Vec& z, Mode& m, double t0, double dt, long* n_events,
                         std::vector<SwitchEvent>* events,
                         TrajectoryObserver* observer = nullptr) = 0;
  // Internal steps taken so far (CVODE, Odeint); 0 for the exact path, which has none.
  virtual long steps() const noexcept { return 0; }
};

// The exact path's fast sample step: one product with the cached exp(M dt) of the mode (only
// its five non-trivial rows) and the event test of every guard, from plain per-mode arrays.
// step() returns false, leaving z untouched, when the step needs the general path: a guard
// may cross zero, the step is long against the mode's dynamics, or dt is not the cached one.
class ExactFastStep {
 public:
  // nominal_dt > 0: a log's mean sample step, whose propagator serves every sample within 1e-3
  // of it (else the first step seen in each mode is cached).
  explicit ExactFastStep(const HybridPlant& plant, double nominal_dt = -1.0);
  // One step of dt from a consistent state. Returns false, leaving z untouched, when the step
  // needs the general path. A dt within 1e-3 relative of the cached one (a log's clock, whose
  // sample times are rounded) shares its propagator: exp(M dt) = exp(M dt_c) exp(M eps), the
  // second factor at first order (I + eps M, from a cached Phi M) when |M eps| <= 1e-7, else by
  // its Taylor series (|M eps| <= 1e-3, at most four terms: exact to rounding).
  bool step(Vec& z, const Mode& m, double dt);
  // A closed-loop sample after the held input was set (and restart_fixup applied):
  // 0 = done (z advanced, *i0 the current at the start); 1 = a guard is negative at the start
  // (nothing done: restore consistency first); 2 = consistent (*i0 valid) but the step needs
  // the general path (z untouched).
  int sample(Vec& z, const Mode& m, double dt, double* i0);
  // What sample() does to the caches (this one's per-mode slot, the plant's propagator) without
  // stepping: a replayed sample (TrajectoryRecord) where the plain run's step rebuilt them
  // rebuilds them the same way, so that the samples after it see the same cached step (a log's
  // clock that changes its rate rebuilds them). Anywhere else sample() only looks them up.
  void prepare(const Mode& m, double dt) { (void)fast(m, dt); }
  // How many times the caches were (re)built so far.
  long rebuilds() const noexcept { return rebuilds_; }

 private:
  static constexpr int kMaxGuards = 4;
  static constexpr int kRows = 3 * kMaxGuards;
  struct Fast {
    double dt = -1;
    bool ok = false;
    int ng = 0;
    // The rows among X1..Q that move over a step (a row of Phi that is not the identity's, or a
    // non-zero row of Phi M): the others keep their value (their row of M is zero). Static
    // electronics move two or three of the five (W, Q; the play state with a ramping input),
    // and the products run on those only.
    int nrow = 0;
    std::array<int, 5> rows{};
    int ncol_phi = 0, ncol_g = 0;
    std::array<int, kAug> col_phi{}, col_g{};  // columns with a non-zero entry on those rows
    alignas(64) double phi[kAug][6];           // column-major, the moving rows packed (+ zeros)
    alignas(64) double phim[kAug][6];          // Phi M, the same rows (a jittering clock)
    alignas(64) double g[kAug][kRows];         // column-major: guard values, slopes, curvatures
    double row_i[kAug];
    const ModeData* mode = nullptr;  // for the correction of a jittering step (M)
  };
  const Fast* fast(const Mode& m, double dt);
  template <bool kCheckStart>
  int run(Vec& z, const Fast& f, double dt, double* i0);
  // kNG = f.ng, so the guard loops have fixed lengths; kR = 4 when at most four rows move (the
  // products on two vectors of two), else 6.
  template <bool kCheckStart, int kNG>
  int run_ng(Vec& z, const Fast& f, double dt, double* i0);
  template <bool kCheckStart, int kNG, int kR>
  int run_rows(Vec& z, const Fast& f, double dt, double* i0);
  const HybridPlant& plant_;
  double nominal_dt_;
  long rebuilds_ = 0;
  std::array<std::unique_ptr<Fast>, kModeKeys> cache_;
};

// Event test of one guard over a step h from g, g', g'' at both ends (see exact_integrator.cpp).
bool guard_suspect(double g0, double s0, double c0, double g1, double s1, double c1, double h);

// nominal_dt: see ExactFastStep.
std::unique_ptr<Integrator> make_exact_integrator(const HybridPlant& plant,
                                                  const SimulationOptions& opt,
                                                  double nominal_dt = -1.0);
std::unique_ptr<Integrator> make_cvode_integrator(const HybridPlant& plant,
                                                  const SimulationOptions& opt);
std::unique_ptr<Integrator> make_odeint_integrator(const HybridPlant& plant,
                                                   const SimulationOptions& opt);

// Refuses fewer than 2 sample times or times that do not increase (std::invalid_argument).
void check_sample_times(const Eigen::VectorXd& t);

// The mean step of an open-loop log's clock (at least 2 samples): the nominal step of the plain
// and the sensitivity runs, which must take the same one to follow the same trajectory.
inline double mean_step(const Eigen::VectorXd& t) {
  return (t(t.size() - 1) - t(0)) / static_cast<double>(t.size() - 1);
}

// Shared by the back-ends that localise roots themselves: after an event at time t with guard
// `g`, apply its transition and restore consistency.
void handle_event(const HybridPlant& plant, Vec& z, Mode& m, const Guard& g, double t,
                  long* n_events, std::vector<SwitchEvent>* events,
                  TrajectoryObserver* observer = nullptr);

}  // namespace axisid::axis::detail

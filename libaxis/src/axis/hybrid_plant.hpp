// The axis model as a hybrid system: a finite set of modes, in each of which the continuous
// dynamics are affine, z' = M z (z augmented with a constant 1), and affine guard functions
// whose sign change is a switching event. Shared by every integrator (CVODE, Odeint, exact).
// Private to libaxis.
#pragma once

#include <Eigen/Core>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <memory>
#include <vector>

#include "axisid/axis/axis_model.hpp"
#include "axisid/axis/simulator.hpp"

namespace axisid::axis::detail {

// State layout. X2 is the scaled derivative of the electronic state, x2 = x1'/w0, so that the
// entries of the mode matrices are of order w0 rather than w0^2 (Taylor series stay accurate).
enum StateIndex : int { X1 = 0, X2 = 1, P = 2, W = 3, Q = 4, U = 5, S = 6, ONE = 7 };
inline constexpr int kStates = 7;  // continuous states (U and S are the held input and slope)
inline constexpr int kAug = 8;     // augmented with the constant 1
using Vec = Eigen::Matrix<double, kAug, 1>;
using Mat = Eigen::Matrix<double, kAug, kAug>;
using Row = Eigen::Matrix<double, 1, kAug>;

enum class Sat : std::uint8_t { none, hi, lo };
enum class Play : std::uint8_t { direct, hold, up, down };
enum class Zone : std::uint8_t { off, below, inside, above };
enum class Fric : std::uint8_t { none, pos, neg, stick };

struct Mode {
  Sat sat = Sat::none;
  Play play = Play::direct;
  Zone zone = Zone::off;
  Fric fric = Fric::none;
  int key() const noexcept {
    return ((static_cast<int>(sat) * 4 + static_cast<int>(play)) * 4 + static_cast<int>(zone)) * 4 +
           static_cast<int>(fric);
  }
  bool operator==(const Mode&) const = default;
};
inline constexpr int kModeKeys = 3 * 4 * 4 * 4;

// Transition codes carried by the guards (HybridPlant::apply_transition).
// clang-format off
enum Transition : std::uint8_t {
  kSatToHi, kSatToLo, kSatToNone,
  kPlayToUp, kPlayToDown, kPlayToHold,
  kZoneToAbove, kZoneToInside, kZoneToBelow,
  kFricFromPos, kFricFromNeg, kFricToPos, kFricToNeg,
};
// clang-format on

// A guard G(z) = row . z (tolerance folded into the constant): the mode is valid while G >= 0;
// a crossing to G < 0 fires `transition`.
struct Guard {
  Row row;
  Row row_d;                // d G / dt  = row . M z
  Row row_dd;               // d2 G / dt2 = row . M^2 z
  std::uint8_t transition;  // index into HybridPlant's transition handler
  SwitchKind kind;
  // True for a guard the mode's own flow keeps at its tolerance (i - p = h/2 while the play
  // follows): it can only turn negative at a restart (an input jump with static electronics),
  // so make_consistent checks it, but the variable-step integrators leave it out of their root
  // finding, where their integration error alone would make it cross (see HybridPlant::project).
  bool flow_invariant = false;
};

// One non-zero entry of an augmented matrix: the short series over a clock's jitter run on these
// (a handful of the 64) instead of dense products.
struct MatEntry {
  int r, c;
  double v;
};
inline std::vector<MatEntry> nonzero_entries(const Mat& a) {
  std::vector<MatEntry> out;
  for (int c = 0; c < kAug; ++c)
    for (int r = 0; r < kAug; ++r)
      if (a(r, c) != 0.0) out.push_back({r, c, a(r, c)});
  return out;
}

struct ModeData {
  Mat M;          // z' = M z  (last row zero)
  Row row_i;      // current after saturation, i = row_i . z
  Row row_force;  // force into the mechanics
  std::vector<Guard> guards;
  double norm = 0;             // ||M||_inf
  double norm_held = 0;        // ||M||_inf without the slope's column (a held input, z(S) = 0)
  std::vector<MatEntry> m_nz;  // the non-zero entries of M
  // Cached exact propagator for the nominal sample time.
  double phi_dt = -1.0;
  Mat phi;
};

struct Guard;

// Sees the exact path's trajectory piece by piece, in order: the flows (mode, start state,
// duration), the timed switching events (the guard that crossed zero, the state there, then the
// transitions, then the mode and state after) and the instantaneous transitions of a restart
// (a guard negative after an input jump). The forward sensitivities (sensitivity.cpp) are
// propagated from these calls. Null everywhere a plain simulation runs.
class TrajectoryObserver {
 public:
  virtual ~TrajectoryObserver() = default;
  // The state z0 is about to flow for `duration` in mode m.
  virtual void flow(const Mode& m, const Vec& z0, double duration) = 0;
  // A guard of mode m crossed zero at state z (before its transition).
  virtual void event_begin(const Mode& m, const Vec& z, const Guard& g) = 0;
  // One transition: from mode `before` at state z_before (before its reset).
  virtual void transition(const Mode& before, const Vec& z_before, std::uint8_t transition) = 0;
  // The timed event is complete: mode m, state z after every transition it caused.
  virtual void event_end(const Mode& m, const Vec& z) = 0;
};

class HybridPlant {
 public:
  explicit HybridPlant(const AxisModel& model);

  const AxisModel& model() const noexcept { return model_; }
  bool has_play() const noexcept { return has_play_; }
  bool deadzone() const noexcept { return deadzone_; }
  double play_width() const noexcept { return h_; }
  const ModeData& data(const Mode& m) const {
    const auto& slot = cache_[m.key()];
    if (slot) [[likely]]
      return *slot;
    return build_slot(m);
  }

  // Mode consistent with a state at rest or given (used once at the start).
  Mode initial_mode(const Vec& z) const;
  // Before a restart where the held input changed: follow-mode play states snap to the input.
  // Inline: the exact path calls it on every sample.
  void restart_fixup(Vec& z, const Mode& m) const {
    if (!deadzone_) return;
    switch (m.play) {
      case Play::direct: z(P) = current(z, m); break;
      case Play::up: z(P) = std::max(z(P), current(z, m) - h_ / 2); break;
      case Play::down: z(P) = std::min(z(P), current(z, m) + h_ / 2); break;
      case Play::hold: break;
    }
  }
  // Restores the invariant of a follow mode, p = i -+ h/2, which the exact flow keeps (p' = i')
  // but a variable-step integrator, carrying p as a state of its own, lets drift by its local
  // errors. CVODE and Odeint call it on every state they hand back.
  void project(Vec& z, const Mode& m) const;
  // Applies transitions while a guard is negative. Throws NumericalError on chattering.
  // Appends the switching events to `events` when it is non-null.
  void make_consistent(Vec& z, Mode& m, double t, std::vector<SwitchEvent>* events,
                       TrajectoryObserver* observer = nullptr) const;
  // Applies one guard's transition (may snap states: p on engagement, w = 0 on sticking).
  Mode apply_transition(Vec& z, const Mode& m, std::uint8_t transition) const;

  double current(const Vec& z, const Mode& m) const { return data(m).row_i.dot(z); }
  double force(const Vec& z, const Mode& m) const { return data(m).row_force.dot(z); }

  // Exact propagator exp(M dt), cached per mode for the nominal step.
  const Mat& phi(const Mode& m, double dt) const;

 private:
  ModeData build(const Mode& m) const;
  const ModeData& build_slot(const Mode& m) const;

  AxisModel model_;
  double K_, w0_, xi_, tauz_, imax_, h_, dpos_, dneg_, fcpos_, fcneg_, off_;
  bool second_order_, deadzone_, coulomb_, has_sat_, has_play_, has_zone_;
  double tol_i_, tol_di_, tol_w_;
  mutable std::array<std::unique_ptr<ModeData>, kModeKeys> cache_;
};

// Two step lengths within 1e-9 (relative) share one cached propagator: a log's clock
// t(k+1) - t(k) differs from sample to sample by the rounding of t (about 4e-15 s at t = 20 s,
// 4e-12 relative at 1 kHz), and recomputing exp(M dt) for each would cost microseconds per
// sample for a change of the state of order |z'| 1e-9 dt, far below any tolerance.
inline bool same_step(double a, double b) noexcept { return std::abs(a - b) <= 1e-9 * std::abs(b); }

// The augmented state at a simulation's start: at rest but for the given q and w.
inline Vec start_state(const InitialState& x0) {
  Vec z = Vec::Zero();
  z(ONE) = 1.0;
  z(Q) = x0.q;
  z(W) = x0.w;
  return z;
}

// exp(M t) z by a Taylor series on sub-steps with ||M dt_sub||_inf <= 0.5.
Vec propagate_taylor(const Mat& M, const Vec& z, double t);

}  // namespace axisid::axis::detail

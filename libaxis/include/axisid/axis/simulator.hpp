/// @file
/// Simulation of an axis model, open loop (replaying a logged command) or closed loop (a
/// discrete controller at Ts with zero-order hold). The continuous plant is integrated between
/// samples by one of three integrators that agree within their tolerances:
/// - `cvode`: SUNDIALS CVODE (BDF, the corrector solved exactly: the mode is affine), root
///   finding at every switching point, restarted at every sample where the held input jumps
///   (the reference);
/// - `odeint`: Boost.Odeint Dormand-Prince 5(4) with dense output, switching points located by
///   bisection on the dense output (the cross-check);
/// - `exact`: the model is affine between switching events, so each sample is one product with a
///   cached matrix exponential; switching points are found on a Taylor expansion of the exact
///   solution (the fast path).
#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "axisid/axis/axis_model.hpp"
#include "axisid/axis/controllers.hpp"
#include "axisid/axis/enum_names.hpp"

namespace axisid::axis {

enum class IntegratorKind { cvode, odeint, exact };
inline constexpr EnumNames<IntegratorKind, 3> kIntegratorKindNames{
    "integrator",
    {{{IntegratorKind::cvode, "cvode"},
      {IntegratorKind::odeint, "odeint"},
      {IntegratorKind::exact, "exact"}}}};
static_assert(kIntegratorKindNames.well_formed());
constexpr const auto& enum_names(IntegratorKind) noexcept { return kIntegratorKindNames; }

/// How the logged command is held between samples in open loop.
enum class InputHold {
  zoh,  ///< zero-order hold (what a digital drive does)
  foh,  ///< linear between samples (ramps, analytic tests)
};
inline constexpr EnumNames<InputHold, 2> kInputHoldNames{
    "command hold", {{{InputHold::zoh, "zoh"}, {InputHold::foh, "foh"}}}};
static_assert(kInputHoldNames.well_formed());
constexpr const auto& enum_names(InputHold) noexcept { return kInputHoldNames; }

struct SimulationOptions {
  IntegratorKind integrator = IntegratorKind::exact;
  InputHold hold = InputHold::zoh;
  double rtol = 1e-8;          ///< cvode/odeint relative tolerance, in (0, 1e-2]
  double atol = 1e-10;         ///< cvode/odeint absolute tolerance (state units), > 0
  bool record_events = false;  ///< fill SimulationResult::events
  /// Abort (NumericalError) when |w| or |i| exceed this; catches diverging trial models.
  double blowup = 1e12;
  std::string check() const;
};

/// Initial state of the plant: everything else (current loop, play) starts at rest.
struct InitialState {
  double q = 0.0;
  double w = 0.0;
};

enum class SwitchKind : std::uint8_t {
  saturation,     ///< current saturation engaged or released
  play_engage,    ///< play operator starts following
  play_release,   ///< play operator holds
  deadzone_edge,  ///< dead-zone edge crossed
  stick,          ///< velocity reached zero and the axis sticks (or reverses)
  slip,           ///< the axis breaks away
};
inline constexpr EnumNames<SwitchKind, 6> kSwitchKindNames{
    "switching event",
    {{{SwitchKind::saturation, "saturation"},
      {SwitchKind::play_engage, "play_engage"},
      {SwitchKind::play_release, "play_release"},
      {SwitchKind::deadzone_edge, "deadzone_edge"},
      {SwitchKind::stick, "stick"},
      {SwitchKind::slip, "slip"}}}};
static_assert(kSwitchKindNames.well_formed());
constexpr const auto& enum_names(SwitchKind) noexcept { return kSwitchKindNames; }

struct SwitchEvent {
  double t;
  SwitchKind kind;
};

/// Sampled trajectories, one entry per sample time t(k). u is the command applied over
/// [t(k), t(k+1)) (after saturation and with the disturbance), i, w, q the plant at t(k)
/// (i just after the command update), q_m and w_m what the controller measured.
struct SimulationResult {
  Eigen::VectorXd t, u, i, w, q, q_m, w_m;
  std::vector<SwitchEvent> events;
  long n_events = 0;  ///< number of switching events located
  /// Internal steps of the variable-step integrators (cvode, odeint) over the whole run; 0 for
  /// `exact`, which advances each sample in one product.
  long integrator_steps = 0;
  /// The run that wrote these arrays: every simulation takes a new number (0: none yet), so a
  /// TrajectoryRecord can tell that the result it was made with has not been rewritten since.
  std::uint64_t run = 0;
};

/// Open loop: replays the command u(k) given at times t(k) (increasing).
/// @throws std::invalid_argument on bad options/model, NumericalError when the run diverges.
SimulationResult simulate_open_loop(const AxisModel& model, const Eigen::VectorXd& t,
                                    const Eigen::VectorXd& u, const SimulationOptions& opt = {},
                                    const InitialState& x0 = {}, const SensorConfig& sensor = {});

/// Closed loop: the controller runs at the sample times t(k) on reference(k) (w_ref for
/// velocity_pi, q_ref otherwise); disturbance(k) (may be empty) is added to the command after
/// the controller's saturation.
SimulationResult simulate_closed_loop(const AxisModel& model, const ControllerConfig& controller,
                                      const Eigen::VectorXd& t, const Eigen::VectorXd& reference,
                                      const Eigen::VectorXd& disturbance,
                                      const SimulationOptions& opt = {},
                                      const InitialState& x0 = {});

/// What a plain run on the exact path keeps for a sensitivity run at the same point
/// (simulate_*_sensitivities, sensitivity.hpp): each sample's mode and whether it took the
/// one-product step, the electronics' and the play's states when they move, and the whole state
/// at the samples that took the general path (an event, a first-order hold). A fit asks for the
/// Jacobian at an accepted trial point right after it simulated that point; with the record the
/// sensitivity run carries the derivatives along the kept trajectory instead of simulating it a
/// second time (the same numbers, bit for bit). The record names the run it is of (model,
/// inputs, options, initial state, and the result it wrote): a sensitivity run of any other
/// simply ignores it. Empty after a run that is not on the exact path or that threw.
class TrajectoryRecord {
 public:
  TrajectoryRecord();
  ~TrajectoryRecord();
  TrajectoryRecord(TrajectoryRecord&&) noexcept;
  TrajectoryRecord& operator=(TrajectoryRecord&&) noexcept;
  /// True when it holds a complete run.
  bool valid() const noexcept;
  void clear() noexcept;
  struct Data;  // private to libaxis
  Data& data();
  const Data& data() const;

 private:
  std::unique_ptr<Data> d_;
};

/// The same two runs written into `out`, whose seven arrays are not reallocated when they already
/// hold t.size() samples, so a loop of simulations (a fit, a benchmark) does not pay for fresh
/// memory each time (on this project's VM the first-touch page faults of a 20 001-sample result
/// can cost more than the exact path's arithmetic; the plant's mode data and the integrator are
/// still set up per call). Every member of `out` is overwritten. The inputs may be channels of
/// `out` (each sample's inputs are read before its outputs are written), except that `t` may only
/// be `out.t` itself: `t` as another channel is refused with std::invalid_argument. If the call
/// throws, the contents of `out`, and of any input that is one of its channels, are unspecified.
/// A non-null `record` keeps the run for a sensitivity run at the same point (TrajectoryRecord);
/// the inputs, `out` and the record must then stay unchanged until that run.
void simulate_open_loop(SimulationResult& out, const AxisModel& model, const Eigen::VectorXd& t,
                        const Eigen::VectorXd& u, const SimulationOptions& opt = {},
                        const InitialState& x0 = {}, const SensorConfig& sensor = {},
                        TrajectoryRecord* record = nullptr);
void simulate_closed_loop(SimulationResult& out, const AxisModel& model,
                          const ControllerConfig& controller, const Eigen::VectorXd& t,
                          const Eigen::VectorXd& reference, const Eigen::VectorXd& disturbance,
                          const SimulationOptions& opt = {}, const InitialState& x0 = {},
                          TrajectoryRecord* record = nullptr);

/// A reusable simulator workspace: one model, stepped sample by sample with a held input.
/// Used by the closed-loop drivers above and by the wrist's closed loop.
class AxisSimulator {
 public:
  AxisSimulator(const AxisModel& model, const SimulationOptions& opt, const InitialState& x0 = {});
  ~AxisSimulator();
  AxisSimulator(AxisSimulator&&) noexcept;
  AxisSimulator& operator=(AxisSimulator&&) noexcept;

  /// Holds input u from now on, rising at `slope` per second (0 for a zero-order hold); the
  /// play, saturation and friction modes are updated for a jump of the input.
  void set_input(double u, double slope = 0.0);
  /// Integrates over dt > 0 with the held input, locating every switching event.
  void advance(double dt);
  double time() const noexcept;
  double position() const noexcept;
  double velocity() const noexcept;
  double current() const noexcept;  ///< i after saturation, with the present held input
  double force() const noexcept;    ///< the force into the mechanics
  long events() const noexcept;
  long integrator_steps() const noexcept;  ///< see SimulationResult::integrator_steps
  const std::vector<SwitchEvent>& event_log() const noexcept;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace axisid::axis

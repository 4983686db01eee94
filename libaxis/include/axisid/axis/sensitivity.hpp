/// @file
/// Forward sensitivities of the exact piecewise-affine path: a simulation together with the
/// derivatives of every sampled output with respect to chosen model parameters and the initial
/// position and velocity. They are what a Gauss-Newton / Levenberg-Marquardt fit needs (the
/// Jacobian of the residual vector) and what the parameter uncertainty is computed from.
///
/// How (docs/simulation.md, "Forward sensitivities"):
/// - within a mode the plant is affine, z' = M(theta) z, so S = dz/dtheta obeys
///   S' = M S + dM/dtheta z; over a whole sample both are one product with the blocks of the
///   exponential of [[M, 0], [dM/dtheta, M]] (Van Loan), cached per mode like exp(M dt);
///   pieces of a sample cut by events are propagated by the Taylor series of the same system;
/// - at every switching event the jump (saltation) correction is applied: the event time moves
///   with theta, dtau = -(g_z S + g_theta) / (g_z f-), and S+ = R (S- + f- dtau) - f+ dtau with
///   f-, f+ the flows before and after and R the transition's reset (the play snapping onto the
///   current, the velocity set to zero when the axis sticks);
/// - in a stick phase the velocity and its sensitivity stay zero; saturation, play and dead-zone
///   modes enter through their own matrices; the discrete controller is differentiated along
///   the branches it took (a clamped command or reference has zero derivative, the integral is
///   differentiated only when it was updated);
/// - encoder quantisation counts as the identity for derivatives (dq_m/dtheta = dq/dtheta): the
///   quantised output is piecewise constant, its derivative zero almost everywhere, which would
///   make a fit blind; the smooth part of the response is what carries the information.
/// The parameter derivatives of the mode matrices are taken by central differences of their
/// entries, which are polynomial or rational of low degree in the parameters (exact to about
/// 1e-10 relative). A play or dead zone of width exactly 0 is absent from the trajectory (no
/// play or dead-zone modes), so the derivative with respect to that width is 0 there; a fit
/// keeps these widths off 0 (docs/identification.md). At most 32 columns. Only the exact integrator
/// has sensitivities; a fit on CVODE or Odeint falls back to finite differences of whole
/// simulations.
#pragma once

#include <Eigen/Core>

#include <string>
#include <vector>

#include "axisid/axis/axis_model.hpp"
#include "axisid/axis/controllers.hpp"
#include "axisid/axis/simulator.hpp"

namespace axisid::axis {

/// What the derivatives are taken with respect to: the listed parameters (in this order), then
/// the initial position, then the initial velocity (when asked).
struct SensitivityRequest {
  std::vector<Param> parameters;
  bool initial_q = false;
  bool initial_w = false;
  /// Which derivative matrices are filled (the others are left empty): a large log's matrices
  /// are megabytes, and a fit needs only the channels it compares.
  struct Outputs {
    bool u = true, i = true, w = true, q = true, w_m = true;
  } outputs;
  int columns() const noexcept {
    return static_cast<int>(parameters.size()) + (initial_q ? 1 : 0) + (initial_w ? 1 : 0);
  }
  /// Empty when valid for the model: every parameter used by its structure (or i_max), none
  /// listed twice.
  std::string check(const AxisModel& model) const;
};

/// A simulation and the derivatives of its sampled outputs: row k, column j of each matrix is
/// d(channel at sample k) / d(column j of the request). The derivative of q_m is dq (encoder
/// quantisation as the identity), of the measured velocity dw_m. A matrix the request's
/// `outputs` leaves out has no rows.
struct SensitivityResult {
  SimulationResult sim;
  Eigen::MatrixXd du, di, dw, dq, dw_m;
  /// The run replayed a TrajectoryRecord (the `replay` argument below) instead of simulating.
  bool replayed = false;
};

/// simulate_open_loop with sensitivities. Same trajectories as simulate_open_loop with the exact
/// integrator. @throws std::invalid_argument when opt.integrator is not exact or the request is
/// invalid, NumericalError as the simulation does.
/// `replay`: a TrajectoryRecord of the plain run of the same point (simulator.hpp), made by
/// simulate_open_loop(out.sim, ..., &record) with the same model, arrays, options, initial state
/// and sensor, nothing changed since. The run then carries the derivatives along the kept
/// trajectory, leaves out.sim as the plain run wrote it, and gives the same numbers as without
/// (about 25 % less time on the EMPS log); any other record is ignored.
void simulate_open_loop_sensitivities(SensitivityResult& out, const AxisModel& model,
                                      const Eigen::VectorXd& t, const Eigen::VectorXd& u,
                                      const SensitivityRequest& request,
                                      const SimulationOptions& opt = {},
                                      const InitialState& x0 = {}, const SensorConfig& sensor = {},
                                      const TrajectoryRecord* replay = nullptr);

/// simulate_closed_loop with sensitivities (the command u depends on the parameters through
/// the controller). `replay` as for simulate_open_loop_sensitivities, from
/// simulate_closed_loop(out.sim, ..., &record).
void simulate_closed_loop_sensitivities(
    SensitivityResult& out, const AxisModel& model, const ControllerConfig& controller,
    const Eigen::VectorXd& t, const Eigen::VectorXd& reference, const Eigen::VectorXd& disturbance,
    const SensitivityRequest& request, const SimulationOptions& opt = {},
    const InitialState& x0 = {}, const TrajectoryRecord* replay = nullptr);

}  // namespace axisid::axis

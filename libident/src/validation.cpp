// Validation of an axis model on a log: simulation, metrics per channel, residual tests
// (its HTML report and figures: libreport/src/validation_report.cpp). Conventions:
// docs/validation.md.
#include "axisid/ident/validation.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <fmt/format.h>

#include "axisid/axis/errors.hpp"

namespace axisid::ident {

namespace fs = std::filesystem;
using axis::ControllerType;

std::string ValidationOptions::check() const {
  auto fail = [](std::string m) { return m; };
  if (skip < 0) return fail(fmt::format("skip must be >= 0 (got {})", skip));
  // Below a millihertz the Butterworth design's coefficients underflow (1e-300 Hz made every
  // velocity metric NaN).
  if (!(velocity_cutoff_hz >= 1e-3) || !std::isfinite(velocity_cutoff_hz)) {
    return fail(fmt::format("velocity cut-off must be a finite number >= 0.001 Hz (got {})",
                            velocity_cutoff_hz));
  }
  if (initial_state == InitialStatePolicy::given &&
      !(std::isfinite(given_initial_state.q) && std::isfinite(given_initial_state.w))) {
    return fail(fmt::format("the given initial state must be finite (got q = {}, w = {})",
                            given_initial_state.q, given_initial_state.w));
  }
  if (std::string m = correlation.check(); !m.empty()) return fail("correlation options: " + m);
  if (std::string m = simulation.check(); !m.empty()) return fail("simulation options: " + m);
  return {};
}

const ChannelValidation* ValidationResult::find(std::string_view channel) const noexcept {
  for (const auto& c : channels) {
    if (c.metrics.channel == channel) return &c;
  }
  return nullptr;
}

namespace {

// Both correlation tests of one channel's residual (samples skip..N-1). A test that cannot be
// computed (zero residual, constant input, too few samples) is left empty with the reason.
void residual_tests(ChannelValidation& cv, const Eigen::VectorXd& input,
                    const std::string& input_name, Eigen::Index skip,
                    const CorrelationOptions& copt) {
  const Eigen::Index n = cv.measured.size() - skip;
  const Eigen::VectorXd e = cv.measured.tail(n) - cv.simulated.tail(n);
  cv.cross_input = input_name;
  if (n < copt.max_lag + 2) {
    cv.note = fmt::format("{} samples are too few for {} lags: no residual tests", n, copt.max_lag);
    return;
  }
  if (!e.allFinite()) {
    cv.note = "the residual is not finite: no residual tests";
    return;
  }
  if ((e.array() - (copt.subtract_mean ? e.mean() : 0.0)).matrix().norm() == 0.0) {
    cv.note = "the residual is zero (or constant): no residual tests";
    return;
  }
  cv.whiteness = residual_autocorrelation(e, copt);
  const Eigen::VectorXd x = input.tail(n);
  if ((x.array() - (copt.subtract_mean ? x.mean() : 0.0)).matrix().norm() == 0.0) {
    cv.note = fmt::format("the input {} is constant: no cross-correlation", input_name);
    return;
  }
  cv.cross = input_residual_crosscorrelation(x, e, copt);
}

std::string unit_or(const Experiment& log, std::string_view name, const std::string& fallback) {
  if (log.has(name)) {
    const std::string& u = log.unit(name);
    if (!u.empty()) return u;
  }
  return fallback;
}

}  // namespace

ValidationResult validate_model(const axis::ModelFile& mf, const Experiment& log,
                                const ValidationOptions& o) {
  if (const std::string why = o.check(); !why.empty()) {
    throw std::invalid_argument("validation options: " + why);
  }
  mf.model.validate();
  const Eigen::Index n = log.size();
  if (n < o.skip + 2) {
    throw InputError(log.source(), "",
                     fmt::format("the log has {} samples; validation needs at least skip + 2 = {}",
                                 n, o.skip + 2));
  }
  ValidationResult r;
  r.experiment = log.name();
  r.source = log.source();
  r.criterion = ValidationCriterion::simulation;
  r.initial_policy = o.initial_state;
  r.outputs = o.outputs;
  r.closed_loop = o.closed_loop;
  r.skip = o.skip;
  r.Ts = log.Ts();
  r.t = log.t();
  r.units = mf.units;

  // What the log measures: q, w (possibly derived from q), u, i.
  const bool has_q = log.has(channel_names::position);
  const bool has_w = log.has(channel_names::velocity);
  std::optional<Eigen::VectorXd> w_meas;
  std::string w_from = "log";
  bool w_derived = false;
  if (has_w) {
    w_meas = log.channel(channel_names::velocity);
  } else if (has_q && o.derive_velocity) {
    if (o.velocity_cutoff_hz < 0.5 / log.Ts() && n > 12) {
      w_meas = emps_velocity(log.channel(channel_names::position), log.Ts(), o.velocity_cutoff_hz);
      w_derived = true;
      w_from = fmt::format("emps_velocity(q, {:g} Hz)", o.velocity_cutoff_hz);
      r.notes.push_back(fmt::format(
          "The log has no w: measured velocity derived from q by a zero-phase 4th-order "
          "Butterworth low-pass at {:g} Hz and central differences (EMPS convention).",
          o.velocity_cutoff_hz));
    } else {
      r.notes.push_back(fmt::format(
          "The log has no w, and a {:g} Hz cut-off is not below its Nyquist frequency {:g} Hz "
          "(or it is too short): velocity not compared.",
          o.velocity_cutoff_hz, 0.5 / log.Ts()));
    }
  }
  if (!has_q && !w_meas && !log.has(channel_names::current) &&
      !(o.closed_loop && log.has(channel_names::command))) {
    throw InputError(log.source(), "",
                     "nothing to compare: the log has none of the channels q, w, i" +
                         std::string(o.closed_loop ? ", u" : ""));
  }

  // Initial state.
  switch (o.initial_state) {
    case InitialStatePolicy::zero: r.initial_state = {}; break;
    case InitialStatePolicy::model:
      r.initial_state = mf.initial_state.value_or(axis::InitialState{});
      break;
    case InitialStatePolicy::log:
      r.initial_state = {};
      if (has_q) r.initial_state.q = log.channel(channel_names::position)(0);
      if (w_meas) r.initial_state.w = (*w_meas)(0);
      break;
    case InitialStatePolicy::given: r.initial_state = o.given_initial_state; break;
  }

  // Simulation.
  if (o.closed_loop) {
    if (!mf.controller || mf.controller->type == ControllerType::none) {
      throw std::invalid_argument(
          "closed-loop validation needs a controller in the model file (key 'controller')");
    }
    const auto& ctl = *mf.controller;
    r.input_name =
        std::string(ctl.type == ControllerType::velocity_pi ? channel_names::velocity_ref
                                                            : channel_names::position_ref);
    r.input = log.channel(r.input_name);
    Eigen::VectorXd d;
    if (log.has(channel_names::disturbance)) {
      d = log.channel(channel_names::disturbance);
      r.disturbance = true;
    }
    if (std::abs(log.Ts() - ctl.Ts) > 1e-3 * ctl.Ts) {
      r.notes.push_back(
          fmt::format("The log's sample time {:g} s differs from the controller's Ts = {:g} s: the "
                      "controller runs at its own Ts, samples are labelled by the log's times.",
                      log.Ts(), ctl.Ts));
    }
    r.simulation = axis::simulate_closed_loop(mf.model, ctl, log.t(), r.input, d, o.simulation,
                                              r.initial_state);
  } else {
    r.input_name = std::string(channel_names::command);
    r.input = log.channel(r.input_name);
    const axis::SensorConfig sensor = mf.controller ? mf.controller->sensor : axis::SensorConfig{};
    r.simulation =
        axis::simulate_open_loop(mf.model, log.t(), r.input, o.simulation, r.initial_state, sensor);
  }
  const auto& s = r.simulation;
  const bool sensor_out = o.outputs == ModelOutputs::sensor;

  auto add = [&](std::string name, Eigen::VectorXd meas, std::string meas_from, Eigen::VectorXd sim,
                 std::string sim_from, const std::string& unit) {
    ChannelValidation cv;
    cv.metrics = channel_metrics(name, meas, sim, o.skip);
    cv.metrics.unit = unit;
    cv.measured = std::move(meas);
    cv.simulated = std::move(sim);
    cv.measured_from = std::move(meas_from);
    cv.simulated_from = std::move(sim_from);
    residual_tests(cv, r.input, r.input_name, o.skip, o.correlation);
    r.channels.push_back(std::move(cv));
  };

  if (w_meas) {
    Eigen::VectorXd w_sim;
    std::string from;
    if (w_derived) {
      if (o.derived_velocity_model == DerivedVelocityModel::filtered) {
        w_sim = emps_velocity(s.q_m, log.Ts(), o.velocity_cutoff_hz);
        from = fmt::format("emps_velocity(q_m, {:g} Hz)", o.velocity_cutoff_hz);
      } else {
        w_sim = s.w;
        from = "w";
      }
    } else if (sensor_out) {
      w_sim = s.w_m;
      from = "w_m";
    } else {
      w_sim = s.w;
      from = "w";
    }
    add(std::string(channel_names::velocity), *w_meas, w_from, std::move(w_sim), from,
        has_w ? unit_or(log, channel_names::velocity, mf.units.w)
              : (log.unit(channel_names::position).empty()
                     ? mf.units.w
                     : log.unit(channel_names::position) + "/s"));
  }
  if (has_q) {
    add(std::string(channel_names::position), log.channel(channel_names::position), "log",
        sensor_out ? s.q_m : s.q, sensor_out ? "q_m" : "q",
        unit_or(log, channel_names::position, mf.units.q));
  }
  if (o.closed_loop && log.has(channel_names::command)) {
    add(std::string(channel_names::command), log.channel(channel_names::command), "log", s.u,
        r.disturbance ? "u (controller output after saturation, + d)"
                      : "u (controller output after saturation)",
        unit_or(log, channel_names::command, mf.units.u));
  } else if (o.closed_loop) {
    r.notes.push_back("The log has no u: the controller output is not compared.");
  }
  if (log.has(channel_names::current)) {
    add(std::string(channel_names::current), log.channel(channel_names::current), "log", s.i, "i",
        unit_or(log, channel_names::current, mf.units.i));
  }
  return r;
}

std::vector<ValidationResult> validate_fitted_logs(
    const axis::ModelFile& mf, const DataSet& data,
    const std::vector<axis::InitialState>& initial_states, const ValidationOptions& options) {
  if (!initial_states.empty() && initial_states.size() != data.experiments.size()) {
    throw std::invalid_argument(fmt::format(
        "validate_fitted_logs: {} initial states for {} logs (give one per log, or none)",
        initial_states.size(), data.experiments.size()));
  }
  const bool has_ctl = mf.controller && mf.controller->type != ControllerType::none;
  const std::string_view ref = has_ctl && mf.controller->type == ControllerType::velocity_pi
                                   ? channel_names::velocity_ref
                                   : channel_names::position_ref;
  std::vector<ValidationResult> out;
  for (std::size_t e = 0; e < data.experiments.size(); ++e) {
    const Experiment& log = data.experiments[e];
    ValidationOptions o = options;
    o.closed_loop = has_ctl && log.has(ref);
    if (!o.closed_loop && !log.has(channel_names::command)) continue;
    if (!initial_states.empty()) {
      o.initial_state = InitialStatePolicy::given;
      o.given_initial_state = initial_states[e];
    }
    out.push_back(validate_model(mf, log, o));
  }
  return out;
}

}  // namespace axisid::ident

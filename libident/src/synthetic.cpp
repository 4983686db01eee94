#include "axisid/ident/synthetic.hpp"

#include <cmath>
#include <numbers>
#include <random>
#include <stdexcept>

#include <fmt/format.h>

#include "axisid/axis/file_io.hpp"

namespace axisid::ident {

using axis::ControllerType;

std::string GenerateOptions::check() const {
  if (!(duration > 0) || !std::isfinite(duration)) return "duration must be > 0";
  if (!(rate_hz >= 0) || !std::isfinite(rate_hz)) return "rate must be >= 0 (0: default)";
  if (!(amplitude >= 0) || !std::isfinite(amplitude)) return "amplitude must be >= 0";
  if (!(step_period >= 0) || !std::isfinite(step_period)) return "step period must be >= 0";
  if (!(noise_i >= 0) || !(noise_w >= 0) || !std::isfinite(noise_i) || !std::isfinite(noise_w)) {
    return "noise levels must be finite and >= 0";
  }
  if (!(chirp_f0 > 0 && chirp_f1 > chirp_f0)) return "chirp needs 0 < f0 < f1";
  if (!std::isfinite(chirp_f1)) return "chirp f1 must be finite";
  return simulation.check();
}

namespace {

// Static gain from the command u to the steady velocity, ignoring the nonlinearity.
double velocity_gain(const axis::AxisModel& m) {
  using axis::Param;
  const double K = m[Param::K];
  if (m.structure().mechanics == axis::Mechanics::first_order) return K * m[Param::k];
  const double fv = m.structure().nonlinearity == axis::Nonlinearity::coulomb_viscous_asymmetric
                        ? m[Param::Fv_pos]
                        : m[Param::Fv];
  return fv > 0 ? K / fv : K / m[Param::M];
}

// Fig. 8 of the paper: steps in both directions, of several sizes, with rests between.
constexpr double kStepPattern[] = {1.0, 0.0, -1.0, 0.0, 0.5, -0.5, 0.0, 0.25, -1.0, 0.0};

}  // namespace

Experiment generate_log(const axis::ModelFile& mf, const GenerateOptions& o) {
  if (auto msg = o.check(); !msg.empty()) throw std::invalid_argument(msg);
  const auto& model = mf.model;
  model.validate();
  const bool open_loop = o.kind == Excitation::current_steps || !mf.controller ||
                         mf.controller->type == ControllerType::none;
  if (o.kind == Excitation::velocity_steps && open_loop) {
    throw std::invalid_argument(
        "velocity_steps is a closed-loop protocol: the model file needs a controller");
  }
  const bool position_ref = !open_loop && mf.controller->type != ControllerType::velocity_pi;
  double rate = o.rate_hz;
  if (rate == 0)
    rate = o.kind == Excitation::current_steps || open_loop
               ? (o.kind == Excitation::current_steps ? 1e4 : 1e3)
               : 1.0 / mf.controller->Ts;
  if (!open_loop && std::abs(rate * mf.controller->Ts - 1.0) > 1e-9) {
    throw std::invalid_argument(fmt::format(
        "closed-loop logs are sampled at the controller's rate 1/Ts = {} Hz (got {} Hz)",
        1.0 / mf.controller->Ts, rate));
  }
  const double Ts = 1.0 / rate;
  // Before anything is allocated: the samples of every channel, the simulation's copies and the
  // CSV text come to about 300 bytes per sample.
  axisid::check_allocation(o.duration * rate + 1, 300, "--duration x --rate", "the generated log");
  const auto n = static_cast<Eigen::Index>(std::floor(o.duration * rate + 1e-9)) + 1;
  Eigen::VectorXd t(n);
  for (Eigen::Index k = 0; k < n; ++k) t(k) = k * Ts;

  std::mt19937_64 rng(o.seed);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  std::normal_distribution<double> gauss(0.0, 1.0);

  // Default amplitude: a velocity of about 60 % of what the command saturation allows (or
  // 100 w-units), a current step of 4 dead zones, a position swing of one w-second.
  const double g = std::abs(velocity_gain(model));
  const double u_cap =
      (!open_loop && std::isfinite(mf.controller->u_max)) ? mf.controller->u_max : 1000.0;
  double amp = o.amplitude;
  if (amp == 0) {
    if (open_loop) amp = o.kind == Excitation::current_steps ? 500.0 : 0.5 * u_cap;
    else amp = 0.4 * g * u_cap;
    if (position_ref) amp *= 0.5;  // q units: about half a second of travel at that speed
  }
  double period = o.step_period;
  if (period == 0)
    period = o.kind == Excitation::current_steps ? 0.02 : o.kind == Excitation::prbs ? 0.25 : 1.0;

  Eigen::VectorXd ref(n);
  double prbs_level = amp;
  for (Eigen::Index k = 0; k < n; ++k) {
    const double tk = t(k);
    const auto step_index = static_cast<long>(std::floor(tk / period + 1e-12));
    switch (o.kind) {
      case Excitation::current_steps: {
        // Steps of random height and alternating sign, back to zero between them.
        if (k == 0 || std::floor(t(k - 1) / period + 1e-12) != step_index) {
          prbs_level = (step_index % 2 == 0) ? 0.0
                                             : (((step_index / 2) % 2 == 0) ? 1.0 : -1.0) * amp *
                                                   (0.4 + 0.6 * uni(rng));
        }
        ref(k) = prbs_level;
        break;
      }
      case Excitation::velocity_steps:
        ref(k) = kStepPattern[step_index % 10] * amp;  // a velocity, integrated below if needed
        break;
      case Excitation::prbs:
        if (k == 0 || std::floor(t(k - 1) / period + 1e-12) != step_index) {
          prbs_level = uni(rng) < 0.5 ? -amp : amp;
        }
        ref(k) = prbs_level;
        break;
      case Excitation::chirp: {
        const double T = o.duration, f0 = o.chirp_f0, f1 = o.chirp_f1;
        const double phase = 2 * std::numbers::pi * (f0 * tk + (f1 - f0) * tk * tk / (2 * T));
        ref(k) = amp * std::sin(phase);
        break;
      }
    }
  }
  if (o.kind == Excitation::velocity_steps && position_ref) {
    // Position loops: the reference is the integral of the velocity pattern (ramps both ways).
    double q = 0;
    for (Eigen::Index k = 0; k < n; ++k) {
      const double v = ref(k) / period;
      ref(k) = q;
      q += v * Ts;
    }
  }

  const axis::InitialState x0 = mf.initial_state.value_or(axis::InitialState{});
  axis::SimulationResult r;
  std::string ref_name;
  if (open_loop) {
    axis::SensorConfig sensor = mf.controller ? mf.controller->sensor : axis::SensorConfig{};
    r = axis::simulate_open_loop(model, t, ref, o.simulation, x0, sensor);
  } else {
    r = axis::simulate_closed_loop(model, *mf.controller, t, ref, Eigen::VectorXd(), o.simulation,
                                   x0);
    ref_name =
        std::string(position_ref ? channel_names::position_ref : channel_names::velocity_ref);
  }

  Eigen::VectorXd i_log = r.i, w_log = r.w_m, q_log = r.q_m;
  for (Eigen::Index k = 0; k < n; ++k) {
    if (o.noise_i > 0) i_log(k) += o.noise_i * gauss(rng);
    if (o.noise_w > 0) w_log(k) += o.noise_w * gauss(rng);
  }
  Experiment e(std::string(to_string(o.kind)), "<generated>", t, Ts);
  const auto& u = mf.units;
  if (!ref_name.empty())
    e.add_channel({ref_name, ref_name == channel_names::position_ref ? u.q : u.w, ref});
  e.add_channel({std::string(channel_names::command), u.u, r.u});
  e.add_channel({std::string(channel_names::current), u.i, i_log});
  e.add_channel({std::string(channel_names::velocity), u.w, w_log});
  e.add_channel({std::string(channel_names::position), u.q, q_log});
  e.set_metadata("generator", "axisid generate");
  e.set_metadata("excitation", std::string(to_string(o.kind)));
  e.set_metadata("seed", std::to_string(o.seed));
  // The values actually used (a 0 option means "the default", which is resolved above).
  e.set_metadata("amplitude", fmt::format("{}", amp));
  e.set_metadata("step_period", fmt::format("{}", period));
  e.set_metadata("duration", fmt::format("{}", o.duration));
  e.set_metadata("noise_i", fmt::format("{}", o.noise_i));
  e.set_metadata("noise_w", fmt::format("{}", o.noise_w));
  e.set_metadata("controller", open_loop ? "none" : std::string(to_string(mf.controller->type)));
  e.set_metadata("w_channel", "encoder velocity estimate (w_m)");
  return e;
}

}  // namespace axisid::ident

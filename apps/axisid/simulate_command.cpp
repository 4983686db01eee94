// axisid simulate: replays a logged command open loop, or runs the model's controller on the
// logged reference (--closed-loop), and writes t,u,i,w,q (+ q_m, w_m) as a CSV log.
#include <chrono>
#include <cmath>
#include <memory>

#include <fmt/format.h>

#include "app_support.hpp"
#include "axisid/axis/errors.hpp"
#include "axisid/axis/model_file.hpp"
#include "axisid/axis/simulator.hpp"
#include "axisid/ident/log_io.hpp"
#include "axisid/ident/validation.hpp"

namespace axisid::app {
namespace {

struct SimulateOptions {
  std::string model, input, out;
  axis::IntegratorKind integrator = axis::IntegratorKind::exact;
  axis::InputHold hold = axis::InputHold::zoh;
  /// zero, model or log (InitialStatePolicy's names; `given` is not read).
  ident::InitialStatePolicy initial = ident::InitialStatePolicy::model;
  std::vector<std::string> map;
  bool closed_loop = false, force = false, json = false;
  double rtol = 1e-8, atol = 1e-10;
};

int run_simulate(const SimulateOptions& o) {
  using namespace axisid::axis;
  const auto t_start = std::chrono::steady_clock::now();
  SimulationOptions sim;
  sim.integrator = o.integrator;
  sim.hold = o.hold;
  sim.rtol = o.rtol;
  sim.atol = o.atol;
  if (auto msg = sim.check(); !msg.empty()) throw UsageError(msg);
  check_output_file(o.out, o.force);
  const ModelFile mf = load_model_file(o.model);
  ident::LogReadOptions ro;
  try {
    ro.column_map = ident::parse_column_map(o.map);
  } catch (const std::invalid_argument& e) {
    throw UsageError(fmt::format("--map: {}", e.what()));
  }
  const ident::Experiment log = ident::read_log(o.input, ro);

  using ident::InitialStatePolicy;
  InitialState x0 = o.initial == InitialStatePolicy::model
                        ? mf.initial_state.value_or(InitialState{})
                        : InitialState{};
  if (o.initial == InitialStatePolicy::log) {
    if (log.has("q")) x0.q = log.channel("q")(0);
    if (log.has("w")) x0.w = log.channel("w")(0);
  }
  SimulationResult r;
  std::string mode;
  if (o.closed_loop) {
    if (!mf.controller || mf.controller->type == ControllerType::none) {
      throw InputError(o.model, "key 'controller'",
                       "--closed-loop needs a controller in the model file");
    }
    // The controller runs at its Ts on the log's samples: a log at another rate would give a
    // trajectory no real loop could produce (Ts = 2 ms on a 1 kHz log), so it is refused.
    if (std::abs(log.Ts() - mf.controller->Ts) > 1e-3 * mf.controller->Ts) {
      throw InputError(o.input, "sample time",
                       fmt::format("{:g} s differs from the controller's Ts = {:g} s in {}: a "
                                   "closed-loop simulation needs the log at the controller's rate",
                                   log.Ts(), mf.controller->Ts, o.model));
    }
    const bool velocity = mf.controller->type == ControllerType::velocity_pi;
    const char* ref = velocity ? "w_ref" : "q_ref";
    const Eigen::VectorXd d = log.has("d") ? log.channel("d") : Eigen::VectorXd();
    r = simulate_closed_loop(mf.model, *mf.controller, log.t(), log.channel(ref), d, sim, x0);
    mode = fmt::format("closed loop ({} on {})", to_string(mf.controller->type), ref);
  } else {
    const SensorConfig sensor = mf.controller ? mf.controller->sensor : SensorConfig{};
    r = simulate_open_loop(mf.model, log.t(), log.channel("u"), sim, x0, sensor);
    mode = "open loop (logged u)";
  }
  ident::Experiment out("simulation", o.out, r.t, log.Ts());
  out.add_channel({"u", mf.units.u, r.u});
  out.add_channel({"i", mf.units.i, r.i});
  out.add_channel({"w", mf.units.w, r.w});
  out.add_channel({"q", mf.units.q, r.q});
  out.add_channel({"q_m", mf.units.q, r.q_m});
  out.add_channel({"w_m", mf.units.w, r.w_m});
  out.set_metadata("generator", "axisid simulate");
  out.set_metadata("model", o.model);
  out.set_metadata("input", o.input);
  out.set_metadata("mode", mode);
  out.set_metadata("integrator", std::string(to_string(sim.integrator)));
  ident::write_log_csv(o.out, out, o.force);
  const double secs = seconds_since(t_start);
  if (o.json) {
    print_json({{"out", o.out},
                {"samples", r.t.size()},
                {"events", r.n_events},
                {"integrator", std::string(to_string(sim.integrator))},
                {"mode", mode},
                {"seconds", secs}});
  } else {
    fmt::print(stderr,
               "axisid simulate: {} samples, {} switching events, {} integrator, {:.3f} s -> {}\n",
               r.t.size(), r.n_events, to_string(sim.integrator), secs, o.out);
  }
  return 0;
}

}  // namespace

void add_simulate(CLI::App& app) {
  auto o = std::make_shared<SimulateOptions>();
  auto* c = app.add_subcommand("simulate",
                               "Simulate a model on a log's command (open loop) or reference "
                               "(--closed-loop); writes t,u,i,w,q,q_m,w_m");
  c->add_option("--model", o->model, "Model file (JSON)")->required();
  c->add_option("--input", o->input, "Log with u (open loop) or w_ref/q_ref [and d]")->required();
  c->add_option("--out", o->out, "Output CSV log")->required();
  c->add_flag("--closed-loop", o->closed_loop,
              "Run the model's controller on the logged reference (w_ref for velocity_pi, else "
              "q_ref), adding a logged disturbance d after saturation");
  add_enum_option(c, "--integrator", o->integrator, "Integrator");
  add_enum_option(c, "--hold", o->hold, "Open-loop command hold (zero or first order)");
  c->add_option("--map", o->map, "Column mapping name=column (e.g. u=vir,q=qm,q_ref=qg)");
  add_enum_option(c, "--initial-state", o->initial,
                  "Start: the model file's initial_state, else rest (model), the log's first "
                  "sample (log), or rest (zero)");
  c->add_option("--rtol", o->rtol, "Relative tolerance (cvode, odeint)");
  c->add_option("--atol", o->atol, "Absolute tolerance (cvode, odeint)");
  c->add_flag("--force", o->force, "Overwrite an existing output");
  c->add_flag("--json", o->json, "Print a JSON summary on stdout");
  c->callback([o] { run_simulate(*o); });
}

}  // namespace axisid::app

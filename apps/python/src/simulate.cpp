// Simulation: axisid.simulate (open loop on the logged u, or closed loop with the model's
// controller on the logged reference), every integrator, results as numpy arrays viewing the
// library's buffers (no copy), optionally written into an earlier result (out=).
#include <memory>

#include "axisid/axis/errors.hpp"
#include "axisid/axis/simulator.hpp"
#include "common.hpp"

namespace axisid::python {

namespace {

using axis::SimulationResult;

template <Eigen::VectorXd SimulationResult::*member>
py::array_t<double> channel_view(py::object self) {
  const SimulationResult& r = self.cast<const SimulationResult&>();
  return view_array(r.*member, self);
}

axis::InitialState initial_state(py::handle spec, const PyModel& model,
                                 const ident::Experiment* log) {
  if (py::isinstance<py::str>(spec)) {
    const auto s = spec.cast<std::string>();
    if (s == "model") return model.file.initial_state.value_or(axis::InitialState{});
    if (s == "zero") return {};
    if (s == "log") {
      if (!log) throw py::value_error("initial_state='log' needs a log");
      axis::InitialState x0;
      if (log->has("q")) x0.q = log->channel("q")(0);
      if (log->has("w")) x0.w = log->channel("w")(0);
      return x0;
    }
    throw py::value_error("initial_state must be 'model', 'log', 'zero' or (q, w); got '" + s +
                          "'");
  }
  const auto qw = spec.cast<std::pair<double, double>>();
  return {qw.first, qw.second};
}

}  // namespace

void init_simulate(py::module_& m) {
  py::class_<SimulationResult, std::shared_ptr<SimulationResult>> res(m, "SimulationResult", R"doc(
Sampled trajectories, one value per sample time: t [s]; u the command applied over
[t(k), t(k+1)) (after saturation, with the disturbance) [u unit]; i current [i unit]; w velocity
and q position of the plant [w, q units]; q_m, w_m what the controller measured (encoder
position, velocity estimate). The arrays are read-only float64 views of the result's buffers
(copy() them to keep values across a simulate(..., out=result)).)doc");
  res.def_property_readonly("t", &channel_view<&SimulationResult::t>, "Sample times [s]")
      .def_property_readonly("u", &channel_view<&SimulationResult::u>, "Command [u unit]")
      .def_property_readonly("i", &channel_view<&SimulationResult::i>, "Current [i unit]")
      .def_property_readonly("w", &channel_view<&SimulationResult::w>, "Velocity [w unit]")
      .def_property_readonly("q", &channel_view<&SimulationResult::q>, "Position [q unit]")
      .def_property_readonly("q_m", &channel_view<&SimulationResult::q_m>,
                             "Measured (encoder) position [q unit]")
      .def_property_readonly("w_m", &channel_view<&SimulationResult::w_m>,
                             "Measured velocity estimate [w unit]")
      .def_readonly("n_events", &SimulationResult::n_events, "Switching events located")
      .def_readonly("integrator_steps", &SimulationResult::integrator_steps,
                    "Internal steps of cvode/odeint (0 for exact)")
      .def_property_readonly(
          "events",
          [](const SimulationResult& r) {
            py::list l;
            for (const auto& e : r.events) {
              l.append(py::make_tuple(e.t, std::string(axis::to_string(e.kind))));
            }
            return l;
          },
          "(t [s], kind) of each switching event (with record_events=True)")
      .def("__len__", [](const SimulationResult& r) { return r.t.size(); });

  m.def(
      "simulate",
      [](py::handle model_arg, py::object log_arg, bool closed_loop, py::object t_arg,
         py::object u_arg, py::object ref_arg, py::object d_arg, const std::string& integrator,
         const std::string& hold, py::object initial, double rtol, double atol, bool record_events,
         py::object map,
         std::shared_ptr<SimulationResult> out) -> std::shared_ptr<SimulationResult> {
        const PyModel model = model_argument(model_arg, false);
        axis::SimulationOptions sim;
        sim.integrator = parse_enum<axis::IntegratorKind>(integrator);
        sim.hold = parse_enum<axis::InputHold>(hold);
        sim.rtol = rtol;
        sim.atol = atol;
        sim.record_events = record_events;
        if (auto msg = sim.check(); !msg.empty()) throw py::value_error(msg);
        // The log: a Log is used in place (no copy); a path is read.
        std::optional<ident::Experiment> read;
        const ident::Experiment* log = nullptr;
        if (!log_arg.is_none()) {
          if (py::isinstance<ident::Experiment>(log_arg)) {
            if (!map.is_none()) throw py::value_error("map applies to logs given as paths");
            log = &log_arg.cast<const ident::Experiment&>();
          } else {
            read = log_argument(log_arg, map);
            log = &*read;
          }
        }
        Eigen::VectorXd t_own, in_own, d_own;
        const Eigen::VectorXd* t = nullptr;
        const Eigen::VectorXd* in = nullptr;
        const Eigen::VectorXd* d = &d_own;
        const char* in_name = closed_loop ? "reference" : "u";
        const py::object& in_arg = closed_loop ? ref_arg : u_arg;
        if (log) {
          if (!t_arg.is_none() || !in_arg.is_none()) {
            throw py::value_error("give a log or arrays (t and " + std::string(in_name) +
                                  "), not both");
          }
          t = &log->t();
        } else {
          if (t_arg.is_none() || in_arg.is_none()) {
            throw py::value_error("simulate needs a log, or the arrays t and " +
                                  std::string(in_name));
          }
          t_own = to_vector(t_arg, "t");
          in_own = to_vector(in_arg, in_name);
          t = &t_own;
          in = &in_own;
        }
        if (closed_loop ? !u_arg.is_none() : !ref_arg.is_none()) {
          throw py::value_error(closed_loop
                                    ? "u applies to open loop (closed_loop=False)"
                                    : "reference applies to closed loop (closed_loop=True)");
        }
        if (closed_loop) {
          if (!model.file.controller || model.file.controller->type == axis::ControllerType::none) {
            throw InputError(model.source, "key 'controller'",
                             "closed_loop=True needs a controller in the model file");
          }
          const bool velocity = model.file.controller->type == axis::ControllerType::velocity_pi;
          if (log) {
            in = &log->channel(velocity ? "w_ref" : "q_ref");
            if (log->has("d")) d = &log->channel("d");
          } else if (!d_arg.is_none()) {
            d_own = to_vector(d_arg, "disturbance");
          }
        } else {
          if (log) in = &log->channel("u");
          if (!d_arg.is_none()) throw py::value_error("a disturbance applies to closed loop only");
        }
        const axis::InitialState x0 = initial_state(initial, model, log);
        if (out && out->t.size() != 0 && out->t.size() != t->size()) {
          throw py::value_error("out holds " + std::to_string(out->t.size()) +
                                " samples, the run " + std::to_string(t->size()) +
                                " (its arrays would be reallocated under their views)");
        }
        auto r = out ? out : std::make_shared<SimulationResult>();
        {
          py::gil_scoped_release release;
          if (closed_loop) {
            axis::simulate_closed_loop(*r, model.file.model, *model.file.controller, *t, *in, *d,
                                       sim, x0);
          } else {
            const axis::SensorConfig sensor =
                model.file.controller ? model.file.controller->sensor : axis::SensorConfig{};
            axis::simulate_open_loop(*r, model.file.model, *t, *in, sim, x0, sensor);
          }
        }
        return r;
      },
      py::arg("model"), py::arg("log") = py::none(), py::kw_only(), py::arg("closed_loop") = false,
      py::arg("t") = py::none(), py::arg("u") = py::none(), py::arg("reference") = py::none(),
      py::arg("disturbance") = py::none(), py::arg("integrator") = "exact", py::arg("hold") = "zoh",
      py::arg("initial_state") = "model", py::arg("rtol") = 1e-8, py::arg("atol") = 1e-10,
      py::arg("record_events") = false, py::arg("map") = py::none(), py::arg("out") = nullptr,
      R"doc(Simulates a model, as `axisid simulate`.

model: a Model or a model-file path. log: a Log or a log path (read with map), or instead the
arrays t [s] and u (open loop) or reference (closed loop: w_ref [w unit] for velocity_pi, q_ref
[q unit] otherwise) with an optional disturbance [u unit].
closed_loop: run the model's controller on the logged reference (w_ref for velocity_pi, else
q_ref), adding the log's d after the saturation; otherwise replay the logged u (held by hold:
'zoh' or 'foh'). integrator: 'exact' (matrix exponential, default), 'cvode' (SUNDIALS BDF,
the reference) or 'odeint' (Boost.Odeint Dormand-Prince), with rtol and atol [state units]
for the last two. initial_state: 'model' (the model file's, else at rest), 'log' (the log's
first q and w), 'zero', or (q, w). record_events: fill SimulationResult.events.
out: an earlier SimulationResult of the same length whose buffers are reused (its arrays then
show the new run). Runs without the GIL. Raises InputError (a missing channel, no controller),
ValueError (bad options), NumericalError (a diverging run).)doc");
}

}  // namespace axisid::python

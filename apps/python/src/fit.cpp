// Estimation: axisid.fit (ident::fit) with every option, a progress callback into Python, and
// the result (summary, parameters with standard errors and intervals, correlations) as Python
// objects. The fit runs without the GIL; the callback takes it back for each message.
#include <memory>
#include <optional>

#include "axisid/axis/errors.hpp"
#include "axisid/ident/fit.hpp"
#include "common.hpp"

namespace axisid::python {

namespace {

/// Carries the Python progress callable into the fit without touching reference counts off the
/// GIL; the first exception it raises is kept and re-raised when the fit returns.
struct ProgressBridge {
  PyObject* callable = nullptr;  // borrowed: the argument outlives the fit
  std::optional<py::error_already_set> error;
};

py::dict estimates_dict(const ident::FitResult& r) {
  py::dict d;
  for (const auto& p : r.parameters) d[py::str(p.name)] = py::cast(p);
  return d;
}

}  // namespace

void init_fit(py::module_& m) {
  using ident::ParameterEstimate;
  py::class_<ParameterEstimate>(m, "ParameterEstimate",
                                "One estimated (or fixed) parameter, in the log's units (unit)")
      .def_readonly("name", &ParameterEstimate::name)
      .def_readonly("unit", &ParameterEstimate::unit, "e.g. 'mA/mA', '(rad/s)/mA', 's'")
      .def_readonly("value", &ParameterEstimate::value)
      .def_readonly("lower", &ParameterEstimate::lower, "Search bound")
      .def_readonly("upper", &ParameterEstimate::upper, "Search bound")
      .def_readonly("fixed", &ParameterEstimate::fixed)
      .def_readonly("std_error", &ParameterEstimate::std_error,
                    "Standard error: sqrt(std_statistical^2 + std_numerical^2), 0 if fixed")
      .def_readonly("std_statistical", &ParameterEstimate::std_statistical,
                    "From the Jacobian at the optimum (sandwich covariance)")
      .def_readonly("std_numerical", &ParameterEstimate::std_numerical,
                    "Spread of the dispersion starts' ends (0 without them)")
      .def_property_readonly(
          "ci95", [](const ParameterEstimate& p) { return py::make_tuple(p.ci_low, p.ci_high); },
          "95 % interval (value -+ 1.96 std, clipped to the bounds)")
      .def_readonly("at_bound", &ParameterEstimate::at_bound, "The optimum lies on a bound")
      .def("__repr__", [](const ParameterEstimate& p) {
        return "<ParameterEstimate " + p.name + " = " +
               py::repr(py::float_(p.value)).cast<std::string>() + " +- " +
               py::repr(py::float_(p.std_error)).cast<std::string>() + " " + p.unit + ">";
      });

  using ident::StageSummary;
  py::class_<StageSummary>(m, "StageSummary", "What one stage of the fit did")
      .def_property_readonly(
          "name", [](const StageSummary& s) { return std::string(ident::to_string(s.stage)); },
          "'electronic', 'electromechanical', 'joint'")
      .def_readonly("parameters", &StageSummary::parameters, "Free parameters of the stage")
      .def_readonly("initial_cost", &StageSummary::initial_cost)
      .def_readonly("final_cost", &StageSummary::final_cost)
      .def_readonly("evaluations", &StageSummary::evaluations, "Simulations, Jacobians included")
      .def_readonly("jacobian_evaluations", &StageSummary::jacobian_evaluations)
      .def_readonly("iterations", &StageSummary::iterations)
      .def_readonly("seconds", &StageSummary::seconds, "Wall time [s]")
      .def_property_readonly(
          "termination",
          [](const StageSummary& s) { return std::string(ident::to_string(s.termination)); },
          "'converged', 'max_iterations' or 'failure'")
      .def_readonly("solver_message", &StageSummary::solver_message)
      .def_readonly("global_search", &StageSummary::global_search, "Whether the global search ran")
      .def_property_readonly(
          "search", [](const StageSummary& s) { return std::string(ident::to_string(s.search)); },
          "'ran', 'not needed' (the fit decided so) or 'not run' (switched off by the options): "
          "the fit report's 'global search' column")
      .def_readonly("decision", &StageSummary::decision, "Why the global search ran or did not");

  using ident::FitSummary;
  py::class_<FitSummary>(m, "FitSummary", "Result summary (a non-converged fit is a status here)")
      .def_readonly("converged", &FitSummary::converged)
      .def_property_readonly(
          "termination",
          [](const FitSummary& s) { return std::string(ident::to_string(s.termination)); })
      .def_readonly("initial_cost", &FitSummary::initial_cost)
      .def_readonly("final_cost", &FitSummary::final_cost,
                    "Sum over residual channels of weight * (normalised RMS error)^2")
      .def_readonly("evaluations", &FitSummary::evaluations)
      .def_readonly("iterations", &FitSummary::iterations)
      .def_readonly("seconds", &FitSummary::seconds, "Wall time [s]")
      .def_readonly("stages", &FitSummary::stages)
      .def_readonly("warnings", &FitSummary::warnings, "Identifiability and bound warnings")
      .def_readonly("notes", &FitSummary::notes, "How the initial guess was derived")
      .def("brief_report", &FitSummary::brief_report)
      .def("full_report", &FitSummary::full_report, "The report `axisid fit` prints");

  using ident::FitResult;
  py::class_<FitResult>(m, "FitResult",
                        "What fit() returns: the fitted model, the estimates with standard "
                        "errors and 95 % intervals, their correlations, the summary")
      .def_property_readonly(
          "model",
          [](const FitResult& r) {
            return PyModel{r.model, "<fit>"};
          },
          "The template with the estimated values, std and ci95 (a new Model)")
      .def_property_readonly("parameters", &estimates_dict,
                             "dict name -> ParameterEstimate, in structure order")
      .def_property_readonly(
          "values",
          [](const FitResult& r) {
            py::dict d;
            for (const auto& p : r.parameters) d[py::str(p.name)] = p.value;
            return d;
          },
          "dict name -> estimated value")
      .def_property_readonly(
          "std",
          [](const FitResult& r) {
            py::dict d;
            for (const auto& p : r.parameters) d[py::str(p.name)] = p.std_error;
            return d;
          },
          "dict name -> standard error")
      .def_property_readonly(
          "correlation", [](const FitResult& r) { return copy_matrix(r.correlation); },
          "Correlation matrix of the free parameters (order of free_names), float64 (n, n)")
      .def_readonly("free_names", &FitResult::free_names)
      .def_property_readonly(
          "initial_states",
          [](const FitResult& r) {
            py::list l;
            for (const auto& s : r.initial_states) l.append(py::make_tuple(s.q, s.w));
            return l;
          },
          "Per log: the (q0, w0) used")
      .def_readonly("residual_channels", &FitResult::residual_channels,
                    "Per log: the channels compared")
      .def_readonly("summary", &FitResult::summary);

  static const std::string fit_doc =
      R"doc(Fits a template's free parameters to one or more logs, as `axisid fit`.

template: a Model (partial allowed) or a template path; its "fixed" and "bounds" apply.
logs: a Log or path, or a list of them (read with map). fix: dict name -> value to hold.
progress: callable(message: str), called after every stage and during long ones (with the GIL;
an exception it raises is re-raised when the fit returns). The options are those of the CLI
(docs/user-guide.md): global_search )doc" +
      quoted_names<ident::GlobalPolicy>() + "; global_algorithm " +
      quoted_names<ident::GlobalAlgorithm>() + "; local " + quoted_names<ident::LocalAlgorithm>() +
      R"doc(;
global_max_evaluations, max_iterations (Levenberg-Marquardt, per start),
local_max_evaluations (NLopt), multistart, threads, good_fit_cost, dispersion_starts,
xtol_rel, ftol_rel, step_tolerance_se (Levenberg-Marquardt ends when a step moved the
parameters by about this fraction of their standard errors; 0: only ftol_rel), box_factor, staged, initial_state )doc" +
      quoted_names<ident::FitInitialStatePolicy>() + R"doc(,
weight_u/i/w/q, seed, integrator )doc" +
      quoted_names<axis::IntegratorKind>() + R"doc(.
The estimates are in the log's units (ParameterEstimate.unit: T [s], w0 [rad/s], k
[(rad/s)/mA] for the paper's axis); costs are dimensionless. Runs without the GIL. Returns a
FitResult; raises InputError (a log lacks a channel its kind
needs, bad template values) or ValueError (bad options).)doc";
  m.def(
      "fit",
      [](py::handle tmpl_arg, py::handle logs_arg, py::object map, py::object fix,
         py::object progress, const std::string& global_search, const std::string& global,
         const std::string& local, int global_max_evaluations, int max_iterations,
         int local_max_evaluations, int multistart, int threads, double good_fit_cost,
         int dispersion_starts, double xtol_rel, double ftol_rel, double step_tolerance_se,
         double box_factor, bool staged, const std::string& initial_state, double weight_u,
         double weight_i, double weight_w, double weight_q, std::uint64_t seed,
         const std::string& integrator) {
        ident::FitOptions o;
        o.global_policy = parse_enum<ident::GlobalPolicy>(global_search);
        o.global = parse_enum<ident::GlobalAlgorithm>(global);
        o.local = parse_enum<ident::LocalAlgorithm>(local);
        o.initial_state = parse_enum<ident::FitInitialStatePolicy>(initial_state);
        o.integrator = parse_enum<axis::IntegratorKind>(integrator);
        o.global_max_evaluations = global_max_evaluations;
        o.max_iterations = max_iterations;
        o.local_max_evaluations = local_max_evaluations;
        o.multistart = multistart;
        o.threads = threads;
        o.good_fit_cost = good_fit_cost;
        o.dispersion_starts = dispersion_starts;
        o.xtol_rel = xtol_rel;
        o.ftol_rel = ftol_rel;
        o.step_tolerance_se = step_tolerance_se;
        o.box_factor = box_factor;
        o.staged = staged;
        o.weight_u = weight_u;
        o.weight_i = weight_i;
        o.weight_w = weight_w;
        o.weight_q = weight_q;
        o.seed = seed;
        if (auto msg = o.check(); !msg.empty()) throw py::value_error(msg);

        PyModel tmpl = model_argument(tmpl_arg, /*partial=*/true);
        if (!fix.is_none()) {
          for (auto kv : fix.cast<py::dict>()) {
            const auto name = kv.first.cast<std::string>();
            const auto p = axis::parse_parameter(name);
            if (!p) {
              throw py::value_error("fix: unknown parameter '" + name +
                                    "' (valid: " + axis::parameter_names_list() + ")");
            }
            tmpl.file.model.set(*p, kv.second.cast<double>());
            tmpl.file.record(*p).fixed = true;
            tmpl.file.record(*p).given = true;
          }
        }
        if (auto msg = tmpl.file.model.check(); !msg.empty()) {
          throw InputError(tmpl.source, "parameters", msg);
        }
        ident::DataSet data;
        const bool single = py::isinstance<ident::Experiment>(logs_arg) ||
                            py::isinstance<py::str>(logs_arg) ||
                            py::hasattr(logs_arg, "__fspath__");
        if (single) {
          data.experiments.push_back(log_argument(logs_arg, map));
        } else {
          for (auto l : logs_arg) data.experiments.push_back(log_argument(l, map));
        }
        auto bridge = std::make_shared<ProgressBridge>();
        if (!progress.is_none()) {
          bridge->callable = progress.ptr();
          o.progress = [bridge](std::string_view msg) {
            py::gil_scoped_acquire acquire;
            if (bridge->error) return;
            try {
              py::handle(bridge->callable)(std::string(msg));
            } catch (py::error_already_set& e) {
              bridge->error.emplace(std::move(e));
            }
          };
        }
        std::optional<ident::FitResult> r;
        {
          py::gil_scoped_release release;
          r = ident::fit(tmpl.file, data, o);
        }
        if (bridge->error) {
          py::error_already_set e = std::move(*bridge->error);
          bridge->error.reset();
          throw e;
        }
        return std::move(*r);
      },
      py::arg("template"), py::arg("logs"), py::kw_only(), py::arg("map") = py::none(),
      py::arg("fix") = py::none(), py::arg("progress") = py::none(),
      py::arg("global_search") = std::string(to_string(ident::FitOptions{}.global_policy)),
      py::arg("global_algorithm") = std::string(to_string(ident::FitOptions{}.global)),
      py::arg("local") = std::string(to_string(ident::FitOptions{}.local)),
      py::arg("global_max_evaluations") = 400, py::arg("max_iterations") = 200,
      py::arg("local_max_evaluations") = 1500, py::arg("multistart") = 4, py::arg("threads") = 2,
      py::arg("good_fit_cost") = 0.01, py::arg("dispersion_starts") = 0, py::arg("xtol_rel") = 1e-8,
      py::arg("ftol_rel") = 1e-10, py::arg("step_tolerance_se") = 0.1, py::arg("box_factor") = 3.0,
      py::arg("staged") = true,
      py::arg("initial_state") = std::string(to_string(ident::FitOptions{}.initial_state)),
      py::arg("weight_u") = 1.0, py::arg("weight_i") = 1.0, py::arg("weight_w") = 1.0,
      py::arg("weight_q") = 0.2, py::arg("seed") = 42,
      py::arg("integrator") = std::string(to_string(ident::FitOptions{}.integrator)),
      fit_doc.c_str());
}

}  // namespace axisid::python

// Validation: axisid.validate (ident::validate_model) with the metrics, the per-sample signals and
// residuals, and the residual tests; the metric and correlation functions; the HTML report.
#include <filesystem>
#include <memory>

#include "axisid/axis/errors.hpp"
#include "axisid/ident/metrics.hpp"
#include "axisid/ident/residual_analysis.hpp"
#include "axisid/ident/validation.hpp"
#include "axisid/report/validation_report.hpp"
#include "common.hpp"

namespace axisid::python {

namespace {

using ident::ChannelValidation;
using ident::CorrelationResult;
using ident::ValidationResult;

ident::CorrelationOptions correlation_options(int max_lag, double z, double max_fraction,
                                              double strong, bool subtract_mean) {
  ident::CorrelationOptions c;
  c.max_lag = max_lag;
  c.z = z;
  c.max_fraction_outside = max_fraction;
  c.strong_factor = strong;
  c.subtract_mean = subtract_mean;
  return c;
}

template <class F>
py::dict metric_dict(const ValidationResult& r, F f) {
  py::dict d;
  for (const auto& c : r.channels) d[py::str(c.metrics.channel)] = f(c.metrics);
  return d;
}

}  // namespace

void init_validate(py::module_& m) {
  using ident::ChannelMetrics;
  py::class_<ChannelMetrics>(m, "ChannelMetrics",
                             "fit %, relerr %, RMSE and max |error| of one channel "
                             "(docs/data-formats.md, Metrics)")
      .def_readonly("channel", &ChannelMetrics::channel)
      .def_readonly("unit", &ChannelMetrics::unit, "Unit of rmse and max_abs_error")
      .def_readonly("fit_percent", &ChannelMetrics::fit_percent,
                    "100 (1 - ||y - y_sim|| / ||y - mean(y)||) [%]")
      .def_readonly("relerr_percent", &ChannelMetrics::relerr_percent,
                    "100 ||y - y_sim|| / ||y|| [%]")
      .def_readonly("rmse", &ChannelMetrics::rmse, "||y - y_sim|| / sqrt(N) [unit]")
      .def_readonly("max_abs_error", &ChannelMetrics::max_abs_error, "max |y - y_sim| [unit]")
      .def_readonly("samples", &ChannelMetrics::samples, "Samples compared (after skip)");

  py::class_<CorrelationResult>(m, "CorrelationResult",
                                "A residual correlation sequence with its bound and verdict")
      .def_property_readonly(
          "lags",
          [](const CorrelationResult& c) {
            py::array_t<int> a(c.lags.size());
            std::copy(c.lags.data(), c.lags.data() + c.lags.size(), a.mutable_data());
            return a;
          },
          "Lags [samples], ascending (int32)")
      .def_property_readonly(
          "values", [](const CorrelationResult& c) { return copy_array(c.values); },
          "Normalised correlation at each lag")
      .def_readonly("bound", &CorrelationResult::bound, "z / sqrt(N)")
      .def_readonly("lags_tested", &CorrelationResult::lags_tested)
      .def_readonly("lags_outside", &CorrelationResult::lags_outside)
      .def_readonly("fraction_outside", &CorrelationResult::fraction_outside)
      .def_readonly("passed", &CorrelationResult::passed)
      .def_readonly("peak_lag", &CorrelationResult::peak_lag)
      .def_readonly("peak_value", &CorrelationResult::peak_value);

  py::class_<ChannelValidation>(m, "ChannelValidation",
                                "One compared channel: metrics, signals, residual tests")
      .def_readonly("metrics", &ChannelValidation::metrics)
      .def_property_readonly(
          "measured",
          [](py::object self) {
            return view_array(self.cast<const ChannelValidation&>().measured, self);
          },
          "The measured signal, all N samples (derived velocity if so)")
      .def_property_readonly(
          "simulated",
          [](py::object self) {
            return view_array(self.cast<const ChannelValidation&>().simulated, self);
          },
          "The model's signal, all N samples")
      .def_property_readonly(
          "residual",
          [](const ChannelValidation& c) { return copy_array(c.measured - c.simulated); },
          "measured - simulated, all N samples (the tests use samples skip..N-1)")
      .def_readonly("measured_from", &ChannelValidation::measured_from)
      .def_readonly("simulated_from", &ChannelValidation::simulated_from)
      .def_readonly("whiteness", &ChannelValidation::whiteness,
                    "Residual autocorrelation test (lags 0..M), or None (see note)")
      .def_readonly("cross", &ChannelValidation::cross,
                    "Cross-correlation of the residual with cross_input (lags -M..M), or None")
      .def_readonly("cross_input", &ChannelValidation::cross_input)
      .def_readonly("note", &ChannelValidation::note);

  py::class_<ValidationResult, std::shared_ptr<ValidationResult>>(
      m, "ValidationResult", "Validation of one model on one log (validate())")
      .def_readonly("experiment", &ValidationResult::experiment)
      .def_readonly("source", &ValidationResult::source)
      .def_readonly("closed_loop", &ValidationResult::closed_loop)
      .def_readonly("input_name", &ValidationResult::input_name)
      .def_readonly("disturbance", &ValidationResult::disturbance)
      .def_readonly("skip", &ValidationResult::skip)
      .def_readonly("Ts", &ValidationResult::Ts, "Sample time [s]")
      .def_property_readonly(
          "t",
          [](py::object self) { return view_array(self.cast<const ValidationResult&>().t, self); },
          "Time instants [s]")
      .def_property_readonly(
          "input",
          [](py::object self) {
            return view_array(self.cast<const ValidationResult&>().input, self);
          },
          "The logged simulation input (u, w_ref or q_ref)")
      .def_property_readonly(
          "simulation",
          [](std::shared_ptr<ValidationResult> r) {
            return std::shared_ptr<axis::SimulationResult>(r, &r->simulation);
          },
          "All simulated trajectories (SimulationResult)")
      .def_property_readonly(
          "channels",
          [](py::object self) {
            py::dict d;
            const auto& r = self.cast<const ValidationResult&>();
            for (const auto& c : r.channels) {
              d[py::str(c.metrics.channel)] =
                  py::cast(&c, py::return_value_policy::reference_internal, self);
            }
            return d;
          },
          "dict channel -> ChannelValidation, in the order w, q, u, i (those compared)")
      .def_property_readonly(
          "fit_percent",
          [](const ValidationResult& r) {
            return metric_dict(r, [](const ChannelMetrics& c) { return c.fit_percent; });
          },
          "dict channel -> fit [%]")
      .def_property_readonly(
          "relerr_percent",
          [](const ValidationResult& r) {
            return metric_dict(r, [](const ChannelMetrics& c) { return c.relerr_percent; });
          },
          "dict channel -> relative error [%]")
      .def_property_readonly(
          "rmse",
          [](const ValidationResult& r) {
            return metric_dict(r, [](const ChannelMetrics& c) { return c.rmse; });
          },
          "dict channel -> RMSE [channel unit]")
      .def_property_readonly(
          "max_abs_error",
          [](const ValidationResult& r) {
            return metric_dict(r, [](const ChannelMetrics& c) { return c.max_abs_error; });
          },
          "dict channel -> max |error| [channel unit]")
      .def_property_readonly(
          "initial_state",
          [](const ValidationResult& r) {
            return py::make_tuple(r.initial_state.q, r.initial_state.w);
          },
          "(q0, w0) the simulation started from")
      .def_property_readonly(
          "initial_policy",
          [](const ValidationResult& r) { return std::string(ident::to_string(r.initial_policy)); })
      .def_readonly("notes", &ValidationResult::notes);

  m.def(
      "validate",
      [](py::handle model_arg, py::handle log_arg, py::object map, bool closed_loop,
         py::object initial, long skip, bool derive_velocity, double cutoff,
         const std::string& outputs, const std::string& derived, int max_lag, double z,
         const std::string& integrator, double rtol, double atol) {
        const PyModel model = model_argument(model_arg, false);
        ident::ValidationOptions vo;
        vo.simulation.integrator = parse_enum<axis::IntegratorKind>(integrator);
        vo.simulation.rtol = rtol;
        vo.simulation.atol = atol;
        if (py::isinstance<py::str>(initial)) {
          vo.initial_state = parse_enum<ident::InitialStatePolicy>(initial.cast<std::string>());
        } else {
          const auto qw = initial.cast<std::pair<double, double>>();
          vo.initial_state = ident::InitialStatePolicy::given;
          vo.given_initial_state = {qw.first, qw.second};
        }
        vo.outputs = parse_enum<ident::ModelOutputs>(outputs);
        vo.derived_velocity_model = parse_enum<ident::DerivedVelocityModel>(derived);
        vo.closed_loop = closed_loop;
        vo.skip = skip;
        vo.derive_velocity = derive_velocity;
        vo.velocity_cutoff_hz = cutoff;
        vo.correlation.max_lag = max_lag;
        vo.correlation.z = z;
        if (const std::string why = vo.check(); !why.empty()) throw py::value_error(why);
        if (closed_loop &&
            (!model.file.controller || model.file.controller->type == axis::ControllerType::none)) {
          throw InputError(model.source, "key 'controller'",
                           "closed_loop=True needs a controller in the model file");
        }
        std::optional<ident::Experiment> read;
        const ident::Experiment* log = nullptr;
        if (py::isinstance<ident::Experiment>(log_arg)) {
          if (!map.is_none()) throw py::value_error("map applies to logs given as paths");
          log = &log_arg.cast<const ident::Experiment&>();
        } else {
          read = log_argument(log_arg, map);
          log = &*read;
        }
        auto r = std::make_shared<ValidationResult>();
        {
          py::gil_scoped_release release;
          *r = ident::validate_model(model.file, *log, vo);
        }
        return r;
      },
      py::arg("model"), py::arg("log"), py::kw_only(), py::arg("map") = py::none(),
      py::arg("closed_loop") = false, py::arg("initial_state") = "model", py::arg("skip") = 0,
      py::arg("derive_velocity") = true, py::arg("velocity_cutoff_hz") = 100.0,
      py::arg("outputs") = "sensor", py::arg("derived_velocity_model") = "state",
      py::arg("max_lag") = 25, py::arg("z") = 2.58, py::arg("integrator") = "exact",
      py::arg("rtol") = 1e-8, py::arg("atol") = 1e-10,
      R"doc(Validates a model on a log, as `axisid validate` (docs/validation.md).

model: a Model or path; log: a Log or path (read with map). closed_loop: the model's controller
on the logged reference (plus d), u compared too; otherwise open loop on the logged u.
initial_state: 'model', 'zero', 'log' or (q, w). skip: samples left out of the metrics and tests
at the start (EMPS: 50). derive_velocity / velocity_cutoff_hz [Hz]: a log without w gets
emps_velocity(q). outputs: 'sensor' (q_m, w_m) or 'state' (q, w). derived_velocity_model:
'state' or 'filtered'. max_lag, z: the residual tests (lags, bound z / sqrt(N)).
integrator: 'exact' | 'cvode' | 'odeint'. Runs without the GIL. Returns a ValidationResult.)doc");

  m.def(
      "write_validation_report",
      [](const std::filesystem::path& dir, std::vector<std::shared_ptr<ValidationResult>> results,
         const std::string& title, const std::string& model_label, bool overwrite) {
        std::vector<ValidationResult> rs;
        for (const auto& r : results) rs.push_back(*r);
        report::ValidationReportOptions o;
        o.title = title;
        o.model_label = model_label;
        o.overwrite = overwrite;
        py::gil_scoped_release release;
        return report::write_validation_report(dir, rs, o);
      },
      py::arg("dir"), py::arg("results"), py::kw_only(),
      py::arg("title") = "axisid validation report", py::arg("model_label") = "",
      py::arg("overwrite") = false,
      "Writes DIR/index.html with the figures (SVG and PNG, gnuplot) of validation results; "
      "returns the path of index.html");

  auto vec = [](py::handle a, const char* what) { return to_vector(a, what); };
  m.def(
      "fit_percent",
      [vec](py::handle y, py::handle s) {
        return ident::fit_percent(vec(y, "y"), vec(s, "y_sim"));
      },
      py::arg("y"), py::arg("y_sim"),
      "100 (1 - ||y - y_sim|| / ||y - mean(y)||) [%] (MATLAB compare); NaN when y is constant");
  m.def(
      "relerr_percent",
      [vec](py::handle y, py::handle s) {
        return ident::relerr_percent(vec(y, "y"), vec(s, "y_sim"));
      },
      py::arg("y"), py::arg("y_sim"), "100 ||y - y_sim|| / ||y|| [%]");
  m.def(
      "rmse",
      [vec](py::handle y, py::handle s) { return ident::rmse(vec(y, "y"), vec(s, "y_sim")); },
      py::arg("y"), py::arg("y_sim"), "||y - y_sim|| / sqrt(N), in the unit of y");
  m.def(
      "max_abs_error",
      [vec](py::handle y, py::handle s) {
        return ident::max_abs_error(vec(y, "y"), vec(s, "y_sim"));
      },
      py::arg("y"), py::arg("y_sim"), "max |y - y_sim|, in the unit of y");
  m.def(
      "emps_velocity",
      [vec](py::handle q, double Ts, double cutoff) {
        return copy_array(ident::emps_velocity(vec(q, "q"), Ts, cutoff));
      },
      py::arg("q"), py::arg("Ts"), py::arg("cutoff_hz") = 100.0,
      "Velocity from position (EMPS convention): zero-phase 4th-order Butterworth at cutoff_hz "
      "[Hz], then central differences; Ts [s]");
  m.def(
      "residual_autocorrelation",
      [vec](py::handle e, int max_lag, double z, double frac, double strong, bool sub) {
        return ident::residual_autocorrelation(vec(e, "e"),
                                               correlation_options(max_lag, z, frac, strong, sub));
      },
      py::arg("e"), py::kw_only(), py::arg("max_lag") = 25, py::arg("z") = 2.58,
      py::arg("max_fraction_outside") = 0.05, py::arg("strong_factor") = 2.0,
      py::arg("subtract_mean") = true,
      "Whiteness test of a residual: normalised autocorrelation at lags 0..max_lag, verdict "
      "over 1..max_lag against z / sqrt(N)");
  m.def(
      "input_residual_crosscorrelation",
      [vec](py::handle u, py::handle e, int max_lag, double z, double frac, double strong,
            bool sub) {
        return ident::input_residual_crosscorrelation(
            vec(u, "u"), vec(e, "e"), correlation_options(max_lag, z, frac, strong, sub));
      },
      py::arg("u"), py::arg("e"), py::kw_only(), py::arg("max_lag") = 25, py::arg("z") = 2.58,
      py::arg("max_fraction_outside") = 0.05, py::arg("strong_factor") = 2.0,
      py::arg("subtract_mean") = true,
      "Independence test of a residual from an input: normalised cross-correlation at lags "
      "-max_lag..max_lag");
}

}  // namespace axisid::python

// Model files: axisid.Model (axis::ModelFile), load_model, from a dict or JSON text, save, and
// the parameters with their units, standard errors, intervals, bounds and fixed flags.
#include <cmath>
#include <filesystem>

#include "axisid/axis/errors.hpp"
#include "axisid/axis/file_io.hpp"
#include "common.hpp"

namespace axisid::python {

namespace {

axis::Param param_or_key_error(const std::string& name) {
  const auto p = axis::parse_parameter(name);
  if (!p) {
    throw py::key_error("unknown parameter '" + name + "' (valid: " + axis::parameter_names_list() +
                        ")");
  }
  return *p;
}

std::vector<axis::Param> listed(const axis::ModelFile& f) {
  auto ps = axis::structure_parameters(f.model.structure());
  if (std::isfinite(f.model[axis::Param::i_max])) ps.push_back(axis::Param::i_max);
  return ps;
}

PyModel from_text(const std::string& text, bool partial, const std::string& source) {
  return {axis::parse_model_file(text, source, partial), source};
}

}  // namespace

void init_model(py::module_& m) {
  py::class_<PyModel> model(m, "Model", R"doc(
An axis model file (docs/model.md): structure (block variants), parameters (in the log's units:
see parameter_info), controller, units, initial state, and after a fit the standard errors and
95 % intervals. load_model(path), Model.from_dict(d) or Model.from_json(text); to_dict() and
save(path) write it back in the CLI's format.)doc");
  model
      .def_static("from_json", &from_text, py::arg("text"), py::kw_only(),
                  py::arg("partial") = false, py::arg("source") = "<string>",
                  "Parses model-file JSON text; partial for fit templates (parameters may be "
                  "missing). InputError naming source and key on bad content.")
      .def_static(
          "from_dict",
          [](py::handle d, bool partial, const std::string& source) {
            return from_text(json_dumps(d), partial, source);
          },
          py::arg("d"), py::kw_only(), py::arg("partial") = false, py::arg("source") = "<dict>",
          "A model from a dict shaped like a model file (as json.load gives)")
      .def_static(
          "paper",
          [] {
            PyModel p;
            p.file.model = axis::AxisModel::paper();
            p.source = "<paper>";
            return p;
          },
          "The paper's axis (w0 = 730.97 rad/s, xi = 0.4258, K = 0.9955, h = 75 mA, "
          "d = 115 mA, k = 0.5969 (rad/s)/mA, T = 0.539 s), no controller")
      .def_readonly("source", &PyModel::source, "Where the model came from (path, <dict>, ...)")
      .def(
          "to_json", [](const PyModel& p) { return axis::format_model_file(p.file); },
          "The model file's JSON text (the CLI's format)")
      .def(
          "to_dict", [](const PyModel& p) { return json_loads(axis::format_model_file(p.file)); },
          "The model file as a dict")
      .def(
          "save",
          [](const PyModel& p, const std::filesystem::path& path, bool overwrite) {
            write_file_atomic(path, axis::format_model_file(p.file), overwrite);
          },
          py::arg("path"), py::arg("overwrite") = false,
          "Writes the model file; an existing file is refused (InputError) unless overwrite")
      .def_property_readonly(
          "structure",
          [](const PyModel& p) {
            const auto& s = p.file.model.structure();
            py::dict d;
            d["electronic"] = std::string(axis::to_string(s.electronic));
            d["nonlinearity"] = std::string(axis::to_string(s.nonlinearity));
            d["mechanics"] = std::string(axis::to_string(s.mechanics));
            return d;
          },
          "dict electronic, nonlinearity, mechanics -> variant name")
      .def_property_readonly(
          "parameters",
          [](const PyModel& p) {
            py::dict d;
            for (auto id : listed(p.file)) d[py::str(axis::parameter_name(id))] = p.file.model[id];
            return d;
          },
          "dict name -> value of the structure's parameters (units: parameter_info)")
      .def_property_readonly(
          "parameter_info",
          [](const PyModel& p) {
            py::dict d;
            const auto& u = p.file.units;
            for (auto id : listed(p.file)) {
              const auto& r = p.file.record(id);
              py::dict e;
              e["value"] = p.file.model[id];
              e["unit"] = axis::parameter_unit(id, u.u, u.i, u.w);
              e["std"] = r.std ? py::object(py::float_(*r.std)) : py::none();
              e["ci95"] =
                  r.ci95 ? py::object(py::make_tuple((*r.ci95)[0], (*r.ci95)[1])) : py::none();
              e["bounds"] = r.bounds ? py::object(py::make_tuple((*r.bounds)[0], (*r.bounds)[1]))
                                     : py::none();
              e["fixed"] = r.fixed;
              e["given"] = r.given;
              d[py::str(axis::parameter_name(id))] = e;
            }
            return d;
          },
          "dict name -> {value, unit, std, ci95, bounds, fixed, given}")
      .def(
          "__getitem__",
          [](const PyModel& p, const std::string& name) {
            return p.file.model[param_or_key_error(name)];
          },
          py::arg("name"), "A parameter's value")
      .def(
          "__setitem__",
          [](PyModel& p, const std::string& name, double v) {
            const auto id = param_or_key_error(name);
            p.file.model.set(id, v);
            p.file.record(id).given = true;
          },
          py::arg("name"), py::arg("value"),
          "Sets a parameter (checked when the model is used; check() tells now)")
      .def(
          "check", [](const PyModel& p) { return p.file.model.check(); },
          "Empty when every parameter is valid, otherwise the problem naming the parameter")
      .def_property_readonly(
          "fixed",
          [](const PyModel& p) {
            std::vector<std::string> out;
            for (int k = 0; k < axis::kParamCount; ++k) {
              if (p.file.records[k].fixed) {
                out.emplace_back(axis::parameter_name(static_cast<axis::Param>(k)));
              }
            }
            return out;
          },
          "Names of the fixed parameters (templates)")
      .def_property_readonly(
          "units",
          [](const PyModel& p) {
            py::dict d;
            d["u"] = p.file.units.u;
            d["i"] = p.file.units.i;
            d["w"] = p.file.units.w;
            d["q"] = p.file.units.q;
            return d;
          },
          "dict signal -> unit (u, i, w, q)")
      .def_property_readonly(
          "controller",
          [](const PyModel& p) -> py::object {
            if (!p.file.controller) return py::none();
            return json_loads(axis::format_model_file(p.file))["controller"];
          },
          "The controller section as a dict (type, Ts [s], gains, u_max), or None")
      .def_property_readonly(
          "initial_state",
          [](const PyModel& p) -> py::object {
            if (!p.file.initial_state) return py::none();
            return py::make_tuple(p.file.initial_state->q, p.file.initial_state->w);
          },
          "(q, w) the simulation starts from, or None (at rest)")
      .def_property_readonly(
          "provenance",
          [](const PyModel& p) -> py::object {
            if (!p.file.provenance) return py::none();
            return json_loads(axis::format_model_file(p.file))["provenance"];
          },
          "Where a fitted model came from, as a dict (tool, version, date, command, template and "
          "logs with their sha256, options), or None")
      .def_property_readonly(
          "fit_record",
          [](const PyModel& p) -> py::object {
            if (!p.file.fit) return py::none();
            return json_loads(axis::format_model_file(p.file))["fit"];
          },
          "What the fit that wrote the file found, as a dict (cost, initial_cost, evaluations, "
          "seconds, converged, termination, warnings, free_parameters, initial_states, "
          "correlation), or None")
      .def(
          "copy", [](const PyModel& p) { return p; }, "An independent copy")
      .def("__repr__", [](const PyModel& p) {
        const auto& s = p.file.model.structure();
        return "<axisid.Model " + std::string(axis::to_string(s.electronic)) + "/" +
               std::string(axis::to_string(s.nonlinearity)) + "/" +
               std::string(axis::to_string(s.mechanics)) + " from " + p.source + ">";
      });

  m.def(
      "load_model",
      [](const std::filesystem::path& path, bool partial) {
        return PyModel{axis::load_model_file(path, partial), path.string()};
      },
      py::arg("path"), py::kw_only(), py::arg("partial") = false,
      "Reads a model file (partial: a fit template). InputError naming the file and key.");
}

}  // namespace axisid::python

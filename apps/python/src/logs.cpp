// Logs: axisid.Log (ident::Experiment), read_log, parse_log_csv, and logs built from numpy
// arrays with the file readers' checks (ident::make_log).
#include <filesystem>
#include <map>

#include "axisid/axis/errors.hpp"
#include "common.hpp"

namespace axisid::python {

namespace {

ident::LogReadOptions read_options(py::handle map, double jitter, bool irregular, double max_abs,
                                   const std::string& name) {
  ident::LogReadOptions ro;
  ro.column_map = column_map(map);
  ro.max_relative_jitter = jitter;
  ro.allow_irregular_sampling = irregular;
  ro.max_abs_value = max_abs;
  ro.experiment_name = name;
  return ro;
}

ident::Experiment make_log(py::handle t, const py::dict& channels, const py::object& units,
                           const std::optional<double>& sample_time, const std::string& source,
                           const py::object& metadata, const py::object& map, double jitter,
                           bool irregular, double max_abs) {
  std::map<std::string, std::string> unit_of;
  if (!units.is_none()) {
    for (auto kv : units.cast<py::dict>()) {
      unit_of[kv.first.cast<std::string>()] = kv.second.cast<std::string>();
    }
  }
  std::vector<ident::LogColumn> cols;
  cols.push_back({"t", unit_of.count("t") ? unit_of["t"] : "", to_vector(t, "t")});
  for (auto kv : channels) {
    const auto name = kv.first.cast<std::string>();
    cols.push_back({name, unit_of.count(name) ? unit_of[name] : "",
                    to_vector(kv.second, "channel '" + name + "'")});
  }
  for (const auto& [name, unit] : unit_of) {
    if (name != "t" && !channels.contains(name)) {
      throw py::value_error("units: no channel '" + name + "'");
    }
  }
  std::vector<std::pair<std::string, std::string>> meta;
  if (!metadata.is_none()) {
    for (auto kv : metadata.cast<py::dict>()) {
      meta.emplace_back(kv.first.cast<std::string>(), py::str(kv.second).cast<std::string>());
    }
  }
  const auto ro = read_options(map, jitter, irregular, max_abs, "");
  return ident::make_log(cols, source, sample_time, meta, ro);
}

}  // namespace

void init_logs(py::module_& m) {
  using ident::Experiment;
  py::class_<Experiment> log(m, "Log", R"doc(
One log (an experiment): a time vector t [s], a nominal sample time Ts [s], named channels with
units (u command, i current, w velocity, q position, q_ref / w_ref references, d disturbance, or
any other name) and metadata. Read one with read_log(), or build one from numpy arrays:

    Log(t, {"u": u, "w": w}, units={"u": "mA", "w": "rad/s"})

with exactly the checks of the file readers (finite values, strictly increasing and regular
time, valid names); a refusal raises InputError naming the source, the column and the index.
Channel values are returned as new float64 arrays.)doc");
  log.def(py::init(&make_log), py::arg("t"), py::arg("channels"), py::kw_only(),
          py::arg("units") = py::none(), py::arg("sample_time") = py::none(),
          py::arg("source") = "<arrays>", py::arg("metadata") = py::none(),
          py::arg("map") = py::none(), py::arg("max_relative_jitter") = 1e-3,
          py::arg("allow_irregular_sampling") = false, py::arg("max_abs_value") = 1e12,
          R"doc(Builds a log from arrays.

t: time instants [s], strictly increasing, regular within max_relative_jitter of the sample time.
channels: dict name -> 1-D array of len(t) (in order); map renames them like read_log's map.
units: dict name -> unit ("mA", "rad/s"; "t" may only be "s"). sample_time: Ts [s] (default:
(t[-1] - t[0]) / (len(t) - 1)). source: the name used in error messages and as the log's name.
metadata: dict key -> value (strings), as a log file's "# key: value" lines.)doc");
  log.def_property_readonly("name", &Experiment::name, "Experiment name (the file stem)")
      .def_property_readonly("source", &Experiment::source, "The file (or source) it came from")
      .def_property_readonly("Ts", &Experiment::Ts, "Nominal sample time [s]")
      .def_property_readonly(
          "t", [](const Experiment& e) { return copy_array(e.t()); }, "Time instants [s]")
      .def_property_readonly("channels", &Experiment::channel_names, "Channel names, in order")
      .def_property_readonly(
          "units",
          [](const Experiment& e) {
            py::dict d;
            for (const auto& c : e.channels()) d[py::str(c.name)] = c.unit;
            return d;
          },
          "dict channel -> unit (empty when unknown)")
      .def_property_readonly(
          "metadata",
          [](const Experiment& e) {
            py::dict d;
            for (const auto& [k, v] : e.metadata()) d[py::str(k)] = v;
            return d;
          },
          "dict key -> value of the log's metadata")
      .def("__len__", &Experiment::size, "Number of samples")
      .def("__contains__", &Experiment::has, py::arg("name"))
      .def(
          "__getitem__",
          [](const Experiment& e, const std::string& name) { return copy_array(e.channel(name)); },
          py::arg("name"),
          "The values of a channel (a new array); InputError naming the log and the channel "
          "when absent")
      .def(
          "unit", [](const Experiment& e, const std::string& n) { return e.unit(n); },
          py::arg("name"), "Unit of a channel")
      .def(
          "set_channel",
          [](Experiment& e, const std::string& name, py::handle values, const std::string& unit) {
            e.set_channel({name, unit, to_vector(values, "channel '" + name + "'")});
          },
          py::arg("name"), py::arg("values"), py::arg("unit") = "",
          "Adds or replaces a channel (len(values) == len(log))")
      .def("remove_channel", &Experiment::remove_channel, py::arg("name"),
           "Removes a channel; False when there was none of that name")
      .def("rename_channel", &Experiment::rename_channel, py::arg("old"), py::arg("new"))
      .def("segment", &Experiment::segment, py::arg("first"), py::arg("count"),
           "Samples first .. first+count-1 as a new Log")
      .def(
          "to_csv", [](const Experiment& e) { return ident::format_log_csv(e); },
          "The log as CSV text (read back bit for bit)")
      .def(
          "save",
          [](const Experiment& e, const std::filesystem::path& path, bool overwrite) {
            py::gil_scoped_release release;
            if (path.extension() == ".mat") {
              ident::write_log_mat(path, e, overwrite);
            } else {
              ident::write_log_csv(path, e, overwrite);
            }
          },
          py::arg("path"), py::arg("overwrite") = false,
          "Writes the log as CSV, or as MATLAB .mat when the name ends in .mat; an existing file "
          "is refused (InputError) unless overwrite")
      .def("__repr__", [](const Experiment& e) {
        std::string names;
        for (const auto& n : e.channel_names()) names += (names.empty() ? "" : ", ") + n;
        return "<axisid.Log '" + e.name() + "': " + std::to_string(e.size()) + " samples, Ts " +
               py::repr(py::float_(e.Ts())).cast<std::string>() + " s, channels " + names + ">";
      });

  m.def(
      "read_log",
      [](const std::filesystem::path& path, py::object map, double jitter, bool irregular,
         double max_abs, const std::string& name) {
        const auto ro = read_options(map, jitter, irregular, max_abs, name);
        py::gil_scoped_release release;
        return ident::read_log(path, ro);
      },
      py::arg("path"), py::kw_only(), py::arg("map") = py::none(),
      py::arg("max_relative_jitter") = 1e-3, py::arg("allow_irregular_sampling") = false,
      py::arg("max_abs_value") = 1e12, py::arg("name") = "",
      R"doc(Reads a log: CSV ("# key: value" lines, a header row, columns by name) or MATLAB .mat.

map: column map, {"u": "vir", "q": "qm"} or "u=vir,q=qm" (canonical name = file column), as the
CLI's --map. max_relative_jitter: accepted deviation of the sampling intervals (relative, default
0.1 %). allow_irregular_sampling: accept any strictly increasing time. max_abs_value: larger
values are refused. name: experiment name (default: the file stem).
Raises InputError (a ValueError) naming the file, line/variable, column and problem.)doc");
  m.def(
      "parse_log_csv",
      [](const std::string& text, const std::string& source, py::object map, double jitter,
         bool irregular, double max_abs, const std::string& name) {
        const auto ro = read_options(map, jitter, irregular, max_abs, name);
        py::gil_scoped_release release;
        return ident::parse_log_csv(text, source, ro);
      },
      py::arg("text"), py::arg("source") = "<string>", py::kw_only(), py::arg("map") = py::none(),
      py::arg("max_relative_jitter") = 1e-3, py::arg("allow_irregular_sampling") = false,
      py::arg("max_abs_value") = 1e12, py::arg("name") = "",
      "Parses CSV log text (as read_log); source names it in error messages");
}

}  // namespace axisid::python

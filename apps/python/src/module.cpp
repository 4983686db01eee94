// The Python module axisid._axisid (re-exported by the package axisid): exceptions, helpers, and
// the registration of every binding. docs/python.md is the guide.
#include <filesystem>
#include <stdexcept>

#include "axisid/axis/errors.hpp"
#include "axisid/ident/log_io.hpp"
#include "axisid/ident/version.hpp"
#include "axisid/report/plot.hpp"
#include "common.hpp"

namespace axisid::python {

namespace {
PyObject* g_input_error = nullptr;
PyObject* g_numerical_error = nullptr;
PyObject* g_plot_error = nullptr;
}  // namespace

py::array_t<double> copy_array(const Eigen::VectorXd& v) {
  py::array_t<double> a(v.size());
  std::copy(v.data(), v.data() + v.size(), a.mutable_data());
  return a;
}

py::array_t<double> view_array(const Eigen::VectorXd& v, py::handle owner) {
  py::array_t<double> a({v.size()}, {static_cast<py::ssize_t>(sizeof(double))}, v.data(), owner);
  py::detail::array_proxy(a.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
  return a;
}

py::array_t<double> copy_matrix(const Eigen::MatrixXd& m) {
  py::array_t<double> a({m.rows(), m.cols()});
  auto r = a.mutable_unchecked<2>();
  for (Eigen::Index i = 0; i < m.rows(); ++i) {
    for (Eigen::Index j = 0; j < m.cols(); ++j) r(i, j) = m(i, j);
  }
  return a;
}

Eigen::VectorXd to_vector(py::handle obj, const std::string& what) {
  py::array_t<double, py::array::c_style | py::array::forcecast> a;
  try {
    a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(obj);
  } catch (const py::error_already_set&) {
  }
  if (!a || a.ndim() != 1) {
    throw py::value_error(what + ": expected a 1-D array of numbers" +
                          (a ? ", got " + std::to_string(a.ndim()) + " dimensions" : ""));
  }
  Eigen::VectorXd v(a.shape(0));
  std::copy(a.data(), a.data() + a.shape(0), v.data());
  return v;
}

std::vector<std::array<double, 3>> to_rows3(py::handle obj, const std::string& what, bool* single) {
  py::array_t<double, py::array::c_style | py::array::forcecast> a;
  try {
    a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(obj);
  } catch (const py::error_already_set&) {
  }
  const bool one = a && a.ndim() == 1 && a.shape(0) == 3;
  if (!a || !(one || (a.ndim() == 2 && a.shape(1) == 3))) {
    throw py::value_error(what + ": expected 3 numbers or an (N, 3) array");
  }
  if (single) *single = one;
  const py::ssize_t n = one ? 1 : a.shape(0);
  std::vector<std::array<double, 3>> rows(static_cast<std::size_t>(n));
  for (py::ssize_t k = 0; k < n; ++k) {
    for (int j = 0; j < 3; ++j) rows[static_cast<std::size_t>(k)][j] = a.data()[3 * k + j];
  }
  return rows;
}

std::vector<ident::ColumnMapping> column_map(py::handle map) {
  std::vector<std::string> items;
  if (map.is_none()) return {};
  if (py::isinstance<py::str>(map)) {
    items.push_back(map.cast<std::string>());
  } else if (py::isinstance<py::dict>(map)) {
    for (auto kv : map.cast<py::dict>()) {
      items.push_back(py::str(kv.first).cast<std::string>() + "=" +
                      py::str(kv.second).cast<std::string>());
    }
  } else {
    items = map.cast<std::vector<std::string>>();
  }
  return ident::parse_column_map(items);
}

ident::Experiment log_argument(py::handle log, py::handle map) {
  if (py::isinstance<ident::Experiment>(log)) {
    if (!map.is_none()) throw py::value_error("map applies to logs given as paths, not to a Log");
    return log.cast<ident::Experiment>();
  }
  ident::LogReadOptions ro;
  ro.column_map = column_map(map);
  const auto path = log.cast<std::filesystem::path>();
  py::gil_scoped_release release;
  return ident::read_log(path, ro);
}

PyModel model_argument(py::handle model, bool partial) {
  if (py::isinstance<PyModel>(model)) return model.cast<PyModel>();
  const auto path = model.cast<std::filesystem::path>();
  return {axis::load_model_file(path, partial), path.string()};
}

py::object json_loads(const std::string& text) {
  return py::module_::import("json").attr("loads")(text);
}

std::string json_dumps(py::handle obj) {
  return py::module_::import("json").attr("dumps")(obj).cast<std::string>();
}

}  // namespace axisid::python

PYBIND11_MODULE(_axisid, m) {
  using namespace axisid::python;
  m.doc() =
      "axisid: system identification and axis dynamics of a dental-implant robot wrist "
      "(bindings of libaxis and libident; guide: docs/python.md)";
  m.attr("__version__") = axisid::version();
  // Every libmatio problem reaches Python as an InputError: libmatio's own printing to stderr is
  // switched off (process-wide, libmatio's log function; docs/python.md).
  axisid::ident::set_matio_messages_quiet(true);

  // Bad input data (a file's or an array's content): a ValueError, with the library's one-line
  // message naming the source, the location and the problem.
  static py::exception<axisid::InputError> input_error(m, "InputError", PyExc_ValueError);
  input_error.doc() =
      "Bad input data (a file's, a dict's or an array's content): the message names the source "
      "(file), the location (line, column, key or index) and the problem; the three are also "
      "the attributes source, location and problem. A ValueError.";
  static py::exception<axisid::NumericalError> numerical_error(m, "NumericalError",
                                                               PyExc_RuntimeError);
  numerical_error.doc() =
      "A numerical failure: a diverging simulation, an integrator or solver "
      "error. A RuntimeError.";
  static py::exception<axisid::report::PlotError> plot_error(m, "PlotError", PyExc_RuntimeError);
  plot_error.doc() = "gnuplot is missing or failed while writing a figure. A RuntimeError.";
  g_input_error = input_error.ptr();
  g_numerical_error = numerical_error.ptr();
  g_plot_error = plot_error.ptr();
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const axisid::InputError& e) {
      py::object exc = py::reinterpret_borrow<py::object>(g_input_error)(e.what());
      exc.attr("source") = e.source();
      exc.attr("location") = e.location();
      exc.attr("problem") = e.problem();
      PyErr_SetObject(g_input_error, exc.ptr());
    } catch (const axisid::NumericalError& e) {
      PyErr_SetString(g_numerical_error, e.what());
    } catch (const axisid::report::PlotError& e) {
      PyErr_SetString(g_plot_error, e.what());
    }
  });

  init_logs(m);
  init_model(m);
  init_simulate(m);
  init_fit(m);
  init_validate(m);
  init_wrist(m);
}

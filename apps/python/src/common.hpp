// Shared helpers of the Python bindings (apps/python): numpy conversions, the model and log
// holders, and the option parsers the bindings share. Bindings only: every computation is a
// library call (libaxis, libident).
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <Eigen/Core>

#include <array>
#include <optional>
#include <string>
#include <vector>

#include "axisid/axis/enum_names.hpp"
#include "axisid/axis/model_file.hpp"
#include "axisid/ident/dataset.hpp"
#include "axisid/ident/log_io.hpp"

namespace py = pybind11;

namespace axisid::python {

/// A model file and the name it came from (a path, "<dict>", "<string>"), for messages.
struct PyModel {
  axis::ModelFile file;
  std::string source;
};

/// A new float64 numpy array holding a copy of v.
py::array_t<double> copy_array(const Eigen::VectorXd& v);
/// A read-only numpy view of v; `owner` (the Python object holding v) is kept alive by it.
py::array_t<double> view_array(const Eigen::VectorXd& v, py::handle owner);
/// A new (rows, cols) float64 array (C order) copied from m.
py::array_t<double> copy_matrix(const Eigen::MatrixXd& m);
/// A 1-D sequence of numbers as an Eigen vector; ValueError naming `what` otherwise.
Eigen::VectorXd to_vector(py::handle obj, const std::string& what);
/// An (N, 3) array (or one row of 3) as rows; ValueError naming `what` otherwise.
std::vector<std::array<double, 3>> to_rows3(py::handle obj, const std::string& what,
                                            bool* single = nullptr);

/// A column map given as a dict {"u": "vir"}, a string "u=vir,q=qm", a list of such strings or
/// None, as parsed by ident::parse_column_map (std::invalid_argument -> ValueError).
std::vector<ident::ColumnMapping> column_map(py::handle map);

/// A Log argument that may also be a path (read with `map`).
ident::Experiment log_argument(py::handle log, py::handle map);
/// A Model argument that may also be a path (loaded, partial for fit templates).
PyModel model_argument(py::handle model, bool partial);

/// The Python object of the json module's loads/dumps.
py::object json_loads(const std::string& text);
std::string json_dumps(py::handle obj);

void init_logs(py::module_& m);
void init_model(py::module_& m);
void init_simulate(py::module_& m);
void init_fit(py::module_& m);
void init_validate(py::module_& m);
void init_wrist(py::module_& m);

/// E's names for a docstring, from its table: "'cvode' | 'odeint' | 'exact'".
template <NamedEnum E>
std::string quoted_names() {
  return "'" + enum_names_list<E>("' | '") + "'";
}

}  // namespace axisid::python

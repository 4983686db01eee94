// The HTML report of a fit: parameter table with uncertainty, correlations, stages, and for
// every log the validation of the fitted model on it (libident's validate_fitted_logs and
// add_validation_sections: metrics, residual tests, measured against simulated figures).
#pragma once

#include <filesystem>
#include <string>

#include "axisid/axis/model_file.hpp"
#include "axisid/ident/dataset.hpp"
#include "axisid/ident/fit.hpp"

namespace axisid::app {

/// Writes DIR/index.html and its figures. `model_label` (the model file written) is shown on
/// the page. @throws axisid::InputError when index.html exists and !overwrite (before any
/// figure is drawn), report::PlotError when gnuplot is missing or fails.
void write_fit_report(const std::filesystem::path& dir, const axis::ModelFile& model,
                      const std::string& model_label, const ident::FitResult& result,
                      const ident::DataSet& data, bool overwrite);

}  // namespace axisid::app

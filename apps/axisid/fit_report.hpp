// The HTML report of a fit: parameter table with uncertainty, correlations, stages, and for
// every log the measured channels against the fitted model's simulation.
#pragma once

#include <filesystem>

#include "axisid/axis/model_file.hpp"
#include "axisid/ident/dataset.hpp"
#include "axisid/ident/fit.hpp"

namespace axisid::app {

void write_fit_report(const std::filesystem::path& dir, const axis::ModelFile& model,
                      const ident::FitResult& result, const ident::DataSet& data, bool overwrite);

}  // namespace axisid::app

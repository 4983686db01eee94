/// @file
/// The report of a model comparison (docs/validation.md, "Comparing models"): the table and the
/// figures of an axisid::ident::ModelComparison.
#pragma once

#include <filesystem>

#include "axisid/ident/compare.hpp"
#include "axisid/report/validation_report.hpp"

namespace axisid::report {

/// Writes DIR/index.html with the comparison table (per model: parameters, AIC, BIC, FPE; per
/// log and channel: fit %, relerr %, RMSE) and, per log and channel, one figure `<k>_<log>_<ch>`
/// with the measured trace first (wide, light), every model over it (thin, dark) and every
/// model's residual in a panel below. @return the path of index.html.
/// @throws as write_validation_report() (axisid/report/validation_report.hpp).
std::filesystem::path write_comparison_report(const std::filesystem::path& dir,
                                              const ident::ModelComparison& comparison,
                                              const ValidationReportOptions& options = {});

}  // namespace axisid::report

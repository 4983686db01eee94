#include "fit_report.hpp"

#include <fmt/format.h>
#include <cmath>

#include "axisid/axis/errors.hpp"
#include "axisid/ident/validation.hpp"
#include "axisid/report/report.hpp"
#include "axisid/report/validation_report.hpp"

namespace axisid::app {

void write_fit_report(const std::filesystem::path& dir, const axis::ModelFile& mf,
                      const std::string& model_label, const ident::FitResult& r,
                      const ident::DataSet& data, bool overwrite) {
  if (!overwrite && std::filesystem::exists(dir / "index.html")) {
    throw InputError((dir / "index.html").string(), "",
                     "output exists; pass --force to overwrite it");
  }
  report::HtmlReport rep("axisid fit report");
  rep.add_section("Summary");
  rep.add_paragraph(r.summary.brief_report());
  for (const auto& w : r.summary.warnings) rep.add_paragraph(w);
  std::vector<std::vector<std::string>> stage_rows;
  for (const auto& s : r.summary.stages) {
    stage_rows.push_back(
        {std::string(ident::to_string(s.stage)), fmt::format("{}", fmt::join(s.parameters, ", ")),
         fmt::format("{:.4g}", s.initial_cost), fmt::format("{:.4g}", s.final_cost),
         fmt::format("{} ({} Jacobians)", s.evaluations, s.jacobian_evaluations),
         std::to_string(s.iterations), fmt::format("{:.3f}", s.seconds),
         std::string(ident::to_string(s.termination)), std::string(ident::to_string(s.search))});
  }
  rep.add_table("Stages (cost: weighted sum of squared normalised residuals)",
                {"stage", "parameters", "initial cost", "final cost", "simulations", "iterations",
                 "s", "termination", "global search"},
                stage_rows);
  // The solver's words and the search decision are sentences: below the table, one per stage.
  for (const auto& s : r.summary.stages) {
    rep.add_paragraph(fmt::format(
        "{} stage. Solver: {}. Global search: {}.", ident::to_string(s.stage),
        s.solver_message.ends_with('.') ? s.solver_message.substr(0, s.solver_message.size() - 1)
                                        : s.solver_message,
        s.decision));
  }
  std::vector<report::ParameterRow> rows;
  for (const auto& p : r.parameters) {
    report::ParameterRow row;
    row.name = p.name;
    row.unit = p.unit;
    row.value = p.value;
    row.fixed = p.fixed;
    if (!p.fixed) {
      row.std = p.std_error;
      row.ci_low = p.ci_low;
      row.ci_high = p.ci_high;
    }
    rows.push_back(row);
  }
  rep.add_section("Parameters");
  rep.add_parameter_table(
      "Estimates with standard errors and 95 % intervals (from the Jacobian "
      "at the optimum, residuals assumed white)",
      rows);
  if (r.correlation.rows() > 1) {
    std::vector<std::string> header{""};
    for (const auto& n : r.free_names) header.push_back(n);
    std::vector<std::vector<std::string>> crow;
    for (Eigen::Index a = 0; a < r.correlation.rows(); ++a) {
      std::vector<std::string> row{r.free_names[a]};
      for (Eigen::Index b = 0; b < r.correlation.cols(); ++b)
        // Rounded first, so that a tiny negative value reads 0.000, not -0.000.
        row.push_back(fmt::format("{:.3f}", std::round(r.correlation(a, b) * 1e3) / 1e3 + 0.0));
      crow.push_back(row);
    }
    rep.add_table("Correlation of the estimates", header, crow);
  }

  // The fitted model on its own logs: the validation report's sections (libident).
  rep.add_section("Model against the fitted logs");
  rep.add_paragraph(
      "Every log simulated with the fitted model from the initial state the fit used for it: "
      "closed loop (the model's controller on the logged reference) when the log has the "
      "reference, otherwise open loop on the logged command.");
  const auto results = ident::validate_fitted_logs(mf, data, r.initial_states);
  if (!results.empty()) {
    report::ValidationReportOptions vo;
    vo.model_label = model_label;
    vo.overwrite = overwrite;
    report::add_validation_sections(rep, dir, results, vo);
  }
  rep.write(dir, overwrite);
}

}  // namespace axisid::app

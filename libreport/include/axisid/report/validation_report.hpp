/// @file
/// The HTML report of a validation (docs/validation.md, "Report"): the page and figures of what
/// axisid::ident::validate_model() computed, or the same sections appended to another page (the
/// fit report). With the libident-typed pieces of the figures and pages: plot_correlation() of an
/// ident::CorrelationResult, add_metrics_table() of ident::ChannelMetrics (axisid::report; the
/// figures and the page builder themselves are axisid::figures, without libident).
#pragma once

#include <Eigen/Core>

#include <filesystem>
#include <string>
#include <vector>

#include "axisid/ident/validation.hpp"
#include "axisid/report/report.hpp"

namespace axisid::report {

/// plot_correlation() (axisid/report/plot.hpp) of a residual test: its lags, values and bound.
FigureFiles plot_correlation(const std::filesystem::path& stem,
                             const ident::CorrelationResult& result, const FigureOptions& options);

/// A table of channel metrics on `page`: channel, fit %, relerr %, RMSE, max |error|, unit,
/// samples (a NaN metric is shown as a dash).
void add_metrics_table(HtmlReport& page, const std::string& caption,
                       const std::vector<ident::ChannelMetrics>& rows);

/// Layout of write_validation_report().
struct ValidationReportOptions {
  std::string title = "axisid validation report";
  std::string model_label;  ///< e.g. the model file's path, shown on the page
  bool overwrite = false;   ///< replace an existing index.html and figures
  int width_px = 960;       ///< figure size, 100..10000
  int height_px = 480;      ///< 100..10000
  /// Curves longer than this are reduced, per bucket of samples, to their minimum and maximum
  /// (the envelope is kept exactly, the files stay small). Default 4000; >= 100.
  Eigen::Index max_plot_points = 4000;
  /// Empty when valid, else the problem naming the field.
  std::string check() const;
};

/// Writes DIR/index.html (an HtmlReport titled `options.title`, holding what
/// add_validation_sections() adds: model, criterion and initial-state notes, metrics and
/// residual-test tables per log) and the figures, each as SVG and PNG, named
/// `<k>_<experiment>_<figure>`: velocity measured vs model (paper Fig. 11), position (Fig. 12),
/// command u measured vs simulated (closed loop), residual, its autocorrelation and its
/// cross-correlation with the input per channel, the velocity-current signature (Fig. 9) when
/// the log has i, and the current step (Fig. 10) for a fast current-loop log (u and i,
/// Ts <= 2e-4 s). @return the path of index.html.
/// @throws axisid::InputError when index.html exists and !overwrite, PlotError when gnuplot is
/// missing or fails, std::invalid_argument when `results` is empty or options.check() fails.
std::filesystem::path write_validation_report(const std::filesystem::path& dir,
                                              const std::vector<ident::ValidationResult>& results,
                                              const ValidationReportOptions& options = {});

/// The content of write_validation_report() appended to `page`, for a report with sections of
/// its own (the fit report): a paragraph on the model (`options.model_label`), the criterion and
/// the metrics, then per result a section with its notes, tables and figures. The figures are
/// written into `dir` (created when missing; replaced only when `options.overwrite`); `page`
/// is not written. `options.title` is not used.
/// @throws std::invalid_argument when `results` is empty or options.check() fails,
/// axisid::InputError when the folder cannot be created or a figure exists and !overwrite,
/// PlotError when gnuplot is missing or fails.
void add_validation_sections(HtmlReport& page, const std::filesystem::path& dir,
                             const std::vector<ident::ValidationResult>& results,
                             const ValidationReportOptions& options = {});

}  // namespace axisid::report

/// @file
/// An HTML report: title, sections, paragraphs, tables (parameters, any) and figures, written
/// atomically to DIR/index.html. The figures must lie in DIR (or below it) so that the folder is
/// self-contained; they are referenced by relative paths. Part of axisid::figures, which knows
/// nothing of libident (the table of ident::ChannelMetrics is add_metrics_table() of
/// axisid/report/validation_report.hpp).
#pragma once

#include <filesystem>
#include <limits>
#include <string>
#include <vector>

#include "axisid/report/plot.hpp"

namespace axisid::report {

/// One row of a parameter table. NaN std or interval means "not estimated" (shown as a dash).
struct ParameterRow {
  std::string name;
  std::string unit;
  double value = 0.0;
  double std = std::numeric_limits<double>::quiet_NaN();      ///< standard error
  double ci_low = std::numeric_limits<double>::quiet_NaN();   ///< 95 % interval, low end
  double ci_high = std::numeric_limits<double>::quiet_NaN();  ///< 95 % interval, high end
  bool fixed = false;                                         ///< held fixed in the fit
};

/// Builder of a self-contained HTML page. Text is escaped; nothing is printed.
class HtmlReport {
 public:
  explicit HtmlReport(std::string title);

  void add_section(const std::string& heading);
  void add_paragraph(const std::string& text);
  /// Name, unit, value, std, 95 % interval, fixed flag.
  void add_parameter_table(const std::string& caption, const std::vector<ParameterRow>& rows);
  /// Any table of text cells. @throws std::invalid_argument when a row's width differs.
  void add_table(const std::string& caption, const std::vector<std::string>& header,
                 const std::vector<std::vector<std::string>>& rows);
  /// A table whose header is text but whose cells are HTML, inserted as they are: the caller
  /// escapes text with html_escape() (numbers: html_number()). @throws std::invalid_argument
  /// when a row's width differs.
  void add_html_table(const std::string& caption, const std::vector<std::string>& header,
                      const std::vector<std::vector<std::string>>& html_rows);
  /// A figure (its SVG shown, its PNG linked).
  void add_figure(const FigureFiles& figure, const std::string& caption);

  /// The page, with figure paths relative to `dir`.
  /// @throws std::invalid_argument when a figure is not inside `dir`.
  std::string html(const std::filesystem::path& dir) const;
  /// Writes DIR/index.html atomically (creating DIR) and returns its path.
  /// @throws axisid::InputError when a figure file is missing, or index.html exists and
  /// `overwrite` is false.
  std::filesystem::path write(const std::filesystem::path& dir, bool overwrite) const;

  const std::vector<FigureFiles>& figures() const noexcept { return figures_; }

 private:
  struct Block {
    enum class Kind { section, paragraph, raw, figure } kind;
    std::string text;
    std::size_t figure = 0;
    std::string caption;
  };
  std::string title_;
  std::vector<Block> blocks_;
  std::vector<FigureFiles> figures_;
};

/// Escapes &, <, >, " and ' for HTML text and attributes.
std::string html_escape(const std::string& text);

/// A number for a table cell, by `printf_format` (a printf conversion of one double, e.g.
/// "%.6g"); NaN (not estimated, not available) is an en dash (&ndash;).
std::string html_number(double v, const char* printf_format = "%.6g");

}  // namespace axisid::report

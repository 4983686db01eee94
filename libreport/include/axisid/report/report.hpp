/// @file
/// An HTML report: title, sections, paragraphs, tables (parameters, metrics, any) and figures,
/// written atomically to DIR/index.html. The figures must lie in DIR (or below it) so that the
/// folder is self-contained; they are referenced by relative paths.
#pragma once

#include <filesystem>
#include <limits>
#include <string>
#include <vector>

#include "axisid/ident/metrics.hpp"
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
  bool fixed = false;  ///< held fixed in the fit
};

/// Builder of a self-contained HTML page. Text is escaped; nothing is printed.
class HtmlReport {
 public:
  explicit HtmlReport(std::string title);

  void add_section(const std::string& heading);
  void add_paragraph(const std::string& text);
  /// Name, unit, value, std, 95 % interval, fixed flag.
  void add_parameter_table(const std::string& caption, const std::vector<ParameterRow>& rows);
  /// Channel, fit %, relerr %, RMSE, max |error|, samples.
  void add_metrics_table(const std::string& caption, const std::vector<ident::ChannelMetrics>& rows);
  /// Any table of text cells. @throws std::invalid_argument when a row's width differs.
  void add_table(const std::string& caption, const std::vector<std::string>& header,
                 const std::vector<std::vector<std::string>>& rows);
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

}  // namespace axisid::report

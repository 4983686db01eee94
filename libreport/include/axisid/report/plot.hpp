/// @file
/// Figures through gnuplot, run as an external program (no shell) on a generated script and data
/// file in a private temporary folder. Every figure is written as STEM.svg and STEM.png (pngcairo
/// when gnuplot has it, else png), or only one of them (FigureOptions::formats), each installed
/// atomically. Titles and labels are passed to gnuplot as literal text (quotes are safe); a line
/// break in them starts a new line.
#pragma once

#include <Eigen/Core>

#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

namespace axisid::report {

/// gnuplot missing or failing. The message says what to install or what gnuplot reported.
class PlotError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// One curve of a figure.
struct Curve {
  std::string title;    ///< legend entry
  Eigen::VectorXd x;    ///< abscissa (time in s, or a signal for an XY plot)
  Eigen::VectorXd y;    ///< ordinate, same length as x
  bool points = false;  ///< draw points instead of lines
  /// Line or point colour "#rrggbb"; empty: gnuplot's next colour.
  std::string colour{};
  /// Line width (points: point size is 0.3 times it); 0: the default 1.5.
  double line_width = 0.0;
  bool dashed = false;  ///< dashed line (e.g. a set-point drawn in its joint's colour)
};

/// Colours of overlays: the measured trace wide and light, drawn first, so that a model on top
/// of it (thin and dark) leaves it visible even at a 99.9 % fit.
inline constexpr const char* kMeasuredColour = "#a6c8e6";
inline constexpr double kMeasuredWidth = 6.0;
/// Colours of model traces, in order (the first is the single model of a validation): the
/// Okabe-Ito palette (colour-blind safe), without its sky blue and yellow: vermillion, black,
/// bluish green, reddish purple, orange, blue. Each differs from the others in hue or lightness
/// (the first two, drawn by every comparison of two models, in both) and from the light-blue
/// measured trace; a 7th model reuses the colours dashed.
inline constexpr const char* kModelColours[] = {"#d55e00", "#000000", "#009e73",
                                                "#cc79a7", "#e69f00", "#0072b2"};
inline constexpr double kModelWidth = 1.2;

/// Which files a figure writes.
enum class FigureFormats {
  svg_and_png,  ///< STEM.svg and STEM.png (default; what HtmlReport::add_figure needs)
  svg,          ///< STEM.svg only
  png,          ///< STEM.png only
};

/// Layout of a figure. Defaults: 960 x 540 px, SVG and PNG, existing files replaced.
struct FigureOptions {
  std::string title;
  std::string xlabel;
  std::string ylabel;
  int width_px = 960;     ///< 100..10000
  int height_px = 540;    ///< 100..10000
  bool overwrite = true;  ///< replace existing STEM.svg / STEM.png
  FigureFormats formats = FigureFormats::svg_and_png;
  /// Empty when valid, else the problem naming the field.
  std::string check() const;
};

/// The files of a figure; a format that was not written (FigureOptions::formats) has an empty
/// path.
struct FigureFiles {
  std::filesystem::path svg;
  std::filesystem::path png;
};

/// Curve of y(x) reduced to at most about `max_points` points: per bucket of consecutive samples
/// its minimum and maximum, in order (the envelope and every peak survive); unchanged when it
/// has no more points than that.
Curve envelope_curve(std::string title, const Eigen::VectorXd& x, const Eigen::VectorXd& y,
                     Eigen::Index max_points);

/// True when a `gnuplot` program is found on PATH and runs.
bool gnuplot_available();

/// Several curves against a common kind of abscissa (e.g. measured and model velocity against
/// time, the paper's Fig. 11/12). @param stem output path without extension.
/// @throws std::invalid_argument on empty or mismatched curves, PlotError when gnuplot is
/// missing or fails, axisid::InputError when an output exists and overwrite is false.
FigureFiles plot_time_series(const std::filesystem::path& stem, const std::vector<Curve>& curves,
                             const FigureOptions& options);

/// An overlay of `curves` (upper panel, about two thirds of the height) over a residual panel
/// (`residuals`, e.g. measured - model for each model) on the same abscissa range, labelled
/// `residual_ylabel`; a zero line is drawn in the residual panel. Same throws as
/// plot_time_series (also for empty or mismatched residuals).
FigureFiles plot_with_residuals(const std::filesystem::path& stem, const std::vector<Curve>& curves,
                                const std::vector<Curve>& residuals, const FigureOptions& options,
                                const std::string& residual_ylabel);

/// XY signature plot (e.g. velocity against current, the paper's Fig. 9): every curve is drawn
/// as points. Same throws as plot_time_series.
FigureFiles plot_xy(const std::filesystem::path& stem, const std::vector<Curve>& curves,
                    const FigureOptions& options);

/// A correlation sequence as impulses, `values[k]` at lag `lags[k]` (ascending), with its
/// +-`bound` lines (residual whiteness). The overload taking an ident::CorrelationResult is in
/// axisid/report/validation_report.hpp. @throws std::invalid_argument when `lags` is empty or
/// `values` has another length; otherwise as plot_time_series.
FigureFiles plot_correlation(const std::filesystem::path& stem, const Eigen::VectorXi& lags,
                             const Eigen::VectorXd& values, double bound,
                             const FigureOptions& options);

/// Layout of a heat map beyond FigureOptions.
struct HeatmapOptions {
  std::string zlabel;       ///< title of the colour bar (none when empty)
  bool equal_axes = false;  ///< one unit of x as long as one unit of y (gnuplot `size ratio -1`)
  bool reverse_y = false;   ///< y grows downwards (e.g. a tilt measured from the pole)
  /// Colour of the cells whose z is NaN (e.g. directions that cannot be reached), "#rrggbb".
  /// The colour bar spans the finite values only.
  std::string nan_colour = "#cccccc";
  /// Vertical and horizontal lines drawn over the map (e.g. joint limits), in the units of x
  /// and y; values outside the map's range are ignored. Labelled `marks_title` in the key.
  std::vector<double> x_marks, y_marks;
  std::string marks_title = "joint limits";
  /// Empty when valid (nan_colour is #rrggbb), else the problem naming the field.
  std::string check() const;
};

/// Heat map of z(i, j) at (x(i), y(j)) (z has x.size() rows and y.size() columns, x and y
/// evenly spaced, each cell centred on its point), e.g. an error map over two joint angles.
/// The axes span [min x, max x] and [min y, max y]; NaN cells are drawn in
/// `heatmap.nan_colour` (a rainbow palette colours the others).
/// @throws std::invalid_argument when x or y has fewer than 2 values, z's shape differs, z
/// holds an infinity or heatmap.check() fails (nan_colour not #rrggbb); otherwise as
/// plot_time_series.
FigureFiles plot_heatmap(const std::filesystem::path& stem, const Eigen::VectorXd& x,
                         const Eigen::VectorXd& y, const Eigen::MatrixXd& z,
                         const FigureOptions& options, const HeatmapOptions& heatmap);

/// plot_heatmap() with the default HeatmapOptions and the colour bar titled `zlabel`.
FigureFiles plot_heatmap(const std::filesystem::path& stem, const Eigen::VectorXd& x,
                         const Eigen::VectorXd& y, const Eigen::MatrixXd& z,
                         const FigureOptions& options, const std::string& zlabel = "");

}  // namespace axisid::report

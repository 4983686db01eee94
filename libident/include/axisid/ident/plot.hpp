/// @file
/// Figures through gnuplot, run as an external program (no shell) on a generated script and data
/// file in a private temporary folder. Every figure is written as STEM.svg and STEM.png (pngcairo
/// when gnuplot has it, else png), each installed atomically.
#pragma once

#include <Eigen/Core>

#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "axisid/ident/residual_analysis.hpp"

namespace axisid::ident {

/// gnuplot missing or failing. The message says what to install or what gnuplot reported.
class PlotError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// One curve of a figure.
struct Curve {
  std::string title;  ///< legend entry
  Eigen::VectorXd x;  ///< abscissa (time in s, or a signal for an XY plot)
  Eigen::VectorXd y;  ///< ordinate, same length as x
  bool points = false;  ///< draw points instead of lines
};

/// Layout of a figure. Defaults: 960 x 540 px, existing files replaced.
struct FigureOptions {
  std::string title;
  std::string xlabel;
  std::string ylabel;
  int width_px = 960;   ///< 100..10000
  int height_px = 540;  ///< 100..10000
  bool overwrite = true;  ///< replace existing STEM.svg / STEM.png
};

/// The two files of a figure.
struct FigureFiles {
  std::filesystem::path svg;
  std::filesystem::path png;
};

/// True when a `gnuplot` program is found on PATH and runs.
bool gnuplot_available();

/// Several curves against a common kind of abscissa (e.g. measured and model velocity against
/// time, the paper's Fig. 11/12). @param stem output path without extension.
/// @throws std::invalid_argument on empty or mismatched curves, PlotError when gnuplot is
/// missing or fails, axisid::InputError when an output exists and overwrite is false.
FigureFiles plot_time_series(const std::filesystem::path& stem, const std::vector<Curve>& curves,
                             const FigureOptions& options);

/// XY signature plot (e.g. velocity against current, the paper's Fig. 9): every curve is drawn
/// as points. Same throws as plot_time_series.
FigureFiles plot_xy(const std::filesystem::path& stem, const std::vector<Curve>& curves,
                    const FigureOptions& options);

/// A correlation sequence as impulses with its +- bound lines (residual whiteness, Fig. of
/// residual analysis). Same throws as plot_time_series.
FigureFiles plot_correlation(const std::filesystem::path& stem, const CorrelationResult& result,
                             const FigureOptions& options);

/// Heat map of z(i, j) at (x(i), y(j)) (z has x.size() rows and y.size() columns), e.g. an
/// error map over two joint angles; `zlabel` titles the colour bar. Same throws as
/// plot_time_series.
FigureFiles plot_heatmap(const std::filesystem::path& stem, const Eigen::VectorXd& x,
                         const Eigen::VectorXd& y, const Eigen::MatrixXd& z,
                         const FigureOptions& options, const std::string& zlabel = "");

}  // namespace axisid::ident

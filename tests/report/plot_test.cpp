// Tests of libreport/src/plot.cpp: gnuplot figures as SVG and PNG.
#include "axisid/report/plot.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <set>
#include <string>

#include "axisid/axis/errors.hpp"
#include "test_support.hpp"

namespace {

using namespace axisid::report;
namespace at = axisid::testing;
namespace fs = std::filesystem;

#define SKIP_WITHOUT_GNUPLOT() \
  if (!gnuplot_available()) GTEST_SKIP() << "gnuplot not installed"

void expect_figure(const FigureFiles& f, const std::vector<std::string>& titles) {
  ASSERT_TRUE(fs::exists(f.svg)) << f.svg;
  ASSERT_TRUE(fs::exists(f.png)) << f.png;
  EXPECT_GT(fs::file_size(f.png), 1000u);
  const std::string png = at::read_text(f.png);
  EXPECT_EQ(png.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  const std::string svg = at::read_text(f.svg);
  EXPECT_NE(svg.find("<svg"), std::string::npos);
  EXPECT_NE(svg.find("</svg>"), std::string::npos);
  for (const auto& t : titles) EXPECT_NE(svg.find(t), std::string::npos) << t;
}

Curve sine(const std::string& title, double phase) {
  Curve c{title, Eigen::VectorXd::LinSpaced(500, 0.0, 0.499), {}, false};
  c.y = (2 * M_PI * 3.0 * c.x.array() + phase).sin();
  return c;
}

TEST(Plot, TimeSeriesWritesSvgAndPngWithTheCurveTitles) {
  SKIP_WITHOUT_GNUPLOT();
  const auto dir = at::temp_dir("plot-ts");
  FigureOptions o;
  o.title = "Velocity, measured vs model";
  o.xlabel = "t (s)";
  o.ylabel = "w (m/s)";
  const auto f =
      plot_time_series(dir / "velocity", {sine("w measured", 0), sine("w_model", 0.1)}, o);
  EXPECT_EQ(f.svg, dir / "velocity.svg");
  expect_figure(f, {"w measured", "w_model", "Velocity, measured vs model", "t (s)"});
  // No temporary file is left beside the outputs.
  int files = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir)) ++files;
  EXPECT_EQ(files, 2);
  o.overwrite = false;
  EXPECT_THROW(plot_time_series(dir / "velocity", {sine("a", 0)}, o), axisid::InputError);
  fs::remove_all(dir);
}

TEST(Plot, XySignatureCorrelationAndHeatmap) {
  SKIP_WITHOUT_GNUPLOT();
  const auto dir = at::temp_dir("plot-kinds");
  FigureOptions o;
  o.title = "Signature";
  Curve sig{"w vs i", Eigen::VectorXd::LinSpaced(200, -1, 1), {}, true};
  sig.y = sig.x.array().cube();
  expect_figure(plot_xy(dir / "signature", {sig}, o), {"w vs i"});

  const Eigen::VectorXi lags = Eigen::VectorXi::LinSpaced(11, 0, 10);
  Eigen::VectorXd values = Eigen::VectorXd::Zero(11);
  values[0] = 1.0;
  values[3] = 0.2;
  o.title = "Residual autocorrelation";
  expect_figure(plot_correlation(dir / "whiteness", lags, values, 0.05, o),
                {"99 % bound +-0.05", "correlation"});
  EXPECT_THROW(plot_correlation(dir / "bad", lags, values.head(10), 0.05, o),
               std::invalid_argument);
  EXPECT_THROW(plot_correlation(dir / "bad", Eigen::VectorXi(), Eigen::VectorXd(), 0.05, o),
               std::invalid_argument);

  const Eigen::VectorXd x = Eigen::VectorXd::LinSpaced(20, -180, 180);
  const Eigen::VectorXd y = Eigen::VectorXd::LinSpaced(15, -90, 90);
  Eigen::MatrixXd z(20, 15);
  for (int i = 0; i < 20; ++i)
    for (int j = 0; j < 15; ++j) z(i, j) = std::hypot(x[i], y[j]) / 100.0;
  o.title = "Tip error map";
  expect_figure(plot_heatmap(dir / "map", x, y, z, o, "error (mm)"), {"Tip error map"});
  EXPECT_THROW(plot_heatmap(dir / "bad", x, y, z.transpose(), o), std::invalid_argument);
  fs::remove_all(dir);
}

TEST(Plot, HeatmapDrawsNanCellsInTheirOwnColourWithTheOptionsLayout) {
  SKIP_WITHOUT_GNUPLOT();
  const auto dir = at::temp_dir("plot-heatmap");
  const Eigen::VectorXd x = Eigen::VectorXd::LinSpaced(24, -180, 180);
  const Eigen::VectorXd y = Eigen::VectorXd::LinSpaced(13, 0, 180);
  Eigen::MatrixXd z(24, 13);
  for (int i = 0; i < 24; ++i)
    for (int j = 0; j < 13; ++j) z(i, j) = j > 9 ? std::nan("") : 100.0 + i + j;
  FigureOptions o;
  o.title = "Reachable axes\nsecond line";
  HeatmapOptions h;
  h.zlabel = "feasible theta4 (deg)";
  h.reverse_y = true;
  h.equal_axes = true;
  h.nan_colour = "#c0c0c0";
  const auto f = plot_heatmap(dir / "ws", x, y, z, o, h);
  expect_figure(f, {"Reachable axes", "second line", "feasible theta4 (deg)"});
  // The two title lines are two text elements, not one joined line.
  EXPECT_EQ(at::read_text(f.svg).find("Reachable axes second line"), std::string::npos);
  h.nan_colour = "grey";
  EXPECT_THROW(plot_heatmap(dir / "bad", x, y, z, o, h), std::invalid_argument);
  h.nan_colour = "#cccccc";
  z(0, 0) = INFINITY;
  EXPECT_THROW(plot_heatmap(dir / "bad", x, y, z, o, h), std::invalid_argument);
  fs::remove_all(dir);
}

TEST(Plot, AFigureCanBeWrittenInOneFormatOnly) {
  SKIP_WITHOUT_GNUPLOT();
  const auto dir = at::temp_dir("plot-formats");
  FigureOptions o;
  o.formats = FigureFormats::png;
  auto f = plot_time_series(dir / "a", {sine("a", 0)}, o);
  EXPECT_TRUE(f.svg.empty());
  EXPECT_EQ(f.png, dir / "a.png");
  o.formats = FigureFormats::svg;
  f = plot_time_series(dir / "b", {sine("b", 0)}, o);
  EXPECT_TRUE(f.png.empty());
  EXPECT_EQ(f.svg, dir / "b.svg");
  std::set<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.insert(e.path().filename().string());
  EXPECT_EQ(names, (std::set<std::string>{"a.png", "b.svg"}));
  EXPECT_EQ(at::read_text(dir / "a.png").substr(0, 4), "\x89PNG");
  // Only the file asked for is checked against overwriting.
  o.overwrite = false;
  o.formats = FigureFormats::png;
  EXPECT_NO_THROW(plot_time_series(dir / "b", {sine("b", 0)}, o));
  EXPECT_THROW(plot_time_series(dir / "a", {sine("a", 0)}, o), axisid::InputError);
  fs::remove_all(dir);
}

TEST(Plot, TitlesWithQuotesAndPathsWithSpacesAreSafe) {
  SKIP_WITHOUT_GNUPLOT();
  const auto dir = at::temp_dir("plot quote's dir");
  FigureOptions o;
  o.title = "it's \"quoted\"; system('false')";
  const auto f = plot_time_series(dir / "a b", {sine("O'Brien's curve", 0)}, o);
  expect_figure(f, {"O'Brien's curve"});
  EXPECT_EQ(f.svg, dir / "a b.svg");
  fs::remove_all(dir);
}

TEST(Plot, RefusesBadCurves) {
  EXPECT_THROW(plot_time_series("/tmp/x", {}, {}), std::invalid_argument);
  Curve bad{"bad", Eigen::VectorXd::Zero(3), Eigen::VectorXd::Zero(2), false};
  EXPECT_THROW(plot_time_series("/tmp/x", {bad}, {}), std::invalid_argument);
}

TEST(Plot, MissingGnuplotIsAClearError) {
  const char* old = std::getenv("PATH");
  const std::string saved = old ? old : "";
  ::setenv("PATH", "/nonexistent-axisid", 1);
  EXPECT_FALSE(gnuplot_available());
  const auto dir = at::temp_dir("plot-missing");
  try {
    plot_time_series(dir / "x", {sine("a", 0)}, {});
    ADD_FAILURE() << "no exception";
  } catch (const PlotError& e) {
    EXPECT_NE(std::string(e.what()).find("gnuplot not found"), std::string::npos) << e.what();
  }
  ::setenv("PATH", saved.c_str(), 1);
  EXPECT_FALSE(fs::exists(dir / "x.svg"));
  fs::remove_all(dir);
}

}  // namespace

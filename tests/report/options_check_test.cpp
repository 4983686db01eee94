// The one validity idiom of libreport's options structs (docs/user-guide.md, "Using axisid from
// C++"): `std::string check() const`, empty when usable, else one line naming the field and
// its allowed range; the function that takes the struct refuses it with that line, before
// gnuplot runs or a folder is made. Every default passes; for each struct a bad value is
// refused naming its field.
#include <gtest/gtest.h>

#include <Eigen/Core>

#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "axisid/ident/compare.hpp"
#include "axisid/ident/validation.hpp"
#include "axisid/report/compare_report.hpp"
#include "axisid/report/plot.hpp"
#include "axisid/report/validation_report.hpp"
#include "options_check.hpp"
#include "test_support.hpp"

namespace {

using axisid::testing::expect_refused;
using axisid::testing::expect_throws;

using namespace axisid;
using namespace axisid::report;
namespace fs = std::filesystem;

TEST(ReportOptionsCheck, EveryDefaultPasses) {
  EXPECT_EQ(FigureOptions{}.check(), "");
  EXPECT_EQ(HeatmapOptions{}.check(), "");
  EXPECT_EQ(ValidationReportOptions{}.check(), "");
}

TEST(ReportOptionsCheck, BadValuesAreRefusedNamingTheField) {
  FigureOptions f;
  f.width_px = 99;
  expect_refused(f.check(), "width_px");
  f = {};
  f.height_px = 10001;
  expect_refused(f.check(), "height_px");
  HeatmapOptions h;
  h.nan_colour = "grey";
  expect_refused(h.check(), "nan_colour");
  h.nan_colour = "#12345g";
  expect_refused(h.check(), "nan_colour");
  ValidationReportOptions v;
  v.max_plot_points = 99;
  expect_refused(v.check(), "max_plot_points");
  v = {};
  v.height_px = 50;
  expect_refused(v.check(), "height_px");
}

TEST(ReportOptionsCheck, EntryFunctionsRefuseWithTheChecksMessage) {
  const fs::path dir = axisid::testing::temp_dir("report-options-check");
  const Eigen::VectorXd x = Eigen::VectorXd::LinSpaced(5, 0, 1);
  FigureOptions f;
  f.width_px = 20;
  expect_throws(
      [&] {
        plot_time_series(dir / "f", {{"c", x, x}}, f);
      },
      {"figure: ", "width_px must lie in 100..10000 pixels (got 20)"});
  HeatmapOptions h;
  h.nan_colour = "red";
  expect_throws([&] { plot_heatmap(dir / "h", x, x, Eigen::MatrixXd::Zero(5, 5), {}, h); },
                {"plot_heatmap: ", "nan_colour must be #rrggbb (got 'red')"});
  ValidationReportOptions v;
  v.width_px = 0;
  const std::vector<ident::ValidationResult> one(1);
  expect_throws([&] { write_validation_report(dir / "v", one, v); },
                {"validation report: ", "width_px"});
  ident::ModelComparison cmp;
  cmp.results = {one};
  v = {};
  v.max_plot_points = 10;
  expect_throws([&] { write_comparison_report(dir / "c", cmp, v); },
                {"comparison report: ", "max_plot_points must be >= 100 (got 10)"});
  // Refused before anything was written.
  EXPECT_TRUE(fs::is_empty(dir));
  fs::remove_all(dir);
}

}  // namespace

// Tests of libreport/src/validation_report.cpp: the validation page with every figure, and its
// sections added to another page (the fit report).
#include "axisid/report/validation_report.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>

#include "axisid/axis/errors.hpp"
#include "axisid/ident/residual_analysis.hpp"
#include "axisid/ident/synthetic.hpp"
#include "axisid/ident/validation.hpp"
#include "axisid/report/plot.hpp"
#include "axisid/report/report.hpp"
#include "ident_fixtures.hpp"
#include "test_support.hpp"

namespace axisid::report {
namespace {

using axisid::testing::fixtures::paper_closed_loop;
using axisid::testing::fixtures::velocity_steps_log;

using namespace axisid::ident;
using axis::ControllerType;
using axis::ModelFile;

TEST(ValidationReport, WritesAPageWithEveryFigure) {
  if (!gnuplot_available()) GTEST_SKIP() << "gnuplot not installed";
  const auto dir = testing::temp_dir("validation-report");
  const ModelFile mf = paper_closed_loop();
  ValidationOptions o;
  o.closed_loop = true;
  const ValidationResult r = validate_model(mf, velocity_steps_log(mf, 5.0), o);
  ModelFile open;
  open.model = axis::AxisModel::paper();
  GenerateOptions g;
  g.kind = Excitation::current_steps;
  g.duration = 0.1;
  g.noise_i = 3.0;
  const ValidationResult fast = validate_model(open, generate_log(open, g), {});
  const auto index = write_validation_report(dir, {r, fast}, {});
  EXPECT_EQ(index, dir / "index.html");
  const std::string html = testing::read_text(index);
  for (const char* stem :
       {"1_velocity_steps_velocity", "1_velocity_steps_position", "1_velocity_steps_command",
        "1_velocity_steps_signature", "1_velocity_steps_residual_w",
        "1_velocity_steps_autocorrelation_i", "1_velocity_steps_crosscorrelation_i",
        "2_current_steps_current_step", "2_current_steps_signature"}) {
    for (const char* ext : {".svg", ".png"}) {
      EXPECT_TRUE(std::filesystem::exists(dir / (std::string(stem) + ext))) << stem << ext;
    }
    EXPECT_NE(html.find(std::string(stem) + ".svg"), std::string::npos) << stem;
  }
  EXPECT_FALSE(std::filesystem::exists(dir / "1_velocity_steps_current_step.svg"))
      << "a 1 kHz closed-loop log is not a current-loop step log";
  EXPECT_NE(html.find("simulation"), std::string::npos);
  EXPECT_NE(html.find("Initial state: model"), std::string::npos);
  // An existing page is kept unless overwrite is set.
  EXPECT_THROW(write_validation_report(dir, {r}, {}), InputError);
  ValidationReportOptions ow;
  ow.overwrite = true;
  EXPECT_NO_THROW(write_validation_report(dir, {r}, ow));
  std::filesystem::remove_all(dir);
}

// The sections of the validation report on a page that has sections of its own (fit report).
TEST(ValidationReport, SectionsCanBeAddedToAnotherPage) {
  if (!gnuplot_available()) GTEST_SKIP() << "gnuplot not installed";
  const auto dir = testing::temp_dir("validation-sections");
  const ModelFile mf = paper_closed_loop();
  ValidationOptions o;
  o.closed_loop = true;
  const ValidationResult r = validate_model(mf, velocity_steps_log(mf, 5.0), o);
  HtmlReport page("a fit report");
  page.add_section("Parameters of the fit");
  ValidationReportOptions ro;
  ro.model_label = "fitted.json";
  add_validation_sections(page, dir / "sub", {r}, ro);
  EXPECT_FALSE(std::filesystem::exists(dir / "sub" / "index.html")) << "the page is not written";
  for (const char* stem : {"1_velocity_steps_velocity", "1_velocity_steps_residual_i"}) {
    EXPECT_TRUE(std::filesystem::exists(dir / "sub" / (std::string(stem) + ".png"))) << stem;
  }
  const std::string html = page.html(dir / "sub");
  const auto own = html.find("Parameters of the fit");
  const auto log = html.find("Log 1: velocity_steps");
  ASSERT_NE(own, std::string::npos);
  ASSERT_NE(log, std::string::npos);
  EXPECT_LT(own, log);
  EXPECT_NE(html.find("Model: fitted.json"), std::string::npos);
  EXPECT_NE(html.find("Signals compared and residual tests"), std::string::npos);
  // The same content as write_validation_report's page.
  ValidationReportOptions ow = ro;
  ow.overwrite = true;
  const std::string full = testing::read_text(write_validation_report(dir / "full", {r}, ow));
  const auto tail = [](const std::string& h) { return h.substr(h.find("<p>Model: ")); };
  EXPECT_EQ(tail(html), tail(full));
  // Existing figures are kept unless overwrite is set.
  EXPECT_THROW(add_validation_sections(page, dir / "sub", {r}, ro), InputError);
  EXPECT_THROW(add_validation_sections(page, dir / "sub", {}, ro), std::invalid_argument);
  std::filesystem::remove_all(dir);
}

// The table of libident's ChannelMetrics (moved out of HtmlReport, axisid::figures): the same
// cells as before the move, a NaN metric as a dash, text escaped.
TEST(ValidationReport, MetricsTableHasOneRowPerChannel) {
  ChannelMetrics w;
  w.channel = "w";
  w.unit = "m/s";
  w.fit_percent = 97.5;
  w.relerr_percent = 0.479;
  w.rmse = 0.0012;
  w.max_abs_error = 0.01;
  w.samples = 24791;
  ChannelMetrics i = w;
  i.channel = "i<1>";
  i.unit = "A";
  i.fit_percent = std::nan("");
  HtmlReport page("metrics");
  add_metrics_table(page, "Simulation, zero initial state", {w, i});
  const std::string html = page.html(".");
  for (const char* s :
       {"<caption>Simulation, zero initial state</caption>\n<tr><th>channel</th><th>fit %</th>"
        "<th>relerr %</th><th>RMSE</th><th>max |error|</th><th>unit</th><th>samples</th></tr>\n",
        "<tr><td>w</td><td>97.5000</td><td>0.479</td><td>0.0012</td><td>0.01</td><td>m/s</td>"
        "<td>24791</td></tr>\n",
        "<tr><td>i&lt;1&gt;</td><td>&ndash;</td><td>0.479</td><td>0.0012</td><td>0.01</td>"
        "<td>A</td><td>24791</td></tr>\n</table>"}) {
    EXPECT_NE(html.find(s), std::string::npos) << s << "\nin\n" << html;
  }
}

// plot_correlation of a residual test draws its lags, values and bound.
TEST(ValidationReport, CorrelationFigureOfAResidualTest) {
  if (!gnuplot_available()) GTEST_SKIP() << "gnuplot not installed";
  const auto dir = testing::temp_dir("validation-correlation");
  Eigen::VectorXd e(400);
  for (Eigen::Index k = 0; k < e.size(); ++k) e[k] = std::sin(0.37 * k) + 0.5 * std::cos(1.3 * k);
  const CorrelationResult r = residual_autocorrelation(e, {});
  FigureOptions o;
  o.title = "Autocorrelation";
  const FigureFiles f = plot_correlation(dir / "auto", r, o);
  const std::string svg = testing::read_text(f.svg);
  char bound[64];
  std::snprintf(bound, sizeof bound, "99 %% bound +-%.3g", r.bound);
  EXPECT_NE(svg.find(bound), std::string::npos) << bound;
  EXPECT_NE(svg.find("Autocorrelation"), std::string::npos);
  EXPECT_TRUE(std::filesystem::exists(f.png));
  CorrelationResult bad = r;
  bad.values.conservativeResize(3);
  EXPECT_THROW(plot_correlation(dir / "bad", bad, o), std::invalid_argument);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace axisid::report

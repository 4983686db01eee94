// Tests of libreport/src/report.cpp: the HTML page, its tables and figure references.
#include "axisid/report/report.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "axisid/axis/errors.hpp"
#include "test_support.hpp"

namespace {

using namespace axisid::report;
namespace at = axisid::testing;
namespace fs = std::filesystem;

TEST(HtmlReport, WritesTablesAndReferencesEveryFigure) {
  if (!gnuplot_available()) GTEST_SKIP() << "gnuplot not installed";
  const auto dir = at::temp_dir("report");
  Curve c{"w measured", Eigen::VectorXd::LinSpaced(50, 0, 1), Eigen::VectorXd::LinSpaced(50, 0, 2),
          false};
  FigureOptions o;
  const auto f1 = plot_time_series(dir / "velocity", {c}, o);
  fs::create_directories(dir / "figs");
  const auto f2 = plot_xy(dir / "figs" / "signature", {c}, o);

  HtmlReport r("EMPS <fit> & validation");
  r.add_section("Parameters");
  r.add_parameter_table("Estimated",
                        {{"M", "kg", 95.1089, 0.12, 94.87, 95.35, false},
                         {"gtau", "N/V", 35.15, std::nan(""), std::nan(""), std::nan(""), true}});
  r.add_section("Validation");
  // Cells of an HTML table are inserted as they are (a link, a number or its dash).
  r.add_html_table("Simulation, zero initial state", {"channel", "fit %", "samples"},
                   {{"<a href=\"#w\">w</a>", html_number(0.479, "%.5g"), "24791"},
                    {html_escape("i <A>"), html_number(std::nan("")), "10"}});
  r.add_table("Notes", {"key", "value"}, {{"criterion", "simulation"}});
  r.add_figure(f1, "Velocity");
  r.add_figure(f2, "Signature");
  r.add_paragraph("Velocity from qm by filtfilt <Butterworth>.");
  const auto index = r.write(dir, false);
  EXPECT_EQ(index, dir / "index.html");
  const std::string html = at::read_text(index);
  EXPECT_NE(html.find("<title>EMPS &lt;fit&gt; &amp; validation</title>"), std::string::npos);
  for (const char* s :
       {"src=\"velocity.svg\"", "href=\"velocity.png\"", "src=\"figs/signature.svg\"",
        "href=\"figs/signature.png\"", "95.1089", "[94.87, 95.35]", "&lt;Butterworth&gt;", "yes",
        "simulation", "<th>fit %</th>",
        "<tr><td><a href=\"#w\">w</a></td><td>0.479</td><td>24791</td></tr>",
        "<tr><td>i &lt;A&gt;</td><td>&ndash;</td><td>10</td></tr>"}) {
    EXPECT_NE(html.find(s), std::string::npos) << s;
  }
  EXPECT_EQ(html.find("<Butterworth>"), std::string::npos);
  // Not overwritten without permission; overwritten with it.
  EXPECT_THROW(r.write(dir, false), axisid::InputError);
  EXPECT_NO_THROW(r.write(dir, true));
  fs::remove_all(dir);
}

TEST(HtmlReport, RefusesMissingFiguresAndFiguresOutsideTheFolder) {
  const auto dir = at::temp_dir("report-bad");
  HtmlReport r("x");
  r.add_figure({dir / "nope.svg", dir / "nope.png"}, "missing");
  EXPECT_THROW(r.write(dir, true), axisid::InputError);
  EXPECT_FALSE(fs::exists(dir / "index.html"));
  HtmlReport outside("y");
  outside.add_figure({"/tmp/elsewhere.svg", "/tmp/elsewhere.png"}, "outside");
  EXPECT_THROW(outside.html(dir), std::invalid_argument);
  EXPECT_THROW(r.add_table("t", {"a", "b"}, {{"1"}}), std::invalid_argument);
  EXPECT_THROW(r.add_html_table("t", {"a"}, {{"1", "2"}}), std::invalid_argument);
  fs::remove_all(dir);
}

TEST(HtmlEscape, EscapesMarkup) {
  EXPECT_EQ(html_escape("a<b & \"c\" 'd'>"), "a&lt;b &amp; &quot;c&quot; &#39;d&#39;&gt;");
}

}  // namespace

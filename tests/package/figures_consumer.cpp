// A program outside axisid that links axisid::figures alone (tests/package/run.sh): the figures
// and HTML pages without libident, as the wrist commands use them. It builds a page with a
// parameter table and a table of numbers in memory (no file written, no gnuplot needed), so a
// package whose figures target is missing, or needs libident to link, fails to build or to run.
#include <cmath>
#include <cstdio>
#include <string>

#include "axisid/report/plot.hpp"
#include "axisid/report/report.hpp"

int main() {
  using namespace axisid::report;
  HtmlReport page("figures <only>");
  page.add_section("Tolerance");
  page.add_parameter_table("Joint offsets", {{"theta4", "deg", 0.25}});
  page.add_html_table("Tip error", {"pair", "max [mm]"},
                      {{html_escape("t4t5"), html_number(0.0123, "%.3g")},
                       {html_escape("t5t6"), html_number(std::nan(""))}});
  const std::string html = page.html(".");
  const bool ok = html.find("figures &lt;only&gt;") != std::string::npos &&
                  html.find("<td>0.0123</td>") != std::string::npos &&
                  html.find("<td>&ndash;</td>") != std::string::npos;
  // Only asks whether gnuplot runs: the call links the plotting code into this program.
  std::printf("figures page %zu bytes, gnuplot %s\n", html.size(),
              gnuplot_available() ? "found" : "not found");
  return ok ? 0 : 1;
}

// Tests of libreport/src/compare_report.cpp: the comparison page with its table and one figure
// per log and channel.
#include "axisid/report/compare_report.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "axisid/axis/errors.hpp"
#include "axisid/axis/model_file.hpp"
#include "axisid/ident/compare.hpp"
#include "axisid/ident/synthetic.hpp"
#include "axisid/report/plot.hpp"
#include "ident_fixtures.hpp"
#include "test_support.hpp"

namespace axisid::report {
namespace {

using axisid::testing::fixtures::closed_loop;
using axisid::testing::fixtures::noisy_log;
using axisid::testing::fixtures::theta4;

namespace fs = std::filesystem;
using namespace axisid::ident;
using axis::Param;

TEST(CompareReport, HasTheTableAndOneFigurePerChannel) {
  if (!gnuplot_available()) GTEST_SKIP() << "gnuplot not installed";
  const auto truth = theta4();
  auto slow = truth;
  slow.model.set(Param::T, 1.2 * truth.model[Param::T]);
  DataSet data;
  data.experiments.push_back(noisy_log());
  const auto cmp = compare_models({{"truth", truth}, {"slow", slow}}, data, closed_loop());
  const auto dir = axisid::testing::temp_dir("compare-report");
  ValidationReportOptions ro;
  ro.max_plot_points = 1000;
  const fs::path index = write_comparison_report(dir, cmp, ro);
  const std::string html = axisid::testing::read_text(index);
  EXPECT_NE(html.find("AIC"), std::string::npos);
  EXPECT_NE(html.find("slow"), std::string::npos);
  for (const auto& ch : cmp.channels[0]) {
    const std::string stem = "1_" + data.experiments[0].name() + "_" + ch;
    EXPECT_TRUE(fs::exists(dir / (stem + ".svg"))) << stem;
    EXPECT_TRUE(fs::exists(dir / (stem + ".png"))) << stem;
  }
  EXPECT_THROW(write_comparison_report(dir, cmp, ro), InputError);  // exists, no overwrite
  fs::remove_all(dir);
}

}  // namespace
}  // namespace axisid::report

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
#include "test_support.hpp"

namespace axisid::report {
namespace {

namespace fs = std::filesystem;
using namespace axisid::ident;
using axis::Param;

axis::ModelFile theta4() {
  return axis::load_model_file(axisid::testing::source_dir() / "datasets/models/theta4.json");
}

// A noisy closed-loop log made by the theta4 model.
Experiment noisy_log() {
  GenerateOptions g;
  g.kind = Excitation::velocity_steps;
  g.duration = 3.0;
  g.noise_i = 3.0;    // mA
  g.noise_w = 0.02;   // rad/s
  g.seed = 7;
  return generate_log(theta4(), g);
}

ValidationOptions closed_loop() {
  ValidationOptions o;
  o.closed_loop = true;
  o.outputs = ModelOutputs::sensor;
  return o;
}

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

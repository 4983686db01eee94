// Tests of `axisid fit --report` (apps/axisid/fit_report.cpp) through the binary: the fit's own
// sections, then the validation of the fitted model on every fitted log, drawn by libident's
// validation report (validate_fitted_logs + add_validation_sections), not by the app.
#include <gtest/gtest.h>

#include <filesystem>
#include <set>
#include <string>

#include "axisid/axis/model_file.hpp"
#include "axisid/ident/log_io.hpp"
#include "axisid/ident/synthetic.hpp"
#include "axisid/report/plot.hpp"
#include "test_support.hpp"

namespace axisid {
namespace {

namespace fs = std::filesystem;
using testing::run_axisid;

constexpr const char* kModel = R"({
  "structure": {"electronic": "second_order", "nonlinearity": "deadzone_hysteresis",
                "mechanics": "first_order"},
  "parameters": {"K": 0.9955, "w0": 730.97, "xi": 0.4258, "tau_z": 0.0,
                 "h": 75.0, "d": 115.0, "k": 0.5969, "T": 0.539},
  "controller": {"type": "velocity_pi", "Ts": 0.001, "kp": 2.0, "ki": 20.0, "u_max": 1500.0},
  "units": {"u": "mA", "i": "mA", "w": "rad/s", "q": "rad"}
})";

// The same axis with k and T to be estimated from perturbed starting values.
constexpr const char* kTemplate = R"({
  "structure": {"electronic": "second_order", "nonlinearity": "deadzone_hysteresis",
                "mechanics": "first_order"},
  "parameters": {"K": 0.9955, "w0": 730.97, "xi": 0.4258, "tau_z": 0.0,
                 "h": 75.0, "d": 115.0, "k": 0.62, "T": 0.5},
  "fixed": ["K", "w0", "xi", "tau_z", "h", "d"],
  "controller": {"type": "velocity_pi", "Ts": 0.001, "kp": 2.0, "ki": 20.0, "u_max": 1500.0},
  "units": {"u": "mA", "i": "mA", "w": "rad/s", "q": "rad"}
})";

std::set<std::string> listing(const fs::path& dir) {
  std::set<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.insert(e.path().filename().string());
  return names;
}

TEST(FitReportCli, TheReportHoldsTheFitAndTheValidationOfEveryFittedLog) {
  if (!report::gnuplot_available()) GTEST_SKIP() << "gnuplot not installed";
  const fs::path dir = testing::temp_dir("fit-report-cli");
  const axis::ModelFile mf = axis::parse_model_file(kModel, "model");
  ident::GenerateOptions g;
  g.duration = 2.0;
  g.noise_i = 2.0;
  const fs::path closed = dir / "steps.csv";  // closed loop (w_ref)
  ident::write_log_csv(closed, ident::generate_log(mf, g), true);
  g.kind = ident::Excitation::current_steps;  // open loop on u at 10 kHz
  g.duration = 0.1;
  const fs::path open = dir / "current.csv";
  ident::write_log_csv(open, ident::generate_log(mf, g), true);
  const fs::path tmpl = dir / "template.json";
  testing::write_text(tmpl, kTemplate);
  const fs::path rep = dir / "report";
  const std::string args = "fit --template '" + tmpl.string() + "' --log '" + closed.string() +
                           "' --log '" + open.string() +
                           "' --no-stages --global none --multistart 1 --local-evals 60 --quiet "
                           "--report '" +
                           rep.string() + "'";
  const auto r = run_axisid(args + " --out '" + (dir / "fitted.json").string() + "'");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string html = testing::read_text(rep / "index.html");
  // The fit's own sections.
  for (const char* text : {"Stages (cost", "Estimates with standard errors",
                           "Correlation of the estimates", "Model against the fitted logs"}) {
    EXPECT_NE(html.find(text), std::string::npos) << text;
  }
  // The validation sections, per log in the mode the fit used, from the fit's initial state.
  for (const char* text : {"Log 1: steps", "Log 2: current",
                           "Closed loop: the model&#39;s controller on the logged w_ref",
                           "Open loop: the logged command u replayed", "Initial state: given",
                           "Signals compared and residual tests", "fitted.json"}) {
    EXPECT_NE(html.find(text), std::string::npos) << text;
  }
  // Its figures (SVG and PNG each), the fitted logs' counterparts of the validation report's.
  for (const char* stem :
       {"1_steps_velocity", "1_steps_position", "1_steps_command", "1_steps_residual_w",
        "1_steps_autocorrelation_i", "1_steps_crosscorrelation_i", "1_steps_signature",
        "2_current_current_step", "2_current_residual_i"}) {
    for (const char* ext : {".svg", ".png"}) {
      EXPECT_TRUE(fs::exists(rep / (std::string(stem) + ext))) << stem << ext;
    }
    EXPECT_NE(html.find(std::string(stem) + ".svg"), std::string::npos) << stem;
  }
  // Every figure in the folder is on the page.
  for (const auto& name : listing(rep)) {
    if (name != "index.html") {
      EXPECT_NE(html.find(name), std::string::npos) << name;
    }
  }
  EXPECT_FALSE(fs::exists(rep / "2_current_command.svg")) << "u is the input in open loop";
  // --global none switched the search off: the column says "not run", the sentence why.
  EXPECT_NE(html.find("<td>not run</td></tr>"), std::string::npos);
  EXPECT_NE(html.find("Global search: not run (disabled: global algorithm &#39;none&#39;)"),
            std::string::npos);

  // An existing report is kept, and refused before the fit runs (so nothing is written), unless
  // --force.
  const auto before = listing(rep);
  fs::remove(rep / "1_steps_velocity.svg");
  const auto again = run_axisid(args + " --out '" + (dir / "again.json").string() + "'");
  EXPECT_EQ(again.exit_code, 1);
  EXPECT_NE(again.err.find("index.html"), std::string::npos) << again.err;
  EXPECT_NE(again.err.find("--force"), std::string::npos) << again.err;
  EXPECT_FALSE(fs::exists(rep / "1_steps_velocity.svg")) << "a figure was drawn";
  EXPECT_FALSE(fs::exists(dir / "again.json"))
      << "the refusal must come before the fit, which wrote its model file";
  const auto forced = run_axisid(args + " --force --out '" + (dir / "again.json").string() + "'");
  EXPECT_EQ(forced.exit_code, 0) << forced.err;
  EXPECT_EQ(listing(rep), before);
  fs::remove_all(dir);
}

// The "global search" column says what happened in each stage: "not needed" when the fit decided
// the local optimum from the data-derived start was good enough (never "not run", which is for
// a search switched off), "ran" when it ran.
TEST(FitReportCli, TheGlobalSearchColumnSaysNotNeededRanOrNotRun) {
  if (!report::gnuplot_available()) GTEST_SKIP() << "gnuplot not installed";
  const fs::path dir = testing::temp_dir("fit-report-search");
  const axis::ModelFile mf = axis::parse_model_file(kModel, "model");
  ident::GenerateOptions g;
  g.duration = 2.0;
  g.noise_i = 2.0;
  const fs::path log = dir / "steps.csv";
  ident::write_log_csv(log, ident::generate_log(mf, g), true);
  const fs::path tmpl = dir / "template.json";
  testing::write_text(tmpl, kTemplate);
  const std::string args = "fit --template '" + tmpl.string() + "' --log '" + log.string() +
                           "' --quiet --out '" + (dir / "m.json").string() + "' --force ";
  // Default policy (auto): the staged fit reaches the good-fit cost from the data-derived start.
  const auto a = run_axisid(args + "--report '" + (dir / "auto").string() + "'");
  ASSERT_EQ(a.exit_code, 0) << a.err;
  const std::string auto_html = testing::read_text(dir / "auto" / "index.html");
  EXPECT_NE(auto_html.find("<td>not needed</td></tr>"), std::string::npos);
  EXPECT_EQ(auto_html.find("<td>not run</td></tr>"), std::string::npos);
  EXPECT_EQ(auto_html.find("<td>ran</td></tr>"), std::string::npos);
  EXPECT_NE(auto_html.find("Global search: not needed: the local optimum from the data-derived"),
            std::string::npos);
  // Policy always: it ran.
  const auto b = run_axisid(args + "--global-search always --global-evals 40 --report '" +
                            (dir / "always").string() + "'");
  ASSERT_EQ(b.exit_code, 0) << b.err;
  const std::string always_html = testing::read_text(dir / "always" / "index.html");
  EXPECT_NE(always_html.find("<td>ran</td></tr>"), std::string::npos);
  EXPECT_NE(always_html.find("Global search: run (policy &#39;always&#39;)"), std::string::npos);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace axisid

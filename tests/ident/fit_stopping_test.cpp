// The fit's stopping rule on the data's resolution (FitOptions::step_tolerance_se): the
// Levenberg-Marquardt run ends once a step moves the parameters by about a tenth of their
// standard errors, and the end is the full run's within that resolution.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "axisid/axis/model_file.hpp"
#include "axisid/ident/fit.hpp"
#include "axisid/ident/log_io.hpp"
#include "test_support.hpp"

namespace {

using namespace axisid;
using axis::Param;

// The paper axis from its empty template and bundled estimation logs (current steps at 10 kHz,
// the velocity loop at 1 kHz), the project's main fit.
ident::FitResult paper_fit(double step_tolerance_se) {
  const auto src = axisid::testing::source_dir();
  const auto tmpl = axis::load_model_file(src / "datasets/templates/theta4.json", true);
  const auto data = ident::read_logs(
      {src / "datasets/theta4/estimation_current.csv", src / "datasets/theta4/estimation_velocity.csv"});
  ident::FitOptions o;
  o.step_tolerance_se = step_tolerance_se;
  return ident::fit(tmpl, data, o);
}

TEST(FitStopping, AStepOfATenthOfTheStandardErrorsEndsTheRunAtTheFullRunsResolution) {
  const auto full = paper_fit(0.0), settled = paper_fit(0.1);
  ASSERT_TRUE(full.summary.converged) << full.summary.full_report();
  ASSERT_TRUE(settled.summary.converged) << settled.summary.full_report();
  int full_iterations = 0, settled_iterations = 0;
  for (const auto& s : full.summary.stages) full_iterations += s.iterations;
  for (const auto& s : settled.summary.stages) settled_iterations += s.iterations;
  EXPECT_LT(settled_iterations, full_iterations)
      << "the rule should save the iterations that move the parameters below their resolution";
  // Same cost to 1e-4 relative, every parameter within half a standard error of the full run's.
  EXPECT_NEAR(settled.summary.final_cost / full.summary.final_cost, 1.0, 1e-4);
  ASSERT_EQ(settled.parameters.size(), full.parameters.size());
  for (std::size_t k = 0; k < full.parameters.size(); ++k) {
    const auto& f = full.parameters[k];
    const auto& s = settled.parameters[k];
    if (f.fixed || !(f.std_error > 0)) continue;
    EXPECT_LE(std::abs(s.value - f.value), 0.5 * f.std_error)
        << f.name << ": " << s.value << " against " << f.value << " (standard error "
        << f.std_error << ")";
  }
}

TEST(FitStopping, TheToleranceIsCheckedAsAFraction) {
  ident::FitOptions o;
  for (double bad : {-0.1, 1.5, std::nan("")}) {
    o.step_tolerance_se = bad;
    EXPECT_EQ(o.check(), "step_tolerance_se must be in [0, 1]") << bad;
  }
  o.step_tolerance_se = 0.0;
  EXPECT_EQ(o.check(), "");
}

}  // namespace

// The fit as a least-squares solver: the global-search policy and its recorded decision, the
// derivative-free and difference-Jacobian paths against the sensitivity one, the solver's
// reasons, and the option refusals.
#include "axisid/ident/fit.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <string>

#include "axisid/axis/model_file.hpp"
#include "axisid/ident/synthetic.hpp"
#include "test_support.hpp"

namespace {

using namespace axisid;
using axis::Param;

// An EMPS-like axis (static gain, Coulomb/viscous friction, inertia, cascade loop) and one
// noise-free closed-loop log of it.
axis::ModelFile friction_axis() {
  axis::ModelFile m = axis::load_model_file(axisid::testing::source_dir() /
                                            "datasets/emps/idim_ls_reference.json");
  return m;
}

ident::DataSet friction_log(double duration = 6.0, double noise = 0.0) {
  ident::GenerateOptions g;
  g.noise_i = noise;          // N
  g.noise_w = 1e-4 * noise;   // m/s
  // A swept sine the loop follows without driving the command from one limit to the other in a
  // sample (bang-bang saturation makes the cost discontinuous at the scale of 1e-6 relative).
  g.kind = ident::Excitation::chirp;
  g.duration = duration;
  g.amplitude = 0.01;
  g.chirp_f1 = 1.5;
  g.seed = 3;
  ident::DataSet d;
  d.experiments.push_back(ident::generate_log(friction_axis(), g));
  return d;
}

// K fixed, as in datasets/emps/fit_template.json: with K free, scaling K, M, Fv, Fc and the
// offset together changes only the logged force, a valley too flat for any local solver.
axis::ModelFile friction_template() {
  axis::ModelFile t = friction_axis();
  for (Param p : {Param::M, Param::Fv, Param::Fc, Param::offset}) t.record(p).given = false;
  t.record(Param::K).fixed = true;
  return t;
}

void expect_recovered(const ident::FitResult& r, double rel) {
  const auto truth = friction_axis();
  for (Param p : {Param::M, Param::Fv, Param::Fc}) {
    EXPECT_NEAR(r.model.model[p] / truth.model[p], 1.0, rel)
        << axis::parameter_name(p) << " = " << r.model.model[p] << "\n"
        << r.summary.full_report();
  }
  EXPECT_NEAR(r.model.model[Param::offset], truth.model[Param::offset], 0.05 * 3.2)
      << r.summary.full_report();
}

TEST(FitSolver, LevenbergMarquardtRecoversTheAxisFromTheDataDerivedStartWithoutASearch) {
  const auto r = ident::fit(friction_template(), friction_log(), ident::FitOptions{});
  expect_recovered(r, 1e-3);
  ASSERT_EQ(r.summary.stages.size(), 2u);  // electromechanical (i -> w), then joint
  const auto& st = r.summary.stages.back();
  EXPECT_FALSE(st.global_search);
  EXPECT_EQ(st.search, ident::GlobalSearchState::not_needed) << st.decision;
  EXPECT_NE(st.decision.find("not needed"), std::string::npos) << st.decision;
  EXPECT_EQ(st.termination, ident::Termination::converged) << st.solver_message;
  EXPECT_GT(st.jacobian_evaluations, 0);
  EXPECT_LT(st.evaluations, 40) << "a least-squares solver needs tens of simulations, not hundreds";
  EXPECT_TRUE(r.summary.converged);
}

// A threshold no fit can reach forces the multi-start and then the global search; the result
// is still the axis, and the decision says what ran and why.
TEST(FitSolver, AnUnreachableGoodFitCostRunsTheMultiStartAndTheGlobalSearch) {
  ident::FitOptions o;
  o.good_fit_cost = 1e-300;
  o.global_max_evaluations = 60;
  const auto r = ident::fit(friction_template(), friction_log(), o);
  const auto& st = r.summary.stages.back();
  EXPECT_TRUE(st.global_search);
  EXPECT_EQ(st.search, ident::GlobalSearchState::ran) << st.decision;
  EXPECT_NE(st.decision.find("run:"), std::string::npos) << st.decision;
  expect_recovered(r, 1e-3);
}

TEST(FitSolver, PolicyNeverAndAlwaysAreObeyed) {
  ident::FitOptions never;
  never.global_policy = ident::GlobalPolicy::never;
  never.good_fit_cost = 1e-300;
  const auto a = ident::fit(friction_template(), friction_log(), never);
  EXPECT_FALSE(a.summary.stages.back().global_search);
  EXPECT_EQ(a.summary.stages.back().search, ident::GlobalSearchState::not_run);
  EXPECT_NE(a.summary.stages.back().decision.find("disabled: global-search policy 'never'"),
            std::string::npos) << a.summary.stages.back().decision;
  ident::FitOptions always;
  always.global_policy = ident::GlobalPolicy::always;
  always.global_max_evaluations = 40;
  const auto b = ident::fit(friction_template(), friction_log(), always);
  EXPECT_TRUE(b.summary.stages.back().global_search);
  EXPECT_EQ(b.summary.stages.back().search, ident::GlobalSearchState::ran);
  EXPECT_NE(b.summary.stages.back().decision.find("always"), std::string::npos);
  expect_recovered(b, 1e-3);
}

// Policy 'always' with the search switched off (algorithm 'none', or 0 evaluations): the search
// is "not run", said so, and the local solver still runs from the data-derived start (it once
// ran nothing, and the stage kept its start).
TEST(FitSolver, PolicyAlwaysWithTheSearchSwitchedOffStillRunsTheLocalSolver) {
  ident::FitOptions none;
  none.global_policy = ident::GlobalPolicy::always;
  none.global = ident::GlobalAlgorithm::none;
  const auto a = ident::fit(friction_template(), friction_log(), none);
  const auto& st = a.summary.stages.back();
  EXPECT_FALSE(st.global_search);
  EXPECT_EQ(st.search, ident::GlobalSearchState::not_run);
  EXPECT_NE(st.decision.find("disabled: global algorithm 'none'"), std::string::npos) << st.decision;
  EXPECT_LT(st.final_cost, st.initial_cost) << a.summary.full_report();
  EXPECT_GT(st.iterations, 0) << a.summary.full_report();
  expect_recovered(a, 1e-3);
  ident::FitOptions zero = none;
  zero.global = ident::GlobalAlgorithm::crs2;
  zero.global_max_evaluations = 0;
  const auto b = ident::fit(friction_template(), friction_log(), zero);
  EXPECT_EQ(b.summary.stages.back().search, ident::GlobalSearchState::not_run);
  EXPECT_NE(b.summary.stages.back().decision.find("disabled: 0 global evaluations"),
            std::string::npos) << b.summary.stages.back().decision;
  expect_recovered(b, 1e-3);
}

// The same problem through the derivative-free NLopt path and the difference-Jacobian path of
// the variable-step integrators ends at the same parameters as the sensitivity path.
TEST(FitSolver, BobyqaAndTheCvodeDifferenceJacobianAgreeWithTheSensitivityPath) {
  const auto data = friction_log(3.0, 1.0);  // noise: the standard errors are the residuals'
                                             // (noise-free, they are integrator round-off)
  const auto lm = ident::fit(friction_template(), data, ident::FitOptions{});
  ident::FitOptions nl;
  nl.local = ident::LocalAlgorithm::bobyqa;
  nl.local_max_evaluations = 1500;
  const auto bq = ident::fit(friction_template(), data, nl);
  ident::FitOptions cv;
  cv.integrator = axis::IntegratorKind::cvode;
  const auto cd = ident::fit(friction_template(), data, cv);
  for (Param p : {Param::M, Param::Fv, Param::Fc}) {
    EXPECT_NEAR(bq.model.model[p] / lm.model.model[p], 1.0, 2e-3) << axis::parameter_name(p);
    EXPECT_NEAR(cd.model.model[p] / lm.model.model[p], 1.0, 2e-3) << axis::parameter_name(p);
  }
  // The standard errors from the difference Jacobian agree with the sensitivities' to 10 %.
  for (std::size_t k = 0; k < lm.parameters.size(); ++k) {
    if (lm.parameters[k].fixed || !(lm.parameters[k].std_error > 0)) continue;
    EXPECT_NEAR(cd.parameters[k].std_error / lm.parameters[k].std_error, 1.0, 0.1)
        << lm.parameters[k].name;
  }
}

bool has_warning(const ident::FitResult& r, const std::string& text) {
  for (const auto& w : r.summary.warnings)
    if (w.find(text) != std::string::npos) return true;
  return false;
}

// The template's bounds hold: a box that excludes the true M ends on its bound, says so, and
// the interval is clipped to the box.
TEST(FitSolver, TemplateBoundsAreRespectedAndAnEndOnABoundIsReported) {
  auto t = friction_template();
  t.record(Param::M).bounds = std::array<double, 2>{90.0, 94.0};  // true M = 95.1089
  const auto r = ident::fit(t, friction_log(), ident::FitOptions{});
  EXPECT_DOUBLE_EQ(r.model.model[Param::M], 94.0) << r.summary.full_report();
  EXPECT_TRUE(has_warning(r, "'M' = 94 lies on its search bound [90, 94]"))
      << r.summary.full_report();
  for (const auto& pe : r.parameters) {
    EXPECT_GE(pe.value, pe.lower) << pe.name;
    EXPECT_LE(pe.value, pe.upper) << pe.name;
    if (pe.id == Param::M) {
      EXPECT_TRUE(pe.at_bound);
      EXPECT_LE(pe.ci_high, 94.0);
    }
  }
}

// With the logged force out of the criterion, scaling K, M, Fv, Fc and the offset together
// leaves the closed loop unchanged: an exact null direction of the Jacobian, which the fit
// must report as rank deficiency; with the force in, the scale is identified (no warning, K
// recovered).
TEST(FitSolver, AnUnidentifiableScaleIsReportedAsRankDeficiency) {
  auto t = friction_template();
  t.record(Param::K).fixed = false;
  ident::FitOptions o;
  o.weight_i = 0.0;
  o.staged = false;
  const auto r = ident::fit(t, friction_log(), o);
  EXPECT_TRUE(has_warning(r, "rank deficient: the data cannot identify")) << r.summary.full_report();
  ident::FitOptions with_force;
  with_force.staged = false;
  const auto c = ident::fit(t, friction_log(), with_force);
  EXPECT_FALSE(has_warning(c, "rank deficient")) << c.summary.full_report();
  EXPECT_NEAR(c.model.model[Param::K] / 35.15, 1.0, 1e-4) << c.summary.full_report();
}

TEST(FitSolver, OptionsAndNamesAreCheckedAndSpelledOnce) {
  EXPECT_EQ(axisid::parse_enum<ident::GlobalPolicy>("auto"), ident::GlobalPolicy::automatic);
  EXPECT_EQ(axisid::parse_enum<ident::LocalAlgorithm>("lm"),
            ident::LocalAlgorithm::levenberg_marquardt);
  for (auto p : {ident::GlobalPolicy::automatic, ident::GlobalPolicy::always, ident::GlobalPolicy::never})
    EXPECT_EQ(axisid::parse_enum<ident::GlobalPolicy>(ident::to_string(p)), p);
  try {
    axisid::parse_enum<ident::GlobalPolicy>("sometimes");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("auto, always, never"), std::string::npos) << e.what();
  }
  ident::FitOptions o;
  o.threads = 0;
  EXPECT_NE(o.check().find("threads"), std::string::npos);
  o = {};
  o.good_fit_cost = 0;
  EXPECT_NE(o.check().find("good_fit_cost"), std::string::npos);
  EXPECT_EQ(ident::to_string(ident::Termination::max_iterations), "max iterations");
}

}  // namespace

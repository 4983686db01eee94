// The real EMPS axis (../shared): fit static + coulomb_viscous + inertia with the cascade_p_pd
// controller on DATA_EMPS only, validate in closed loop on DATA_EMPS_PULSES (pulses_N as a
// command disturbance), and compare with the published IDIM-LS parameters run through the same
// clean 1 ms loop (docs/identification.md).
#include <gtest/gtest.h>

#include "axisid/axis/model_file.hpp"
#include "axisid/ident/fit.hpp"
#include "axisid/ident/log_io.hpp"
#include "axisid/ident/validation.hpp"
#include "test_support.hpp"

namespace {

using namespace axisid;

struct CrossTest {
  double q, w, u;
};

CrossTest cross_test(const axis::ModelFile& m, const std::filesystem::path& pulses) {
  ident::LogReadOptions ro;
  ro.column_map = ident::parse_column_map({"u=vir,q=qm,q_ref=qg,d=pulses_N"});
  const auto log = ident::read_log(pulses, ro);
  ident::ValidationOptions vo;
  vo.closed_loop = true;
  vo.skip = 50;
  const auto r = ident::validate_model(m, log, vo);
  return {r.find("q")->metrics.relerr_percent, r.find("w")->metrics.relerr_percent,
          r.find("u")->metrics.relerr_percent};
}

ident::FitResult fit_emps(const std::string& tmpl_name, const std::filesystem::path& mat) {
  const auto tmpl =
      axis::load_model_file(axisid::testing::source_dir() / "datasets/emps" / tmpl_name, true);
  ident::LogReadOptions ro;
  ro.column_map = ident::parse_column_map({"u=vir,q=qm,q_ref=qg"});
  return ident::fit(tmpl, ident::read_logs({mat}, ro), ident::FitOptions{});
}

// The nonlinear_benchmarks protocol's training fit: open loop on vir, from the log's state.
ident::FitResult fit_emps_open_loop(const std::filesystem::path& mat, int threads) {
  const auto tmpl = axis::load_model_file(
      axisid::testing::source_dir() / "datasets/emps/fit_template.json", true);
  ident::LogReadOptions ro;
  ro.column_map = ident::parse_column_map({"u=vir,q=qm"});
  ident::FitOptions o;
  o.initial_state = ident::FitInitialStatePolicy::log;
  o.threads = threads;
  return ident::fit(tmpl, ident::read_logs({mat}, ro), o);
}

TEST(EmpsFit, SymmetricFrictionFitBeatsIdimLsOnTheCrossTest) {
  AXISID_SHARED_FILE_OR_SKIP(est, "datasets/emps/DATA_EMPS.mat");
  AXISID_SHARED_FILE_OR_SKIP(val, "datasets/emps/DATA_EMPS_PULSES.mat");
  const auto r = fit_emps("fit_template.json", est);
  using axis::Param;
  // Physically the same axis as the published IDIM-LS estimate (M 95.1, Fv 203.5, Fc 20.4).
  EXPECT_NEAR(r.model.model[Param::M], 95.11, 2.0);
  EXPECT_NEAR(r.model.model[Param::Fv], 203.5, 15.0);
  EXPECT_NEAR(r.model.model[Param::Fc], 20.39, 2.0);
  EXPECT_NEAR(r.model.model[Param::offset], -3.16, 1.0);
  const auto ours = cross_test(r.model, val);
  const auto idim = cross_test(
      axis::load_model_file(axisid::testing::source_dir() / "datasets/emps/idim_ls_reference.json"),
      val);
  EXPECT_LT(ours.q, idim.q * 1.02);
  EXPECT_LT(ours.w, idim.w);
  EXPECT_LT(ours.u, idim.u);
  // And the absolute level of the README's clean-loop figures (0.0016 %, 0.187 %, 5.44 %).
  EXPECT_LT(ours.q, 0.0017);
  EXPECT_LT(ours.w, 0.19);
  EXPECT_LT(ours.u, 5.5);
}

// Asymmetric friction: offset, Fc_pos and Fc_neg are not separable (the data see offset + Fc_pos
// and Fc_neg - offset only), so the fit holds the offset at 0 as the authors' asymmetric IDIM-LS
// does, and must then land near those published parameters and do at least as well on the
// cross-test, and better than the symmetric model on the force.
TEST(EmpsFit, AsymmetricFrictionFitMatchesTheAsymmetricIdimLsAndImprovesTheCrossTestForce) {
  AXISID_SHARED_FILE_OR_SKIP(est, "datasets/emps/DATA_EMPS.mat");
  AXISID_SHARED_FILE_OR_SKIP(val, "datasets/emps/DATA_EMPS_PULSES.mat");
  const auto sym = cross_test(fit_emps("fit_template.json", est).model, val);
  const auto fitted = fit_emps("fit_template_asymmetric.json", est);
  using axis::Param;
  const auto& m = fitted.model.model;
  EXPECT_EQ(m[Param::offset], 0.0);
  EXPECT_TRUE(fitted.model.record(Param::offset).fixed);
  bool noted = false;
  for (const auto& n : fitted.summary.notes)
    noted = noted || n.find("offset held at 0") != std::string::npos;
  EXPECT_TRUE(noted) << "no note explains why the offset is held";
  for (const auto& w : fitted.summary.warnings)
    EXPECT_EQ(w.find("rank deficient"), std::string::npos) << w;
  // Published (EMPS_Description.pdf 4.2): M 95.1540, Fv+ 166.7061, Fc+ 20.1440, Fv- 240.4236,
  // Fc- 20.6277; the simulation-error fit differs by a few percent from the equation-error one.
  EXPECT_NEAR(m[Param::M], 95.154, 1.0);
  EXPECT_NEAR(m[Param::Fv_pos], 166.71, 12.0);
  EXPECT_NEAR(m[Param::Fv_neg], 240.42, 12.0);
  EXPECT_NEAR(m[Param::Fc_pos], 20.144, 1.5);
  EXPECT_NEAR(m[Param::Fc_neg], 20.628, 1.5);
  const auto asym = cross_test(fitted.model, val);
  const auto idim =
      cross_test(axis::load_model_file(axisid::testing::source_dir() /
                                       "datasets/emps/idim_ls_reference_asymmetric.json"),
                 val);
  EXPECT_LT(asym.q, idim.q * 1.02);
  EXPECT_LT(asym.w, idim.w * 1.01);
  EXPECT_LT(asym.u, idim.u * 1.01);
  EXPECT_LT(asym.u, sym.u);
  EXPECT_LT(asym.w, sym.w * 1.01);
}

}  // namespace

// The open-loop fit (the nonlinear_benchmarks protocol's training half) stalls on the cost's
// kinks and then runs a round of local starts around its end. That round once had one start
// per thread, so `--threads 1` ended in another shallow minimum (M 90.33 against 90.71, and a
// PULSES test RMSE of 6.96 mm against 5.55). The fit must not depend on the machine.
TEST(EmpsFit, OpenLoopFitIsTheSameOnOneTwoAndThreeThreads) {
  AXISID_SHARED_FILE_OR_SKIP(est, "datasets/emps/DATA_EMPS.mat");
  const ident::FitResult r[3] = {fit_emps_open_loop(est, 1), fit_emps_open_loop(est, 2),
                                 fit_emps_open_loop(est, 3)};
  // Bit for bit: every simulation and solve is the same computation on any count (the race of
  // the stall round goes by iterations, not by time, and waits for every start; a Jacobian is
  // one simulation, on whichever thread computes it). Three threads: more than the round's two
  // starts.
  using axis::Param;
  for (int t = 1; t < 3; ++t) {
    SCOPED_TRACE(t + 1);
    for (const Param p : {Param::M, Param::Fv, Param::Fc, Param::offset})
      EXPECT_EQ(r[0].model.model[p], r[t].model.model[p]) << axis::parameter_name(p);
    EXPECT_EQ(r[0].summary.final_cost, r[t].summary.final_cost);
    // The counts too.
    ASSERT_EQ(r[0].summary.stages.size(), r[t].summary.stages.size());
    for (std::size_t s = 0; s < r[0].summary.stages.size(); ++s) {
      EXPECT_EQ(r[0].summary.stages[s].evaluations, r[t].summary.stages[s].evaluations);
      EXPECT_EQ(r[0].summary.stages[s].jacobian_evaluations,
                r[t].summary.stages[s].jacobian_evaluations);
    }
  }
}

// The round of local starts after the stall is raced: both starts pause after 10 iterations,
// and the one more than 5 % behind the best then stops (on DATA_EMPS it was 6 % behind there and
// ended 4 % behind after 38 iterations) while the other goes on, the same Ceres solve. The race
// must save the loser's iterations (72 evaluations without it, 48 with it) and lose nothing: the
// winner's run is the one it would have been unraced, whose end is 1.8961117e-4 (measured with
// the margin at 1e9). The winner settles (lm_backend.cpp, Crawl): over five iterations its best
// cost improved by less than a tenth of a chi-square unit of these drifting position residuals
// (correlation factor about 198); by the plain stall rule it crept on over kinks to 1.8959020e-4,
// 60 evaluations, the parameters within 0.002 standard errors of these.
TEST(EmpsFit, OpenLoopStallRoundStopsTheStartThatFallsBehind) {
  AXISID_SHARED_FILE_OR_SKIP(est, "datasets/emps/DATA_EMPS.mat");
  const auto r = fit_emps_open_loop(est, ident::FitOptions{}.threads);
  ASSERT_EQ(r.summary.stages.size(), 1u);
  const auto& st = r.summary.stages[0];
  EXPECT_NE(st.decision.find("1 stopped after 10 iterations"), std::string::npos) << st.decision;
  EXPECT_LT(st.evaluations, 60) << "the losing start ran to its end, or the winner crept on";
  EXPECT_NE(st.solver_message.find("settled"), std::string::npos) << st.solver_message;
  EXPECT_NEAR(r.summary.final_cost, 1.8961117e-4, 1e-11);
}

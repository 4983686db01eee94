// Tests of libident/src/validation.cpp: a model validated on its own log, perturbed models,
// closed loop with a disturbance channel, initial-state policies, residual tests, the EMPS
// conventions; the EMPS cross-test with the published IDIM-LS parameters.
#include "axisid/ident/validation.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <numbers>
#include <random>

#include "axisid/axis/errors.hpp"
#include "axisid/ident/log_io.hpp"
#include "axisid/ident/synthetic.hpp"
#include "ident_fixtures.hpp"
#include "test_support.hpp"

namespace axisid::ident {
namespace {

using axisid::testing::fixtures::paper_closed_loop;
using axisid::testing::fixtures::velocity_steps_log;

using axis::ControllerType;
using axis::ModelFile;
using axis::Param;

// An EMPS-like prismatic axis: static gain, Coulomb + viscous friction, inertia, cascade P-PD.
ModelFile emps_like() {
  ModelFile mf;
  mf.model = axis::AxisModel({axis::Electronic::static_gain, axis::Nonlinearity::coulomb_viscous,
                              axis::Mechanics::inertia});
  mf.model.set(Param::K, 35.15);
  mf.model.set(Param::Fc, 20.0);
  mf.model.set(Param::offset, -3.0);
  mf.model.set(Param::M, 95.0);
  mf.model.set(Param::Fv, 200.0);
  axis::ControllerConfig c;
  c.type = ControllerType::cascade_p_pd;
  c.Ts = 1e-3;
  c.kp = 160.18;
  c.kv = 243.45;
  c.u_max = 10.0;
  c.sensor.velocity = axis::VelocityEstimate::averaged;
  mf.controller = c;
  mf.units = {"V", "N", "m/s", "m"};
  return mf;
}

// A smooth back-and-forth position reference (m) and a 0/2 V square-wave command disturbance.
Experiment emps_like_log(const ModelFile& mf, bool with_w) {
  const Eigen::Index n = 3001;
  Eigen::VectorXd t(n), q_ref(n), d(n);
  for (Eigen::Index k = 0; k < n; ++k) {
    t(k) = 1e-3 * static_cast<double>(k);
    q_ref(k) = 0.05 * (1.0 - std::cos(2.0 * std::numbers::pi * 0.5 * t(k)));
    d(k) = ((k / 250) % 2 == 1) ? 2.0 : 0.0;
  }
  const auto r = axis::simulate_closed_loop(mf.model, *mf.controller, t, q_ref, d);
  Experiment e("emps_like", "<memory>", t, 1e-3);
  e.add_channel({"q_ref", "m", q_ref});
  e.add_channel({"d", "V", d});
  e.add_channel({"u", "V", r.u});
  e.add_channel({"q", "m", r.q_m});
  if (with_w) e.add_channel({"w", "m/s", r.w_m});
  return e;
}

TEST(Validation, AModelOnItsOwnClosedLoopLogFitsPerfectly) {
  const ModelFile mf = paper_closed_loop();
  const Experiment log = velocity_steps_log(mf);
  ValidationOptions o;
  o.closed_loop = true;
  const ValidationResult r = validate_model(mf, log, o);
  EXPECT_EQ(r.criterion, ValidationCriterion::simulation);
  EXPECT_EQ(r.input_name, "w_ref");
  EXPECT_FALSE(r.disturbance);
  ASSERT_EQ(r.channels.size(), 4u);
  EXPECT_EQ(r.channels[0].metrics.channel, "w");
  EXPECT_EQ(r.channels[1].metrics.channel, "q");
  EXPECT_EQ(r.channels[2].metrics.channel, "u");
  EXPECT_EQ(r.channels[3].metrics.channel, "i");
  for (const auto& c : r.channels) {
    EXPECT_NEAR(c.metrics.fit_percent, 100.0, 1e-6) << c.metrics.channel;
    EXPECT_NEAR(c.metrics.relerr_percent, 0.0, 1e-6) << c.metrics.channel;
    EXPECT_NEAR(c.metrics.rmse, 0.0, 1e-6) << c.metrics.channel;
    EXPECT_EQ(c.metrics.samples, log.size());
  }
  EXPECT_EQ(r.find("w")->simulated_from, "w_m");
  EXPECT_EQ(r.find("w")->metrics.unit, "rad/s");
  EXPECT_EQ(r.find("u")->cross_input, "w_ref");
}

TEST(Validation, AModelOnItsOwnOpenLoopCurrentLogFitsPerfectly) {
  ModelFile mf;
  mf.model = axis::AxisModel::paper();
  GenerateOptions g;
  g.kind = Excitation::current_steps;
  g.duration = 0.2;
  const Experiment log = generate_log(mf, g);
  const ValidationResult r = validate_model(mf, log, {});
  EXPECT_FALSE(r.closed_loop);
  EXPECT_EQ(r.input_name, "u");
  EXPECT_EQ(r.find("u"), nullptr) << "u is the input in open loop, not compared";
  for (const char* ch : {"w", "q", "i"}) {
    ASSERT_NE(r.find(ch), nullptr) << ch;
    EXPECT_NEAR(r.find(ch)->metrics.fit_percent, 100.0, 1e-6) << ch;
    EXPECT_NEAR(r.find(ch)->metrics.relerr_percent, 0.0, 1e-6) << ch;
  }
}

TEST(Validation, APerturbedModelGivesWorseFiguresAndNonWhiteResiduals) {
  const ModelFile truth = paper_closed_loop();
  const Experiment log = velocity_steps_log(truth, 5.0);  // 5 mA white current noise
  ValidationOptions o;
  o.closed_loop = true;
  const ValidationResult good = validate_model(truth, log, o);
  ModelFile wrong = truth;
  wrong.model.set(Param::T, 1.4 * truth.model[Param::T]);
  wrong.model.set(Param::d, 2.0 * truth.model[Param::d]);
  const ValidationResult bad = validate_model(wrong, log, o);

  // With the true model the current residual is exactly the added white noise.
  const auto* gi = good.find("i");
  ASSERT_TRUE(gi->whiteness.has_value()) << gi->note;
  EXPECT_TRUE(gi->whiteness->passed) << gi->whiteness->fraction_outside;
  EXPECT_NEAR(gi->metrics.rmse, 5.0, 0.3);
  EXPECT_NEAR(good.find("w")->metrics.fit_percent, 100.0, 1e-6);

  for (const char* ch : {"w", "q", "u", "i"}) {
    const auto* g = good.find(ch);
    const auto* b = bad.find(ch);
    EXPECT_LT(b->metrics.fit_percent, g->metrics.fit_percent - 0.5) << ch;
    EXPECT_GT(b->metrics.relerr_percent, g->metrics.relerr_percent) << ch;
    EXPECT_GT(b->metrics.rmse, g->metrics.rmse) << ch;
  }
  for (const char* ch : {"w", "i"}) {
    const auto* b = bad.find(ch);
    ASSERT_TRUE(b->whiteness.has_value()) << ch;
    EXPECT_FALSE(b->whiteness->passed) << ch << ": a wrong model leaves correlated residuals";
    EXPECT_GT(b->whiteness->values(1), 0.5) << ch;
  }
}

TEST(Validation, ClosedLoopAddsTheLoggedDisturbanceAfterSaturation) {
  const ModelFile mf = emps_like();
  Experiment log = emps_like_log(mf, true);
  ValidationOptions o;
  o.closed_loop = true;
  const ValidationResult r = validate_model(mf, log, o);
  EXPECT_TRUE(r.disturbance);
  EXPECT_EQ(r.input_name, "q_ref");
  for (const char* ch : {"w", "q", "u"}) {
    ASSERT_NE(r.find(ch), nullptr) << ch;
    EXPECT_NEAR(r.find(ch)->metrics.relerr_percent, 0.0, 1e-9) << ch;
  }
  EXPECT_EQ(r.find("i"), nullptr);

  // Without the disturbance channel the loop runs differently: u, q and w no longer match.
  ASSERT_TRUE(log.remove_channel("d"));
  const ValidationResult nod = validate_model(mf, log, o);
  EXPECT_FALSE(nod.disturbance);
  EXPECT_GT(nod.find("u")->metrics.relerr_percent, 10.0);
  EXPECT_GT(nod.find("w")->metrics.relerr_percent, 0.3);
  EXPECT_GT(nod.find("q")->metrics.rmse, 1e-5);
}

TEST(Validation, ALogWithoutVelocityGetsTheEmpsDerivedVelocityOnBothSides) {
  const ModelFile mf = emps_like();
  const Experiment log = emps_like_log(mf, false);
  ValidationOptions o;
  o.closed_loop = true;
  o.derived_velocity_model = DerivedVelocityModel::filtered;
  const ValidationResult r = validate_model(mf, log, o);
  const auto* w = r.find("w");
  ASSERT_NE(w, nullptr);
  EXPECT_EQ(w->measured_from, "emps_velocity(q, 100 Hz)");
  EXPECT_EQ(w->simulated_from, "emps_velocity(q_m, 100 Hz)");
  EXPECT_EQ(w->metrics.unit, "m/s");
  const Eigen::VectorXd expected = emps_velocity(log.channel("q"), 1e-3, 100.0);
  EXPECT_LT((w->measured - expected).cwiseAbs().maxCoeff(), 1e-15);
  EXPECT_NEAR(w->metrics.relerr_percent, 0.0, 1e-9) << "both sides filtered alike";
  EXPECT_FALSE(r.notes.empty());

  // Default (EMPS benchmark): the filtered measurement against the plant velocity, which
  // differs by the filter's smoothing only.
  o.derived_velocity_model = DerivedVelocityModel::state;
  const ValidationResult s = validate_model(mf, log, o);
  EXPECT_EQ(s.find("w")->simulated_from, "w");
  EXPECT_LT((s.find("w")->simulated - s.simulation.w).norm(), 1e-300);
  EXPECT_GT(s.find("w")->metrics.relerr_percent, 1e-6);
  EXPECT_LT(s.find("w")->metrics.relerr_percent, 5.0);
  EXPECT_EQ(axisid::parse_enum<DerivedVelocityModel>("filtered"), DerivedVelocityModel::filtered);
  EXPECT_THROW(axisid::parse_enum<DerivedVelocityModel>("raw"), std::invalid_argument);

  // Switched off: no velocity is compared.
  o.derive_velocity = false;
  EXPECT_EQ(validate_model(mf, log, o).find("w"), nullptr);
}

TEST(Validation, InitialStatePoliciesAreRecordedAndUsed) {
  ModelFile mf = paper_closed_loop();
  mf.initial_state = axis::InitialState{0.5, 0.0};
  const Experiment log = velocity_steps_log(mf);  // starts at q = 0.5 rad
  ValidationOptions o;
  o.closed_loop = true;
  o.initial_state = InitialStatePolicy::log;
  ModelFile no_init = mf;
  no_init.initial_state.reset();
  const ValidationResult from_log = validate_model(no_init, log, o);
  EXPECT_EQ(from_log.initial_policy, InitialStatePolicy::log);
  EXPECT_DOUBLE_EQ(from_log.initial_state.q, log.channel("q")(0));
  EXPECT_LT(from_log.find("q")->metrics.rmse, 1e-3);

  o.initial_state = InitialStatePolicy::model;
  const ValidationResult from_model = validate_model(mf, log, o);
  EXPECT_DOUBLE_EQ(from_model.initial_state.q, 0.5);
  EXPECT_NEAR(from_model.find("q")->metrics.relerr_percent, 0.0, 1e-9);

  o.initial_state = InitialStatePolicy::zero;
  const ValidationResult zero = validate_model(mf, log, o);
  EXPECT_EQ(zero.initial_state.q, 0.0);
  EXPECT_GT(zero.find("q")->metrics.max_abs_error, 0.1);

  EXPECT_EQ(axisid::parse_enum<InitialStatePolicy>("log"), InitialStatePolicy::log);
  EXPECT_THROW(axisid::parse_enum<InitialStatePolicy>("first"), std::invalid_argument);
}

TEST(Validation, AGivenInitialStateIsUsedAndRecordedButNotParsed) {
  ModelFile mf = paper_closed_loop();
  mf.initial_state = axis::InitialState{0.5, 0.0};
  const Experiment log = velocity_steps_log(mf);  // starts at q = 0.5 rad
  mf.initial_state.reset();
  ValidationOptions o;
  o.closed_loop = true;
  o.initial_state = InitialStatePolicy::given;
  o.given_initial_state = {0.5, 0.0};
  const ValidationResult r = validate_model(mf, log, o);
  EXPECT_EQ(r.initial_policy, InitialStatePolicy::given);
  EXPECT_DOUBLE_EQ(r.initial_state.q, 0.5);
  EXPECT_NEAR(r.find("q")->metrics.relerr_percent, 0.0, 1e-9);
  EXPECT_EQ(to_string(InitialStatePolicy::given), "given");
  EXPECT_THROW(axisid::parse_enum<InitialStatePolicy>("given"), std::invalid_argument);
  o.given_initial_state.w = std::nan("");
  EXPECT_NE(o.check().find("initial state must be finite"), std::string::npos) << o.check();
  EXPECT_THROW(validate_model(mf, log, o), std::invalid_argument);
}

// The fit report's validation: per log the mode the fit used (closed loop when the model's
// controller finds its reference, else open loop on u) and the fit's initial state.
TEST(Validation, FittedLogsAreValidatedInTheirOwnModeFromTheFitsInitialStates) {
  const ModelFile mf = paper_closed_loop();
  DataSet data;
  data.experiments.push_back(velocity_steps_log(mf));
  GenerateOptions g;
  g.kind = Excitation::current_steps;
  g.duration = 0.1;
  data.experiments.push_back(generate_log(mf, g));
  Experiment no_input = data.experiments[1];
  no_input.remove_channel("u");
  no_input.set_name("no_input");
  data.experiments.push_back(no_input);
  const std::vector<axis::InitialState> x0{{0.0, 0.0}, {0.25, 0.0}, {0.0, 0.0}};
  const auto rs = validate_fitted_logs(mf, data, x0);
  ASSERT_EQ(rs.size(), 2u) << "a log with neither reference nor u is left out";
  EXPECT_EQ(rs[0].experiment, "velocity_steps");
  EXPECT_TRUE(rs[0].closed_loop);
  EXPECT_EQ(rs[0].input_name, "w_ref");
  EXPECT_NE(rs[0].find("u"), nullptr);
  EXPECT_NEAR(rs[0].find("w")->metrics.fit_percent, 100.0, 1e-6);
  EXPECT_EQ(rs[1].experiment, "current_steps");
  EXPECT_FALSE(rs[1].closed_loop);
  EXPECT_EQ(rs[1].input_name, "u");
  for (const auto& r : rs) EXPECT_EQ(r.initial_policy, InitialStatePolicy::given);
  EXPECT_DOUBLE_EQ(rs[1].initial_state.q, 0.25);
  // The simulation started there: the model's q is offset by 0.25 rad from the log's.
  EXPECT_NEAR(rs[1].simulation.q(0), 0.25, 1e-12);

  // Without initial states the options' policy applies; a wrong count is refused.
  ValidationOptions o;
  o.initial_state = InitialStatePolicy::zero;
  const auto plain = validate_fitted_logs(mf, data, {}, o);
  ASSERT_EQ(plain.size(), 2u);
  EXPECT_EQ(plain[1].initial_policy, InitialStatePolicy::zero);
  EXPECT_THROW(validate_fitted_logs(mf, data, {{0.0, 0.0}}), std::invalid_argument);

  // A model without controller validates every log open loop.
  ModelFile open;
  open.model = mf.model;
  const auto ol = validate_fitted_logs(open, data, x0);
  ASSERT_EQ(ol.size(), 2u);
  EXPECT_FALSE(ol[0].closed_loop);
  EXPECT_EQ(ol[0].input_name, "u");
}

TEST(Validation, SkippedSamplesAreLeftOutOfMetricsAndCorrelations) {
  const ModelFile truth = paper_closed_loop();
  const Experiment log = velocity_steps_log(truth, 5.0);
  ValidationOptions o;
  o.closed_loop = true;
  o.skip = 50;
  const ValidationResult r = validate_model(truth, log, o);
  const auto* i = r.find("i");
  EXPECT_EQ(i->metrics.samples, log.size() - 50);
  const Eigen::Index n = log.size() - 50;
  EXPECT_NEAR(i->metrics.rmse,
              (i->measured.tail(n) - i->simulated.tail(n)).norm() / std::sqrt(double(n)), 1e-12);
  ASSERT_TRUE(i->whiteness.has_value());
  EXPECT_NEAR(i->whiteness->bound, 2.58 / std::sqrt(double(n)), 1e-12);
}

TEST(Validation, AZeroResidualLeavesTheCorrelationsOutWithANote) {
  const ModelFile mf = paper_closed_loop();
  ValidationOptions o;
  o.closed_loop = true;
  const ValidationResult r = validate_model(mf, velocity_steps_log(mf), o);
  const auto* u = r.find("u");
  EXPECT_FALSE(u->whiteness.has_value());
  EXPECT_NE(u->note.find("zero"), std::string::npos) << u->note;
}

TEST(Validation, RefusesMissingChannelsBadOptionsAndMissingController) {
  ModelFile open;
  open.model = axis::AxisModel::paper();
  Experiment log = velocity_steps_log(paper_closed_loop());
  ValidationOptions o;
  o.closed_loop = true;
  EXPECT_THROW(validate_model(open, log, o), std::invalid_argument);  // no controller

  Experiment no_u = log;
  no_u.remove_channel("u");
  try {
    validate_model(open, no_u, {});
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("'u'"), std::string::npos) << e.what();
  }
  Experiment no_ref = log;
  no_ref.remove_channel("w_ref");
  EXPECT_THROW(validate_model(paper_closed_loop(), no_ref, o), InputError);

  ValidationOptions bad;
  bad.skip = -1;
  EXPECT_THROW(validate_model(open, log, bad), std::invalid_argument);
  bad = {};
  bad.correlation.max_lag = 0;
  EXPECT_THROW(validate_model(open, log, bad), std::invalid_argument);
  bad = {};
  bad.skip = log.size();
  EXPECT_THROW(validate_model(open, log, bad), InputError);
}

// EMPS cross-test with the published IDIM-LS parameters in a clean 1 ms loop (README figures:
// position 0.0016 %, velocity 0.187 %, force 5.44 %; relerr(force) = relerr(u), force = gtau u).
TEST(ValidationEmps, IdimLsParametersReproduceTheCleanLoopCrossTestFigures) {
  AXISID_SHARED_FILE_OR_SKIP(path, "datasets/emps/DATA_EMPS_PULSES.mat");
  const ModelFile mf =
      axis::load_model_file(testing::source_dir() / "datasets/emps/idim_ls_reference.json");
  LogReadOptions ro;
  ro.column_map = parse_column_map({"u=vir,q=qm,q_ref=qg,d=pulses_N"});
  const Experiment log = read_log(path, ro);
  ValidationOptions o;
  o.closed_loop = true;
  o.skip = 50;
  o.initial_state = InitialStatePolicy::log;
  const ValidationResult r = validate_model(mf, log, o);  // default: EMPS conventions
  ASSERT_TRUE(r.disturbance);
  EXPECT_EQ(r.find("w")->measured_from, "emps_velocity(q, 100 Hz)");
  EXPECT_EQ(r.find("w")->simulated_from, "w");
  ASSERT_NE(r.find("q"), nullptr);
  ASSERT_NE(r.find("w"), nullptr);
  ASSERT_NE(r.find("u"), nullptr);
  EXPECT_NEAR(r.find("q")->metrics.relerr_percent, 0.0016, 0.0004);
  EXPECT_NEAR(r.find("w")->metrics.relerr_percent, 0.187, 0.01);
  EXPECT_NEAR(r.find("u")->metrics.relerr_percent, 5.44, 0.1);
}

}  // namespace
}  // namespace axisid::ident

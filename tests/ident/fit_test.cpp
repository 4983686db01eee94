#include "axisid/ident/fit.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include <algorithm>
#include <array>
#include <limits>
#include <numbers>
#include <regex>
#include <string>
#include "axisid/axis/errors.hpp"
#include "axisid/axis/model_file.hpp"
#include "axisid/axis/simulator.hpp"
#include "axisid/ident/log_io.hpp"
#include "axisid/ident/synthetic.hpp"
#include "test_support.hpp"

namespace {

using namespace axisid;
using axis::Param;

axis::ModelFile paper_axis() {
  return axis::load_model_file(axisid::testing::source_dir() / "datasets/models/theta4.json");
}

// A template with the structure and controller of the paper's axis and no parameter values.
axis::ModelFile empty_template() {
  return axis::load_model_file(axisid::testing::source_dir() / "datasets/templates/theta4.json",
                               /*partial=*/true);
}

ident::DataSet paper_logs(double noise_i, double noise_w, std::uint64_t seed) {
  const auto truth = paper_axis();
  ident::GenerateOptions cur;
  cur.kind = ident::Excitation::current_steps;
  cur.duration = 0.3;
  cur.noise_i = noise_i;
  cur.seed = seed;
  ident::GenerateOptions vel;
  vel.kind = ident::Excitation::velocity_steps;
  vel.duration = 10.0;
  vel.amplitude = 100.0;
  vel.noise_i = noise_i;
  vel.noise_w = noise_w;
  vel.seed = seed + 1;
  ident::DataSet d;
  d.experiments.push_back(ident::generate_log(truth, cur));
  d.experiments.push_back(ident::generate_log(truth, vel));
  return d;
}

const Param kPaperParams[] = {Param::K, Param::w0, Param::xi, Param::h,
                              Param::d, Param::k,  Param::T};

TEST(Fit, NoiseFreePaperAxisIsRecoveredWithinHalfAPercentFromNoGuess) {
  const auto truth = paper_axis();
  ident::FitOptions o;
  const auto r = ident::fit(empty_template(), paper_logs(0.0, 0.0, 3), o);
  for (Param p : kPaperParams) {
    const double est = r.model.model[p], ref = truth.model[p];
    EXPECT_NEAR(est / ref, 1.0, 5e-3) << axis::parameter_name(p) << " = " << est;
  }
  // tau_z is 0 in the paper: the estimate stays negligible against the loop's time scale.
  EXPECT_LT(r.model.model[Param::tau_z] * truth.model[Param::w0], 5e-3);
  EXPECT_TRUE(r.summary.converged) << r.summary.full_report();
  EXPECT_GE(r.summary.stages.size(), 3u);
}

TEST(Fit, NoisyPaperAxisEstimatesLieWithinThreeStandardErrorsAndFivePercent) {
  const auto truth = paper_axis();
  const auto r = ident::fit(empty_template(), paper_logs(5.0, 2.0, 21), ident::FitOptions{});
  for (const auto& pe : r.parameters) {
    if (pe.id == Param::tau_z) continue;
    const double ref = truth.model[pe.id];
    EXPECT_NEAR(pe.value / ref, 1.0, 0.05) << pe.name;
    EXPECT_GT(pe.std_error, 0.0) << pe.name;
    EXPECT_LE(std::abs(pe.value - ref), 3.0 * pe.std_error)
        << pe.name << " = " << pe.value << " +- " << pe.std_error << " (true " << ref << ")";
  }
}

TEST(Fit, FixedParametersStayAtTheirValue) {
  auto tmpl = empty_template();
  tmpl.model.set(Param::h, 70.0);
  tmpl.record(Param::h).fixed = true;
  tmpl.record(Param::h).given = true;
  ident::FitOptions o;
  o.global_max_evaluations = 50;
  o.local_max_evaluations = 100;
  const auto r = ident::fit(tmpl, paper_logs(0.0, 0.0, 5), o);
  EXPECT_EQ(r.model.model[Param::h], 70.0);
  for (const auto& pe : r.parameters) {
    if (pe.id == Param::h) {
      EXPECT_TRUE(pe.fixed);
    }
  }
}

TEST(Fit, ALogWithoutTheNeededChannelsIsRefusedNamingIt) {
  ident::Experiment e("bad", "bad.csv", Eigen::VectorXd::LinSpaced(100, 0, 0.099), 1e-3);
  e.add_channel({"w", "rad/s", Eigen::VectorXd::Zero(100)});
  ident::DataSet d;
  d.experiments.push_back(e);
  try {
    ident::fit(empty_template(), d, ident::FitOptions{});
    FAIL();
  } catch (const InputError& err) {
    EXPECT_NE(std::string(err.what()).find("bad.csv"), std::string::npos) << err.what();
    EXPECT_NE(std::string(err.what()).find("'u'"), std::string::npos) << err.what();
  }
}

TEST(Fit, BadOptionsAreRefused) {
  ident::FitOptions o;
  o.multistart = 0;
  EXPECT_THROW(ident::fit(empty_template(), paper_logs(0, 0, 1), o), std::invalid_argument);
}

}  // namespace

// ==== Documented fit behaviours held by tests (docs/behaviours.md, "Identification"): recovery of
// a current loop with its zero and of the asymmetric dead zone and play, template bounds, the fit's
// warnings (rank deficiency naming the parameter, correlation above 0.99, a parameter on its bound,
// diverged trial models counted) and every initial-state policy, `estimate` recovering q0 and w0 of
// a log that starts in motion.
// (was tests/ident/fit_behaviour_test.cpp; its cases and helpers in namespace fit_behaviour_cases)
namespace fit_behaviour_cases {

namespace {

using namespace axisid;
using axis::Param;

axis::ModelFile load(const std::string& relative, bool partial = false) {
  return axis::load_model_file(axisid::testing::source_dir() / relative, partial);
}

axis::ModelFile parse(const std::string& text, bool partial) {
  return axis::parse_model_file(text, "<test>", partial);
}

// The estimation protocol of datasets/README.md: a 0.3 s current-step log at 10 kHz and 10 s of
// closed-loop velocity steps of 100 rad/s both ways.
ident::DataSet estimation_logs(const axis::ModelFile& truth, double noise_i, std::uint64_t seed,
                               double duration = 10.0) {
  ident::GenerateOptions cur;
  cur.kind = ident::Excitation::current_steps;
  cur.duration = 0.3;
  cur.noise_i = noise_i;
  cur.seed = seed;
  ident::GenerateOptions vel;
  vel.kind = ident::Excitation::velocity_steps;
  vel.duration = duration;
  vel.amplitude = 100.0;
  vel.noise_i = noise_i;
  vel.seed = seed + 1;
  ident::DataSet d;
  d.experiments.push_back(ident::generate_log(truth, cur));
  d.experiments.push_back(ident::generate_log(truth, vel));
  return d;
}

bool has_warning(const ident::FitResult& r, const std::string& a, const std::string& b = "") {
  for (const auto& w : r.summary.warnings)
    if (w.find(a) != std::string::npos && w.find(b) != std::string::npos) return true;
  return false;
}

std::string warnings(const ident::FitResult& r) {
  std::string s;
  for (const auto& w : r.summary.warnings) s += "\n  " + w;
  return s.empty() ? " (none)" : s;
}

const ident::ParameterEstimate& estimate(const ident::FitResult& r, Param p) {
  for (const auto& pe : r.parameters)
    if (pe.id == p) return pe;
  throw std::logic_error("no such parameter in the fit");
}

const char* kTheta4Controller = R"("controller": {"type": "velocity_pi", "Ts": 0.001, "kp": 2.0,
  "ki": 20.0, "u_max": 1500.0, "encoder_counts_per_rev": 200000, "velocity_estimate": "difference"},
  "units": {"u": "mA", "i": "mA", "w": "rad/s", "q": "rad"})";

// The paper's axis with the electronics fixed at their true values, the drive and mechanics free
// within `bounds` (a JSON object).
axis::ModelFile drive_template(const std::string& bounds) {
  return parse(std::string(R"({"structure": {"electronic": "second_order",
    "nonlinearity": "deadzone_hysteresis", "mechanics": "first_order"},
    "parameters": {"K": 0.9955, "w0": 730.97, "xi": 0.4258, "tau_z": 0},
    "fixed": ["K", "w0", "xi", "tau_z"], "bounds": )") +
                   bounds + ", " + kTheta4Controller + "}",
               true);
}

// ---- recovery -------------------------------------------------------------------------------

TEST(FitRecovery, TheCurrentLoopZeroOfTheta5IsRecoveredWithEveryOtherParameter) {
  const auto truth = load("datasets/models/theta5.json");
  ASSERT_GT(truth.model[Param::tau_z], 0.0);
  const auto r = ident::fit(load("datasets/templates/theta5.json", true),
                            estimation_logs(truth, 0.0, 7), ident::FitOptions{});
  EXPECT_TRUE(r.summary.converged) << r.summary.full_report();
  for (const auto& pe : r.parameters) {
    const double ref = truth.model[pe.id];
    const double tol = pe.id == Param::tau_z ? 0.02 : 0.005;
    EXPECT_NEAR(pe.value / ref, 1.0, tol)
        << pe.name << " = " << pe.value << " (true " << ref << ")";
  }
  // The zero is a free parameter off its bound, with a standard error.
  const auto& tz = estimate(r, Param::tau_z);
  EXPECT_FALSE(tz.at_bound);
  EXPECT_GT(tz.std_error, 0.0);
}

TEST(FitRecovery, TheAsymmetricDeadZoneEdgesAndThePlayAreRecovered) {
  const std::string structure = R"("structure": {"electronic": "second_order",
    "nonlinearity": "deadzone_hysteresis_asymmetric", "mechanics": "first_order"})";
  const auto truth = parse("{" + structure + R"(, "parameters": {"K": 0.9955, "w0": 730.97,
    "xi": 0.4258, "tau_z": 0, "h": 75, "d_pos": 40, "d_neg": 80, "k": 0.5969, "T": 0.539}, )" +
                               kTheta4Controller + "}",
                           false);
  const auto tmpl =
      parse("{" + structure + R"(, "parameters": {}, )" + kTheta4Controller + "}", true);
  const auto r = ident::fit(tmpl, estimation_logs(truth, 0.0, 11), ident::FitOptions{});
  EXPECT_TRUE(r.summary.converged) << r.summary.full_report();
  for (Param p :
       {Param::K, Param::w0, Param::xi, Param::h, Param::d_pos, Param::d_neg, Param::k, Param::T}) {
    const double est = r.model.model[p], ref = truth.model[p];
    EXPECT_NEAR(est / ref, 1.0, 0.01) << axis::parameter_name(p) << " = " << est;
  }
  // The two edges are told apart: 40 and 80 mA, not their mean.
  EXPECT_GT(r.model.model[Param::d_neg] - r.model.model[Param::d_pos], 35.0);
}

// ---- template bounds ------------------------------------------------------------------------

TEST(FitBounds, EstimatesStayInsideTheTemplateBoundsAndRecoverTheTruth) {
  const auto truth = load("datasets/models/theta4.json");
  const auto tmpl = drive_template(R"({"h": [50, 100], "d": [80, 150], "k": [0.3, 1.0],
                                       "T": [0.2, 1.0]})");
  ident::DataSet d;
  d.experiments.push_back(estimation_logs(truth, 1.0, 3, 6.0).experiments[1]);
  const auto r = ident::fit(tmpl, d, ident::FitOptions{});
  const std::pair<Param, std::array<double, 2>> box[] = {
      {Param::h, {50, 100}}, {Param::d, {80, 150}}, {Param::k, {0.3, 1.0}}, {Param::T, {0.2, 1.0}}};
  for (const auto& [p, b] : box) {
    const auto& pe = estimate(r, p);
    EXPECT_EQ(pe.lower, b[0]) << pe.name;
    EXPECT_EQ(pe.upper, b[1]) << pe.name;
    EXPECT_GE(pe.value, b[0]) << pe.name;
    EXPECT_LE(pe.value, b[1]) << pe.name;
    EXPECT_FALSE(pe.at_bound) << pe.name;
    EXPECT_NEAR(pe.value / truth.model[p], 1.0, 0.01) << pe.name;
  }
  EXPECT_FALSE(has_warning(r, "search bound")) << warnings(r);
}

TEST(FitBounds, ABoundThatExcludesTheTruthHoldsTheEstimateOnItWithAWarning) {
  const auto truth = load("datasets/models/theta4.json");  // h = 75
  const auto tmpl = drive_template(R"({"h": [40, 60]})");
  ident::DataSet d;
  d.experiments.push_back(estimation_logs(truth, 1.0, 3, 6.0).experiments[1]);
  const auto r = ident::fit(tmpl, d, ident::FitOptions{});
  const auto& h = estimate(r, Param::h);
  EXPECT_GE(h.value, 40.0);
  EXPECT_LE(h.value, 60.0);
  EXPECT_NEAR(h.value, 60.0, 1e-6 * 20);
  EXPECT_TRUE(h.at_bound);
  EXPECT_TRUE(has_warning(r, "'h' = 60 lies on its search bound [40, 60]")) << warnings(r);
  // The interval is clipped to the box.
  EXPECT_LE(h.ci_high, 60.0);
  // No other parameter is reported on a bound.
  for (const auto& pe : r.parameters) {
    if (pe.id != Param::h) {
      EXPECT_FALSE(has_warning(r, "'" + pe.name + "' =")) << warnings(r);
    }
  }
}

// ---- warnings ---------------------------------------------------------------------------------

TEST(FitWarnings, AParameterTheDataNeverExerciseIsNamedRankDeficient) {
  // Asymmetric dead zone driven by a command that never goes negative: the play output stays
  // above -h/2 > -d_neg, the lower edge is never reached, and nothing in the data depends on
  // d_neg (an exactly zero Jacobian column).
  const std::string structure = R"("structure": {"electronic": "static",
    "nonlinearity": "deadzone_hysteresis_asymmetric", "mechanics": "first_order"},
    "units": {"u": "mA", "i": "mA", "w": "rad/s", "q": "rad"})";
  const auto truth = parse("{" + structure + R"(, "parameters": {"K": 1, "h": 75, "d_pos": 40,
                           "d_neg": 80, "k": 0.6, "T": 0.5}})",
                           false);
  const auto tmpl = parse("{" + structure + R"(, "parameters": {"K": 1}, "fixed": ["K"]})", true);
  const double levels[] = {0, 150, 300, 100, 250, 0, 200, 50};
  const int n = 6001;
  Eigen::VectorXd t(n), u(n);
  for (int k = 0; k < n; ++k) {
    t(k) = k * 1e-3;
    u(k) = levels[std::min(7, static_cast<int>(t(k) / 0.75))];
  }
  const auto sim = axis::simulate_open_loop(truth.model, t, u);
  ASSERT_GT(sim.q.maxCoeff(), 1.0);
  ident::Experiment e("positive_steps", "<positive_steps>", t, 1e-3);
  e.add_channel({"u", "mA", u});
  e.add_channel({"w", "rad/s", sim.w});
  e.add_channel({"q", "rad", sim.q});
  ident::DataSet d;
  d.experiments.push_back(e);
  const auto r = ident::fit(tmpl, d, ident::FitOptions{});
  EXPECT_TRUE(has_warning(r, "rank deficient", "'d_neg'")) << warnings(r);
  for (const char* other : {"'h'", "'d_pos'", "'k'", "'T'"})
    EXPECT_FALSE(has_warning(r, "rank deficient", other)) << warnings(r);
  // What the data do see is recovered.
  for (Param p : {Param::h, Param::d_pos, Param::k, Param::T})
    EXPECT_NEAR(r.model.model[p] / truth.model[p], 1.0, 0.01) << axis::parameter_name(p);
}

TEST(FitWarnings, ACorrelationAboveNinetyNineHundredthsIsReported) {
  // The EMPS axis with its gain K free: scaling K, M, Fv, Fc and offset together leaves the
  // motion unchanged, and only the logged force i separates them. With the force channel
  // weighted 1e-6 the problem keeps full rank but K is tied to the mechanics (|rho| > 0.99);
  // weighted 1 it is not.
  const auto truth = load("datasets/emps/idim_ls_reference.json");
  ident::GenerateOptions g;
  g.kind = ident::Excitation::chirp;
  g.duration = 3.0;
  g.amplitude = 0.01;
  g.chirp_f1 = 1.5;
  ident::DataSet d;
  d.experiments.push_back(ident::generate_log(truth, g));
  auto tmpl = load("datasets/emps/fit_template.json", true);
  tmpl.record(Param::K).fixed = false;  // K = 35.15 stays the starting value
  ident::FitOptions o;
  o.threads = 1;
  o.weight_i = 1e-6;
  const auto weak = ident::fit(tmpl, d, o);
  EXPECT_TRUE(has_warning(weak, "strongly correlated", "'K'")) << warnings(weak);
  EXPECT_FALSE(has_warning(weak, "rank deficient")) << warnings(weak);
  // The reported pairs are those of the correlation matrix above 0.99, and only those.
  int pairs = 0;
  for (Eigen::Index a = 0; a < weak.correlation.rows(); ++a)
    for (Eigen::Index b = a + 1; b < weak.correlation.cols(); ++b)
      pairs += std::abs(weak.correlation(a, b)) > 0.99;
  int reported = 0;
  for (const auto& w : weak.summary.warnings)
    reported += w.find("strongly correlated") != std::string::npos;
  EXPECT_EQ(reported, pairs);
  EXPECT_GT(pairs, 0);

  o.weight_i = 1.0;
  const auto strong = ident::fit(tmpl, d, o);
  EXPECT_FALSE(has_warning(strong, "strongly correlated", "'K'")) << warnings(strong);
  EXPECT_NEAR(strong.model.model[Param::K] / 35.15, 1.0, 1e-3);
}

// The paper's axis with only k free, in a velocity loop without command saturation: a loop gain
// kp K k Ts / T above about 2 (k above about 540) is unstable and its simulation diverges.
ident::FitResult fit_k_only(double k_hi, const ident::DataSet& d) {
  const auto tmpl = parse(std::string(R"({"structure": {"electronic": "second_order",
    "nonlinearity": "deadzone_hysteresis", "mechanics": "first_order"},
    "parameters": {"K": 0.9955, "w0": 730.97, "xi": 0.4258, "tau_z": 0, "h": 75, "d": 115,
                   "T": 0.539},
    "fixed": ["K", "w0", "xi", "tau_z", "h", "d", "T"], "bounds": {"k": [0.1, )") +
                              std::to_string(k_hi) + R"(]},
    "controller": {"type": "velocity_pi", "Ts": 0.001, "kp": 2.0, "ki": 20.0,
                   "encoder_counts_per_rev": 200000, "velocity_estimate": "difference"},
    "units": {"u": "mA", "i": "mA", "w": "rad/s", "q": "rad"}})",
                          true);
  ident::FitOptions o;
  o.global_policy = ident::GlobalPolicy::always;
  o.staged = false;
  o.global_max_evaluations = 100;
  o.threads = 1;
  return ident::fit(tmpl, d, o);
}

TEST(FitWarnings, DivergedTrialModelsAreCountedInAWarningAndTheFitStillRecovers) {
  auto truth = load("datasets/models/theta4.json");
  truth.controller->u_max = std::numeric_limits<double>::infinity();
  ident::GenerateOptions g;
  g.kind = ident::Excitation::velocity_steps;
  g.duration = 3.0;
  g.amplitude = 100.0;
  ident::DataSet d;
  d.experiments.push_back(ident::generate_log(truth, g));

  const auto wide = fit_k_only(5000.0, d);
  const std::regex count_re("^([0-9]+) trial models diverged during the search");
  int diverged = -1;
  for (const auto& w : wide.summary.warnings) {
    std::smatch m;
    if (std::regex_search(w, m, count_re)) diverged = std::stoi(m[1]);
  }
  ASSERT_GT(diverged, 0) << warnings(wide);
  EXPECT_LT(diverged, wide.summary.evaluations);
  EXPECT_NEAR(wide.model.model[Param::k] / truth.model[Param::k], 1.0, 1e-3);

  // A box of stable loops only: nothing diverges and nothing is reported.
  const auto narrow = fit_k_only(100.0, d);
  EXPECT_FALSE(has_warning(narrow, "diverged")) << warnings(narrow);
  EXPECT_NEAR(narrow.model.model[Param::k] / truth.model[Param::k], 1.0, 1e-3);
}

// ---- initial-state policies ---------------------------------------------------------------

// theta4 with only k and T free (a cheap fit), its controller, and `initial_state` when given.
axis::ModelFile mechanics_template(const std::string& initial_state = "") {
  return parse(std::string(R"({"structure": {"electronic": "second_order",
    "nonlinearity": "deadzone_hysteresis", "mechanics": "first_order"},
    "parameters": {"K": 0.9955, "w0": 730.97, "xi": 0.4258, "tau_z": 0, "h": 75, "d": 115},
    "fixed": ["K", "w0", "xi", "tau_z", "h", "d"], )") +
                   (initial_state.empty() ? "" : "\"initial_state\": " + initial_state + ", ") +
                   kTheta4Controller + "}",
               true);
}

// A closed-loop velocity-step log of theta4 that starts at q0, w0.
ident::Experiment log_from(double q0, double w0, double duration = 4.0) {
  auto truth = load("datasets/models/theta4.json");
  truth.initial_state = axis::InitialState{q0, w0};
  ident::GenerateOptions g;
  g.kind = ident::Excitation::velocity_steps;
  g.duration = duration;
  g.amplitude = 100.0;
  g.step_period = 0.5;
  return ident::generate_log(truth, g);
}

ident::FitOptions with_policy(ident::FitInitialStatePolicy p) {
  ident::FitOptions o;
  o.initial_state = p;
  o.threads = 1;
  return o;
}

TEST(FitInitialState, ZeroStartsEveryLogAtRestWhateverTheTemplateSays) {
  ident::DataSet d;
  d.experiments.push_back(log_from(0.0, 0.0));
  const auto r = ident::fit(mechanics_template(R"({"q": 0.7, "w": 5})"), d,
                            with_policy(ident::FitInitialStatePolicy::zero));
  ASSERT_EQ(r.initial_states.size(), 1u);
  EXPECT_EQ(r.initial_states[0].q, 0.0);
  EXPECT_EQ(r.initial_states[0].w, 0.0);
  EXPECT_NEAR(r.model.model[Param::k] / 0.5969, 1.0, 1e-3);
}

TEST(FitInitialState, ModelUsesTheTemplatesInitialStateElseRest) {
  ident::DataSet d;
  d.experiments.push_back(log_from(0.7, 0.0));
  const auto given = ident::fit(mechanics_template(R"({"q": 0.7, "w": 0})"), d,
                                with_policy(ident::FitInitialStatePolicy::model));
  ASSERT_EQ(given.initial_states.size(), 1u);
  EXPECT_EQ(given.initial_states[0].q, 0.7);
  EXPECT_EQ(given.initial_states[0].w, 0.0);
  EXPECT_NEAR(given.model.model[Param::k] / 0.5969, 1.0, 1e-3);
  EXPECT_NEAR(given.model.model[Param::T] / 0.539, 1.0, 1e-3);
  // Without one the log is taken to start at rest at 0: the fit pays for the 0.7 rad offset.
  const auto none =
      ident::fit(mechanics_template(), d, with_policy(ident::FitInitialStatePolicy::model));
  EXPECT_EQ(none.initial_states[0].q, 0.0);
  EXPECT_GT(none.summary.final_cost, 10 * given.summary.final_cost);
}

TEST(FitInitialState, LogTakesEachLogsFirstPositionAndVelocity) {
  ident::DataSet d;
  d.experiments.push_back(log_from(0.4, 0.0));
  d.experiments.push_back(log_from(-1.25, 0.0));
  // A log with a measured (not encoder-estimated) velocity: its first sample is the truth.
  ident::Experiment tach = log_from(0.0, 0.0);
  Eigen::VectorXd w = tach.channel("w");
  w(0) = 12.5;
  tach.set_channel({"w", "rad/s", w});
  d.experiments.push_back(tach);
  const auto r = ident::fit(mechanics_template(R"({"q": 3, "w": 3})"), d,
                            with_policy(ident::FitInitialStatePolicy::log));
  ASSERT_EQ(r.initial_states.size(), 3u);
  for (std::size_t e = 0; e < 3; ++e) {
    EXPECT_EQ(r.initial_states[e].q, d.experiments[e].channel("q")(0)) << e;
    EXPECT_EQ(r.initial_states[e].w, d.experiments[e].channel("w")(0)) << e;
  }
  EXPECT_EQ(r.initial_states[2].w, 12.5);
}

TEST(FitInitialState, EstimateRecoversQ0AndW0OfALogThatStartsInMotion) {
  // The axis moves at 40 rad/s at 0.3 rad when the log starts. An encoder's velocity estimate
  // reads 0 at the first sample, so `log` gets w0 wrong; `estimate` finds both.
  const double q0 = 0.3, w0 = 40.0;
  ident::DataSet d;
  d.experiments.push_back(log_from(q0, w0));
  d.experiments.push_back(log_from(-0.2, -25.0));
  ASSERT_EQ(d.experiments[0].channel("w")(0), 0.0);
  const auto r =
      ident::fit(mechanics_template(), d, with_policy(ident::FitInitialStatePolicy::estimate));
  ASSERT_EQ(r.initial_states.size(), 2u);
  const double count = 2 * std::numbers::pi / 200000;
  EXPECT_NEAR(r.initial_states[0].q, q0, 2 * count);
  EXPECT_NEAR(r.initial_states[0].w, w0, 0.01 * w0);
  EXPECT_NEAR(r.initial_states[1].q, -0.2, 2 * count);
  EXPECT_NEAR(r.initial_states[1].w, -25.0, 0.01 * 25.0);
  // The unknowns are named per log, after the parameters.
  ASSERT_EQ(r.free_names.size(), 6u);
  EXPECT_EQ(r.free_names[2], "q0[velocity_steps]");
  EXPECT_EQ(r.free_names[3], "w0[velocity_steps]");
  EXPECT_NEAR(r.model.model[Param::k] / 0.5969, 1.0, 2e-3);
  EXPECT_NEAR(r.model.model[Param::T] / 0.539, 1.0, 2e-3);
  // `log` starts the first log at rest (w = 0 at its first sample) and fits worse.
  const auto from_log =
      ident::fit(mechanics_template(), d, with_policy(ident::FitInitialStatePolicy::log));
  EXPECT_EQ(from_log.initial_states[0].w, 0.0);
  EXPECT_GT(from_log.summary.final_cost, 10 * r.summary.final_cost);
}

}  // namespace

}  // namespace fit_behaviour_cases

// ==== The fit as a least-squares solver: the global-search policy and its recorded decision, the
// derivative-free and difference-Jacobian paths against the sensitivity one, the solver's
// reasons, and the option refusals.
// (was tests/ident/fit_solver_test.cpp; its cases and helpers in namespace fit_solver_cases)
namespace fit_solver_cases {

namespace {

using namespace axisid;
using axis::Param;

// An EMPS-like axis (static gain, Coulomb/viscous friction, inertia, cascade loop) and one
// noise-free closed-loop log of it.
axis::ModelFile friction_axis() {
  axis::ModelFile m =
      axis::load_model_file(axisid::testing::source_dir() / "datasets/emps/idim_ls_reference.json");
  return m;
}

ident::DataSet friction_log(double duration = 6.0, double noise = 0.0) {
  ident::GenerateOptions g;
  g.noise_i = noise;         // N
  g.noise_w = 1e-4 * noise;  // m/s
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

// The fit does not depend on the threads: the same estimates, standard errors, cost and counts,
// bit for bit, on one, two and three threads (with two and more the multi-start's local solves
// run side by side, on the fit's threads). With the data-derived start alone, and with the
// multi-start and the global search forced: there, on one thread, the later starts used to
// overwrite the best start's kept Jacobian and the uncertainty simulated it again, one
// evaluation more than on two threads (fit.cpp, Problem::residuals).
TEST(FitSolver, TheFitIsTheSameOnOneTwoAndThreeThreads) {
  for (const double good : {0.01, 1e-300}) {
    SCOPED_TRACE(good);
    ident::FitOptions o;
    o.good_fit_cost = good;
    o.global_max_evaluations = 60;
    std::vector<ident::FitResult> r;
    for (int t = 1; t <= 3; ++t) {
      o.threads = t;
      r.push_back(ident::fit(friction_template(), friction_log(), o));
    }
    ASSERT_GT(r[0].summary.stages.back().iterations, 2) << "too short a run to speculate in";
    for (int t = 1; t < 3; ++t) {
      SCOPED_TRACE(t + 1);
      EXPECT_EQ(r[0].summary.final_cost, r[t].summary.final_cost);
      ASSERT_EQ(r[0].parameters.size(), r[t].parameters.size());
      for (std::size_t k = 0; k < r[0].parameters.size(); ++k) {
        EXPECT_EQ(r[0].parameters[k].value, r[t].parameters[k].value) << r[0].parameters[k].name;
        EXPECT_EQ(r[0].parameters[k].std_error, r[t].parameters[k].std_error)
            << r[0].parameters[k].name;
      }
      EXPECT_EQ(r[0].summary.evaluations, r[t].summary.evaluations);
      ASSERT_EQ(r[0].summary.stages.size(), r[t].summary.stages.size());
      for (std::size_t s = 0; s < r[0].summary.stages.size(); ++s) {
        EXPECT_EQ(r[0].summary.stages[s].evaluations, r[t].summary.stages[s].evaluations) << s;
        EXPECT_EQ(r[0].summary.stages[s].jacobian_evaluations,
                  r[t].summary.stages[s].jacobian_evaluations)
            << s;
      }
    }
  }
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
            std::string::npos)
      << a.summary.stages.back().decision;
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
  EXPECT_NE(st.decision.find("disabled: global algorithm 'none'"), std::string::npos)
      << st.decision;
  EXPECT_LT(st.final_cost, st.initial_cost) << a.summary.full_report();
  EXPECT_GT(st.iterations, 0) << a.summary.full_report();
  expect_recovered(a, 1e-3);
  ident::FitOptions zero = none;
  zero.global = ident::GlobalAlgorithm::crs2;
  zero.global_max_evaluations = 0;
  const auto b = ident::fit(friction_template(), friction_log(), zero);
  EXPECT_EQ(b.summary.stages.back().search, ident::GlobalSearchState::not_run);
  EXPECT_NE(b.summary.stages.back().decision.find("disabled: 0 global evaluations"),
            std::string::npos)
      << b.summary.stages.back().decision;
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
  EXPECT_TRUE(has_warning(r, "rank deficient: the data cannot identify"))
      << r.summary.full_report();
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
  for (auto p :
       {ident::GlobalPolicy::automatic, ident::GlobalPolicy::always, ident::GlobalPolicy::never})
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

}  // namespace fit_solver_cases

// ==== The fit's stopping rule on the data's resolution (FitOptions::step_tolerance_se): the
// Levenberg-Marquardt run ends once a step moves the parameters by about a tenth of their
// standard errors, and the end is the full run's within that resolution.
// (was tests/ident/fit_stopping_test.cpp; its cases and helpers in namespace fit_stopping_cases)
namespace fit_stopping_cases {

namespace {

using namespace axisid;
using axis::Param;

// The paper axis from its empty template and bundled estimation logs (current steps at 10 kHz,
// the velocity loop at 1 kHz), the project's main fit.
ident::FitResult paper_fit(double step_tolerance_se) {
  const auto src = axisid::testing::source_dir();
  const auto tmpl = axis::load_model_file(src / "datasets/templates/theta4.json", true);
  const auto data = ident::read_logs({src / "datasets/theta4/estimation_current.csv",
                                      src / "datasets/theta4/estimation_velocity.csv"});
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
        << f.name << ": " << s.value << " against " << f.value << " (standard error " << f.std_error
        << ")";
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

}  // namespace fit_stopping_cases

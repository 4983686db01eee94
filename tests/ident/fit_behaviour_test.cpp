// Documented fit behaviours held by tests (docs/behaviours.md, "Identification"): recovery of a
// current loop with its zero and of the asymmetric dead zone and play, template bounds, the fit's
// warnings (rank deficiency naming the parameter, correlation above 0.99, a parameter on its bound,
// diverged trial models counted) and every initial-state policy, `estimate` recovering q0 and w0 of
// a log that starts in motion.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <regex>
#include <string>

#include "axisid/axis/model_file.hpp"
#include "axisid/axis/simulator.hpp"
#include "axisid/ident/fit.hpp"
#include "axisid/ident/synthetic.hpp"
#include "test_support.hpp"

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
    "fixed": ["K", "w0", "xi", "tau_z"], "bounds": )") + bounds + ", " + kTheta4Controller + "}",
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
    EXPECT_NEAR(pe.value / ref, 1.0, tol) << pe.name << " = " << pe.value << " (true " << ref << ")";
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
  const auto tmpl = parse("{" + structure + R"(, "parameters": {}, )" + kTheta4Controller + "}",
                          true);
  const auto r = ident::fit(tmpl, estimation_logs(truth, 0.0, 11), ident::FitOptions{});
  EXPECT_TRUE(r.summary.converged) << r.summary.full_report();
  for (Param p : {Param::K, Param::w0, Param::xi, Param::h, Param::d_pos, Param::d_neg, Param::k,
                  Param::T}) {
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
                           "d_neg": 80, "k": 0.6, "T": 0.5}})", false);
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
  for (const auto& w : weak.summary.warnings) reported += w.find("strongly correlated") != std::string::npos;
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
  const auto none = ident::fit(mechanics_template(), d,
                               with_policy(ident::FitInitialStatePolicy::model));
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
  const auto r = ident::fit(mechanics_template(), d,
                            with_policy(ident::FitInitialStatePolicy::estimate));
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
  const auto from_log = ident::fit(mechanics_template(), d,
                                   with_policy(ident::FitInitialStatePolicy::log));
  EXPECT_EQ(from_log.initial_states[0].w, 0.0);
  EXPECT_GT(from_log.summary.final_cost, 10 * r.summary.final_cost);
}

}  // namespace

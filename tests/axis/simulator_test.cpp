#include "axisid/axis/simulator.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include <Eigen/Core>
#include <algorithm>
#include <set>
#include <string>
#include <tuple>
#include <vector>
#include "axisid/axis/axis_model.hpp"
#include "axisid/axis/controllers.hpp"
#include "axisid/axis/errors.hpp"

namespace {

using namespace axisid::axis;

const IntegratorKind kAll[] = {IntegratorKind::exact, IntegratorKind::cvode,
                               IntegratorKind::odeint};

SimulationOptions tight(IntegratorKind k) {
  SimulationOptions o;
  o.integrator = k;
  o.rtol = 1e-10;
  o.atol = 1e-12;
  o.record_events = true;
  return o;
}

class EachIntegrator : public ::testing::TestWithParam<IntegratorKind> {};
INSTANTIATE_TEST_SUITE_P(All, EachIntegrator, ::testing::ValuesIn(kAll),
                         [](const auto& info) { return std::string(to_string(info.param)); });

// A tiny play (h) releases exactly where di/dt = 0: the first release is the step's peak.
TEST_P(EachIntegrator, SecondOrderStepHasTheAnalyticOvershootAndPeakTime) {
  AxisModel m = AxisModel::paper();
  m.set(Param::h, 1e-6);
  m.set(Param::d, 0.0);
  const double u = 1000.0;
  AxisSimulator sim(m, tight(GetParam()));
  sim.set_input(u);
  sim.advance(0.02);
  double t_peak = -1;
  for (const auto& e : sim.event_log()) {
    if (e.kind == SwitchKind::play_release) {
      t_peak = e.t;
      break;
    }
  }
  const double w0 = m[Param::w0], xi = m[Param::xi], K = m[Param::K];
  const double tp = std::numbers::pi / (w0 * std::sqrt(1 - xi * xi));
  const double os = std::exp(-std::numbers::pi * xi / std::sqrt(1 - xi * xi));
  ASSERT_GT(t_peak, 0) << "no play release located";
  EXPECT_NEAR(t_peak / tp, 1.0, 1e-4);
  AxisSimulator at_peak(m, tight(GetParam()));
  at_peak.set_input(u);
  at_peak.advance(tp);
  const double overshoot = (at_peak.current() - K * u) / (K * u);
  EXPECT_NEAR(overshoot / os, 1.0, 1e-4) << "overshoot " << overshoot << " expected " << os;
}

// The same step, sampled at 1 kHz (a restart at every sample): each integrator must locate the
// events the exact path locates, one engagement and one release per current-loop swing, at the
// same times. The variable-step integrators carry the play output p as a state of its own, and
// their integration error once let i - p drift off h/2 while the play followed, which fired
// spurious zero-length release/engage pairs at sample boundaries and, with CVODE free to change
// its step at every step, in the middle of a sample.
TEST_P(EachIntegrator, SampledStepLocatesTheSameEventsAsTheExactPath) {
  AxisModel m = AxisModel::paper();
  m.set(Param::h, 1e-6);
  m.set(Param::d, 0.0);
  auto events = [&](IntegratorKind k) {
    AxisSimulator sim(m, tight(k));
    sim.set_input(1000.0);
    for (int j = 0; j < 20; ++j) sim.advance(1e-3);
    return sim.event_log();
  };
  const auto want = events(IntegratorKind::exact);
  const auto got = events(GetParam());
  ASSERT_GE(want.size(), 8u) << "the step should engage and release the play several times";
  ASSERT_EQ(got.size(), want.size());
  for (std::size_t j = 0; j < want.size(); ++j) {
    EXPECT_EQ(got[j].kind, want[j].kind) << "event " << j;
    EXPECT_NEAR(got[j].t, want[j].t, 1e-8) << "event " << j;
  }
}

TEST_P(EachIntegrator, FirstOrderMechanicsReaches632PercentAtT) {
  AxisModel m(AxisStructure{Electronic::static_gain, Nonlinearity::none, Mechanics::first_order});
  m.set(Param::K, 2.0);
  m.set(Param::k, 0.6);
  m.set(Param::T, 0.539);
  AxisSimulator sim(m, tight(GetParam()));
  sim.set_input(10.0);
  sim.advance(0.539);
  EXPECT_NEAR(sim.velocity() / (2.0 * 0.6 * 10.0), 1 - std::exp(-1.0), 1e-7);
}

// Triangle input through a play of width h: the output follows at distance h/2 on both
// branches and is flat while the input turns: a parallelogram of width h.
TEST_P(EachIntegrator, PlayOperatorOnATriangleTracesAParallelogramOfWidthH) {
  AxisModel m(AxisStructure{Electronic::static_gain, Nonlinearity::deadzone_hysteresis,
                            Mechanics::first_order});
  m.set(Param::h, 75.0);
  m.set(Param::d, 0.0);
  auto opt = tight(GetParam());
  opt.hold = InputHold::foh;
  const double dt = 1e-3, amp = 300.0, period = 1.2;
  Eigen::VectorXd t = Eigen::VectorXd::LinSpaced(2401, 0.0, 2.4);
  Eigen::VectorXd u(t.size());
  for (Eigen::Index k = 0; k < t.size(); ++k) {
    const double ph = std::fmod(t(k), period) / period;
    u(k) = amp * (ph < 0.5 ? 4 * ph - 1 : 3 - 4 * ph);
  }
  AxisSimulator sim(m, opt);
  int rising = 0, falling = 0, flat = 0;
  double prev_p = 0;
  for (Eigen::Index k = 0; k + 1 < t.size(); ++k) {
    sim.set_input(u(k), (u(k + 1) - u(k)) / dt);
    const double p = sim.force();
    ASSERT_LE(std::abs(u(k) - p), 75.0 / 2 + 1e-9) << "play wider than h/2 at t=" << t(k);
    if (k > 200) {  // after the first engagement
      if (std::abs(p - (u(k) - 37.5)) < 1e-9) {
        ++rising;
      } else if (std::abs(p - (u(k) + 37.5)) < 1e-9) {
        ++falling;
      } else {
        ++flat;
        EXPECT_NEAR(p, prev_p, 1e-9) << "output moved inside the play at t=" << t(k);
      }
    }
    prev_p = p;
    sim.advance(dt);
  }
  EXPECT_GT(rising, 500);
  EXPECT_GT(falling, 500);
  EXPECT_GT(flat, 100);  // 75 mA of reversal at 1000 mA/s = 75 samples per turn
}

TEST_P(EachIntegrator, DeadZoneStaticMapIsZeroInsideAndShiftedOutside) {
  AxisModel m(AxisStructure{Electronic::static_gain, Nonlinearity::deadzone_hysteresis,
                            Mechanics::first_order});
  m.set(Param::h, 0.0);
  m.set(Param::d, 115.0);
  AxisSimulator sim(m, tight(GetParam()));
  for (double u = -300; u <= 300; u += 7.5) {
    sim.set_input(u);
    const double expected = u > 57.5 ? u - 57.5 : (u < -57.5 ? u + 57.5 : 0.0);
    EXPECT_NEAR(sim.force(), expected, 1e-12) << "u = " << u;
    sim.advance(1e-3);
  }
}

TEST_P(EachIntegrator, CoulombAxisBelowBreakawayNeverMoves) {
  AxisModel m(
      AxisStructure{Electronic::second_order, Nonlinearity::coulomb_viscous, Mechanics::inertia});
  m.set(Param::Fc, 20.0);
  m.set(Param::offset, -3.0);
  m.set(Param::M, 95.0);
  m.set(Param::Fv, 200.0);
  m.set(Param::xi, 1.2);  // no overshoot, so |i - offset| < Fc holds along the way
  AxisSimulator sim(m, tight(GetParam()));
  std::uint32_t state = 12345;
  for (int k = 0; k < 2000; ++k) {
    state = state * 1664525u + 1013904223u;
    const double r = (state >> 8) / double(1 << 24);  // [0, 1)
    // |i - offset| < Fc  <=>  i in (-23, 17); stay inside with margin.
    sim.set_input(-22.0 + 38.0 * r);
    sim.advance(1e-3);
    ASSERT_EQ(sim.velocity(), 0.0) << "moved at sample " << k;
  }
  EXPECT_EQ(sim.position(), 0.0);
}

// Ramp through a play and a dead zone: engagement at i = h/2, dead-zone edge at i = (h+d)/2.
TEST_P(EachIntegrator, SwitchingTimesOfARampAreLocatedWithin1ns) {
  AxisModel m(AxisStructure{Electronic::static_gain, Nonlinearity::deadzone_hysteresis,
                            Mechanics::first_order});
  m.set(Param::K, 0.9955);
  m.set(Param::h, 75.0);
  m.set(Param::d, 115.0);
  const double slope = 1000.0;  // mA/s
  auto opt = tight(GetParam());
  AxisSimulator sim(m, opt);
  for (int k = 0; k < 200; ++k) {
    sim.set_input(slope * k * 1e-3, slope);
    sim.advance(1e-3);
  }
  const double K = m[Param::K];
  const double t_engage = 37.5 / (K * slope);
  const double t_edge = (37.5 + 57.5) / (K * slope);
  std::vector<SwitchEvent> ev = sim.event_log();
  ASSERT_EQ(ev.size(), 2u);
  EXPECT_EQ(ev[0].kind, SwitchKind::play_engage);
  EXPECT_NEAR(ev[0].t, t_engage, 1e-9);
  EXPECT_EQ(ev[1].kind, SwitchKind::deadzone_edge);
  EXPECT_NEAR(ev[1].t, t_edge, 1e-9);
}

TEST_P(EachIntegrator, CoulombBreakawayOfARampIsLocatedWithin1ns) {
  AxisModel m(
      AxisStructure{Electronic::static_gain, Nonlinearity::coulomb_viscous, Mechanics::inertia});
  m.set(Param::K, 35.15);
  m.set(Param::Fc, 20.39);
  m.set(Param::offset, -3.16);
  m.set(Param::M, 95.1);
  m.set(Param::Fv, 203.5);
  const double slope = 2.0;  // V/s
  AxisSimulator sim(m, tight(GetParam()));
  for (int k = 0; k < 400; ++k) {
    sim.set_input(slope * k * 1e-3, slope);
    sim.advance(1e-3);
  }
  // Slip when K u - offset = Fc.
  const double t_slip = (20.39 - 3.16) / (35.15 * slope);
  ASSERT_FALSE(sim.event_log().empty());
  EXPECT_EQ(sim.event_log()[0].kind, SwitchKind::slip);
  EXPECT_NEAR(sim.event_log()[0].t, t_slip, 1e-9);
  EXPECT_GT(sim.velocity(), 0.0);
}

ControllerConfig paper_velocity_pi() {
  ControllerConfig c;
  c.type = ControllerType::velocity_pi;
  c.Ts = 1e-3;
  c.kp = 2.0;
  c.ki = 20.0;
  c.u_max = 1500.0;
  return c;
}

// 5 s of the paper's axis in its velocity loop, reversing every 0.25 s: the play engages and
// releases and both dead-zone edges are crossed at every reversal.
SimulationResult five_second_run(const SimulationOptions& o) {
  const int n = 5001;
  Eigen::VectorXd t = Eigen::VectorXd::LinSpaced(n, 0.0, 5.0);
  Eigen::VectorXd w_ref(n);
  for (int j = 0; j < n; ++j)
    w_ref(j) = 80.0 * std::sin(2 * std::numbers::pi * 2.0 * t(j)) +
               (std::fmod(t(j), 0.5) < 0.25 ? 40.0 : -40.0);
  return simulate_closed_loop(AxisModel::paper(), paper_velocity_pi(), t, w_ref, Eigen::VectorXd(),
                              o);
}

SimulationResult five_second_run(IntegratorKind k, double rtol = 1e-10, double atol = 1e-10) {
  SimulationOptions o;
  o.integrator = k;
  o.rtol = rtol;
  o.atol = atol;
  return five_second_run(o);
}

double rel_diff(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  return (a - b).cwiseAbs().maxCoeff() / b.cwiseAbs().maxCoeff();
}

TEST(Integrators, CvodeOdeintAndExactAgreeOnAFiveSecondClosedLoopRun) {
  const auto cv = five_second_run(IntegratorKind::cvode);
  const auto od = five_second_run(IntegratorKind::odeint);
  const auto ex = five_second_run(IntegratorKind::exact);
  EXPECT_GT(cv.n_events, 40) << "the run should cross the switching points many times";
  EXPECT_LT(rel_diff(od.w, cv.w), 1e-5);
  EXPECT_LT(rel_diff(od.q, cv.q), 1e-5);
  EXPECT_LT(rel_diff(od.u, cv.u), 1e-5);
  EXPECT_LT(rel_diff(ex.w, cv.w), 1e-5);
  EXPECT_LT(rel_diff(ex.q, cv.q), 1e-5);
  EXPECT_LT(rel_diff(ex.i, cv.i), 1e-5);
  EXPECT_EQ(ex.n_events, cv.n_events);
}

// The fused closed loop of the exact path gives what stepping an AxisSimulator gives.
TEST(Integrators, FusedExactClosedLoopEqualsSteppingTheSimulator) {
  const int n = 3001;
  Eigen::VectorXd t = Eigen::VectorXd::LinSpaced(n, 0.0, 3.0);
  Eigen::VectorXd w_ref(n);
  for (int j = 0; j < n; ++j)
    w_ref(j) = 80.0 * std::sin(2 * std::numbers::pi * 2.0 * t(j)) +
               (std::fmod(t(j), 0.5) < 0.25 ? 40.0 : -40.0);
  ControllerConfig c = paper_velocity_pi();
  c.sensor.resolution = 2 * std::numbers::pi / 200000;
  SimulationOptions o;
  o.integrator = IntegratorKind::exact;
  o.record_events = true;
  const auto fused = simulate_closed_loop(AxisModel::paper(), c, t, w_ref, Eigen::VectorXd(), o);
  AxisSimulator sim(AxisModel::paper(), o);
  Controller ctl(c);
  ctl.reset(c.sensor.quantize(sim.position()));
  for (int k = 0; k < n; ++k) {
    const double qm = c.sensor.quantize(sim.position());
    const double u = ctl.step(w_ref(k), qm);
    sim.set_input(u);
    ASSERT_EQ(fused.u(k), u) << "sample " << k;
    ASSERT_EQ(fused.i(k), sim.current()) << "sample " << k;
    ASSERT_EQ(fused.w(k), sim.velocity()) << "sample " << k;
    ASSERT_EQ(fused.q(k), sim.position()) << "sample " << k;
    if (k + 1 < n) sim.advance(c.Ts);
  }
  EXPECT_GT(fused.n_events, 40);
  EXPECT_EQ(fused.n_events, sim.events());
  ASSERT_EQ(fused.events.size(), sim.event_log().size());
  for (std::size_t j = 0; j < fused.events.size(); ++j) {
    EXPECT_EQ(fused.events[j].t, sim.event_log()[j].t);
    EXPECT_EQ(fused.events[j].kind, sim.event_log()[j].kind);
  }
}

// CVODE at the default tolerances (what callers get) meets the agreement the tests demand.
TEST(Integrators, CvodeAtDefaultTolerancesAgreesWithExact) {
  SimulationOptions o;
  o.integrator = IntegratorKind::cvode;
  const auto cv = five_second_run(o);
  const auto ex = five_second_run(IntegratorKind::exact);
  EXPECT_LT(rel_diff(cv.w, ex.w), 1e-5);
  EXPECT_LT(rel_diff(cv.q, ex.q), 1e-5);
  EXPECT_LT(rel_diff(cv.i, ex.i), 1e-5);
  EXPECT_EQ(cv.n_events, ex.n_events);
}

// The tolerances the CVODE speed benchmark quotes (rtol = atol = 2e-6) still meet the agreement
// the issue demands on the 5 s run: a speed figure is only quoted where the accuracy holds.
TEST(Integrators, CvodeAtTheBenchmarkTolerancesAgreesWithExact) {
  const auto cv = five_second_run(IntegratorKind::cvode, 2e-6, 2e-6);
  const auto ex = five_second_run(IntegratorKind::exact);
  EXPECT_LT(rel_diff(cv.w, ex.w), 1e-5);
  EXPECT_LT(rel_diff(cv.q, ex.q), 1e-5);
  EXPECT_LT(rel_diff(cv.i, ex.i), 1e-5);
  EXPECT_EQ(cv.n_events, ex.n_events);
  // 19.3 steps per sample measured: more would mean an inexact corrector or a lost step-size
  // setting (each costs CVODE extra steps at the same accuracy).
  EXPECT_GT(cv.integrator_steps, 10 * 5000) << "a restart per sample takes several steps each";
  EXPECT_LT(cv.integrator_steps, 22 * 5000);
}

using Channel = Eigen::VectorXd SimulationResult::*;
constexpr Channel kChannels[] = {
    &SimulationResult::t, &SimulationResult::u,   &SimulationResult::i,  &SimulationResult::w,
    &SimulationResult::q, &SimulationResult::q_m, &SimulationResult::w_m};

// Every member of a result, so that a member the reusing overloads forget to write shows.
void expect_same_result(const SimulationResult& a, const SimulationResult& b, const char* what) {
  for (Channel m : kChannels) {
    ASSERT_EQ((a.*m).size(), (b.*m).size()) << what;
    EXPECT_TRUE((a.*m) == (b.*m)) << what;
  }
  EXPECT_EQ(a.n_events, b.n_events) << what;
  EXPECT_EQ(a.integrator_steps, b.integrator_steps) << what;
  ASSERT_EQ(a.events.size(), b.events.size()) << what;
  for (std::size_t j = 0; j < a.events.size(); ++j) {
    EXPECT_EQ(a.events[j].t, b.events[j].t) << what;
    EXPECT_EQ(a.events[j].kind, b.events[j].kind) << what;
  }
}

// A result full of values no run produces.
void fill_with_junk(SimulationResult& r, Eigen::Index n) {
  for (Channel m : kChannels) (r.*m) = Eigen::VectorXd::Constant(n, std::nan(""));
  r.n_events = -7;
  r.integrator_steps = -7;
  r.events.assign(3, SwitchEvent{-1.0, SwitchKind::slip});
}

// Writing into a kept result reuses its arrays and gives exactly what a fresh result gets, for
// every integrator and both drivers, whatever the kept result held before (another length,
// junk of the same length); inputs may be the result's own channels, t only as out.t.
TEST_P(EachIntegrator, ARunIntoAKeptResultEqualsAFreshRun) {
  const int n = 801;
  Eigen::VectorXd t = Eigen::VectorXd::LinSpaced(n, 0.0, 0.8);
  Eigen::VectorXd w_ref(n);
  for (int j = 0; j < n; ++j) w_ref(j) = std::fmod(t(j), 0.4) < 0.2 ? 60.0 : -60.0;
  SimulationOptions o = tight(GetParam());
  o.record_events = true;
  const ControllerConfig c = paper_velocity_pi();
  const AxisModel m = AxisModel::paper();
  const auto fresh = simulate_closed_loop(m, c, t, w_ref, Eigen::VectorXd(), o);
  ASSERT_GT(fresh.n_events, 4);

  SimulationResult kept;
  fill_with_junk(kept, 1201);
  simulate_closed_loop(kept, m, c, t, w_ref, Eigen::VectorXd(), o);
  expect_same_result(kept, fresh, "closed loop after a longer junk result");
  fill_with_junk(kept, n);
  const double* junk = kept.q.data();
  simulate_closed_loop(kept, m, c, t, w_ref, Eigen::VectorXd(), o);
  EXPECT_EQ(kept.q.data(), junk) << "same length: the arrays are reused";
  expect_same_result(kept, fresh, "closed loop over junk of the same length");

  const auto open_fresh = simulate_open_loop(m, t, fresh.u, o);
  fill_with_junk(kept, n);
  simulate_open_loop(kept, m, t, fresh.u, o);
  expect_same_result(kept, open_fresh, "open loop over junk");

  // The inputs as the result's own channels: t = out.t, u = out.u (open loop), the reference
  // = out.w (closed loop).
  SimulationResult alias = fresh;
  simulate_open_loop(alias, m, alias.t, alias.u, o);
  expect_same_result(alias, open_fresh, "open loop with t = out.t, u = out.u");
  alias = fresh;
  const Eigen::VectorXd w_copy = fresh.w;
  const auto on_w = simulate_closed_loop(m, c, t, w_copy, Eigen::VectorXd(), o);
  simulate_closed_loop(alias, m, c, alias.t, alias.w, Eigen::VectorXd(), o);
  expect_same_result(alias, on_w, "closed loop with the reference = out.w");

  // t as another channel would be overwritten while it is still read: refused.
  alias = fresh;
  alias.u = t;
  try {
    simulate_open_loop(alias, m, alias.u, fresh.u, o);
    ADD_FAILURE() << "t = out.u was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("only out.t may be passed as t"), std::string::npos)
        << e.what();
  }
}

TEST(Simulator, SampleTimesThatDoNotIncreaseAreRefusedNamingTheFirst) {
  // A repeated time, a step back and a NaN, each at a sample of its own, and later offenders
  // too: the message names the first (every run checks its clock in one pass first).
  const AxisModel m = AxisModel::paper();
  for (const auto& [at, bad, shown] : {std::tuple{5, 4e-3, "t[5] = 0.004 after 0.004"},
                                       std::tuple{37, 1e-3, "t[37] = 0.001 after 0.036"},
                                       std::tuple{63, std::nan(""), "t[63] = nan after 0.062"}}) {
    Eigen::VectorXd t = Eigen::VectorXd::LinSpaced(100, 0.0, 0.099);
    t(at) = bad;
    t(90) = t(89);  // a later offender
    try {
      (void)simulate_open_loop(m, t, Eigen::VectorXd::Zero(100), SimulationOptions{});
      ADD_FAILURE() << "accepted: " << shown;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(shown), std::string::npos) << e.what();
    }
  }
}

TEST(Simulator, ABadModelIsRefusedNamingTheParameter) {
  AxisModel m = AxisModel::paper();
  m.set(Param::xi, -0.1);
  try {
    AxisSimulator sim(m, SimulationOptions{});
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("'xi'"), std::string::npos) << e.what();
  }
}

TEST(Simulator, ADivergingModelIsReportedNotAborted) {
  AxisModel m(AxisStructure{Electronic::static_gain, Nonlinearity::none, Mechanics::first_order});
  m.set(Param::k, 1.0);
  m.set(Param::T, 1.0);
  SimulationOptions o;
  o.blowup = 1e3;
  Eigen::VectorXd t = Eigen::VectorXd::LinSpaced(100, 0.0, 0.099);
  Eigen::VectorXd u = Eigen::VectorXd::Constant(100, 1e6);
  EXPECT_THROW(simulate_open_loop(m, t, u, o), axisid::NumericalError);
}

}  // namespace

// A log's clock whose steps differ from sample to sample by far more than rounding (DATA_EMPS:
// 0.99998396 and 1.00002406 ms) shares the cached propagator of the mean step: the result must
// still be the exact zero-order-hold solution for each sample's own step. Both corrections:
// with T = 0.05 s (|M eps| ~ 5e-7) by the series of exp(M eps), with T = 1 s (|M eps| ~ 5e-8)
// folded into the propagator at first order, exp(M dt)(I + eps M) (a sign or a factor wrong
// in either is an error of order eps |M z| per sample, 1e-8 here).
TEST(ExactPath, AJitteringClockGivesTheExactSolutionOfEachStep) {
  for (const double T : {0.05, 1.0}) {
    SCOPED_TRACE(T);
    AxisStructure s;
    s.electronic = Electronic::static_gain;
    s.nonlinearity = Nonlinearity::none;
    AxisModel m(s);
    m.set(Param::K, 1.2);
    m.set(Param::k, 0.8);
    m.set(Param::T, T);
    const int n = 2000;
    Eigen::VectorXd t(n), u(n);
    t(0) = 0;
    for (int k = 1; k < n; ++k) t(k) = t(k - 1) + 1e-3 * (1.0 + ((k % 5) < 3 ? -1.6e-5 : 2.4e-5));
    for (int k = 0; k < n; ++k) u(k) = std::sin(7.0 * t(k)) + (k % 300 < 150 ? 0.5 : -0.5);
    SimulationOptions o;
    o.integrator = IntegratorKind::exact;
    const auto r = simulate_open_loop(m, t, u, o);
    double w = 0, q = 0, err_w = 0, err_q = 0;
    const double g = 0.8 * 1.2;
    for (int k = 0; k < n; ++k) {
      err_w = std::max(err_w, std::abs(r.w(k) - w));
      err_q = std::max(err_q, std::abs(r.q(k) - q));
      if (k + 1 == n) break;
      const double dt = t(k + 1) - t(k), e = std::exp(-dt / T), ws = g * u(k);
      q += ws * dt + (w - ws) * T * (1 - e);
      w = ws + (w - ws) * e;
    }
    EXPECT_LT(err_w, 1e-12);
    EXPECT_LT(err_q, 1e-12);
  }
}

// ==== Closed forms the model must reproduce with every integrator (docs/behaviours.md, "The axis
// model"):
// - the current loop with its stable zero,
//   G_e(s) = K (1 + tau_z s) w0^2 / (s^2 + 2 xi w0 s + w0^2):
//   the response to a staircase of steps is K sum_j du_j (h(t - t_j) + tau_z h'(t - t_j)), h the
//   unit step response of the plain second order;
// - the asymmetric play and dead zone (deadzone_hysteresis_asymmetric): the force against the
//   current under a slow triangle is a parallelogram whose sloped sides are the lines
//   i - e = d_pos -+ h/2 (e > 0) and i - e = -d_neg -+ h/2 (e < 0): two bands of width h, one
//   around each dead-zone edge, with the dead band [-d_neg, d_pos] between them.
// (was tests/axis/closed_form_test.cpp; its cases and helpers in namespace closed_form_cases)
namespace closed_form_cases {

namespace {

using namespace axisid::axis;

const IntegratorKind kAll[] = {IntegratorKind::exact, IntegratorKind::cvode,
                               IntegratorKind::odeint};

class ClosedForm : public ::testing::TestWithParam<IntegratorKind> {};
INSTANTIATE_TEST_SUITE_P(EachIntegrator, ClosedForm, ::testing::ValuesIn(kAll),
                         [](const auto& info) { return std::string(to_string(info.param)); });

// Agreement demanded of each integrator against a closed form, relative to the signal's scale.
double tolerance(IntegratorKind k) { return k == IntegratorKind::exact ? 1e-10 : 1e-6; }

// theta5's current loop (datasets/models/theta5.json): the bundled axis with a zero.
AxisModel current_loop_with_zero() {
  AxisModel m(AxisStructure{Electronic::second_order, Nonlinearity::none, Mechanics::first_order});
  m.set(Param::K, 1.012);
  m.set(Param::w0, 812.0);
  m.set(Param::xi, 0.38);
  m.set(Param::tau_z, 2e-4);
  m.set(Param::i_max, std::numeric_limits<double>::infinity());
  m.set(Param::k, 0.48);
  m.set(Param::T, 0.41);
  return m;
}

// Response of K (1 + tau_z s) w0^2 / (s^2 + 2 xi w0 s + w0^2) to a unit step at t = 0.
double step_with_zero(const AxisModel& m, double t) {
  if (t <= 0) return 0.0;
  const double K = m[Param::K], w0 = m[Param::w0], xi = m[Param::xi], tz = m[Param::tau_z];
  const double r = std::sqrt(1 - xi * xi), wd = w0 * r, decay = std::exp(-xi * w0 * t);
  const double h = 1 - decay * (std::cos(wd * t) + xi / r * std::sin(wd * t));
  const double dh = w0 / r * decay * std::sin(wd * t);
  return K * (h + tz * dh);
}

TEST_P(ClosedForm, CurrentLoopWithAZeroFollowsTheAnalyticStaircaseResponse) {
  const AxisModel m = current_loop_with_zero();
  // 10 kHz, 30 ms: a step up at 0, down past zero at 10 ms, back to rest at 20 ms.
  const int n = 301;
  const double Ts = 1e-4;
  Eigen::VectorXd t(n), u(n);
  const double steps[3][2] = {{0.0, 400.0}, {0.010, -250.0}, {0.020, 0.0}};
  for (int k = 0; k < n; ++k) {
    t(k) = k * Ts;
    u(k) = t(k) < 0.010 - 1e-12 ? steps[0][1] : t(k) < 0.020 - 1e-12 ? steps[1][1] : steps[2][1];
  }
  SimulationOptions o;
  o.integrator = GetParam();
  const SimulationResult r = simulate_open_loop(m, t, u, o);
  double worst = 0, zero_part = 0;
  for (int k = 0; k < n; ++k) {
    double want = 0, prev = 0;
    for (const auto& s : steps) {
      want += (s[1] - prev) * step_with_zero(m, t(k) - s[0] + 1e-15);
      prev = s[1];
    }
    worst = std::max(worst, std::abs(r.i(k) - want));
    // The zero's share of the response, to show the test can see it.
    double plain = 0;
    prev = 0;
    AxisModel no_zero = m;
    no_zero.set(Param::tau_z, 0.0);
    for (const auto& s : steps) {
      plain += (s[1] - prev) * step_with_zero(no_zero, t(k) - s[0] + 1e-15);
      prev = s[1];
    }
    zero_part = std::max(zero_part, std::abs(want - plain));
  }
  const double scale = m[Param::K] * 400.0;
  EXPECT_LT(worst, tolerance(GetParam()) * scale) << "max |i - closed form| = " << worst << " mA";
  // tau_z w0 / sqrt(1 - xi^2) = 0.18: the zero moves the response by a sixth of the step.
  EXPECT_GT(zero_part, 0.1 * scale);
}

TEST_P(ClosedForm, CurrentLoopWithAZeroPeaksWhereTheAnalyticDerivativeVanishes) {
  // y = K (h + tau_z h'), y' = 0 where sin(wd t) (1 - tau_z sigma) + tau_z wd cos(wd t) = 0
  // (sigma = xi w0): the first peak at t_p = (pi - atan(tau_z wd / (1 - tau_z sigma))) / wd,
  // earlier than the plain second order's pi / wd, and higher.
  const AxisModel m = current_loop_with_zero();
  const double K = m[Param::K], w0 = m[Param::w0], xi = m[Param::xi], tz = m[Param::tau_z];
  const double r = std::sqrt(1 - xi * xi), wd = w0 * r, sigma = xi * w0;
  const double tp = (M_PI - std::atan(tz * wd / (1 - tz * sigma))) / wd;
  SimulationOptions o;
  o.integrator = GetParam();
  auto current_at = [&](double t) {  // one unit step held from 0, integrated to t in one go
    AxisSimulator sim(m, o);
    sim.set_input(1.0);
    sim.advance(t);
    return sim.current();
  };
  const double peak = current_at(tp);
  EXPECT_NEAR(peak, step_with_zero(m, tp), tolerance(GetParam()) * K);
  // It is the maximum: 50 us either side the current is lower by far more than the tolerance
  // (y'' (50 us)^2 / 2 ~ 2.3e-4).
  for (double dt : {-5e-5, 5e-5}) {
    EXPECT_LT(current_at(tp + dt), peak - 1e-4 * K) << dt;
  }
  const double tp_plain = M_PI / wd;
  const double os_plain = std::exp(-M_PI * xi / r);
  EXPECT_LT(tp, 0.97 * tp_plain);
  EXPECT_LT(current_at(tp_plain), peak - 1e-3 * K);
  EXPECT_GT(peak / K - 1.0, os_plain + 0.002);  // 0.2790 against 0.2751
}

// ---- the asymmetric play and dead zone --------------------------------------------------------

struct PlayCase {
  double h = 40, d_pos = 30, d_neg = 70;
};

AxisModel asymmetric_play(const PlayCase& c) {
  AxisModel m(AxisStructure{Electronic::static_gain, Nonlinearity::deadzone_hysteresis_asymmetric,
                            Mechanics::inertia});
  m.set(Param::K, 1.0);
  m.set(Param::i_max, std::numeric_limits<double>::infinity());
  m.set(Param::h, c.h);
  m.set(Param::d_pos, c.d_pos);
  m.set(Param::d_neg, c.d_neg);
  m.set(Param::M, 1.0);
  m.set(Param::Fv, 1.0);
  return m;
}

TEST_P(ClosedForm, AsymmetricPlayAndDeadZoneTraceTheirParallelogram) {
  const PlayCase c;
  const AxisModel m = asymmetric_play(c);
  SimulationOptions o;
  o.integrator = GetParam();
  AxisSimulator sim(m, o);
  // The current in ramps of 1000 /s (first-order hold): 0 -> 200 -> -200 -> 200 -> -200.
  const double rate = 1000.0, dt = 1e-3, A = 200.0;
  const double corners[] = {A, -A, A, -A};
  double i = 0, p = 0;  // p: the play output by its definition, clamp(p, i - h/2, i + h/2)
  double worst = 0;
  // i - e on the sloped sides, by direction and sign of e
  std::vector<double> rise_pos, fall_pos, rise_neg, fall_neg;
  for (double target : corners) {
    const double dir = target > i ? 1.0 : -1.0;
    sim.set_input(i, dir * rate);
    while (std::abs(target - i) > 1e-9) {
      sim.advance(dt);
      i += dir * rate * dt;
      const double p_prev = p;
      p = std::clamp(p, i - c.h / 2, i + c.h / 2);
      const double e_want = p > c.d_pos ? p - c.d_pos : p < -c.d_neg ? p + c.d_neg : 0.0;
      const double e = sim.force();
      ASSERT_NEAR(sim.current(), i, 1e-9 * A);
      worst = std::max(worst, std::abs(e - e_want));
      if (p != p_prev && std::abs(e) > 1.0) {  // the play follows and the dead zone is passed
        (dir > 0 ? (e > 0 ? rise_pos : rise_neg) : (e > 0 ? fall_pos : fall_neg)).push_back(i - e);
      }
    }
  }
  EXPECT_LT(worst, tolerance(GetParam()) * A) << "max |force - closed form| = " << worst;
  // The four sloped sides of the parallelogram, measured on the simulated force.
  auto side = [](const std::vector<double>& v, double want, const char* name) {
    ASSERT_GE(v.size(), 20u) << name;
    for (double x : v) ASSERT_NEAR(x, want, 1e-6 * 200) << name;
  };
  side(rise_pos, c.d_pos + c.h / 2, "rising, e > 0");
  side(fall_pos, c.d_pos - c.h / 2, "falling, e > 0");
  side(rise_neg, -c.d_neg + c.h / 2, "rising, e < 0");
  side(fall_neg, -c.d_neg - c.h / 2, "falling, e < 0");
}

TEST(AsymmetricDeadZone, TheThreeIntegratorsAgreeInAVelocityLoop) {
  // The paper's axis with the asymmetric variant in its 1 kHz velocity PI, no encoder (a
  // quantised loop amplifies differences by flipping counts): 5 s of steps both ways.
  AxisModel m(AxisStructure{Electronic::second_order, Nonlinearity::deadzone_hysteresis_asymmetric,
                            Mechanics::first_order});
  const AxisModel paper = AxisModel::paper();
  for (Param p : {Param::K, Param::w0, Param::xi, Param::k, Param::T}) m.set(p, paper[p]);
  m.set(Param::tau_z, 1e-4);
  m.set(Param::i_max, std::numeric_limits<double>::infinity());
  m.set(Param::h, 75.0);
  m.set(Param::d_pos, 40.0);
  m.set(Param::d_neg, 80.0);
  ControllerConfig c;
  c.type = ControllerType::velocity_pi;
  c.Ts = 1e-3;
  c.kp = 2.0;
  c.ki = 20.0;
  c.u_max = 1500.0;
  const int n = 5001;
  Eigen::VectorXd t(n), ref(n);
  for (int k = 0; k < n; ++k) {
    t(k) = k * 1e-3;
    const int s = static_cast<int>(t(k) / 0.5) % 4;
    ref(k) = s == 0 ? 100.0 : s == 2 ? -60.0 : 0.0;
  }
  SimulationOptions o;
  o.record_events = true;
  const auto exact = simulate_closed_loop(m, c, t, ref, Eigen::VectorXd(), o);
  ASSERT_GT(exact.n_events, 20) << "the loop must cross the play and both dead-zone edges";
  for (IntegratorKind k : {IntegratorKind::cvode, IntegratorKind::odeint}) {
    o.integrator = k;
    const auto r = simulate_closed_loop(m, c, t, ref, Eigen::VectorXd(), o);
    const double dw = (r.w - exact.w).cwiseAbs().maxCoeff() / exact.w.cwiseAbs().maxCoeff();
    const double dq = (r.q - exact.q).cwiseAbs().maxCoeff() / exact.q.cwiseAbs().maxCoeff();
    const double di = (r.i - exact.i).cwiseAbs().maxCoeff() / exact.i.cwiseAbs().maxCoeff();
    EXPECT_LT(dw, 1e-5) << to_string(k);
    EXPECT_LT(dq, 1e-5) << to_string(k);
    EXPECT_LT(di, 1e-5) << to_string(k);
  }
}

}  // namespace

}  // namespace closed_form_cases

// Forward sensitivities of the exact path against their oracle, central finite differences of
// whole simulations, for every model structure and controller, open and closed loop, on runs
// that cross switching events of every kind (play engage/release, dead-zone edges, stick, slip,
// current and command saturation).
#include "axisid/axis/sensitivity.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>
#include <set>

#include <fmt/format.h>

namespace {

using namespace axisid::axis;

struct Case {
  std::string name;
  AxisModel model;
  std::optional<ControllerConfig> controller;  // closed loop when set
  SensitivityRequest request;
  Eigen::VectorXd t, input, disturbance;  // input: u (open) or the reference (closed)
  InitialState x0;
  InputHold hold = InputHold::zoh;
  std::set<SwitchKind> must_cross;  // the run must contain these events
};

SimulationOptions options(const Case& c) {
  SimulationOptions o;
  o.integrator = IntegratorKind::exact;
  o.hold = c.hold;
  o.record_events = true;
  return o;
}

SimulationResult run(const Case& c, const AxisModel& m, const InitialState& x0) {
  if (c.controller) {
    return simulate_closed_loop(m, *c.controller, c.t, c.input, c.disturbance, options(c), x0);
  }
  return simulate_open_loop(m, c.t, c.input, options(c), x0);
}

SensitivityResult run_sens(const Case& c) {
  SensitivityResult r;
  if (c.controller) {
    simulate_closed_loop_sensitivities(r, c.model, *c.controller, c.t, c.input, c.disturbance,
                                       c.request, options(c), c.x0);
  } else {
    simulate_open_loop_sensitivities(r, c.model, c.t, c.input, c.request, options(c), c.x0);
  }
  return r;
}

Eigen::VectorXd grid(double t_end, double dt) {
  const auto n = static_cast<Eigen::Index>(std::llround(t_end / dt)) + 1;
  return Eigen::VectorXd::LinSpaced(n, 0.0, dt * static_cast<double>(n - 1));
}

// Paper axis: a velocity_pi loop on a reference that reverses (play and dead zone crossed in
// both directions, the current loop's zero active) and a command limit that is reached.
Case paper_velocity_pi() {
  Case c;
  c.name = "paper_velocity_pi";
  c.model = AxisModel::paper();
  c.model.set(Param::tau_z, 4e-4);
  ControllerConfig k;
  k.type = ControllerType::velocity_pi;
  k.kp = 4.0;
  k.ki = 40.0;
  k.u_max = 250.0;
  c.controller = k;
  c.t = grid(1.2, 1e-3);
  c.input.resize(c.t.size());
  for (Eigen::Index i = 0; i < c.t.size(); ++i) {
    const double t = c.t(i);
    c.input(i) = t < 0.05 ? 0.0 : (t < 0.6 ? 60.0 : -40.0) + 10.0 * std::sin(9 * t);
  }
  c.request.parameters = {Param::K, Param::w0, Param::xi, Param::tau_z,
                          Param::h, Param::d,  Param::k,  Param::T};
  c.request.initial_q = c.request.initial_w = true;
  c.x0 = {0.01, 0.0};
  c.must_cross = {SwitchKind::play_engage, SwitchKind::play_release, SwitchKind::deadzone_edge};
  return c;
}

// Asymmetric dead zone and play, open loop, first-order hold, a saturating current loop.
Case asymmetric_deadzone_open_loop() {
  Case c;
  c.name = "asymmetric_deadzone_open_loop";
  AxisStructure s;
  s.nonlinearity = Nonlinearity::deadzone_hysteresis_asymmetric;
  c.model = AxisModel(s);
  c.model.set(Param::K, 0.98);
  c.model.set(Param::w0, 600.0);
  c.model.set(Param::xi, 0.5);
  c.model.set(Param::tau_z, 2e-4);
  c.model.set(Param::i_max, 260.0);
  c.model.set(Param::h, 60.0);
  c.model.set(Param::d_pos, 40.0);
  c.model.set(Param::d_neg, 70.0);
  c.model.set(Param::k, 0.6);
  c.model.set(Param::T, 0.3);
  c.t = grid(0.8, 1e-3);
  c.input.resize(c.t.size());
  for (Eigen::Index i = 0; i < c.t.size(); ++i)
    c.input(i) = 300.0 * std::sin(2 * std::numbers::pi * 2.5 * c.t(i));
  c.hold = InputHold::foh;
  c.request.parameters = {Param::K, Param::w0,    Param::xi,    Param::tau_z, Param::i_max,
                          Param::h, Param::d_pos, Param::d_neg, Param::k,     Param::T};
  c.request.initial_w = true;
  c.x0 = {0.0, 0.2};
  c.must_cross = {SwitchKind::play_engage, SwitchKind::play_release, SwitchKind::deadzone_edge,
                  SwitchKind::saturation};
  return c;
}

// Static electronics with play: the input jumps at every sample and the play snaps onto it
// (the restart path), open loop, zero-order hold.
Case static_play_open_loop() {
  Case c;
  c.name = "static_play_open_loop";
  AxisStructure s;
  s.electronic = Electronic::static_gain;
  c.model = AxisModel(s);
  c.model.set(Param::K, 1.1);
  c.model.set(Param::h, 50.0);
  c.model.set(Param::d, 80.0);
  c.model.set(Param::k, 0.5);
  c.model.set(Param::T, 0.2);
  c.t = grid(0.6, 1e-3);
  c.input.resize(c.t.size());
  for (Eigen::Index i = 0; i < c.t.size(); ++i)
    c.input(i) = 200.0 * std::sin(2 * std::numbers::pi * 3.0 * c.t(i)) + 20.0;
  c.request.parameters = {Param::K, Param::h, Param::d, Param::k, Param::T};
  c.must_cross = {SwitchKind::play_engage, SwitchKind::play_release, SwitchKind::deadzone_edge};
  return c;
}

// EMPS-like: static gain, Coulomb/viscous friction with stiction, inertia, the cascade P/PD
// controller with the averaged velocity estimate and a command disturbance (pulses), the
// command limit reached.
Case emps_cascade() {
  Case c;
  c.name = "emps_cascade";
  AxisStructure s;
  s.electronic = Electronic::static_gain;
  s.nonlinearity = Nonlinearity::coulomb_viscous;
  s.mechanics = Mechanics::inertia;
  c.model = AxisModel(s);
  c.model.set(Param::K, 35.15);
  c.model.set(Param::M, 95.1);
  c.model.set(Param::Fv, 203.5);
  c.model.set(Param::Fc, 20.4);
  c.model.set(Param::offset, -3.16);
  ControllerConfig k;
  k.type = ControllerType::cascade_p_pd;
  k.kp = 160.18;
  k.kv = 243.45;
  k.u_max = 10.0;
  k.sensor.velocity = VelocityEstimate::averaged;
  c.controller = k;
  c.t = grid(3.0, 1e-3);
  c.input.resize(c.t.size());
  c.disturbance.resize(c.t.size());
  for (Eigen::Index i = 0; i < c.t.size(); ++i) {
    const double t = c.t(i);
    c.input(i) = t < 0.2 ? 0.0 : (t < 1.4 ? 0.05 : 0.01) + 0.02 * std::sin(3 * t);
    c.disturbance(i) = (i / 300) % 2 == 1 ? 1.0 : 0.0;
  }
  c.request.parameters = {Param::K, Param::M, Param::Fv, Param::Fc, Param::offset};
  c.request.initial_q = true;
  c.must_cross = {SwitchKind::stick, SwitchKind::slip};
  return c;
}

// Asymmetric Coulomb and viscous friction, open loop: the axis sticks and slips both ways.
Case asymmetric_friction_open_loop() {
  Case c;
  c.name = "asymmetric_friction_open_loop";
  AxisStructure s;
  s.electronic = Electronic::static_gain;
  s.nonlinearity = Nonlinearity::coulomb_viscous_asymmetric;
  s.mechanics = Mechanics::inertia;
  c.model = AxisModel(s);
  c.model.set(Param::K, 35.0);
  c.model.set(Param::M, 90.0);
  c.model.set(Param::Fc_pos, 18.0);
  c.model.set(Param::Fc_neg, 23.0);
  c.model.set(Param::Fv_pos, 170.0);
  c.model.set(Param::Fv_neg, 240.0);
  c.model.set(Param::offset, 2.0);
  c.t = grid(2.0, 1e-3);
  c.input.resize(c.t.size());
  for (Eigen::Index i = 0; i < c.t.size(); ++i) {
    const double t = c.t(i);  // a pause long enough to stick, then a break-away
    c.input(i) = (t > 0.75 && t < 1.2) ? 0.1 : 1.4 * std::sin(2 * std::numbers::pi * 1.5 * t);
  }
  c.request.parameters = {Param::K,      Param::M,      Param::Fc_pos, Param::Fc_neg,
                          Param::Fv_pos, Param::Fv_neg, Param::offset};
  c.request.initial_q = c.request.initial_w = true;
  c.x0 = {0.0, 0.05};  // moving: at rest, w0 = 0 is a switching point (no derivative there)
  c.must_cross = {SwitchKind::stick, SwitchKind::slip};
  return c;
}

// A log's jittering clock (DATA_EMPS's t is off its 1 ms grid by ~1.6e-8 s on almost every
// sample): second-order electronics (|M| ~ w0^2, so the two-term series over the jitter and its
// general fallback both run), Coulomb friction with sticking, first-order mechanics, open loop.
Case jittering_clock_open_loop() {
  Case c;
  c.name = "jittering_clock_open_loop";
  AxisStructure s;
  s.nonlinearity = Nonlinearity::coulomb_viscous;
  c.model = AxisModel(s);
  c.model.set(Param::K, 1.0);
  c.model.set(Param::w0, 900.0);
  c.model.set(Param::xi, 0.6);
  c.model.set(Param::Fc, 40.0);
  c.model.set(Param::offset, 5.0);
  c.model.set(Param::k, 0.01);
  c.model.set(Param::T, 0.1);
  c.t = grid(1.5, 1e-3);
  for (Eigen::Index i = 1; i + 1 < c.t.size(); ++i) {
    // |M| eps ~ 1e-3 at 1e-9 s; every 50th sample 2e-7 s (beyond the two-term series).
    c.t(i) += (i % 50 == 0) ? 2e-7 : 1e-9 * std::sin(1.7 * static_cast<double>(i));
  }
  c.input.resize(c.t.size());
  for (Eigen::Index i = 0; i < c.t.size(); ++i) {
    const double t = c.t(i);  // a pause long enough to stick, then a break-away
    c.input(i) = (t > 0.6 && t < 0.9) ? 10.0 : 120.0 * std::sin(2 * std::numbers::pi * 1.2 * t);
  }
  c.request.parameters = {Param::K,      Param::w0, Param::xi, Param::Fc,
                          Param::offset, Param::k,  Param::T};
  c.request.initial_q = c.request.initial_w = true;
  c.x0 = {0.0, 0.05};
  c.must_cross = {SwitchKind::stick, SwitchKind::slip};
  return c;
}

// Second-order electronics, symmetric Coulomb friction and first-order mechanics, the position
// loop (reference clamped at w_max) around a velocity PI with a filtered velocity estimate.
Case coulomb_position_loop() {
  Case c;
  c.name = "coulomb_position_loop";
  AxisStructure s;
  s.nonlinearity = Nonlinearity::coulomb_viscous;
  c.model = AxisModel(s);
  c.model.set(Param::K, 1.0);
  c.model.set(Param::w0, 900.0);
  c.model.set(Param::xi, 0.6);
  c.model.set(Param::Fc, 40.0);
  c.model.set(Param::offset, 5.0);
  c.model.set(Param::k, 0.01);
  c.model.set(Param::T, 0.1);
  ControllerConfig k;
  k.type = ControllerType::position_p_velocity_pi;
  k.kpos = 20.0;
  k.kp = 400.0;
  k.ki = 2000.0;
  k.w_max = 1.0;
  k.u_max = 300.0;
  k.sensor.velocity_filter_hz = 150.0;
  c.controller = k;
  c.t = grid(1.5, 1e-3);
  c.input.resize(c.t.size());
  for (Eigen::Index i = 0; i < c.t.size(); ++i)
    c.input(i) = c.t(i) < 0.1 ? 0.0 : (c.t(i) < 0.8 ? 0.2 : -0.05);
  c.request.parameters = {Param::K,      Param::w0, Param::xi, Param::Fc,
                          Param::offset, Param::k,  Param::T};
  c.request.initial_q = true;
  c.must_cross = {SwitchKind::stick, SwitchKind::slip};
  return c;
}

class Sensitivities : public ::testing::TestWithParam<Case> {};

// Central differences of the whole simulation, one column per requested derivative.
struct Fd {
  Eigen::MatrixXd du, di, dw, dq, dw_m;
};
Fd finite_differences(const Case& c) {
  const int nc = c.request.columns();
  const auto n = c.t.size();
  Fd fd;
  for (auto* m : {&fd.du, &fd.di, &fd.dw, &fd.dq, &fd.dw_m}) m->resize(n, nc);
  for (int j = 0; j < nc; ++j) {
    AxisModel mp = c.model, mm = c.model;
    InitialState xp = c.x0, xm = c.x0;
    double h;
    const int np = static_cast<int>(c.request.parameters.size());
    if (j < np) {
      const Param p = c.request.parameters[j];
      h = 1e-6 * std::max(std::abs(c.model[p]), 1e-3);
      mp.set(p, c.model[p] + h);
      mm.set(p, c.model[p] - h);
    } else if (c.request.initial_q && j == np) {
      h = 1e-7;
      xp.q += h;
      xm.q -= h;
    } else {
      h = 1e-7;
      xp.w += h;
      xm.w -= h;
    }
    const auto a = run(c, mp, xp), b = run(c, mm, xm);
    fd.du.col(j) = (a.u - b.u) / (2 * h);
    fd.di.col(j) = (a.i - b.i) / (2 * h);
    fd.dw.col(j) = (a.w - b.w) / (2 * h);
    fd.dq.col(j) = (a.q - b.q) / (2 * h);
    fd.dw_m.col(j) = (a.w_m - b.w_m) / (2 * h);
  }
  return fd;
}

std::string column_name(const Case& c, int j) {
  const int np = static_cast<int>(c.request.parameters.size());
  if (j < np) return std::string(parameter_name(c.request.parameters[j]));
  return (c.request.initial_q && j == np) ? "q0" : "w0";
}

TEST_P(Sensitivities, MatchCentralFiniteDifferencesAcrossEvents) {
  const Case& c = GetParam();
  const auto r = run_sens(c);
  // The nominal trajectory is the plain simulation's.
  const auto plain = run(c, c.model, c.x0);
  EXPECT_LE((r.sim.q - plain.q).cwiseAbs().maxCoeff(), 1e-12 * (1 + plain.q.cwiseAbs().maxCoeff()));
  EXPECT_LE((r.sim.i - plain.i).cwiseAbs().maxCoeff(), 1e-9 * (1 + plain.i.cwiseAbs().maxCoeff()));
  EXPECT_LE((r.sim.u - plain.u).cwiseAbs().maxCoeff(), 1e-9 * (1 + plain.u.cwiseAbs().maxCoeff()));
  std::set<SwitchKind> seen;
  for (const auto& e : r.sim.events) seen.insert(e.kind);
  for (SwitchKind k : c.must_cross)
    EXPECT_TRUE(seen.count(k)) << c.name << ": the run never crosses a " << to_string(k)
                               << " event";

  const Fd fd = finite_differences(c);
  struct Channel {
    const char* name;
    const Eigen::MatrixXd& sens;
    const Eigen::MatrixXd& fd;
  };
  const Channel channels[] = {{"u", r.du, fd.du},
                              {"i", r.di, fd.di},
                              {"w", r.dw, fd.dw},
                              {"q", r.dq, fd.dq},
                              {"w_m", r.dw_m, fd.dw_m}};
  for (const auto& ch : channels) {
    // A column that is zero in exact arithmetic (the command of an open loop, dw_m/dq0) shows
    // round-off in both: the floor is relative to the channel's largest column.
    double floor = 0;
    for (int j = 0; j < c.request.columns(); ++j) floor = std::max(floor, ch.fd.col(j).norm());
    floor *= 1e-7;
    for (int j = 0; j < c.request.columns(); ++j) {
      const double ref = ch.fd.col(j).norm();
      const double err = (ch.sens.col(j) - ch.fd.col(j)).norm();
      EXPECT_LE(err, 2e-4 * ref + floor + 1e-12)
          << c.name << ": d" << ch.name << "/d" << column_name(c, j)
          << " differs from central differences by " << err << " (2-norm over the run; the "
          << "differences' norm is " << ref << ")";
    }
  }
}

// Every derivative matrix of a and b the same, bit for bit.
void expect_same_derivatives(const SensitivityResult& a, const SensitivityResult& b,
                             const std::string& name) {
  for (auto [x, y] : {std::pair{&a.du, &b.du},
                      {&a.di, &b.di},
                      {&a.dw, &b.dw},
                      {&a.dq, &b.dq},
                      {&a.dw_m, &b.dw_m}}) {
    ASSERT_EQ(x->rows(), y->rows()) << name;
    EXPECT_EQ((*x - *y).cwiseAbs().maxCoeff(), 0.0) << name;
  }
}

// A sensitivity run that replays the plain run of the same point (TrajectoryRecord) gives the
// same numbers, bit for bit, as one that simulates, and leaves the plain run's outputs; a record
// of another point (a parameter changed, another initial state) is ignored.
TEST_P(Sensitivities, ReplayingThePlainRunGivesTheSameNumbers) {
  const Case& c = GetParam();
  const auto full = run_sens(c);
  EXPECT_FALSE(full.replayed);
  auto plain_into = [&](SensitivityResult& r, TrajectoryRecord& rec, const AxisModel& m,
                        const InitialState& x0) {
    if (c.controller) {
      simulate_closed_loop(r.sim, m, *c.controller, c.t, c.input, c.disturbance, options(c), x0,
                           &rec);
    } else {
      simulate_open_loop(r.sim, m, c.t, c.input, options(c), x0, {}, &rec);
    }
  };
  auto sens_into = [&](SensitivityResult& r, const TrajectoryRecord& rec) {
    if (c.controller) {
      simulate_closed_loop_sensitivities(r, c.model, *c.controller, c.t, c.input, c.disturbance,
                                         c.request, options(c), c.x0, &rec);
    } else {
      simulate_open_loop_sensitivities(r, c.model, c.t, c.input, c.request, options(c), c.x0, {},
                                       &rec);
    }
  };
  const auto same = [&](const SensitivityResult& a, const SensitivityResult& b) {
    expect_same_derivatives(a, b, c.name);
    for (auto [x, y] : {std::pair{&a.sim.u, &b.sim.u},
                        {&a.sim.i, &b.sim.i},
                        {&a.sim.w, &b.sim.w},
                        {&a.sim.q, &b.sim.q},
                        {&a.sim.q_m, &b.sim.q_m},
                        {&a.sim.w_m, &b.sim.w_m}}) {
      EXPECT_EQ((*x - *y).cwiseAbs().maxCoeff(), 0.0) << c.name;
    }
  };
  SensitivityResult r;
  TrajectoryRecord rec;
  plain_into(r, rec, c.model, c.x0);
  ASSERT_TRUE(rec.valid()) << c.name;
  sens_into(r, rec);
  EXPECT_TRUE(r.replayed) << c.name;
  same(r, full);

  // A record of another point is ignored.
  AxisModel other = c.model;
  const Param p0 = c.request.parameters.front();
  other.set(p0, c.model[p0] * (1 + 1e-3));
  SensitivityResult r2;
  plain_into(r2, rec, other, c.x0);
  sens_into(r2, rec);
  EXPECT_FALSE(r2.replayed) << c.name;
  same(r2, full);
  InitialState moved = c.x0;
  moved.q += 1e-3;
  plain_into(r2, rec, c.model, moved);
  sens_into(r2, rec);
  EXPECT_FALSE(r2.replayed) << c.name;
  same(r2, full);
}

// The same on open-loop logs whose clock changes its rate and drops samples (a rate 1.7 times
// the other every 400 samples, gaps of two and three steps, a small jitter; zero- and
// first-order hold): such a clock rebuilds the cached propagators, and a replay that skipped
// what a plain step does to the caches put the later samples off in their last bits (a review
// found 18 of 96 runs off by up to 7e-12 on the dead-zone structure).
TEST(SensitivityReplay, AnIrregularClockReplaysBitForBit) {
  for (const Case& c0 : {asymmetric_deadzone_open_loop(), static_play_open_loop(),
                         asymmetric_friction_open_loop()}) {
    for (const InputHold hold : {InputHold::zoh, InputHold::foh}) {
      Case c = c0;
      c.hold = hold;
      std::mt19937 gen(3);
      std::uniform_real_distribution<double> uni(0.0, 1.0);
      const double t_end = c0.t(c0.t.size() - 1);
      std::vector<double> tv{0.0};
      double base = 1e-3;
      while (tv.back() < t_end) {
        if (tv.size() % 400 == 0) base = uni(gen) < 0.5 ? 1e-3 : 1.7e-3;
        double dt = base;
        if (uni(gen) < 0.1) dt *= uni(gen) < 0.5 ? 2.0 : 3.0;
        dt *= 1 + 1e-6 * (uni(gen) - 0.5);
        tv.push_back(tv.back() + dt);
      }
      c.t = Eigen::Map<Eigen::VectorXd>(tv.data(), static_cast<Eigen::Index>(tv.size()));
      c.input.resize(c.t.size());
      for (Eigen::Index i = 0, j = 0; i < c.t.size(); ++i) {  // the original input, held
        while (j + 1 < c0.t.size() && c0.t(j + 1) <= c.t(i)) ++j;
        c.input(i) = c0.input(j);
      }
      SCOPED_TRACE(c.name + (hold == InputHold::foh ? " foh" : " zoh"));
      const auto full = run_sens(c);
      SensitivityResult r;
      TrajectoryRecord rec;
      simulate_open_loop(r.sim, c.model, c.t, c.input, options(c), c.x0, {}, &rec);
      ASSERT_TRUE(rec.valid());
      simulate_open_loop_sensitivities(r, c.model, c.t, c.input, c.request, options(c), c.x0, {},
                                       &rec);
      EXPECT_TRUE(r.replayed);
      expect_same_derivatives(r, full, c.name);
    }
  }
}

// A record made without the event log is not replayed into a run that asks for it (the replay
// leaves the plain run's events).
TEST(SensitivityReplay, ARecordWithoutTheEventLogIsNotReplayedIntoARunThatWantsIt) {
  const Case c = paper_velocity_pi();
  SensitivityResult r;
  TrajectoryRecord rec;
  SimulationOptions quiet = options(c);
  quiet.record_events = false;
  simulate_closed_loop(r.sim, c.model, *c.controller, c.t, c.input, c.disturbance, quiet, c.x0,
                       &rec);
  ASSERT_TRUE(rec.valid());
  simulate_closed_loop_sensitivities(r, c.model, *c.controller, c.t, c.input, c.disturbance,
                                     c.request, options(c), c.x0, &rec);
  EXPECT_FALSE(r.replayed);
  EXPECT_EQ(r.sim.events.size(), run_sens(c).sim.events.size());
}

INSTANTIATE_TEST_SUITE_P(EveryStructureAndController, Sensitivities,
                         ::testing::Values(paper_velocity_pi(), asymmetric_deadzone_open_loop(),
                                           static_play_open_loop(), emps_cascade(),
                                           asymmetric_friction_open_loop(), coulomb_position_loop(),
                                           jittering_clock_open_loop()),
                         [](const auto& info) { return info.param.name; });

// A log's clock jitters by ~1.6e-8 s (DATA_EMPS): on the EMPS structure (static electronics,
// Coulomb and viscous friction, inertia) |M eps| ~ 5e-8, and
// the jitter is folded into the sample's propagator at first order (sensitivity.cpp, flow()).
// The fold is checked where it matters and the oracle is sharp: a clock fast by 2e-8 s per
// sample for the first half of the run and slow by as much after (the mean step stays 1 ms), so
// the jitter shifts the run by 1e-4 s at its middle; no event (the axis keeps moving forward), so
// the oracle below is accurate to about 1e-8 relative. Leaving the fold out puts dq/dtheta off
// by 1e-5 to 5e-5 relative, and with it they agree to 3e-8 or better; the bound is 1e-6.
TEST(Sensitivities, JitterFoldedAtFirstOrderOnTheEmpsStructure) {
  Case c;
  c.name = "first_order_jitter_fold";
  c.model = emps_cascade().model;  // the EMPS axis, here in open loop
  c.t = grid(10.0, 1e-3);
  const Eigen::Index n = c.t.size();
  for (Eigen::Index i = 1; i + 1 < n; ++i) {
    const double k = static_cast<double>(i), half = static_cast<double>(n - 1) / 2;
    c.t(i) += 2e-8 * (k <= half ? k : 2 * half - k);
  }
  c.input.resize(n);
  for (Eigen::Index i = 0; i < n; ++i)
    c.input(i) = 2.0 + 1.5 * std::sin(2 * std::numbers::pi * 0.3 * c.t(i));
  c.request.parameters = {Param::K, Param::M, Param::Fv, Param::Fc, Param::offset};
  c.request.initial_q = c.request.initial_w = true;
  c.x0 = {0.0, 0.2};
  const auto r = run_sens(c);
  ASSERT_TRUE(r.sim.events.empty()) << "the run must not switch (the oracle is sharp only then)";
  ASSERT_GT(r.sim.w.minCoeff(), 0.0);
  // The oracle: central differences with Richardson's extrapolation, (4 D(h) - D(2h)) / 3 at
  // h = 1e-4 relative (plain central differences at 1e-6 are limited by the round-off that q
  // gathers over 10 000 samples, about 2e-6 relative on dq/dM).
  const int np = static_cast<int>(c.request.parameters.size());
  for (int j = 0; j < c.request.columns(); ++j) {
    auto central = [&](double scale) {
      AxisModel mp = c.model, mm = c.model;
      InitialState xp = c.x0, xm = c.x0;
      double h;
      if (j < np) {
        const Param p = c.request.parameters[j];
        h = scale * 1e-4 * std::abs(c.model[p]);
        mp.set(p, c.model[p] + h);
        mm.set(p, c.model[p] - h);
      } else {
        h = scale * 1e-4;
        (j == np ? xp.q : xp.w) += h;
        (j == np ? xm.q : xm.w) -= h;
      }
      return Eigen::VectorXd((run(c, mp, xp).q - run(c, mm, xm).q) / (2 * h));
    };
    const Eigen::VectorXd oracle = (4 * central(1.0) - central(2.0)) / 3;
    const double ref = oracle.norm();
    const double err = (r.dq.col(j) - oracle).norm();
    EXPECT_LE(err, 1e-6 * ref) << "dq/d" << column_name(c, j) << " differs from the oracle by "
                               << err << " (its norm " << ref << ")";
  }
}

TEST(SensitivityRequest, BadRequestsAreRefusedNamingTheParameter) {
  const AxisModel m = AxisModel::paper();
  SensitivityRequest r;
  r.parameters = {Param::Fc};
  EXPECT_NE(r.check(m).find("'Fc'"), std::string::npos);
  r.parameters = {Param::K, Param::K};
  EXPECT_NE(r.check(m).find("twice for 'K'"), std::string::npos);
  r.parameters = {Param::K};
  EXPECT_TRUE(r.check(m).empty());
  SensitivityResult out;
  SimulationOptions o;
  o.integrator = IntegratorKind::cvode;
  const Eigen::VectorXd t = grid(0.01, 1e-3), u = Eigen::VectorXd::Ones(t.size());
  try {
    simulate_open_loop_sensitivities(out, m, t, u, r, o);
    FAIL() << "cvode accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("exact integrator"), std::string::npos) << e.what();
  }
}

// In closed loop the controller's period is the step and t only labels the samples: labels a
// hair off the period (a mean step within 1e-9 of Ts, not equal) must change nothing, and the
// sensitivity run must follow the plain run's trajectory, since the fit mixes them (residuals
// from plain runs, Jacobians from sensitivity runs). The plain path once took its cached step
// from the labels' mean: q moved by 1.5e-8 and i by 6.2e-7 (found in review).
TEST(Sensitivities, ClosedLoopTimeLabelsDoNotChangeTheTrajectory) {
  for (const double rel : {5e-10, 2e-6}) {
    SCOPED_TRACE(rel);
    Case c = paper_velocity_pi();
    const auto a = run(c, c.model, c.x0);
    c.t *= 1.0 + rel;
    const auto b = run(c, c.model, c.x0);
    const auto sb = run_sens(c);
    EXPECT_EQ((a.q - b.q).cwiseAbs().maxCoeff(), 0.0);
    EXPECT_EQ((a.i - b.i).cwiseAbs().maxCoeff(), 0.0);
    EXPECT_EQ((sb.sim.q - b.q).cwiseAbs().maxCoeff(), 0.0);
    EXPECT_EQ((sb.sim.i - b.i).cwiseAbs().maxCoeff(), 0.0);
  }
}

}  // namespace

namespace {

// At rest inside the stick band the axis stays stuck whatever a tiny initial velocity: the
// velocity's sensitivity to w0 is 0 there (it was left at 1, so dq/dw0 grew like t).
TEST(SensitivityStart, AnAxisStartingStuckIsInsensitiveToItsInitialVelocity) {
  AxisStructure s;
  s.electronic = Electronic::static_gain;
  s.nonlinearity = Nonlinearity::coulomb_viscous;
  s.mechanics = Mechanics::inertia;
  AxisModel m(s);
  m.set(Param::K, 1.0);
  m.set(Param::M, 10.0);
  m.set(Param::Fv, 5.0);
  m.set(Param::Fc, 20.0);
  const Eigen::VectorXd t = grid(0.5, 1e-3), u = Eigen::VectorXd::Constant(t.size(), 5.0);
  SensitivityRequest req;
  req.initial_w = true;
  SensitivityResult r;
  simulate_open_loop_sensitivities(r, m, t, u, req);
  EXPECT_EQ(r.sim.q.cwiseAbs().maxCoeff(), 0.0);
  EXPECT_LE(r.dq.cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LE(r.dw.cwiseAbs().maxCoeff(), 1e-12);
}

}  // namespace

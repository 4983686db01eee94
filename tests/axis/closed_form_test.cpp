// Closed forms the model must reproduce with every integrator (docs/behaviours.md, "The axis
// model"):
// - the current loop with its stable zero, G_e(s) = K (1 + tau_z s) w0^2 / (s^2 + 2 xi w0 s + w0^2):
//   the response to a staircase of steps is K sum_j du_j (h(t - t_j) + tau_z h'(t - t_j)), h the
//   unit step response of the plain second order;
// - the asymmetric play and dead zone (deadzone_hysteresis_asymmetric): the force against the
//   current under a slow triangle is a parallelogram whose sloped sides are the lines
//   i - e = d_pos -+ h/2 (e > 0) and i - e = -d_neg -+ h/2 (e < 0): two bands of width h, one
//   around each dead-zone edge, with the dead band [-d_neg, d_pos] between them.
#include <gtest/gtest.h>

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <set>
#include <string>
#include <vector>

#include "axisid/axis/axis_model.hpp"
#include "axisid/axis/controllers.hpp"
#include "axisid/axis/simulator.hpp"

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

// Tests of libaxis/src/axis/controllers.cpp: the laws docs/model.md states for the three
// controllers, recomputed from what a simulation reports (velocity PI with
// conditional-integration anti-windup, the position loop's clamped reference, EMPS's cascade
// with the averaged velocity estimate) and the difference velocity estimate. The model's own
// laws (current saturation, first-order mechanics as inertia): axis_model_test.cpp.
#include <gtest/gtest.h>

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <limits>

#include "axisid/axis/axis_model.hpp"
#include "axisid/axis/controllers.hpp"
#include "axisid/axis/simulator.hpp"

namespace {

using namespace axisid::axis;

AxisModel paper_axis() {
  AxisModel m = AxisModel::paper();
  m.set(Param::i_max, std::numeric_limits<double>::infinity());
  return m;
}

Eigen::VectorXd times(int n, double Ts) { return Eigen::VectorXd::LinSpaced(n, 0.0, (n - 1) * Ts); }

Eigen::VectorXd steps(const Eigen::VectorXd& t, double a, double period) {
  Eigen::VectorXd r(t.size());
  for (Eigen::Index k = 0; k < t.size(); ++k) {
    const int s = static_cast<int>(std::floor(t(k) / period + 1e-9)) % 4;
    r(k) = s == 0 ? a : s == 2 ? -a : 0.0;
  }
  return r;
}

// velocity_pi: e = w_ref - w_m, u = clamp(kp e + I), I += ki Ts e unless saturated and e pushes
// further into saturation.
struct Pi {
  double I = 0;
  int held = 0;
  double step(const ControllerConfig& c, double w_ref, double w_m) {
    const double e = w_ref - w_m;
    const double unsat = c.kp * e + I;
    const double sat = std::clamp(unsat, -c.u_max, c.u_max);
    if (sat == unsat || (unsat > sat && e < 0) || (unsat < sat && e > 0)) {
      I += c.ki * c.Ts * e;
    } else {
      ++held;
    }
    return sat;
  }
};

TEST(ControllerLaws, VelocityPiWithConditionalIntegrationIsWhatTheLoopApplies) {
  ControllerConfig c;
  c.type = ControllerType::velocity_pi;
  c.Ts = 1e-3;
  c.kp = 2.0;
  c.ki = 20.0;
  c.u_max = 400.0;  // reached by the 150 rad/s steps: the anti-windup acts
  c.sensor.resolution = 2 * M_PI / 200000;
  const Eigen::VectorXd t = times(4001, c.Ts), ref = steps(t, 150.0, 1.0);
  const auto r = simulate_closed_loop(paper_axis(), c, t, ref, Eigen::VectorXd());
  Pi pi;
  int saturated = 0;
  for (Eigen::Index k = 0; k < t.size(); ++k) {
    // the difference estimate from the encoder readings, 0 at the first sample
    const double w_m = k == 0 ? 0.0 : (r.q_m(k) - r.q_m(k - 1)) / c.Ts;
    ASSERT_NEAR(r.w_m(k), w_m, 1e-9 * std::max(1.0, std::abs(w_m))) << k;
    ASSERT_NEAR(r.q_m(k), std::floor(r.q(k) / c.sensor.resolution) * c.sensor.resolution, 1e-12)
        << k;
    const double u = pi.step(c, ref(k), r.w_m(k));
    ASSERT_NEAR(r.u(k), u, 1e-9 * c.u_max) << k;
    saturated += std::abs(u) == c.u_max;
  }
  EXPECT_GT(saturated, 50);
  EXPECT_GT(pi.held, 10) << "the integrator must have been held while saturated";
}

TEST(ControllerLaws, PositionLoopClampsItsVelocityReferenceAtWmax) {
  ControllerConfig c;
  c.type = ControllerType::position_p_velocity_pi;
  c.Ts = 1e-3;
  c.kpos = 30.0;
  c.kp = 2.0;
  c.ki = 20.0;
  c.u_max = 1500.0;
  c.w_max = 50.0;
  const Eigen::VectorXd t = times(3001, c.Ts), ref = steps(t, 2.0, 0.75);  // rad
  const auto r = simulate_closed_loop(paper_axis(), c, t, ref, Eigen::VectorXd());
  Pi pi;
  int clamped = 0;
  for (Eigen::Index k = 0; k < t.size(); ++k) {
    const double w_unclamped = c.kpos * (ref(k) - r.q_m(k));
    const double w_ref = std::clamp(w_unclamped, -c.w_max, c.w_max);
    clamped += w_ref != w_unclamped;
    ASSERT_NEAR(r.u(k), pi.step(c, w_ref, r.w_m(k)), 1e-9 * c.u_max) << k;
  }
  EXPECT_GT(clamped, 100);
}

TEST(ControllerLaws, CascadePpdUsesTheAveragedEncoderVelocityAndAddsTheDisturbanceAfterSaturation) {
  AxisModel m(
      AxisStructure{Electronic::static_gain, Nonlinearity::coulomb_viscous, Mechanics::inertia});
  m.set(Param::K, 35.15);
  m.set(Param::i_max, std::numeric_limits<double>::infinity());
  m.set(Param::Fc, 20.4);
  m.set(Param::offset, -3.16);
  m.set(Param::M, 95.1);
  m.set(Param::Fv, 203.5);
  ControllerConfig c;
  c.type = ControllerType::cascade_p_pd;
  c.Ts = 1e-3;
  c.kp = 160.18;
  c.kv = 243.45;
  c.u_max = 10.0;
  c.sensor.velocity = VelocityEstimate::averaged;
  c.sensor.resolution = 1e-6;
  const Eigen::VectorXd t = times(3001, c.Ts), ref = steps(t, 0.05, 0.75);  // m
  Eigen::VectorXd d(t.size());
  for (Eigen::Index k = 0; k < t.size(); ++k) d(k) = std::fmod(t(k), 0.4) < 0.2 ? 0.0 : 5.0;
  const auto r = simulate_closed_loop(m, c, t, ref, d);
  int saturated = 0;
  double qf_prev = r.q_m(0);
  for (Eigen::Index k = 0; k < t.size(); ++k) {
    const double qf = 0.5 * (r.q_m(k) + r.q_m(k == 0 ? 0 : k - 1));
    const double w_m = (qf - qf_prev) / c.Ts;
    qf_prev = qf;
    ASSERT_NEAR(r.w_m(k), w_m, 1e-9 * std::max(1.0, std::abs(w_m))) << k;
    const double unsat = c.kp * c.kv * (ref(k) - r.q_m(k)) - c.kv * r.w_m(k);
    const double u = std::clamp(unsat, -c.u_max, c.u_max);
    saturated += u != unsat;
    ASSERT_NEAR(r.u(k), u + d(k), 1e-9 * c.u_max) << k;
  }
  EXPECT_GT(saturated, 10);
}

}  // namespace

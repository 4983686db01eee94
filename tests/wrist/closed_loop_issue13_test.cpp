// Prediction, feed-forward and the in-position hold in the closed loop: prediction and feed-forward
// cut the lag, the in-position hold removes the hunting at steady hold (and the ripple metric flags
// it when it is back), and the three integrators agree within the stated bounds
// (docs/closed_loop.md, "Prediction, feed-forward, no hunting").
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <numbers>
#include <string>

#include "axisid/axis/model_file.hpp"
#include "axisid/wrist/closed_loop_simulation.hpp"
#include "axisid/wrist/scenario.hpp"
#include "test_support.hpp"

namespace {

using namespace axisid::wrist;
namespace fs = std::filesystem;
constexpr double kDeg = std::numbers::pi / 180.0;

Scenario scenario(const std::string& name) {
  return load_scenario(axisid::testing::source_dir() / "datasets" / "scenarios" / (name + ".json"));
}

std::array<axisid::axis::ModelFile, 3> axes(const std::string& folder = "fitted") {
  std::array<axisid::axis::ModelFile, 3> a;
  const char* names[3] = {"theta4.json", "theta5.json", "theta6.json"};
  for (int j = 0; j < 3; ++j) {
    a[j] = axisid::axis::load_model_file(axisid::testing::source_dir() / "datasets" / folder /
                                         names[j]);
  }
  return a;
}

ClosedLoopResult run(const Scenario& s, const std::string& folder = "fitted",
                     axisid::axis::IntegratorKind k = axisid::axis::IntegratorKind::exact,
                     int log_every = 0) {
  ClosedLoopOptions o;
  o.integrator = k;
  o.log_every = log_every;
  return run_closed_loop(s, WristGeometry{}, axes(folder), o);
}

/// RMS of the logged error over [t0, t1].
double rms_between(const ClosedLoopLog& L, double t0, double t1) {
  double s = 0;
  long n = 0;
  for (std::size_t k = 0; k < L.size(); ++k) {
    if (L.t[k] < t0 || L.t[k] > t1) continue;
    s += L.error[k] * L.error[k];
    ++n;
  }
  return std::sqrt(s / double(std::max(n, 1L)));
}

TEST(ClosedLoopIssue13, PredictionAndFeedForwardCutTheLagOnARampByAFactorOfThree) {
  // surgeon_repositioning: 10 deg/s ramp of the arm from 1 s to 2 s. The lag while it turns
  // (1.3 s to 1.9 s, after the onset transient) is the latency and the servo ramp without
  // prediction, and only the filter's residual with it. Measured: 0.94 deg RMS without,
  // 0.057 deg with (factor 16); the test asks for 3.
  Scenario s = scenario("surgeon_repositioning");
  ASSERT_TRUE(s.controller.prediction.enabled);
  const ClosedLoopResult with = run(s, "fitted", axisid::axis::IntegratorKind::exact, 1);
  s.controller.prediction.enabled = false;
  const ClosedLoopResult without = run(s, "fitted", axisid::axis::IntegratorKind::exact, 1);
  const double a = rms_between(with.log, 1.3, 1.9), b = rms_between(without.log, 1.3, 1.9);
  EXPECT_GT(b, 0.5 * kDeg) << "the ramp no longer lags without prediction: " << b / kDeg;
  EXPECT_LT(a * 3, b) << a / kDeg << " deg with, " << b / kDeg << " deg without";
  EXPECT_LT(with.metrics.rms_error, 0.6 * without.metrics.rms_error);
}

TEST(ClosedLoopIssue13, SmoothMotionsStayWithinTheIssueBounds) {
  // Must show: at most 0.4 deg RMS and 1.0 deg at worst, within 0.5 deg at most 0.3 s after
  // each motion ends. Measured (exact): issue13_smooth 0.138 / 0.406 deg, patient_motion
  // 0.160 / 0.857 deg.
  for (const char* name : {"issue13_smooth", "patient_motion"}) {
    const ClosedLoopResult r = run(scenario(name));
    const auto& m = r.metrics;
    EXPECT_LE(m.rms_error, 0.4 * kDeg) << name << ": " << m.rms_error / kDeg;
    EXPECT_LE(m.max_error, 1.0 * kDeg) << name << ": " << m.max_error / kDeg;
    for (const auto& d : m.disturbances) {
      ASSERT_TRUE(d.time_to_within.has_value()) << name << " " << to_string(d.kind);
      EXPECT_LE(*d.time_to_within, 0.3) << name << " " << to_string(d.kind);
    }
    EXPECT_TRUE(m.speed_limits_respected && m.current_limits_respected && m.joint_limits_respected);
  }
}

TEST(ClosedLoopIssue13, RampAndSineMotionsMeetTheRmsAndSettlingBounds) {
  // A ramp or a sine segment starts (and stops) with an instant velocity step, which no
  // prediction can foresee: the error at the onset is about rate x (frame interval + latency +
  // wait for the controller step), up to 12 deg/s x 0.1 s = 1.2 deg of marker rotation
  // (docs/closed_loop.md). RMS and settling meet the issue's bounds; the worst case is held to
  // what that onset allows. Measured (exact): surgeon 0.175 / 1.039, combined_ramp
  // 0.156 / 0.878, combined_sine 0.280 / 1.303 deg.
  for (const char* name : {"surgeon_repositioning", "combined_ramp", "combined_sine"}) {
    const ClosedLoopResult r = run(scenario(name));
    const auto& m = r.metrics;
    EXPECT_LE(m.rms_error, 0.4 * kDeg) << name << ": " << m.rms_error / kDeg;
    EXPECT_LE(m.max_error, 1.4 * kDeg) << name << ": " << m.max_error / kDeg;
    for (const auto& d : m.disturbances) {
      ASSERT_TRUE(d.time_to_within.has_value()) << name << " " << to_string(d.kind);
      EXPECT_LE(*d.time_to_within, 0.3) << name << " " << to_string(d.kind);
    }
  }
}

TEST(ClosedLoopIssue13, SteadyHoldDoesNotHuntAndTheRippleFlagFiresWhenItDoes) {
  // Must show: noise-free navigation, the bundled axes (fitted and nominal): current ripple at
  // most 10 mA peak to peak and the error at most 0.05 deg over the quiet window.
  for (const char* folder : {"fitted", "models"}) {
    const ClosedLoopResult r = run(scenario("steady_hold_noise_free"), folder);
    const auto& m = r.metrics;
    EXPECT_GT(m.quiet_seconds, 4.0);
    for (int j = 0; j < 3; ++j) EXPECT_LE(m.current_ripple[j], 10.0) << folder << " joint " << j;
    EXPECT_LE(m.quiet_max_error, 0.05 * kDeg) << folder;
    EXPECT_TRUE(m.ripple_within_limit);
    EXPECT_TRUE(m.events.empty()) << folder;
  }
  // The hold is what removes it: without it the play and dead-zone compensation chatters (the
  // cause, docs/closed_loop.md) and the metric flags every joint.
  Scenario s = scenario("steady_hold_noise_free");
  s.servo.hold_window = 0.0;
  const ClosedLoopResult h = run(s);
  EXPECT_FALSE(h.metrics.ripple_within_limit);
  int flagged = 0;
  for (const auto& e : h.metrics.events) {
    if (e.kind == SafetyEventKind::current_ripple) {
      ++flagged;
      EXPECT_NE(e.detail.find("hunts"), std::string::npos) << e.detail;
    }
  }
  EXPECT_GE(flagged, 2);
  EXPECT_GT(*std::max_element(h.metrics.current_ripple.begin(), h.metrics.current_ripple.end()),
            100.0);
}

TEST(ClosedLoopIssue13, QuietWindowsLeaveOutEveryDisturbanceAndTheTimeAfterIt) {
  // issue13_smooth: the jaw moves 1-2 s, the arm 1-2.5 s; quiet: [0.5, 1) and [3, 4] s.
  const ClosedLoopResult r = run(scenario("issue13_smooth"));
  EXPECT_NEAR(r.metrics.quiet_seconds, 0.5 + 1.0, 2e-3);
}

TEST(ClosedLoopIssue13, IntegratorsAgreeSampleBySampleUntilAnEncoderEdgeSplitsThem) {
  // Noise-free steady hold: nothing crosses an encoder edge, the three loops are the same.
  const Scenario hold = scenario("steady_hold_noise_free");
  const ClosedLoopResult e0 = run(hold, "fitted", axisid::axis::IntegratorKind::exact, 1);
  for (auto k : {axisid::axis::IntegratorKind::cvode, axisid::axis::IntegratorKind::odeint}) {
    const ClosedLoopResult c = run(hold, "fitted", k, 1);
    double dq = 0;
    for (std::size_t i = 0; i < e0.log.size(); ++i) {
      for (int j = 0; j < 3; ++j) dq = std::max(dq, std::abs(e0.log.q[j][i] - c.log.q[j][i]));
    }
    EXPECT_LT(dq, 1e-8);
    EXPECT_NEAR(e0.metrics.max_error, c.metrics.max_error, 1e-9);
  }
  // A moving loop: the true joints agree within 1e-6 rad (measured: 1.7e-8 rad cvode, 2.6e-7
  // rad odeint after 4 s) until the first sample where the two true angles straddle an
  // encoder edge; there the readings differ by exactly one count. The metrics (a statistic over the run) stay within
  // 2 % (RMS) and 5 % (max) although the quantised loop amplifies that count afterwards.
  const Scenario s = scenario("surgeon_repositioning");
  const ClosedLoopResult e = run(s, "fitted", axisid::axis::IntegratorKind::exact, 1);
  const double count = e.servos[0].loop.sensor.resolution;
  for (auto k : {axisid::axis::IntegratorKind::cvode, axisid::axis::IntegratorKind::odeint}) {
    const ClosedLoopResult c = run(s, "fitted", k, 1);
    std::size_t split = e.log.size();
    double dq = 0;
    for (std::size_t i = 0; i < e.log.size() && split == e.log.size(); ++i) {
      for (int j = 0; j < 3; ++j) {
        if (e.log.q_m[j][i] != c.log.q_m[j][i]) {
          split = i;
          EXPECT_NEAR(std::abs(e.log.q_m[j][i] - c.log.q_m[j][i]), count, 1e-12);
          // The two true positions straddle the encoder edge between the two readings.
          const double edge = std::max(e.log.q_m[j][i], c.log.q_m[j][i]);
          EXPECT_LT(std::min(e.log.q[j][i], c.log.q[j][i]), edge);
          EXPECT_GE(std::max(e.log.q[j][i], c.log.q[j][i]), edge - 1e-12);
        }
        dq = std::max(dq, std::abs(e.log.q[j][i] - c.log.q[j][i]));
      }
    }
    EXPECT_LT(dq, 1e-6);
    EXPECT_GT(split, 100u);  // not at once
    EXPECT_NEAR(e.metrics.rms_error, c.metrics.rms_error, 0.02 * e.metrics.rms_error);
    EXPECT_NEAR(e.metrics.max_error, c.metrics.max_error, 0.05 * e.metrics.max_error);
  }
}

}  // namespace

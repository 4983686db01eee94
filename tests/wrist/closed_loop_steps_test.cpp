// The closed loop's steps on their own (closed_loop_simulation.hpp): the setup and one sample
// of ClosedLoop, the SafetyEventRecorder and describe(), the ClosedLoopMetricsRecorder, and
// joint_servo_limits; and that stepping them by hand gives run_closed_loop's result.
#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <cmath>
#include <filesystem>
#include <numbers>
#include <stdexcept>
#include <string>

#include <fmt/format.h>

#include "axisid/axis/model_file.hpp"
#include "axisid/wrist/closed_loop_simulation.hpp"
#include "axisid/wrist/kinematics.hpp"
#include "axisid/wrist/orientation_controller.hpp"
#include "axisid/wrist/scenario.hpp"
#include "test_support.hpp"

namespace {

using namespace axisid::wrist;
constexpr double kDeg = std::numbers::pi / 180.0;

Scenario scenario(const std::string& name) {
  return load_scenario(axisid::testing::source_dir() / "datasets" / "scenarios" /
                       (name + ".json"));
}

std::array<axisid::axis::ModelFile, 3> dataset_axes() {
  std::array<axisid::axis::ModelFile, 3> a;
  const char* names[3] = {"theta4.json", "theta5.json", "theta6.json"};
  for (int j = 0; j < 3; ++j) {
    a[j] = axisid::axis::load_model_file(axisid::testing::source_dir() / "datasets" / "models" /
                                         names[j]);
  }
  return a;
}

double joint(const Joints& q, int j) { return j == 0 ? q.theta4 : j == 1 ? q.theta5 : q.theta6; }

// ---- setup and one sample ----------------------------------------------------------------

TEST(ClosedLoopStep, FirstSampleReadsTheInitialStateAndAdvancesThePlantOneSample) {
  const Scenario s = scenario("steady_hold");
  const WristGeometry g;
  ClosedLoop loop(s, g, dataset_axes());
  const Joints q0 = loop.initial_joints();
  // Setup: the robot starts aligned on the target (IK at t = 0) and the axes at rest there.
  const Eigen::Vector3d target0 =
      s.jaw.rotation_at(0) * s.controller.image_to_jaw * s.controller.planned_axis;
  const Eigen::Vector3d v0 = (s.arm.rotation_at(0).transpose() * target0).normalized();
  EXPECT_LT((drill_axis(g, q0) - v0).norm(), 1e-9);
  EXPECT_EQ(loop.samples(), static_cast<long>(std::lround(s.duration * s.axis_hz)) + 1);

  const ClosedLoopSample& k0 = loop.step();
  EXPECT_EQ(k0.index, 0);
  EXPECT_EQ(k0.t, 0.0);
  EXPECT_TRUE(k0.controller_step);
  for (int j = 0; j < 3; ++j) {
    EXPECT_EQ(joint(k0.q, j), joint(q0, j)) << j;  // nothing has moved yet
    EXPECT_EQ(k0.w[j], 0.0) << j;
    // The encoder: the quantised true angle (no fault in this scenario).
    EXPECT_EQ(k0.q_m[j], loop.servo_options()[j].loop.sensor.quantize(joint(q0, j))) << j;
    EXPECT_NEAR(std::abs(k0.q_m[j] - joint(q0, j)),
                0.0, loop.servo_options()[j].loop.sensor.resolution) << j;
  }
  // The error is the true drill axis against the true target, computed here independently.
  const Eigen::Vector3d actual = s.arm.rotation_at(0) * drill_axis(g, q0);
  EXPECT_NEAR(k0.error, std::atan2(actual.cross(target0).norm(), actual.dot(target0)), 1e-15);
  EXPECT_LT(k0.error, 1e-6);
  // The camera's first frame arrives after the latency: nothing to track yet.
  EXPECT_EQ(k0.controller_state, ControllerState::waiting_for_navigation);
  // After the sample the axes have been integrated over one period, with the held commands.
  for (int j = 0; j < 3; ++j) {
    EXPECT_NEAR(loop.plant(j).time(), loop.period(), 1e-15) << j;
    EXPECT_EQ(loop.servo(j).reference(), k0.reference[j]) << j;
  }
  const ClosedLoopSample& k1 = loop.step();
  EXPECT_EQ(k1.index, 1);
  EXPECT_DOUBLE_EQ(k1.t, loop.period());
  EXPECT_FALSE(k1.controller_step);  // the controller runs every axis_hz / controller_hz samples
}

TEST(ClosedLoopStep, TheControllerRunsEveryRatioSamplesAndTheRunEnds) {
  Scenario s = scenario("steady_hold");
  s.duration = 0.2;
  ClosedLoop loop(s, WristGeometry{}, dataset_axes());
  const long ratio = std::lround(s.axis_hz / s.controller.rate_hz);
  long controller_steps = 0;
  while (!loop.done()) {
    const ClosedLoopSample& k = loop.step();
    EXPECT_EQ(k.controller_step, k.index % ratio == 0) << k.index;
    controller_steps += k.controller_step;
  }
  EXPECT_EQ(loop.last_sample().index, loop.samples() - 1);
  EXPECT_EQ(controller_steps, (loop.samples() - 1) / ratio + 1);
  // The plant is not advanced past the last sample.
  EXPECT_NEAR(loop.plant(0).time(), s.duration, 1e-12);
  EXPECT_THROW(loop.step(), std::logic_error);
}

TEST(ClosedLoopStep, AnEncoderFaultReachesTheEncoderReadingFromItsTimeOn) {
  const Scenario s = scenario("encoder_fault");
  ASSERT_FALSE(s.faults.empty());
  const EncoderFault f = s.faults[0];
  ClosedLoop loop(s, WristGeometry{}, dataset_axes());
  const auto& sensor = loop.servo_options()[static_cast<std::size_t>(f.joint)].loop.sensor;
  bool seen_before = false, seen_after = false;
  while (!loop.done()) {
    const ClosedLoopSample& k = loop.step();
    const double clean = sensor.quantize(joint(k.q, f.joint));
    if (k.t < f.time) {
      EXPECT_EQ(k.q_m[f.joint], clean) << k.t;
      seen_before = true;
    } else {
      EXPECT_EQ(k.q_m[f.joint], clean + f.offset) << k.t;
      seen_after = true;
      break;
    }
  }
  EXPECT_TRUE(seen_before && seen_after);
  // The fault stops the loop in that same sample: one encoder_jump and one stop, on that joint.
  const std::vector<SafetyEvent>& ev = loop.event_recorder().events();
  ASSERT_EQ(ev.size(), 2u);
  EXPECT_EQ(ev[0].kind, SafetyEventKind::encoder_jump);
  EXPECT_TRUE(ev[0].seen_by_servo);
  EXPECT_EQ(ev[0].joint, f.joint);
  EXPECT_NEAR(std::abs(ev[0].value), std::abs(f.offset), 0.05 * kDeg);
  EXPECT_EQ(ev[1].kind, SafetyEventKind::stopped);
  EXPECT_EQ(ev[1].time, loop.last_sample().t);
  EXPECT_EQ(loop.last_sample().u, (std::array<double, 3>{0.0, 0.0, 0.0}));
}

TEST(ClosedLoopStep, StaleNavigationIsRecordedAtTheControllerStepThatHolds) {
  const Scenario s = scenario("navigation_dropout");
  ClosedLoop loop(s, WristGeometry{}, dataset_axes());
  std::size_t seen = 0;
  bool found = false;
  while (!loop.done() && !found) {
    const ClosedLoopSample& k = loop.step();
    const auto& ev = loop.event_recorder().events();
    for (; seen < ev.size(); ++seen) {
      if (ev[seen].kind != SafetyEventKind::navigation_stale) continue;
      found = true;
      // Recorded in the sample whose controller step went into the hold, dated by it.
      EXPECT_TRUE(k.controller_step);
      EXPECT_EQ(k.controller_state, ControllerState::holding_stale_navigation);
      EXPECT_EQ(ev[seen].time, k.t);
      EXPECT_EQ(ev[seen].joint, -1);
      EXPECT_NE(ev[seen].flags & (controller_flag::flag_unseen | controller_flag::jaw_unseen), 0u);
      EXPECT_TRUE(ev[seen].detail.empty());  // the sentence is written after the run
      // Stale once more than stale_periods controller periods pass after the arrival of the
      // last jaw frame captured before the dropout.
      const Dropout& d = s.navigation.dropouts[0];
      const double last_arrival = d.start - 1.0 / s.navigation.rate_hz + s.navigation.latency;
      const double period = 1.0 / s.controller.rate_hz;
      EXPECT_GT(k.t, last_arrival + s.controller.stale_periods * period - 1e-9);
      EXPECT_LT(k.t, last_arrival + (s.controller.stale_periods + 2) * period + 1e-9);
    }
  }
  EXPECT_TRUE(found);
}

TEST(ClosedLoopStep, SteppedByHandGivesRunClosedLoopsResult) {
  for (const char* name : {"navigation_dropout", "unreachable_plan", "encoder_fault"}) {
    SCOPED_TRACE(name);
    Scenario s = scenario(name);
    s.duration = std::min(s.duration, 2.5);
    const auto axes = dataset_axes();
    const WristGeometry g;
    const ClosedLoopResult r = run_closed_loop(s, g, axes);
    ClosedLoop loop(s, g, axes);
    ClosedLoopMetricsRecorder metrics(s, loop.samples(), loop.initial_joints());
    ClosedLoopLog log;
    while (!loop.done()) {
      const ClosedLoopSample& k = loop.step();
      metrics.add(k);
      append_log(log, k);
    }
    const ClosedLoopMetrics m =
        metrics.finish(g.limits(), loop.controller().last().state, loop.switching_events(),
                       loop.event_recorder().events());
    ASSERT_EQ(log.size(), r.log.size());
    EXPECT_EQ(log.error, r.log.error);
    EXPECT_EQ(log.flags, r.log.flags);
    for (int j = 0; j < 3; ++j) EXPECT_EQ(log.u[j], r.log.u[j]);
    EXPECT_EQ(m.rms_error, r.metrics.rms_error);
    EXPECT_EQ(m.controller_steps, r.metrics.controller_steps);
    EXPECT_EQ(m.stale_steps, r.metrics.stale_steps);
    EXPECT_EQ(m.unreachable_steps, r.metrics.unreachable_steps);
    ASSERT_EQ(m.events.size(), r.metrics.events.size());
    for (std::size_t e = 0; e < m.events.size(); ++e) {
      EXPECT_EQ(m.events[e].kind, r.metrics.events[e].kind);
      EXPECT_EQ(m.events[e].time, r.metrics.events[e].time);
      EXPECT_EQ(describe(m.events[e], s, loop.safe_geometry()), r.metrics.events[e].detail);
    }
  }
}

// ---- events --------------------------------------------------------------------------------

ControllerOutput output(ControllerState state, std::uint32_t flags = 0) {
  ControllerOutput o;
  o.state = state;
  o.flags = flags;
  return o;
}

TEST(SafetyEventRecorder, StaleNavigationAndItsEndAreOneEventEachWithKindTimeAndMarkers) {
  SafetyEventRecorder r;
  r.controller_step(0.00, output(ControllerState::waiting_for_navigation));
  r.controller_step(0.05, output(ControllerState::tracking));
  EXPECT_TRUE(r.events().empty());
  const std::uint32_t jaw = controller_flag::nav_stale | controller_flag::jaw_unseen;
  r.controller_step(0.20, output(ControllerState::holding_stale_navigation, jaw));
  r.controller_step(0.25, output(ControllerState::holding_stale_navigation, jaw));  // still
  r.controller_step(0.30, output(ControllerState::tracking));
  ASSERT_EQ(r.events().size(), 2u);
  const SafetyEvent& stale = r.events()[0];
  EXPECT_EQ(stale.kind, SafetyEventKind::navigation_stale);
  EXPECT_EQ(stale.time, 0.20);
  EXPECT_EQ(stale.joint, -1);
  EXPECT_EQ(stale.flags, jaw);
  const SafetyEvent& back = r.events()[1];
  EXPECT_EQ(back.kind, SafetyEventKind::navigation_restored);
  EXPECT_EQ(back.time, 0.30);
  EXPECT_EQ(back.state, ControllerState::tracking);

  // The sentences, from the scenario's stale periods and rates (2 periods at 20 Hz: 100 ms).
  const Scenario s;
  const WristGeometry g;
  EXPECT_EQ(describe(stale, s, g),
            "the jaw marker unseen for more than 2 periods (100 ms); holding the joints");
  SafetyEvent both = stale;
  both.flags |= controller_flag::flag_unseen;
  EXPECT_EQ(describe(both, s, g).rfind("both markers unseen", 0), 0u);
  EXPECT_EQ(describe(back, s, g), "navigation fresh again; tracking");
}

TEST(SafetyEventRecorder, AStopIsRecordedOnceWhoeverSeesTheJumpFirst) {
  {
    SafetyEventRecorder r;
    ControllerOutput out = output(ControllerState::stopped);
    out.jump_joint = 1;
    out.jump_size = 2 * kDeg;
    r.controller_step(1.0, out);
    r.controller_step(1.05, out);  // still stopped: nothing new
    EXPECT_FALSE(r.servo_jump(1.06, 2, 3 * kDeg, 0.1 * kDeg));
    ASSERT_EQ(r.events().size(), 2u);
    EXPECT_TRUE(r.stop_recorded());
    EXPECT_EQ(r.events()[0].kind, SafetyEventKind::encoder_jump);
    EXPECT_FALSE(r.events()[0].seen_by_servo);
    EXPECT_EQ(r.events()[0].joint, 1);
    EXPECT_EQ(r.events()[1].kind, SafetyEventKind::stopped);
    EXPECT_EQ(r.events()[1].time, 1.0);
    const Scenario s;
    EXPECT_EQ(describe(r.events()[0], s, WristGeometry{}),
              "controller: theta5 encoder changed by 2.0000 deg in one period");
  }
  {
    SafetyEventRecorder r;
    r.controller_step(0.05, output(ControllerState::tracking));
    EXPECT_TRUE(r.servo_jump(0.5, 0, 1.5 * kDeg, 0.25 * kDeg));
    // The controller, stopped from outside, reports stopped at its next step: no second stop.
    ControllerOutput out = output(ControllerState::stopped);
    out.jump_joint = 0;
    out.jump_size = 1.5 * kDeg;
    r.controller_step(0.55, out);
    ASSERT_EQ(r.events().size(), 2u);
    const SafetyEvent& jump = r.events()[0];
    EXPECT_TRUE(jump.seen_by_servo);
    EXPECT_EQ(jump.time, 0.5);
    EXPECT_EQ(jump.bound, 0.25 * kDeg);
    const Scenario s;
    EXPECT_EQ(describe(jump, s, WristGeometry{}),
              "servo: theta4 encoder changed by 1.5000 deg in one axis sample (0.2500 deg "
              "allowed)");
    EXPECT_EQ(describe(r.events()[1], s, WristGeometry{}).rfind("stopped: the theta4 encoder", 0),
              0u);
  }
}

TEST(SafetyEventRecorder, UnreachableAndReachableAgain) {
  SafetyEventRecorder r;
  r.controller_step(0.0, output(ControllerState::tracking));
  ControllerOutput out = output(ControllerState::holding_unreachable);
  out.target_axis = Eigen::Vector3d(1, 0, 0);
  out.blocking_joints = 0b010;
  r.controller_step(0.05, out);
  r.controller_step(0.10, output(ControllerState::tracking));
  ASSERT_EQ(r.events().size(), 2u);
  EXPECT_EQ(r.events()[0].kind, SafetyEventKind::target_unreachable);
  EXPECT_EQ(r.events()[0].blocking_joints, 0b010);
  EXPECT_EQ(r.events()[1].kind, SafetyEventKind::target_reachable);
  // The sentence names the blocking joint's range in the geometry given (the safe one).
  const WristGeometry g;
  const std::string text = describe(r.events()[0], Scenario{}, g);
  EXPECT_NE(text.find("90.0 deg from the flag z axis"), std::string::npos) << text;
  EXPECT_NE(text.find(fmt::format("theta5 [{:.1f}, {:.1f}] deg", g.limits().theta5.lower / kDeg,
                                  g.limits().theta5.upper / kDeg)),
            std::string::npos)
      << text;
}

// ---- metrics -------------------------------------------------------------------------------

TEST(ClosedLoopMetricsRecorder, ErrorStatisticsPeaksAndLimitsFromTheSamples) {
  Scenario s;  // no disturbance; 11 samples at 1 kHz
  s.duration = 0.01;
  s.quiet_after = 0.0;
  const long n = 11;
  ClosedLoopMetricsRecorder rec(s, n, Joints{0.1, 0.2, 0.3});
  double sum2 = 0;
  for (long k = 0; k < n; ++k) {
    ClosedLoopSample x;
    x.index = k;
    x.t = static_cast<double>(k) / s.axis_hz;
    x.controller_step = k % 50 == 0;
    x.error = 0.001 * static_cast<double>(k % 7);
    sum2 += x.error * x.error;
    x.q = Joints{0.1, 0.2 + 0.01 * static_cast<double>(k), 0.3};
    x.w = {0.0, k == 4 ? -2.0 : 0.5, 0.0};  // theta5 exceeds its 1 rad/s limit at k = 4
    x.i = {1.0 + static_cast<double>(k % 2), 0.0, 0.0};  // theta4 swings by 1 at hold
    x.saturated = k == 3 ? 2 : 0;
    rec.add(x);
  }
  EXPECT_THROW((void)ClosedLoopMetricsRecorder(s, n + 1, Joints{}).finish(
                   WristGeometry{}.limits(), ControllerState::tracking, 0, {}),
               std::logic_error);
  const ClosedLoopMetrics m =
      rec.finish(WristGeometry{}.limits(), ControllerState::tracking, 7, {});
  EXPECT_DOUBLE_EQ(m.rms_error, std::sqrt(sum2 / n));
  EXPECT_DOUBLE_EQ(m.max_error, 0.006);
  EXPECT_EQ(m.final_error, 0.001 * (10 % 7));
  EXPECT_EQ(m.peak_speed[1], 2.0);
  EXPECT_FALSE(m.speed_limits_respected);
  EXPECT_TRUE(m.current_limits_respected);
  EXPECT_DOUBLE_EQ(m.joint_max[1], 0.3);
  EXPECT_EQ(m.joint_min[1], 0.2);
  EXPECT_EQ(m.controller_steps, 1);
  EXPECT_EQ(m.saturated_samples, 2);
  EXPECT_EQ(m.switching_events, 7);
  EXPECT_EQ(m.current_ripple[0], 1.0);
  EXPECT_TRUE(m.ripple_within_limit);
  EXPECT_GT(m.quiet_seconds, 0.0);
}

TEST(ClosedLoopMetricsRecorder, RippleAboveTheLimitIsAnEventDatedAtTheFirstQuietWindow) {
  Scenario s;
  s.duration = 0.01;
  s.quiet_after = 0.002;
  s.ripple_limit = 0.5;
  const long n = 11;
  ClosedLoopMetricsRecorder rec(s, n, Joints{});
  for (long k = 0; k < n; ++k) {
    ClosedLoopSample x;
    x.index = k;
    x.i = {0.0, 0.0, static_cast<double>(k % 2)};
    rec.add(x);
  }
  const ClosedLoopMetrics m =
      rec.finish(WristGeometry{}.limits(), ControllerState::tracking, 0, {});
  EXPECT_FALSE(m.ripple_within_limit);
  ASSERT_EQ(m.events.size(), 1u);
  EXPECT_EQ(m.events[0].kind, SafetyEventKind::current_ripple);
  EXPECT_EQ(m.events[0].joint, 2);
  EXPECT_DOUBLE_EQ(m.events[0].time, 0.002);
  EXPECT_EQ(describe(m.events[0], s, WristGeometry{}),
            "theta6 current swings 1.0 peak to peak at steady hold (bound 0.5): the axis hunts");
}

// ---- servo limits ----------------------------------------------------------------------------

TEST(JointServoLimits, EachJointGetsItsOwnLimitsAndItsSafeRange) {
  Scenario s = scenario("steady_hold");
  s.controller.speed_limit = {0.5, 0.7, 0.9};
  s.limits.current = {100.0, 200.0, 300.0};
  const OrientationController c(WristGeometry{}, s.controller);
  const WristGeometry& safe = c.safe_geometry();
  const JointRange* ranges[3] = {&safe.limits().theta4, &safe.limits().theta5,
                                 &safe.limits().theta6};
  for (int j = 0; j < 3; ++j) {
    const JointServoLimits l = joint_servo_limits(s, safe, j);
    EXPECT_EQ(l.speed, s.controller.speed_limit[j]) << j;
    EXPECT_EQ(l.current, s.limits.current[j]) << j;
    EXPECT_EQ(l.speed_margin, s.limits.speed_margin);
    EXPECT_EQ(l.encoder_jump_factor, s.controller.encoder_jump_factor);
    EXPECT_EQ(l.range.lower, ranges[j]->lower) << j;
    EXPECT_EQ(l.range.upper, ranges[j]->upper) << j;
  }
  EXPECT_THROW((void)joint_servo_limits(s, safe, 3), std::invalid_argument);
  EXPECT_THROW((void)joint_servo_limits(s, safe, -1), std::invalid_argument);
}

TEST(JointServoLimits, AnAxisThatCannotBeTunedIsNamedInTheSetupsMessage) {
  const Scenario s = scenario("steady_hold");
  auto axes = dataset_axes();
  axes[1].model.set(axisid::axis::Param::K, -1.0);
  try {
    ClosedLoop loop(s, WristGeometry{}, axes);
    ADD_FAILURE() << "a negative electronic gain was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()).rfind("theta5: joint servo design:", 0), 0u) << e.what();
  }
}

}  // namespace

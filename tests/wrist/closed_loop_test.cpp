// The closed loop of docs/closed_loop.md: orientation controller, joint servos, scenarios, metrics,
// and each safety behaviour (stale navigation, unreachable target, joint/speed/current limits,
// encoder jump) by a test that fails when the behaviour breaks.
#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <numbers>
#include <random>
#include <string>

#include "axisid/axis/errors.hpp"
#include "axisid/axis/model_file.hpp"
#include "axisid/wrist/closed_loop_simulation.hpp"
#include "axisid/wrist/kinematics.hpp"
#include "axisid/wrist/orientation_controller.hpp"
#include "axisid/wrist/scenario.hpp"
#include "test_support.hpp"

namespace {

using namespace axisid::wrist;
namespace fs = std::filesystem;
constexpr double kDeg = std::numbers::pi / 180.0;

fs::path scenario_path(const std::string& name) {
  return axisid::testing::source_dir() / "datasets" / "scenarios" / (name + ".json");
}

Scenario scenario(const std::string& name) { return load_scenario(scenario_path(name)); }

std::array<axisid::axis::ModelFile, 3> dataset_axes(const std::string& folder = "models") {
  std::array<axisid::axis::ModelFile, 3> a;
  const char* names[3] = {"theta4.json", "theta5.json", "theta6.json"};
  for (int j = 0; j < 3; ++j) {
    a[j] = axisid::axis::load_model_file(axisid::testing::source_dir() / "datasets" / folder /
                                         names[j]);
  }
  return a;
}

bool has_event(const ClosedLoopMetrics& m, SafetyEventKind k) {
  return std::any_of(m.events.begin(), m.events.end(),
                     [&](const SafetyEvent& e) { return e.kind == k; });
}

const SafetyEvent* first_event(const ClosedLoopMetrics& m, SafetyEventKind k) {
  for (const auto& e : m.events) {
    if (e.kind == k) return &e;
  }
  return nullptr;
}

// ---- scenario files ------------------------------------------------------------------------

TEST(Scenario, EveryDatasetScenarioLoadsAndIsConsistent) {
  int count = 0;
  for (const auto& e : fs::directory_iterator(axisid::testing::source_dir() / "datasets" /
                                              "scenarios")) {
    if (e.path().extension() != ".json") continue;
    const Scenario s = load_scenario(e.path());
    EXPECT_EQ(s.name, e.path().stem().string());
    EXPECT_EQ(s.check(), "") << e.path();
    ++count;
  }
  EXPECT_GE(count, 5);
}

TEST(Scenario, RampSegmentRotatesAtConstantSpeedAboutItsCameraAxis) {
  const Scenario s = scenario("surgeon_repositioning");
  const RotationSegment& seg = s.arm.segments.at(0);
  EXPECT_NEAR(seg.angle_at(1.5), 5 * kDeg, 1e-15);
  EXPECT_NEAR(seg.angle_at(2.5), 10 * kDeg, 1e-15);
  const Eigen::Matrix3d r = s.arm.rotation_at(2.5) * s.arm.rotation_at(0.5).transpose();
  const Eigen::AngleAxisd aa(r);
  EXPECT_NEAR(aa.angle(), 10 * kDeg, 1e-12);
  EXPECT_NEAR(std::abs(aa.axis().x()), 1.0, 1e-12);
}

// The refusals of bad scenario files are a table in scenario_file_test.cpp.

// ---- pieces --------------------------------------------------------------------------------

TEST(CurrentPeakGain, EqualsTheTotalVariationOfTheStepResponseForAnUnderdampedLoop) {
  axisid::axis::AxisModel m = axisid::axis::AxisModel::paper();
  const double xi = m[axisid::axis::Param::xi];
  const double r = std::exp(-std::numbers::pi * xi / std::sqrt(1 - xi * xi));
  const double exact = m[axisid::axis::Param::K] * (1 + 2 * r / (1 - r));
  const double g = current_peak_gain(m);
  EXPECT_GE(g, exact);  // a bound: never below the true value
  EXPECT_NEAR(g, exact, 2e-3 * exact);
  m = axisid::axis::AxisModel({axisid::axis::Electronic::static_gain,
                               axisid::axis::Nonlinearity::none,
                               axisid::axis::Mechanics::first_order});
  m.set(axisid::axis::Param::K, -2.5);
  EXPECT_DOUBLE_EQ(current_peak_gain(m), 2.5);
}

TEST(JointServoDesign, TakesTheScenarioLimitsAndRefusesOnesOutOfRange) {
  const auto axes = dataset_axes();
  const Scenario s = scenario("steady_hold");
  JointServoLimits lim;
  lim.speed = s.controller.speed_limit[0];
  lim.speed_margin = s.limits.speed_margin;
  lim.current = s.limits.current[0];
  lim.encoder_jump_factor = s.controller.encoder_jump_factor;
  lim.range = JointRange{-1.0, 1.0};
  const double Ts = 1.0 / s.axis_hz;
  const JointServoOptions so = design_joint_servo(axes[0], s.servo, lim, Ts);
  EXPECT_DOUBLE_EQ(so.max_setpoint_speed, lim.speed_margin * lim.speed);
  EXPECT_DOUBLE_EQ(so.limits.lower, -1.0);
  EXPECT_DOUBLE_EQ(so.limits.upper, 1.0);
  EXPECT_GE(so.jump_threshold, lim.encoder_jump_factor * lim.speed * Ts);
  // Each limit out of its range is refused with the sentence naming every limit.
  for (int k = 0; k < 4; ++k) {
    JointServoLimits bad = lim;
    if (k == 0) bad.speed = 0.0;
    if (k == 1) bad.speed_margin = 1.5;
    if (k == 2) bad.current = -1.0;
    if (k == 3) bad.encoder_jump_factor = 1.0;
    try {
      (void)design_joint_servo(axes[0], s.servo, bad, Ts);
      ADD_FAILURE() << "limit set " << k << " accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("limits out of range"), std::string::npos) << e.what();
    }
  }
}

OrientationControllerOptions controller_options(const Scenario& s) {
  OrientationControllerOptions o;
  o.rate_hz = s.controller.rate_hz;
  o.planned_axis = s.controller.planned_axis;
  o.image_to_jaw = s.controller.image_to_jaw;
  o.speed_limit = s.controller.speed_limit;
  return o;
}

NavigationInput nav_at(const Scenario& s, double t) {
  NavigationInput in;
  in.flag = MarkerMeasurement{t, s.arm.rotation_at(t), s.arm.position_mm};
  in.jaw = MarkerMeasurement{t, s.jaw.rotation_at(t), s.jaw.position_mm};
  return in;
}

TEST(OrientationController, TracksThePlannedAxisInTheFlagFrame) {
  const Scenario s = scenario("steady_hold");
  const WristGeometry g;
  OrientationController c(g, controller_options(s));
  c.reset({}, 0.0);
  const ControllerOutput o = c.step(0.0, nav_at(s, 0.0), {});
  ASSERT_EQ(o.state, ControllerState::tracking);
  const Eigen::Vector3d want =
      s.arm.rotation_at(0).transpose() * s.jaw.rotation_at(0) * s.controller.planned_axis;
  EXPECT_NEAR((drill_axis(g, o.setpoint) - want).norm(), 0.0, 1e-12);
  EXPECT_TRUE(c.safe_geometry().limits().contains(o.setpoint));
}

TEST(OrientationController, HoldsAndFlagsWhenNavigationIsStaleForMoreThanTwoPeriods) {
  Scenario s = scenario("steady_hold");
  const WristGeometry g;
  OrientationController c(g, controller_options(s));
  c.reset({}, 0.0);
  const double T = c.period();
  const ControllerOutput first = c.step(0.0, nav_at(s, 0.0), {});
  ASSERT_EQ(first.state, ControllerState::tracking);
  // The jaw turns, but its marker is no longer seen: the flag pose keeps arriving.
  s.jaw.segments.push_back({0.0, 0.01, Eigen::Vector3d::UnitX(), 5 * kDeg});
  for (int k = 1; k <= 4; ++k) {
    NavigationInput in = nav_at(s, k * T);
    in.jaw.reset();
    const ControllerOutput o = c.step(k * T, in, {});  // the joints have not moved
    EXPECT_EQ(o.setpoint.theta5, first.setpoint.theta5) << k;  // never moves on old data
    if (k <= 2) {
      EXPECT_EQ(o.state, ControllerState::tracking) << k;
      EXPECT_FALSE(o.flags & controller_flag::nav_stale) << k;
    } else {
      EXPECT_EQ(o.state, ControllerState::holding_stale_navigation) << k;
      EXPECT_TRUE(o.flags & controller_flag::nav_stale) << k;
      EXPECT_TRUE(o.flags & controller_flag::jaw_unseen) << k;
    }
  }
  const ControllerOutput back = c.step(5 * T, nav_at(s, 5 * T), {});
  EXPECT_EQ(back.state, ControllerState::tracking);
  EXPECT_GT(std::abs(back.setpoint.theta5 - first.setpoint.theta5) +
                std::abs(back.setpoint.theta4 - first.setpoint.theta4),
            1 * kDeg);
}

TEST(OrientationController, RefusesAnUnreachableTargetHoldsAndSaysWhichLimitBlocks) {
  const Scenario s = scenario("unreachable_plan");
  const WristGeometry g;
  OrientationController c(g, controller_options(s));
  const Joints start{0.1, -0.2, 0.3};
  c.reset(start, 0.0);
  const ControllerOutput o = c.step(0.0, nav_at(s, 0.0), start);
  EXPECT_EQ(o.state, ControllerState::holding_unreachable);
  EXPECT_TRUE(o.flags & controller_flag::target_unreachable);
  EXPECT_EQ(o.setpoint.theta4, start.theta4);
  EXPECT_EQ(o.setpoint.theta5, start.theta5);
  EXPECT_EQ(o.setpoint.theta6, start.theta6);
  EXPECT_TRUE(o.blocking_joints & 2u);  // theta5
  const std::string why = explain(o, c.safe_geometry());
  EXPECT_NE(why.find("refused"), std::string::npos) << why;
  EXPECT_NE(why.find("theta5"), std::string::npos) << why;
  // Same request, same refusal, still holding.
  EXPECT_EQ(c.step(c.period(), nav_at(s, c.period()), start).state,
            ControllerState::holding_unreachable);
}

TEST(OrientationController, SetPointsStayInsideTheLimitsLessTheMarginForRandomTargets) {
  const WristGeometry g;
  OrientationControllerOptions o;
  o.joint_margin = 2 * kDeg;
  std::mt19937_64 rng(7);
  std::normal_distribution<double> n(0, 1);
  int tracked = 0, refused = 0;
  for (auto strategy : {Theta4Strategy::paper_step, Theta4Strategy::least_motion,
                        Theta4Strategy::largest_margin}) {
    o.theta4.strategy = strategy;
    for (int k = 0; k < 300; ++k) {
      o.planned_axis = Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized();
      OrientationController c(g, o);
      c.reset({}, 0.0);
      NavigationInput in;
      in.flag = MarkerMeasurement{};
      in.jaw = MarkerMeasurement{};
      const ControllerOutput out = c.step(0.0, in, {});
      const auto& L = g.limits();
      EXPECT_GE(out.setpoint.theta4, L.theta4.lower + o.joint_margin - 1e-12);
      EXPECT_LE(out.setpoint.theta4, L.theta4.upper - o.joint_margin + 1e-12);
      EXPECT_GE(out.setpoint.theta5, L.theta5.lower + o.joint_margin - 1e-12);
      EXPECT_LE(out.setpoint.theta5, L.theta5.upper - o.joint_margin + 1e-12);
      EXPECT_GE(out.setpoint.theta6, L.theta6.lower + o.joint_margin - 1e-12);
      EXPECT_LE(out.setpoint.theta6, L.theta6.upper - o.joint_margin + 1e-12);
      (out.state == ControllerState::tracking ? tracked : refused) += 1;
      if (out.state == ControllerState::tracking) {
        EXPECT_NEAR((drill_axis(g, out.setpoint) - o.planned_axis).norm(), 0, 1e-9);
      }
    }
  }
  EXPECT_GT(tracked, 100);
  EXPECT_GT(refused, 10);  // the random targets do visit the unreachable part of the sphere
}

TEST(OrientationController, StopsOnAnEncoderJumpAndStaysStopped) {
  const Scenario s = scenario("steady_hold");
  OrientationController c(WristGeometry{}, controller_options(s));
  c.reset({}, 0.0);
  const ControllerOutput o = c.step(0.0, nav_at(s, 0.0), {});
  ASSERT_EQ(o.state, ControllerState::tracking);
  Joints enc{};
  enc.theta6 = 20 * kDeg;  // 20 deg in 50 ms: 400 deg/s, far beyond 3 x 86 deg/s
  const ControllerOutput j = c.step(c.period(), nav_at(s, c.period()), enc);
  EXPECT_EQ(j.state, ControllerState::stopped);
  EXPECT_EQ(j.jump_joint, 2);
  EXPECT_TRUE(j.flags & controller_flag::encoder_jump);
  EXPECT_NE(explain(j, c.safe_geometry()).find("theta6"), std::string::npos);
  EXPECT_EQ(c.step(2 * c.period(), nav_at(s, 2 * c.period()), enc).state,
            ControllerState::stopped);
  c.reset(enc, 1.0);
  EXPECT_NE(c.step(1.0, nav_at(s, 1.0), enc).state, ControllerState::stopped);
}

JointServoOptions servo_options() {
  JointServoOptions o;
  o.loop.type = axisid::axis::ControllerType::position_p_velocity_pi;
  o.loop.Ts = 1e-3;
  o.loop.kpos = 15;
  o.loop.kp = 80;
  o.loop.ki = 3000;
  o.loop.u_max = 500;
  o.loop.w_max = 0.8;
  o.limits = {-0.5, 0.5};
  o.max_setpoint_speed = 0.8;
  o.jump_threshold = 0.003;
  return o;
}

TEST(JointServo, RampsToTheSetPointWithinTheSpeedLimitAndClampsItIntoTheLimits) {
  JointServo s(servo_options());
  s.reset(0.0);
  s.set_target(0.01, 0.05);  // 0.2 rad/s: not limited
  EXPECT_FALSE(s.rate_limited());
  for (int k = 0; k < 50; ++k) s.step(0.0);
  EXPECT_NEAR(s.reference(), 0.01, 1e-12);
  s.set_target(2.0, 0.05);  // beyond the limit 0.5 and far beyond 0.8 rad/s
  EXPECT_TRUE(s.clamped());
  EXPECT_TRUE(s.rate_limited());
  EXPECT_DOUBLE_EQ(s.target(), 0.5);
  double prev = s.reference();
  for (int k = 0; k < 2000; ++k) {
    s.step(0.0);
    EXPECT_LE(s.reference() - prev, 0.8 * 1e-3 + 1e-15);
    EXPECT_LE(s.reference(), 0.5);
    prev = s.reference();
  }
  EXPECT_DOUBLE_EQ(s.reference(), 0.5);
}

TEST(JointServo, AnEncoderJumpStopsTheDriveUntilReset) {
  JointServo s(servo_options());
  s.reset(0.0);
  s.set_target(0.1, 0.05);
  EXPECT_NE(s.step(0.0), 0.0);
  EXPECT_NE(s.step(0.001), 0.0);  // 1 rad/s: plausible
  EXPECT_EQ(s.step(0.1), 0.0);    // 99 mrad in 1 ms
  EXPECT_TRUE(s.jump_detected());
  EXPECT_TRUE(s.stopped());
  for (int k = 0; k < 10; ++k) EXPECT_EQ(s.step(0.1), 0.0);
  s.reset(0.1);
  EXPECT_FALSE(s.stopped());
}

// ---- closed loop, the "must show" ---------------------------------------------------

TEST(ClosedLoop, SteadyHoldErrorIsBelowATenthOfADegreeRmsWithTheDatasetAxes) {
  std::vector<std::string> folders = {"models"};
  const fs::path fitted = axisid::testing::source_dir() / "datasets" / "fitted";
  if (fs::exists(fitted / "theta4.json") && fs::exists(fitted / "theta5.json") &&
      fs::exists(fitted / "theta6.json")) {
    folders.push_back("fitted");
  }
  for (const auto& folder : folders) {
    const ClosedLoopResult r = run_closed_loop(scenario("steady_hold"), WristGeometry{},
                                               dataset_axes(folder));
    EXPECT_LT(r.metrics.rms_error, 0.1 * kDeg) << folder << ": " << r.metrics.rms_error / kDeg;
    EXPECT_LT(r.metrics.max_error, 0.3 * kDeg) << folder;
    EXPECT_EQ(r.metrics.final_state, ControllerState::tracking);
    // No safety event; with 0.02 deg navigation noise the servos still chase the noisy
    // set-points and the steady-hold ripple flag (docs/closed_loop.md, "The hunting at steady
    // hold, its cause and the fix") may report it.
    for (const auto& e : r.metrics.events) {
      EXPECT_EQ(e.kind, SafetyEventKind::current_ripple) << e.detail;
    }
  }
}

TEST(ClosedLoop, SurgeonRepositioningIsBackWithinHalfADegreeWithinHalfASecond) {
  const Scenario s = scenario("surgeon_repositioning");
  const ClosedLoopResult r = run_closed_loop(s, WristGeometry{}, dataset_axes());
  ASSERT_EQ(r.metrics.disturbances.size(), 1u);
  const DisturbanceMetric& d = r.metrics.disturbances[0];
  EXPECT_EQ(d.kind, DisturbanceKind::arm_motion);
  ASSERT_TRUE(d.time_to_within.has_value());
  EXPECT_LE(*d.time_to_within, 0.5) << *d.time_to_within;
  // The disturbance was real: without the controller's correction the error would be large.
  EXPECT_GT(d.max_error, 0.5 * kDeg);
  EXPECT_LT(r.metrics.final_error, 0.1 * kDeg);
  // The joints did move by about the arm's rotation.
  const auto& L = r.log;
  double moved = 0;
  for (int j = 0; j < 3; ++j) moved += std::abs(L.q[j].back() - L.q[j].front());
  EXPECT_GT(moved, 5 * kDeg);
}

TEST(ClosedLoop, StaleNavigationHoldsTheJointsFlagsItInTheLogAndRecovers) {
  const Scenario s = scenario("navigation_dropout");
  const ClosedLoopResult r = run_closed_loop(s, WristGeometry{}, dataset_axes());
  const SafetyEvent* stale = first_event(r.metrics, SafetyEventKind::navigation_stale);
  ASSERT_NE(stale, nullptr);
  // The jaw marker vanishes from frames captured at 1.0 s; the last one arrives at 0.95 + latency.
  EXPECT_GT(stale->time, 0.95 + s.navigation.latency + 2 / s.controller.rate_hz - 1e-9);
  EXPECT_LT(stale->time, 1.0 + s.navigation.latency + 3 / s.controller.rate_hz + 1e-9);
  ASSERT_TRUE(has_event(r.metrics, SafetyEventKind::navigation_restored));
  const auto& L = r.log;
  std::size_t flagged = 0;
  std::array<double, 3> held{};
  bool first = true;
  for (std::size_t k = 0; k < L.size(); ++k) {
    if (!(L.flags[k] & controller_flag::nav_stale)) continue;
    EXPECT_EQ(L.state[k], static_cast<std::uint8_t>(ControllerState::holding_stale_navigation));
    for (int j = 0; j < 3; ++j) {
      if (first) held[j] = L.setpoint[j][k];
      EXPECT_EQ(L.setpoint[j][k], held[j]);  // set-points frozen while stale
    }
    first = false;
    ++flagged;
  }
  EXPECT_GT(flagged, 300u);  // about 0.45 s of 1 kHz rows
  EXPECT_GT(r.metrics.stale_steps, 5);
  // After the dropout the loop catches up with the patient's 2 deg turn.
  const DisturbanceMetric* drop = nullptr;
  for (const auto& d : r.metrics.disturbances) {
    if (d.kind == DisturbanceKind::navigation_dropout) drop = &d;
  }
  ASSERT_NE(drop, nullptr);
  EXPECT_GT(drop->max_error, 1.0 * kDeg);  // the held pose really was wrong meanwhile
  ASSERT_TRUE(drop->time_to_within.has_value());
  EXPECT_LT(*drop->time_to_within, 0.5);
  EXPECT_EQ(r.metrics.final_state, ControllerState::tracking);
}

TEST(ClosedLoop, UnreachablePlanIsRefusedTheRobotHoldsAndTheEventSaysWhy) {
  const Scenario s = scenario("unreachable_plan");
  const ClosedLoopResult r = run_closed_loop(s, WristGeometry{}, dataset_axes());
  EXPECT_EQ(r.metrics.final_state, ControllerState::holding_unreachable);
  const SafetyEvent* e = first_event(r.metrics, SafetyEventKind::target_unreachable);
  ASSERT_NE(e, nullptr);
  EXPECT_NE(e->detail.find("theta5"), std::string::npos) << e->detail;
  EXPECT_GT(r.metrics.unreachable_steps, 30);
  for (int j = 0; j < 3; ++j) {
    EXPECT_LT(std::abs(r.metrics.joint_min[j]), 0.01 * kDeg);
    EXPECT_LT(std::abs(r.metrics.joint_max[j]), 0.01 * kDeg);
  }
  for (std::size_t k = 50; k < r.log.size(); ++k) {
    ASSERT_TRUE(r.log.flags[k] & controller_flag::target_unreachable) << k;
  }
}

/// A fast, large patient motion: the jaw turns 40 deg in 0.3 s about the camera y axis.
Scenario violent_motion() {
  Scenario s = scenario("steady_hold");
  s.duration = 2.0;
  s.jaw.segments.push_back({0.2, 0.3, Eigen::Vector3d::UnitY(), 40 * kDeg, MotionProfile::smooth});
  return s;
}

TEST(ClosedLoop, JointSpeedsNeverExceedTheirLimitsAndTheLimitIsWhatHoldsThemBack) {
  Scenario s = violent_motion();
  s.controller.speed_limit = {1000 * kDeg, 1000 * kDeg, 1000 * kDeg};
  const ClosedLoopResult free_run = run_closed_loop(s, WristGeometry{}, dataset_axes());
  const double free_peak = *std::max_element(free_run.metrics.peak_speed.begin(),
                                             free_run.metrics.peak_speed.end());
  const double limit = 20 * kDeg;
  ASSERT_GT(free_peak, 2 * limit);  // unlimited, the joints would run much faster
  s.controller.speed_limit = {limit, limit, limit};
  s.duration = 5.0;  // 40 deg at 0.6 x 20 deg/s takes more than 3 s
  const ClosedLoopResult r = run_closed_loop(s, WristGeometry{}, dataset_axes());
  EXPECT_TRUE(r.metrics.speed_limits_respected);
  for (int j = 0; j < 3; ++j) EXPECT_LE(r.metrics.peak_speed[j], limit) << j;
  EXPECT_GT(*std::max_element(r.metrics.peak_speed.begin(), r.metrics.peak_speed.end()),
            0.6 * limit);
  EXPECT_GT(r.metrics.rate_limited_steps, 0);
  EXPECT_EQ(r.metrics.final_state, ControllerState::tracking);
  EXPECT_LT(r.metrics.final_error, 0.5 * kDeg);  // slower, but it gets there
}

TEST(ClosedLoop, CurrentsNeverExceedTheirLimitsAndTheLimitIsWhatHoldsThemBack) {
  Scenario s = violent_motion();
  s.controller.speed_limit = {1000 * kDeg, 1000 * kDeg, 1000 * kDeg};
  const ClosedLoopResult free_run = run_closed_loop(s, WristGeometry{}, dataset_axes());
  const double free_peak = *std::max_element(free_run.metrics.peak_current.begin(),
                                             free_run.metrics.peak_current.end());
  const double limit = 0.5 * free_peak;
  ASSERT_GT(limit, 150.0);  // still above what the dead zone and play need to move
  s.limits.current = {limit, limit, limit};
  const ClosedLoopResult r = run_closed_loop(s, WristGeometry{}, dataset_axes());
  EXPECT_TRUE(r.metrics.current_limits_respected);
  for (int j = 0; j < 3; ++j) EXPECT_LE(r.metrics.peak_current[j], limit) << j;
  EXPECT_GT(r.metrics.saturated_samples, 0);
  EXPECT_LT(r.metrics.final_error, 0.5 * kDeg);
}

TEST(ClosedLoop, InitialJointsOutsideTheLimitsAreRefusedNamingTheScenarioFile) {
  Scenario s = scenario("steady_hold");
  WristDimensions d;
  d.limits.theta5 = {-25 * kDeg, 25 * kDeg};
  s.initial_joints = Joints{0.0, 40 * kDeg, 0.0};
  try {
    (void)run_closed_loop(s, WristGeometry(d), dataset_axes());
    FAIL() << "initial joints outside the limits were accepted";
  } catch (const axisid::InputError& e) {
    EXPECT_EQ(e.source(), s.source) << e.what();
    EXPECT_NE(s.source.find("steady_hold.json"), std::string::npos) << s.source;
    EXPECT_NE(std::string(e.what()).find("initial_joints_deg"), std::string::npos) << e.what();
  }
}

TEST(ClosedLoop, JointLimitsAreNeverExceededWhenTheTargetRunsOutOfTheWorkspace) {
  // A wrist whose theta5 only reaches +-25 deg; the jaw turns the target 80 deg away and back.
  WristDimensions d;
  d.limits.theta5 = {-25 * kDeg, 25 * kDeg};
  d.limits.theta4 = {-30 * kDeg, 30 * kDeg};
  const WristGeometry g(d);
  Scenario s = scenario("steady_hold");
  s.duration = 4.0;
  s.initial_joints.reset();
  s.jaw.segments.push_back({0.2, 2.0, Eigen::Vector3d::UnitX(), 80 * kDeg, MotionProfile::sine,
                            0.5});
  const ClosedLoopResult r = run_closed_loop(s, g, dataset_axes());
  EXPECT_TRUE(r.metrics.joint_limits_respected);
  EXPECT_GE(r.metrics.joint_min[1], -25 * kDeg);
  EXPECT_LE(r.metrics.joint_max[1], 25 * kDeg);
  EXPECT_GE(r.metrics.joint_min[0], -30 * kDeg);
  EXPECT_LE(r.metrics.joint_max[0], 30 * kDeg);
  // It really went to the edge and was refused beyond it.
  EXPECT_GT(std::max(-r.metrics.joint_min[1], r.metrics.joint_max[1]) +
                std::max(-r.metrics.joint_min[0], r.metrics.joint_max[0]),
            40 * kDeg);
  EXPECT_TRUE(has_event(r.metrics, SafetyEventKind::target_unreachable));
  EXPECT_TRUE(has_event(r.metrics, SafetyEventKind::target_reachable));
}

TEST(ClosedLoop, AnEncoderJumpStopsEveryDrive) {
  const Scenario s = scenario("encoder_fault");
  const ClosedLoopResult r = run_closed_loop(s, WristGeometry{}, dataset_axes());
  const SafetyEvent* e = first_event(r.metrics, SafetyEventKind::encoder_jump);
  ASSERT_NE(e, nullptr);
  EXPECT_EQ(e->joint, 1);
  EXPECT_NEAR(e->time, 1.5, 1.5e-3);
  EXPECT_TRUE(has_event(r.metrics, SafetyEventKind::stopped));
  EXPECT_EQ(r.metrics.final_state, ControllerState::stopped);
  const auto& L = r.log;
  std::size_t after = 0;
  for (std::size_t k = 0; k < L.size(); ++k) {
    if (L.t[k] < 1.5) {
      EXPECT_FALSE(L.flags[k] & controller_flag::stopped) << L.t[k];
      continue;
    }
    ++after;
    EXPECT_TRUE(L.flags[k] & controller_flag::stopped) << L.t[k];
    for (int j = 0; j < 3; ++j) EXPECT_EQ(L.u[j][k], 0.0) << L.t[k];
  }
  EXPECT_GT(after, 1000u);
}

TEST(ClosedLoop, TheExactAndCvodeIntegratorsGiveTheSameLoop) {
  Scenario s = scenario("surgeon_repositioning");
  s.duration = 2.5;
  ClosedLoopOptions o;
  o.log_every = 0;
  const ClosedLoopResult a = run_closed_loop(s, WristGeometry{}, dataset_axes(), o);
  o.integrator = axisid::axis::IntegratorKind::cvode;
  const ClosedLoopResult b = run_closed_loop(s, WristGeometry{}, dataset_axes(), o);
  // Encoder quantisation and the compensation's jumps make the loop sensitive to the last
  // digits (a count earlier or later changes the hunting), so the comparison is on the
  // error metrics, within 5 %.
  EXPECT_NEAR(a.metrics.rms_error, b.metrics.rms_error, 0.05 * a.metrics.rms_error);
  EXPECT_NEAR(a.metrics.max_error, b.metrics.max_error, 0.05 * a.metrics.max_error);
}

TEST(ClosedLoop, TheLogCsvCarriesTheStateAndEveryFlag) {
  const Scenario s = scenario("navigation_dropout");
  ClosedLoopOptions o;
  o.log_every = 10;
  const ClosedLoopResult r = run_closed_loop(s, WristGeometry{}, dataset_axes(), o);
  EXPECT_EQ(r.log.size(), 401u);
  const std::string csv = format_log_csv(r, s);
  EXPECT_NE(csv.find("t,error_deg,state,flags,nav_stale,unreachable,stopped,sp4,sp5,sp6,ref4"),
            std::string::npos);
  EXPECT_NE(csv.find("# flags: 1 nav_stale"), std::string::npos);
  EXPECT_NE(csv.find(",2,"), std::string::npos);  // a holding_stale_navigation row
}

}  // namespace

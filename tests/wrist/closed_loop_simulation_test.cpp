// Tests of libaxis/src/wrist/closed_loop_simulation.cpp: the joint servos and their design, the
// closed loop on the bundled scenarios with the dataset axes, its metrics (patient_motion's
// recomputed from the time log), and each safety behaviour (stale navigation, unreachable
// target, joint/speed/current limits, encoder jump) by a test that fails when it breaks. The
// orientation controller alone: orientation_controller_test.cpp; the scenarios: scenario_test.cpp.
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

double angle_between(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

// The true angular error of docs/closed_loop.md: the drill axis R_CF(t) drill_axis(q(t)) against
// the planned axis R_CJ(t) R_JI a_I, from the true joints of the log.
double true_error(const Scenario& s, const WristGeometry& g, double t, const Joints& q) {
  const Eigen::Vector3d drill = s.arm.rotation_at(t) * drill_axis(g, q);
  const Eigen::Vector3d planned = s.jaw.rotation_at(t) * s.controller.image_to_jaw * s.controller.planned_axis;
  return angle_between(drill, planned);
}

TEST(PatientMotion, TheHeadTurnIsFollowedAndTheMetricsAreThoseOfTheLog) {
  const Scenario s =
      load_scenario(axisid::testing::source_dir() / "datasets/scenarios/patient_motion.json");
  const WristGeometry g;
  const ClosedLoopResult r = run_closed_loop(s, g, dataset_axes());
  const auto& m = r.metrics;
  const auto& L = r.log;
  ASSERT_GT(L.size(), 5000u);
  // The log's error is the true angular error, sample by sample, and the metrics are its RMS,
  // maximum and last value.
  double sum2 = 0, mx = 0;
  for (std::size_t k = 0; k < L.size(); ++k) {
    sum2 += L.error[k] * L.error[k];
    mx = std::max(mx, L.error[k]);
    if (k % 97 == 0 || k + 1 == L.size()) {
      const Joints q{L.q[0][k], L.q[1][k], L.q[2][k]};
      ASSERT_NEAR(L.error[k], true_error(s, g, L.t[k], q), 1e-9) << "t = " << L.t[k];
    }
  }
  EXPECT_NEAR(m.rms_error, std::sqrt(sum2 / static_cast<double>(L.size())), 1e-9);
  EXPECT_NEAR(m.max_error, mx, 1e-12);
  EXPECT_NEAR(m.final_error, L.error.back(), 1e-12);

  // Two jaw motions: the 3 deg head turn at 1 s (0.3 s, smooth) and the 1 deg rocking 3-5 s.
  ASSERT_EQ(m.disturbances.size(), 2u);
  const auto& turn = m.disturbances[0];
  const auto& rock = m.disturbances[1];
  EXPECT_EQ(turn.kind, DisturbanceKind::jaw_motion);
  EXPECT_EQ(rock.kind, DisturbanceKind::jaw_motion);
  EXPECT_NEAR(turn.start, 1.0, 1e-12);
  EXPECT_NEAR(turn.end, 1.3, 1e-12);
  EXPECT_NEAR(rock.start, 3.0, 1e-12);
  EXPECT_NEAR(rock.end, 5.0, 1e-12);
  // The turn was a real disturbance (the error left the 0.5 deg band) and the loop was back
  // within it well inside the half second the issue asks for; the slow rocking is followed.
  EXPECT_GT(turn.max_error, 0.5 * kDeg);
  EXPECT_LT(turn.max_error, 3.0 * kDeg);
  ASSERT_TRUE(turn.time_to_within.has_value());
  EXPECT_LE(*turn.time_to_within, 0.5);
  ASSERT_TRUE(rock.time_to_within.has_value());
  EXPECT_LE(*rock.time_to_within, 0.5);
  EXPECT_LT(rock.max_error, 1.0 * kDeg);
  EXPECT_LT(m.final_error, 0.2 * kDeg);
  EXPECT_LT(m.rms_error, 0.5 * kDeg);

  // The arm stands still, so the drill axis in the flag frame turned by what the planned axis
  // turned in the camera frame (to within the errors at both ends).
  const Eigen::Vector3d a0 = s.jaw.rotation_at(0.0) * s.controller.image_to_jaw * s.controller.planned_axis;
  const Eigen::Vector3d a1 = s.jaw.rotation_at(s.duration) * s.controller.image_to_jaw * s.controller.planned_axis;
  const double planned_turn = angle_between(a0, a1);
  ASSERT_GT(planned_turn, 1.0 * kDeg);
  const Joints q0{L.q[0].front(), L.q[1].front(), L.q[2].front()};
  const Joints q1{L.q[0].back(), L.q[1].back(), L.q[2].back()};
  const double drill_turn = angle_between(drill_axis(g, q0), drill_axis(g, q1));
  EXPECT_NEAR(drill_turn, planned_turn, L.error.front() + L.error.back() + 1e-9);

  // No safety event but the steady-hold ripple flag (noisy navigation: the servos chase the
  // noise, docs/closed_loop.md); every limit held; the robot ends tracking.
  for (const auto& e : m.events)
    EXPECT_EQ(e.kind, SafetyEventKind::current_ripple) << e.detail;
  EXPECT_EQ(m.final_state, ControllerState::tracking);
  EXPECT_TRUE(m.joint_limits_respected);
  EXPECT_TRUE(m.speed_limits_respected);
  EXPECT_TRUE(m.current_limits_respected);
  EXPECT_EQ(m.stale_steps, 0);
  EXPECT_EQ(m.unreachable_steps, 0);
  for (int j = 0; j < 3; ++j) {
    EXPECT_LE(m.peak_speed[j], s.controller.speed_limit[j]) << j;
    EXPECT_LE(m.peak_current[j], s.limits.current[j]) << j;
  }
}

}  // namespace

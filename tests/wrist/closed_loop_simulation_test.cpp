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

#include <fmt/format.h>
#include <stdexcept>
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

// ---- closed loop, the issue's "must show" ---------------------------------------------------

TEST(ClosedLoop, SteadyHoldErrorIsBelowATenthOfADegreeRmsWithTheDatasetAxes) {
  std::vector<std::string> folders = {"models"};
  const fs::path fitted = axisid::testing::source_dir() / "datasets" / "fitted";
  if (fs::exists(fitted / "theta4.json") && fs::exists(fitted / "theta5.json") &&
      fs::exists(fitted / "theta6.json")) {
    folders.push_back("fitted");
  }
  for (const auto& folder : folders) {
    const ClosedLoopResult r =
        run_closed_loop(scenario("steady_hold"), WristGeometry{}, dataset_axes(folder));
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
  const double free_peak =
      *std::max_element(free_run.metrics.peak_speed.begin(), free_run.metrics.peak_speed.end());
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
  const double free_peak =
      *std::max_element(free_run.metrics.peak_current.begin(), free_run.metrics.peak_current.end());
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
  s.jaw.segments.push_back(
      {0.2, 2.0, Eigen::Vector3d::UnitX(), 80 * kDeg, MotionProfile::sine, 0.5});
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
  const Eigen::Vector3d planned =
      s.jaw.rotation_at(t) * s.controller.image_to_jaw * s.controller.planned_axis;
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
  const Eigen::Vector3d a0 =
      s.jaw.rotation_at(0.0) * s.controller.image_to_jaw * s.controller.planned_axis;
  const Eigen::Vector3d a1 =
      s.jaw.rotation_at(s.duration) * s.controller.image_to_jaw * s.controller.planned_axis;
  const double planned_turn = angle_between(a0, a1);
  ASSERT_GT(planned_turn, 1.0 * kDeg);
  const Joints q0{L.q[0].front(), L.q[1].front(), L.q[2].front()};
  const Joints q1{L.q[0].back(), L.q[1].back(), L.q[2].back()};
  const double drill_turn = angle_between(drill_axis(g, q0), drill_axis(g, q1));
  EXPECT_NEAR(drill_turn, planned_turn, L.error.front() + L.error.back() + 1e-9);

  // No safety event but the steady-hold ripple flag (noisy navigation: the servos chase the
  // noise, docs/closed_loop.md); every limit held; the robot ends tracking.
  for (const auto& e : m.events) EXPECT_EQ(e.kind, SafetyEventKind::current_ripple) << e.detail;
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

// ==== Prediction, feed-forward and the in-position hold in the closed loop: prediction and
// feed-forward cut the lag, the in-position hold removes the hunting at steady hold (and the ripple
// metric flags it when it is back), and the three integrators agree within the stated bounds
// (docs/closed_loop.md, "Prediction, feed-forward, no hunting").
// (was tests/wrist/closed_loop_issue13_test.cpp; its cases and helpers in namespace
// closed_loop_issue13_cases)
namespace closed_loop_issue13_cases {

namespace {

// The file's scenario(), dataset_axes() and kDeg serve here too; these cases use the fitted axes.
std::array<axisid::axis::ModelFile, 3> axes(const std::string& folder = "fitted") {
  return dataset_axes(folder);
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
  // encoder edge; there the readings differ by exactly one count. The metrics (a statistic over the
  // run) stay within 2 % (RMS) and 5 % (max) although the quantised loop amplifies that count
  // afterwards.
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

}  // namespace closed_loop_issue13_cases

// ==== The closed loop's steps on their own (closed_loop_simulation.hpp): the setup and one sample
// of ClosedLoop, the SafetyEventRecorder and describe(), the ClosedLoopMetricsRecorder, and
// joint_servo_limits; and that stepping them by hand gives run_closed_loop's result.
// (was tests/wrist/closed_loop_steps_test.cpp; its cases and helpers in namespace
// closed_loop_steps_cases)
namespace closed_loop_steps_cases {

namespace {

// The file's scenario(), dataset_axes() (the models) and kDeg serve here too.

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
  // Frame-arrival timing: the first step comes with the first frame, 30 ms in.
  EXPECT_FALSE(k0.controller_step);
  for (int j = 0; j < 3; ++j) {
    EXPECT_EQ(joint(k0.q, j), joint(q0, j)) << j;  // nothing has moved yet
    EXPECT_EQ(k0.w[j], 0.0) << j;
    // The encoder: the quantised true angle (no fault in this scenario).
    EXPECT_EQ(k0.q_m[j], loop.servo_options()[j].loop.sensor.quantize(joint(q0, j))) << j;
    EXPECT_NEAR(std::abs(k0.q_m[j] - joint(q0, j)), 0.0,
                loop.servo_options()[j].loop.sensor.resolution)
        << j;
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
  ASSERT_EQ(s.controller_timing, ControllerTiming::frame_arrival);  // the default
  ClosedLoop loop(s, WristGeometry{}, dataset_axes());
  const long ratio = std::lround(s.axis_hz / s.controller.rate_hz);
  // The navigation latency (30 ms) modulo the period (50 ms), in axis samples.
  const long phase =
      std::lround(std::fmod(s.navigation.latency, 1 / s.controller.rate_hz) * s.axis_hz);
  ASSERT_EQ(phase, 30);
  long controller_steps = 0;
  while (!loop.done()) {
    const ClosedLoopSample& k = loop.step();
    EXPECT_EQ(k.controller_step, k.index % ratio == phase) << k.index;
    controller_steps += k.controller_step;
  }
  EXPECT_EQ(loop.last_sample().index, loop.samples() - 1);
  EXPECT_EQ(controller_steps, (loop.samples() - 1 - phase) / ratio + 1);
  // The plant is not advanced past the last sample.
  EXPECT_NEAR(loop.plant(0).time(), s.duration, 1e-12);
  EXPECT_THROW(loop.step(), std::logic_error);
}

// The two timings (docs/closed_loop.md, "When the controller steps"): clock steps at
// t = k / controller_hz, so each frame (captured at k / 20 s, delivered 30 ms later) waits 20 ms
// for the next step; frame-arrival steps as each frame arrives. The same motion is then seen
// 20 ms earlier, and the drill axis is held closer (surgeon_repositioning: 1.054 deg at worst
// on the clock, 0.837 deg on arrival).
TEST(ClosedLoopStep, FrameArrivalTimingStepsAsEachFrameArrivesAndHoldsTheAxisCloser) {
  Scenario s = scenario("surgeon_repositioning");
  const long ratio = std::lround(s.axis_hz / s.controller.rate_hz);
  auto run = [&](ControllerTiming timing, long* first_step) {
    s.controller_timing = timing;
    ClosedLoop loop(s, WristGeometry{}, dataset_axes());
    double worst = 0;
    *first_step = -1;
    while (!loop.done()) {
      const ClosedLoopSample& k = loop.step();
      if (k.controller_step && *first_step < 0) *first_step = k.index;
      worst = std::max(worst, k.error);
    }
    return worst;
  };
  long first_clock = 0, first_arrival = 0;
  const double clock = run(ControllerTiming::clock, &first_clock);
  const double arrival = run(ControllerTiming::frame_arrival, &first_arrival);
  EXPECT_EQ(first_clock, 0);
  // The first frame is captured at 0 and delivered at the latency: the first step is then.
  EXPECT_EQ(first_arrival, std::lround(s.navigation.latency * s.axis_hz) % ratio);
  EXPECT_LT(arrival, clock - 0.1 * kDeg) << arrival / kDeg << " against " << clock / kDeg;
  EXPECT_LT(arrival, 1.0 * kDeg) << arrival / kDeg << " deg";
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
  EXPECT_THROW((void)ClosedLoopMetricsRecorder(s, n + 1, Joints{})
                   .finish(WristGeometry{}.limits(), ControllerState::tracking, 0, {}),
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

}  // namespace closed_loop_steps_cases

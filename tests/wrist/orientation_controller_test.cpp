// Tests of libaxis/src/wrist/orientation_controller.cpp: the 20 Hz orientation controller
// tracking the planned axis in the flag frame, holding on stale navigation and unreachable
// targets, keeping its set-points inside the limits less the margin, stopping on an encoder
// jump, and its prediction and joint-rate feed-forward.
#include "axisid/wrist/orientation_controller.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <numbers>
#include <random>
#include <string>

#include "axisid/axis/errors.hpp"
#include "axisid/wrist/kinematics.hpp"
#include "axisid/wrist/pose_prediction.hpp"
#include "axisid/wrist/scenario.hpp"
#include "test_support.hpp"

namespace {

using namespace axisid::wrist;
namespace fs = std::filesystem;
constexpr double kDeg = std::numbers::pi / 180.0;

Scenario scenario(const std::string& name) {
  return load_scenario(axisid::testing::source_dir() / "datasets" / "scenarios" / (name + ".json"));
}

double joint(const Joints& q, int j) { return j == 0 ? q.theta4 : j == 1 ? q.theta5 : q.theta6; }

/// R = Rz(yaw) Ry(pitch) Rx(roll), degrees.
Eigen::Matrix3d rpy_like(double r, double p, double y) {
  return (Eigen::AngleAxisd(y * kDeg, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(p * kDeg, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(r * kDeg, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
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
    const ControllerOutput o = c.step(k * T, in, {});          // the joints have not moved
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
  for (auto strategy :
       {Theta4Strategy::paper_step, Theta4Strategy::least_motion, Theta4Strategy::largest_margin}) {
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
  EXPECT_EQ(c.step(2 * c.period(), nav_at(s, 2 * c.period()), enc).state, ControllerState::stopped);
  c.reset(enc, 1.0);
  EXPECT_NE(c.step(1.0, nav_at(s, 1.0), enc).state, ControllerState::stopped);
}

TEST(OrientationControllerPrediction, AimsAtTheAxisWhereItWillBeAndFeedsItsJointRatesForward) {
  // The arm turns at a constant 12 deg/s about a camera axis; the navigation delivers each
  // frame 30 ms late. With prediction, the set-point is the solution for the true poses at the
  // step time (plus the lead), and setpoint_velocity is its derivative.
  const WristGeometry g;
  OrientationControllerOptions o;
  o.planned_axis = Eigen::Vector3d(0.111921948293, -0.317426239616, 0.941654957983).normalized();
  // The first set-point jumps from the zero pose to the target: limits high enough that the
  // encoder plausibility check (a perfect servo, encoders = set-points) does not stop it.
  o.speed_limit = {100.0, 100.0, 100.0};
  o.prediction.enabled = true;
  o.prediction.lead = 0.01;
  const Eigen::Vector3d w = 12 * kDeg * Eigen::Vector3d(1, 0, 0);
  const Eigen::Matrix3d arm0 = rpy_like(10, -5, 30), jaw0 = rpy_like(-20, 10, 0);
  auto arm = [&](double t) -> Eigen::Matrix3d { return rotation_exp(w * t) * arm0; };
  auto target = [&](double t) -> Eigen::Vector3d {
    return (arm(t).transpose() * jaw0 * o.planned_axis).normalized();
  };
  OrientationController c(g, o);
  Joints enc{};
  c.reset(enc, 0.0);
  ControllerOutput prev;
  double worst_axis = 0, worst_rate = 0;
  for (int k = 0; k < 40; ++k) {
    const double t = 0.05 * k + 0.03;  // the frame captured at 0.05 k arrives now
    NavigationInput in;
    in.flag = MarkerMeasurement{0.05 * k, arm(0.05 * k), Eigen::Vector3d::Zero()};
    in.jaw = MarkerMeasurement{0.05 * k, jaw0, Eigen::Vector3d::Zero()};
    const ControllerOutput out = c.step(t, in, enc);
    ASSERT_EQ(out.state, ControllerState::tracking) << k;
    EXPECT_DOUBLE_EQ(out.aim_time, t + 0.01);
    enc = out.setpoint;  // a perfect servo
    if (k >= 20) {
      const double e =
          std::acos(std::clamp(drill_axis(g, out.setpoint).dot(target(out.aim_time)), -1.0, 1.0));
      worst_axis = std::max(worst_axis, e);
      // The feed-forward is the derivative of the set-points (central in time: midpoint rate).
      for (int j = 0; j < 3; ++j) {
        const double fd = (joint(out.setpoint, j) - joint(prev.setpoint, j)) / 0.05;
        const double mid =
            0.5 * (joint(out.setpoint_velocity, j) + joint(prev.setpoint_velocity, j));
        worst_rate = std::max(worst_rate, std::abs(fd - mid));
      }
    }
    prev = out;
  }
  EXPECT_LT(worst_axis, 1e-6) << worst_axis / kDeg << " deg";
  EXPECT_LT(worst_rate, 0.01 * 12 * kDeg) << worst_rate / kDeg << " deg/s";
  // Without prediction the same loop lags by the latency: about 12 deg/s x 40 ms.
  o.prediction.enabled = false;
  OrientationController raw(g, o);
  raw.reset({}, 0.0);
  NavigationInput in;
  in.flag = MarkerMeasurement{1.0, arm(1.0), Eigen::Vector3d::Zero()};
  in.jaw = MarkerMeasurement{1.0, jaw0, Eigen::Vector3d::Zero()};
  const ControllerOutput late = raw.step(1.03, in, {});
  EXPECT_EQ(late.setpoint_velocity.theta5, 0.0);
  const double lag =
      std::acos(std::clamp(drill_axis(g, late.setpoint).dot(target(1.04)), -1.0, 1.0));
  EXPECT_GT(lag, 0.3 * kDeg);
}

TEST(JointVelocityFor, MovesTheAxisAtTheAskedRateAndPaperStepHoldsTheta4) {
  const WristGeometry g;
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> u(-1, 1);
  int checked = 0;
  for (int k = 0; k < 200; ++k) {
    const Joints q{u(rng), 0.8 * u(rng), 1.2 * u(rng)};
    if (std::abs(std::cos(q.theta6)) < 0.3) continue;  // away from the theta6 = +-90 singularity
    const Eigen::Vector3d a = drill_axis(g, q);
    Eigen::Vector3d r(u(rng), u(rng), u(rng));
    r = 0.2 * (r - r.dot(a) * a);  // a tangent rate, rad/s
    for (auto strategy : {Theta4Strategy::least_motion, Theta4Strategy::paper_step}) {
      Theta4ChoiceOptions c;
      c.strategy = strategy;
      const Joints qd = joint_velocity_for(g, q, r, c);
      const Eigen::Vector3d got =
          drill_axis_jacobian(g, q) * Eigen::Vector3d(qd.theta4, qd.theta5, qd.theta6);
      // The damping (lambda = 0.02) costs a fraction lambda^2 / sigma^2 of the rate (measured
      // at most 2.2 % on these poses).
      EXPECT_LT((got - r).norm(), 0.05 * r.norm()) << k;
      if (strategy == Theta4Strategy::paper_step) {
        EXPECT_EQ(qd.theta4, 0.0);
      }
    }
    ++checked;
  }
  EXPECT_GT(checked, 100);
}

}  // namespace

// docs/closed_loop.md, "Prediction of the navigation" and "Feed-forward": the navigation's
// prediction (PosePredictor, a Kalman filter on SO(3) with a constant-angular-velocity model) and
// the joint-velocity feed-forward (drill-axis Jacobian, joint_velocity_for, the controller's
// setpoint_velocity).
#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>

#include "axisid/wrist/kinematics.hpp"
#include "axisid/wrist/orientation_controller.hpp"
#include "axisid/wrist/pose_prediction.hpp"

namespace {

using namespace axisid::wrist;
constexpr double kDeg = std::numbers::pi / 180.0;

double angle_of(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return rotation_log(a * b.transpose()).norm();
}

Eigen::Matrix3d noisy(const Eigen::Matrix3d& r, double sigma, std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, sigma);
  return rotation_exp(Eigen::Vector3d(n(rng), n(rng), n(rng))) * r;
}

double joint(const Joints& q, int j) { return j == 0 ? q.theta4 : j == 1 ? q.theta5 : q.theta6; }

/// R = Rz(yaw) Ry(pitch) Rx(roll), degrees.
Eigen::Matrix3d rpy_like(double r, double p, double y) {
  return (Eigen::AngleAxisd(y * kDeg, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(p * kDeg, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(r * kDeg, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

const Eigen::Matrix3d kR0 =
    (Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 2, 3).normalized())).toRotationMatrix();

TEST(RotationExpLog, AreInversesAndExactNearZero) {
  for (const Eigen::Vector3d& v : {Eigen::Vector3d(1e-12, -2e-12, 3e-12),
                                  Eigen::Vector3d(0.3, -0.2, 0.1), Eigen::Vector3d(2.0, 1.0, -1.5)}) {
    EXPECT_LT((rotation_log(rotation_exp(v)) - v).norm(), 1e-14 + 1e-12 * v.norm()) << v;
  }
  EXPECT_EQ(rotation_log(Eigen::Matrix3d::Identity()).norm(), 0.0);
}

TEST(PosePredictor, PredictsAConstantRateRotationExactly) {
  // 12 deg/s about a fixed camera axis, 20 Hz frames, noise-free; the filter assumes 0.02 deg.
  const Eigen::Vector3d w = 12 * kDeg * Eigen::Vector3d(0.3, -0.8, 0.5).normalized();
  PosePredictor p;
  double worst_late = 0;
  for (int k = 0; k < 60; ++k) {
    const double t = 0.05 * k;
    ASSERT_TRUE(p.update(t, rotation_exp(w * t) * kR0));
    const double aim = t + 0.08;  // latency plus a period ahead
    const double e = angle_of(p.rotation_at(aim), rotation_exp(w * aim) * kR0);
    if (k >= 40) worst_late = std::max(worst_late, e);
  }
  // The constant-velocity model is exact for this motion: once the velocity has converged,
  // the prediction error is round-off.
  EXPECT_LT(worst_late, 1e-9) << worst_late / kDeg << " deg";
  EXPECT_LT((p.angular_velocity() - w).norm(), 1e-8);
}

TEST(PosePredictor, DroppedFramesOnlyLengthenOneStep) {
  const Eigen::Vector3d w = 8 * kDeg * Eigen::Vector3d(1, 0, 0);
  PosePredictor p;
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(0, 1);
  double t = 0;
  for (int k = 0; k < 80; ++k) {
    t += 0.05 * (u(rng) < 0.3 ? 3 : 1);  // 30 % of the steps skip two frames
    p.update(t, rotation_exp(w * t) * kR0);
  }
  EXPECT_LT(angle_of(p.rotation_at(t + 0.1), rotation_exp(w * (t + 0.1)) * kR0), 1e-9);
  // Old or repeated capture times are refused.
  EXPECT_FALSE(p.update(t, kR0));
  EXPECT_FALSE(p.update(t - 0.05, kR0));
}

/// RMS of the prediction error at `horizon` past each frame over `frames` frames after a
/// burn-in, with rotation noise `sigma` per component and `rate` deg/s of true motion.
double prediction_rms(double sigma, double rate_deg_s, double horizon, double loss, int seed) {
  PosePredictorOptions o;
  o.measurement_noise = sigma;
  PosePredictor p(o);
  const Eigen::Vector3d w = rate_deg_s * kDeg * Eigen::Vector3d(0, 1, 0);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  double sum2 = 0;
  long count = 0;
  for (int k = 0; k < 4000; ++k) {
    const double t = 0.05 * k;
    const Eigen::Matrix3d meas = noisy(rotation_exp(w * t) * kR0, sigma, rng);
    if (k > 0 && u(rng) < loss) continue;
    p.update(t, meas);
    if (k < 100) continue;
    const double e = angle_of(p.rotation_at(t + horizon), rotation_exp(w * (t + horizon)) * kR0);
    sum2 += e * e;
    ++count;
  }
  return std::sqrt(sum2 / double(count));
}

TEST(PosePredictor, DoesNotAmplifyTheNavigationNoise) {
  // Noise gain = RMS prediction error / RMS measurement error (sqrt(3) sigma for the rotation
  // angle of a 3-component rotation-vector noise), predicting 80 ms ahead (30 ms latency plus
  // the controller's period and lead): below 1, i.e. the prediction is better than using the
  // raw newest pose even when nothing moves. docs/closed_loop.md quotes the measured gains.
  for (double sigma_deg : {0.02, 0.1}) {
    for (double loss : {0.0, 0.2}) {
      const double sigma = sigma_deg * kDeg;
      const double still = prediction_rms(sigma, 0.0, 0.08, loss, 11);
      const double moving = prediction_rms(sigma, 12.0, 0.08, loss, 12);
      const double gain_still = still / (std::sqrt(3.0) * sigma);
      const double gain_moving = moving / (std::sqrt(3.0) * sigma);
      EXPECT_LT(gain_still, 1.0) << sigma_deg << " deg, loss " << loss;
      EXPECT_LT(gain_moving, 1.0) << sigma_deg << " deg, loss " << loss;
      std::printf("noise %.2f deg, frame loss %.0f %%: noise gain %.3f still, %.3f at 12 deg/s\n",
                  sigma_deg, 100 * loss, gain_still, gain_moving);
    }
  }
}

TEST(DrillAxisJacobian, EqualsCentralDifferencesOfTheForwardKinematics) {
  const WristGeometry g;
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-3, 3);
  for (int k = 0; k < 50; ++k) {
    const Joints q{u(rng), u(rng), u(rng)};
    const Eigen::Matrix3d j = drill_axis_jacobian(g, q);
    const double h = 1e-6;
    for (int c = 0; c < 3; ++c) {
      Joints a = q, b = q;
      (c == 0 ? a.theta4 : c == 1 ? a.theta5 : a.theta6) += h;
      (c == 0 ? b.theta4 : c == 1 ? b.theta5 : b.theta6) -= h;
      const Eigen::Vector3d fd = (drill_axis(g, a) - drill_axis(g, b)) / (2 * h);
      EXPECT_LT((j.col(c) - fd).norm(), 1e-8) << k << " column " << c;
      EXPECT_LT(std::abs(j.col(c).dot(drill_axis(g, q))), 1e-12);  // tangent to the sphere
    }
  }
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
      const Eigen::Vector3d got = drill_axis_jacobian(g, q) * Eigen::Vector3d(qd.theta4, qd.theta5,
                                                                              qd.theta6);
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
      const double e = std::acos(std::clamp(drill_axis(g, out.setpoint).dot(target(out.aim_time)),
                                            -1.0, 1.0));
      worst_axis = std::max(worst_axis, e);
      // The feed-forward is the derivative of the set-points (central in time: midpoint rate).
      for (int j = 0; j < 3; ++j) {
        const double fd = (joint(out.setpoint, j) - joint(prev.setpoint, j)) / 0.05;
        const double mid = 0.5 * (joint(out.setpoint_velocity, j) + joint(prev.setpoint_velocity, j));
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
  const double lag = std::acos(std::clamp(drill_axis(g, late.setpoint).dot(target(1.04)), -1.0, 1.0));
  EXPECT_GT(lag, 0.3 * kDeg);
}

}  // namespace

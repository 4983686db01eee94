// Tests of libaxis/src/wrist/pose_prediction.cpp: the navigation's prediction (PosePredictor, a
// Kalman filter on SO(3) with a constant-angular-velocity model) and the rotation exp/log. The
// joint-velocity feed-forward it serves is tested in orientation_controller_test.cpp, the
// drill-axis Jacobian in kinematics_test.cpp.
#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>

#include "axisid/wrist/kinematics.hpp"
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

const Eigen::Matrix3d kR0 =
    (Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 2, 3).normalized())).toRotationMatrix();

TEST(RotationExpLog, AreInversesAndExactNearZero) {
  for (const Eigen::Vector3d& v :
       {Eigen::Vector3d(1e-12, -2e-12, 3e-12), Eigen::Vector3d(0.3, -0.2, 0.1),
        Eigen::Vector3d(2.0, 1.0, -1.5)}) {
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

}  // namespace

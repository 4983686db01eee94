// The theta4 strategies compared (docs/wrist.md quotes the figures this test prints): random
// targets (success, joint motion) and a slowly moving target tracked at 20 Hz (largest joint
// jump per period). Times come from axisid-bench, not from here.
#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>

#include "axisid/wrist/inverse_kinematics.hpp"
#include "axisid/wrist/kinematics.hpp"

namespace axisid::wrist {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180.0;

const char* name(Theta4Strategy s) {
  return s == Theta4Strategy::paper_step ? "paper_step"
         : s == Theta4Strategy::least_motion ? "least_motion"
                                             : "largest_margin";
}

double max_jump(const Joints& a, const Joints& b) {
  return std::max({std::abs(wrap_angle(a.theta4 - b.theta4)), std::abs(wrap_angle(a.theta5 - b.theta5)),
                   std::abs(wrap_angle(a.theta6 - b.theta6))});
}

TEST(WristTheta4Study, ContinuousLeastMotionSucceedsWheneverPossibleAndMovesLessThanThePaper) {
  const WristGeometry g;
  std::mt19937_64 rng(2024);
  std::normal_distribution<double> n;
  const int count = 20000;
  struct Tally { int found = 0; double motion = 0; double worst_motion = 0; } t[3];
  int reachable = 0;
  for (int i = 0; i < count; ++i) {
    const Eigen::Vector3d v = Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized();
    auto draw = [&](const JointRange& r) {
      return std::uniform_real_distribution<double>(r.lower, r.upper)(rng);
    };
    const Joints cur{draw(g.limits().theta4), draw(g.limits().theta5), draw(g.limits().theta6)};
    const bool ok = !feasible_theta4(g, v).empty();
    reachable += ok;
    if (!ok) continue;
    double motion[3] = {0, 0, 0};
    bool found[3] = {false, false, false};
    for (int s = 0; s < 3; ++s) {
      Theta4ChoiceOptions o;
      o.strategy = static_cast<Theta4Strategy>(s);
      const Theta4Choice c = choose_theta4(g, v, cur, o);
      found[s] = c.found;
      if (!c.found) continue;
      motion[s] = std::sqrt(joint_distance2(c.joints, cur));
      t[s].found++;
    }
    if (found[0] && found[1] && found[2]) {
      for (int s = 0; s < 3; ++s) {
        t[s].motion += motion[s];
        t[s].worst_motion = std::max(t[s].worst_motion, motion[s]);
      }
    }
  }
  std::printf("random targets: %d of %d reachable within the limits\n", reachable, count);
  for (int s = 0; s < 3; ++s) {
    std::printf("  %-15s success %.2f %% of reachable, mean motion %.2f deg, worst %.2f deg\n",
                name(static_cast<Theta4Strategy>(s)), 100.0 * t[s].found / reachable,
                t[s].motion / t[1].found / kDeg, t[s].worst_motion / kDeg);
  }
  EXPECT_EQ(t[1].found, reachable);
  EXPECT_EQ(t[2].found, reachable);
  EXPECT_LE(t[0].found, reachable);
  EXPECT_LT(t[1].motion, t[0].motion);
}

TEST(WristTheta4Study, TrackingASlowlyMovingTargetAtTwentyHertzLeastMotionHasNoJumps) {
  const WristGeometry g;
  const double rate = 20.0, seconds = 120.0;
  const double beta = 35 * kDeg, omega = 2 * kPi / 30.0;  // cone around a tilted axis, 30 s/turn
  const Eigen::Vector3d centre = drill_axis(g, {0.3, 0.2, 0.4});
  const Eigen::Vector3d e1 = centre.unitOrthogonal(), e2 = centre.cross(e1);
  double worst[3] = {0, 0, 0};
  int failures[3] = {0, 0, 0};
  for (int s = 0; s < 3; ++s) {
    Theta4ChoiceOptions o;
    o.strategy = static_cast<Theta4Strategy>(s);
    auto target = [&](double t) {
      return (std::cos(beta) * centre +
              std::sin(beta) * (std::cos(omega * t) * e1 + std::sin(omega * t) * e2))
          .normalized();
    };
    // Start on the path: the pose the least-motion choice gives for the first target.
    Joints cur = choose_theta4(g, target(0.0), {0.3, 0.2, 0.4}).joints;
    for (int k = 1; k <= static_cast<int>(rate * seconds); ++k) {
      const double t = k / rate;
      const Eigen::Vector3d v = target(t);
      const Theta4Choice c = choose_theta4(g, v, cur, o);
      if (!c.found) {
        ++failures[s];
        continue;
      }
      worst[s] = std::max(worst[s], max_jump(c.joints, cur));
      cur = c.joints;
    }
    std::printf("tracking at 20 Hz (%.1f deg/s along the path): %-15s largest joint jump %.3f deg "
                "per period, %d failures\n",
                std::sin(beta) * omega / kDeg, name(o.strategy), worst[s] / kDeg, failures[s]);
  }
  EXPECT_EQ(failures[1], 0);
  EXPECT_LT(worst[1], 2 * kDeg);  // the path moves ~7 deg/s, i.e. ~0.35 deg per period
}

}  // namespace
}  // namespace axisid::wrist

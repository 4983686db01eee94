#include "axisid/wrist/inverse_kinematics.hpp"

#include <gtest/gtest.h>

#include <numbers>
#include <random>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include "axisid/wrist/kinematics.hpp"

namespace axisid::wrist {
namespace {

using Eigen::Vector3d;
constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180.0;

Joints random_joints_within(const JointLimits& L, std::mt19937_64& rng) {
  auto draw = [&](const JointRange& r) {
    return std::uniform_real_distribution<double>(r.lower, r.upper)(rng);
  };
  return {draw(L.theta4), draw(L.theta5), draw(L.theta6)};
}

Vector3d random_unit(std::mt19937_64& rng) {
  std::normal_distribution<double> n;
  Vector3d v(n(rng), n(rng), n(rng));
  return v.normalized();
}

TEST(WristIK, FkOfEveryIkSolutionEqualsTheAxisOver100000RandomReachableAxes) {
  const WristGeometry g;
  std::mt19937_64 rng(7);
  int with_two = 0;
  for (int i = 0; i < 100000; ++i) {
    const Joints q = random_joints_within(g.limits(), rng);
    const Vector3d v = drill_axis(g, q);
    const IkResult r = inverse_kinematics(g, v, q.theta4);
    ASSERT_GE(r.count, 1);
    bool found_original = false;
    for (int k = 0; k < r.count; ++k) {
      const Joints& s = r.solutions[k].joints;
      ASSERT_LT((drill_axis(g, s) - v).norm(), 1e-12) << "sample " << i;
      EXPECT_EQ(s.theta4, q.theta4);
      EXPECT_EQ(r.solutions[k].within_limits, g.limits().contains(s));
      found_original = found_original || joint_distance2(s, q) < 1e-14;
    }
    EXPECT_TRUE(found_original) << "sample " << i;
    with_two += r.count == 2;
  }
  EXPECT_EQ(with_two, 100000);  // the double root has measure zero
}

TEST(WristIK, TheTwoSolutionsAreThetaSixAndItsSupplement) {
  const WristGeometry g;
  const Vector3d v = drill_axis(g, {0.3, -0.4, 0.7});
  const IkResult r = inverse_kinematics(g, v, 0.3);
  ASSERT_EQ(r.status, IkStatus::two_solutions);
  EXPECT_NEAR(r.solutions[0].joints.theta6, 0.7, 1e-12);
  EXPECT_NEAR(r.solutions[1].joints.theta6, kPi - 0.7, 1e-12);
  EXPECT_NEAR(r.solutions[0].joints.theta5, -0.4, 1e-12);
}

TEST(WristIK, NonUnitOrZeroOrNanAxisIsRefusedWithAClearMessage) {
  const WristGeometry g;
  try {
    inverse_kinematics(g, Vector3d(0, 0, 2), 0.0);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("unit vector"), std::string::npos);
  }
  EXPECT_THROW(inverse_kinematics(g, Vector3d::Zero(), 0.0), std::invalid_argument);
  EXPECT_THROW(inverse_kinematics(g, Vector3d(std::nan(""), 0, 1), 0.0), std::invalid_argument);
  EXPECT_THROW(feasible_theta4(g, Vector3d(1, 1, 0)), std::invalid_argument);
  EXPECT_THROW(choose_theta4(g, Vector3d(1, 1, 0), {}), std::invalid_argument);
}

TEST(WristIK, AnAxisOutOfReachForThisThetaFourIsReportedAsUnreachable) {
  const WristGeometry g;  // |w_x| must not exceed sin(20 deg)
  const IkResult r = inverse_kinematics(g, Vector3d::UnitX(), 0.0);
  EXPECT_EQ(r.status, IkStatus::unreachable);
  EXPECT_EQ(r.count, 0);
  // The same axis is reachable once theta4 turns it back: theta4 = 90 deg gives w_x = 0.
  EXPECT_EQ(inverse_kinematics(g, Vector3d::UnitX(), kPi / 2).status, IkStatus::two_solutions);
}

TEST(WristIK, AnAxisOnTheEdgeGivesOneSingularSolutionAtThetaSixNinety) {
  const WristGeometry g;
  const Vector3d v(g.sin_alpha(), 0.0, g.cos_alpha());
  const IkResult r = inverse_kinematics(g, v, 0.0);
  ASSERT_EQ(r.status, IkStatus::singular);
  ASSERT_EQ(r.count, 1);
  EXPECT_NEAR(r.solutions[0].joints.theta6, kPi / 2, 1e-7);
  EXPECT_LT((drill_axis(g, r.solutions[0].joints) - v).norm(), 1e-12);
}

/// Brute-force feasibility at one theta4: some branch exists within all limits.
bool feasible_brute(const WristGeometry& g, const Vector3d& v, double t4) {
  if (!g.limits().theta4.contains(t4)) return false;
  const IkResult r = inverse_kinematics(g, v, t4);
  for (int k = 0; k < r.count; ++k) {
    if (r.solutions[k].within_limits) return true;
  }
  return false;
}

TEST(WristIK, FeasibleThetaFourSetAgreesWithDenseSamplingAwayFromItsEndPoints) {
  WristDimensions d;
  d.limits.theta6 = {-100 * kDeg, 150 * kDeg};
  const WristGeometry g(d);
  std::mt19937_64 rng(11);
  for (int trial = 0; trial < 300; ++trial) {
    const Vector3d v = random_unit(rng);
    const FeasibleTheta4 set = feasible_theta4(g, v);
    for (int i = 0; i < set.count; ++i) {
      EXPECT_LE(set.intervals[i].lower, set.intervals[i].upper);
    }
    for (double t = -kPi; t <= kPi; t += 0.05 * kDeg) {
      double dist = 1e9;  // distance to the nearest end point
      bool inside = false;
      for (int i = 0; i < set.count; ++i) {
        const auto& iv = set.intervals[i];
        dist = std::min({dist, std::abs(t - iv.lower), std::abs(t - iv.upper)});
        inside = inside || (t >= iv.lower && t <= iv.upper);
      }
      if (dist < 1e-7) continue;
      ASSERT_EQ(inside, feasible_brute(g, v, t)) << "trial " << trial << " theta4 " << t / kDeg;
    }
  }
}

TEST(WristIK, EveryStrategyReturnsAnExactSolutionWithinTheLimitsOrReportsNone) {
  const WristGeometry g;
  std::mt19937_64 rng(3);
  for (const auto strategy :
       {Theta4Strategy::paper_step, Theta4Strategy::least_motion, Theta4Strategy::largest_margin}) {
    Theta4ChoiceOptions o;
    o.strategy = strategy;
    for (int i = 0; i < 3000; ++i) {
      const Vector3d v = random_unit(rng);
      const Joints cur = random_joints_within(g.limits(), rng);
      const Theta4Choice c = choose_theta4(g, v, cur, o);
      const bool reachable = !feasible_theta4(g, v).empty();
      if (strategy != Theta4Strategy::paper_step) {
        EXPECT_EQ(c.found, reachable);
      }
      if (!c.found) continue;
      EXPECT_TRUE(reachable);
      EXPECT_TRUE(g.limits().contains(c.joints));
      EXPECT_LT((drill_axis(g, c.joints) - v).norm(), 1e-12);
    }
  }
}

TEST(WristIK, LeastMotionStaysStillWhenTheCurrentPoseAlreadyPointsAtTheTarget) {
  const WristGeometry g;
  std::mt19937_64 rng(5);
  for (int i = 0; i < 1000; ++i) {
    const Joints cur = random_joints_within(g.limits(), rng);
    const Theta4Choice c = choose_theta4(g, drill_axis(g, cur), cur);
    ASSERT_TRUE(c.found);
    EXPECT_LT(joint_distance2(c.joints, cur), 1e-16);
  }
}

TEST(WristIK, LeastMotionNeverMovesMoreThanKeepingThetaFour) {
  const WristGeometry g;
  std::mt19937_64 rng(9);
  for (int i = 0; i < 2000; ++i) {
    const Joints cur = random_joints_within(g.limits(), rng);
    Joints moved = cur;
    moved.theta5 += 0.05;
    moved.theta6 -= 0.05;
    const Vector3d v = drill_axis(g, moved);
    const Theta4Choice c = choose_theta4(g, v, cur);
    if (!c.found) {
      EXPECT_TRUE(feasible_theta4(g, v).empty());
      continue;
    }
    const IkResult r = inverse_kinematics(g, v, cur.theta4);
    for (int k = 0; k < r.count; ++k) {
      if (!r.solutions[k].within_limits) continue;
      EXPECT_LE(joint_distance2(c.joints, cur),
                joint_distance2(r.solutions[k].joints, cur) + 1e-15);
    }
  }
}

TEST(WristIK, PaperStrategyStepsThetaFourByOneDegreeFromTheCurrentValue) {
  const WristGeometry g;
  // Unreachable at theta4 = 0 (w_x = 1 > sin alpha); the first reachable 1-degree step is where
  // cos(theta4) <= sin(20 deg), i.e. theta4 = 70 deg.
  Theta4ChoiceOptions o;
  o.strategy = Theta4Strategy::paper_step;
  const Theta4Choice c = choose_theta4(g, Vector3d::UnitX(), {}, o);
  ASSERT_TRUE(c.found);
  EXPECT_NEAR(c.joints.theta4, 70 * kDeg, 1e-9);
}

TEST(WristIK, InvalidChoiceOptionsAreRefused) {
  const WristGeometry g;
  Theta4ChoiceOptions o;
  o.strategy = Theta4Strategy::paper_step;
  o.paper_step = 0.0;
  EXPECT_THROW(choose_theta4(g, Vector3d::UnitZ(), {}, o), std::invalid_argument);
}

TEST(WristIK, NearestWithinLimitsPicksTheClosestSolutionInsideTheLimits) {
  const WristGeometry g;
  const Vector3d v = drill_axis(g, {0.3, -0.4, 0.7});
  const IkResult r = inverse_kinematics(g, v, 0.3);
  ASSERT_EQ(r.count, 2);
  ASSERT_TRUE(r.solutions[0].within_limits && r.solutions[1].within_limits);
  const auto near0 = nearest_within_limits(r, {0.3, -0.4, 0.6});
  ASSERT_TRUE(near0);
  EXPECT_NEAR(near0->theta6, 0.7, 1e-12);
  const auto near1 = nearest_within_limits(r, {0.3, 0.0, kPi - 0.6});
  ASSERT_TRUE(near1);
  EXPECT_NEAR(near1->theta6, kPi - 0.7, 1e-12);
  IkResult outside = r;
  outside.solutions[0].within_limits = false;
  EXPECT_NEAR(nearest_within_limits(outside, {0.3, -0.4, 0.7})->theta6, kPi - 0.7, 1e-12);
  outside.solutions[1].within_limits = false;
  EXPECT_FALSE(nearest_within_limits(outside, {}));
}

}  // namespace
}  // namespace axisid::wrist

// ==== The theta4 strategies compared (docs/wrist.md quotes the figures this test prints): random
// targets (success, joint motion) and a slowly moving target tracked at 20 Hz (largest joint
// jump per period). Times come from axisid-bench, not from here.
// (was tests/wrist/theta4_strategy_study_test.cpp; its cases and helpers in namespace
// theta4_strategy_study_cases)
namespace theta4_strategy_study_cases {
using namespace axisid::wrist;
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180.0;

const char* name(Theta4Strategy s) {
  return s == Theta4Strategy::paper_step     ? "paper_step"
         : s == Theta4Strategy::least_motion ? "least_motion"
                                             : "largest_margin";
}

double max_jump(const Joints& a, const Joints& b) {
  return std::max({std::abs(wrap_angle(a.theta4 - b.theta4)),
                   std::abs(wrap_angle(a.theta5 - b.theta5)),
                   std::abs(wrap_angle(a.theta6 - b.theta6))});
}

TEST(WristTheta4Study, ContinuousLeastMotionSucceedsWheneverPossibleAndMovesLessThanThePaper) {
  const WristGeometry g;
  std::mt19937_64 rng(2024);
  std::normal_distribution<double> n;
  const int count = 20000;
  struct Tally {
    int found = 0;
    double motion = 0;
    double worst_motion = 0;
  } t[3];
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
    std::printf(
        "tracking at 20 Hz (%.1f deg/s along the path): %-15s largest joint jump %.3f deg "
        "per period, %d failures\n",
        std::sin(beta) * omega / kDeg, name(o.strategy), worst[s] / kDeg, failures[s]);
  }
  EXPECT_EQ(failures[1], 0);
  EXPECT_LT(worst[1], 2 * kDeg);  // the path moves ~7 deg/s, i.e. ~0.35 deg per period
}

}  // namespace
}  // namespace theta4_strategy_study_cases

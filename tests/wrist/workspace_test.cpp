// Tests of libaxis/src/wrist/workspace.cpp, the reachable set of drill axes (docs/wrist.md): the
// grid, each direction's reachability against an independent scan of theta4 with the
// fixed-theta4 inverse kinematics and the forward kinematics, the area-weighted fraction, the
// effect of narrower joint limits, and the refused steps.
#include "axisid/wrist/workspace.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>

#include "axisid/wrist/inverse_kinematics.hpp"
#include "axisid/wrist/kinematics.hpp"

namespace {

using namespace axisid::wrist;
constexpr double kDeg = std::numbers::pi / 180.0;

Workspace every_ten_degrees(const WristGeometry& g) {
  WorkspaceOptions o;
  o.step = 10 * kDeg;
  return reachable_workspace(g, o);
}

TEST(ReachableWorkspace, TheGridIsTiltMajorOverTheWholeSphere) {
  const Workspace w = every_ten_degrees(WristGeometry{});
  EXPECT_EQ(w.tilt_count, 19);     // 0..180 deg
  EXPECT_EQ(w.azimuth_count, 36);  // -180..170 deg
  ASSERT_EQ(w.samples.size(), 19u * 36u);
  for (std::size_t k = 0; k < w.samples.size(); ++k) {
    const WorkspaceSample& s = w.samples[k];
    ASSERT_NEAR(s.tilt, 10 * kDeg * static_cast<double>(k / 36), 1e-12) << k;
    ASSERT_NEAR(s.azimuth, -180 * kDeg + 10 * kDeg * static_cast<double>(k % 36), 1e-12) << k;
    ASSERT_NEAR(s.axis.norm(), 1.0, 1e-12);
    ASSERT_NEAR(s.axis.z(), std::cos(s.tilt), 1e-12);
    ASSERT_NEAR(s.axis.x(), std::sin(s.tilt) * std::cos(s.azimuth), 1e-12);
    EXPECT_EQ(s.reachable, s.theta4_measure > 0) << k;
  }
}

// An axis is reachable when some theta4 within its limits has a fixed-theta4 solution within
// every limit: a scan of theta4 in 0.5 deg steps finds one wherever the feasible set is wider
// than the step, and finds none where the workspace says unreachable (up to grazing points, a
// solution exactly on a limit).
TEST(ReachableWorkspace, ReachabilityIsWhatAScanOfTheInverseKinematicsFinds) {
  const WristGeometry g;
  const Workspace w = every_ten_degrees(g);
  const auto& lim = g.limits();
  int reachable = 0, grazing = 0;
  double area = 0, reached = 0;
  for (const WorkspaceSample& s : w.samples) {
    int hits = 0;
    for (double t4 = lim.theta4.lower; t4 <= lim.theta4.upper + 1e-12; t4 += 0.5 * kDeg) {
      const IkResult ik = inverse_kinematics(g, s.axis, t4);
      bool hit = false;
      for (int k = 0; k < ik.count; ++k) {
        if (!ik.solutions[k].within_limits) continue;
        ASSERT_LT((drill_axis(g, ik.solutions[k].joints) - s.axis).norm(), 1e-9);
        hit = true;
      }
      hits += hit;
    }
    if (s.theta4_measure > 1.0 * kDeg) {
      EXPECT_GT(hits, 0) << "tilt " << s.tilt / kDeg << " azimuth " << s.azimuth / kDeg;
    }
    if (hits >= 2) {
      EXPECT_TRUE(s.reachable) << "tilt " << s.tilt / kDeg << " azimuth " << s.azimuth / kDeg;
    }
    if (!s.reachable && hits == 1) ++grazing;
    reachable += s.reachable;
    area += std::sin(s.tilt);
    reached += s.reachable ? std::sin(s.tilt) : 0.0;
  }
  EXPECT_LE(grazing, 10);
  EXPECT_NEAR(w.reachable_fraction, reached / area, 1e-12);
  EXPECT_GT(reachable, 100);
  EXPECT_LT(reachable, static_cast<int>(w.samples.size()));
  EXPECT_TRUE(w.samples.front().reachable);  // +z, the drill axis near zero joints
  EXPECT_FALSE(w.samples.back().reachable);  // -z
}

TEST(ReachableWorkspace, NarrowerJointLimitsShrinkIt) {
  const Workspace full = every_ten_degrees(WristGeometry{});
  WristDimensions d;
  d.limits.theta5 = {-25 * kDeg, 25 * kDeg};
  const Workspace narrow = every_ten_degrees(WristGeometry(d));
  EXPECT_LT(narrow.reachable_fraction, full.reachable_fraction);
  ASSERT_EQ(narrow.samples.size(), full.samples.size());
  for (std::size_t k = 0; k < full.samples.size(); ++k) {
    // What the narrower limits reach, the wider ones reach too.
    if (narrow.samples[k].reachable) {
      EXPECT_TRUE(full.samples[k].reachable) << k;
    }
  }
}

TEST(ReachableWorkspace, AStepOutsideItsRangeIsRefused) {
  for (double step : {0.0, -1.0, 0.001 * kDeg, 91 * kDeg, std::nan("")}) {
    WorkspaceOptions o;
    o.step = step;
    try {
      (void)reachable_workspace(WristGeometry{}, o);
      ADD_FAILURE() << "step " << step << " accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_EQ(std::string(e.what()).rfind("workspace: ", 0), 0u) << e.what();
    }
  }
}

}  // namespace

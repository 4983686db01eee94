// Tests of libaxis/src/axis/hybrid_plant.cpp, the axis model as a hybrid system shared by the
// three integrators: the mode a state starts in, the switches make_consistent applies at the
// breakaway forces and the current limit (and only there), the dynamics of each mode (a stuck
// axis does not accelerate, a held play state does not move), and the cached exact propagator.
#include "axis/hybrid_plant.hpp"

#include <gtest/gtest.h>

#include <limits>
#include <vector>

#include "axisid/axis/axis_model.hpp"
#include "axisid/axis/simulator.hpp"

namespace {

using namespace axisid::axis;
using namespace axisid::axis::detail;

// The EMPS-like axis: static current gain, Coulomb and viscous friction with an offset, inertia.
AxisModel emps_like(double i_max = std::numeric_limits<double>::infinity()) {
  AxisModel m(
      AxisStructure{Electronic::static_gain, Nonlinearity::coulomb_viscous, Mechanics::inertia});
  m.set(Param::K, 35.15);
  m.set(Param::M, 95.0);
  m.set(Param::Fv, 200.0);
  m.set(Param::Fc, 20.0);
  m.set(Param::offset, -3.0);
  m.set(Param::i_max, i_max);
  return m;
}

// The mode make_consistent reaches from `m` with the held input u at rest, and its events.
Mode settle(const HybridPlant& plant, Mode m, double u, std::vector<SwitchEvent>& events) {
  Vec z = start_state({});
  z(U) = u;
  plant.make_consistent(z, m, 0.0, &events);
  return m;
}

// Force into the mechanics while stuck: K u - offset. The axis breaks away forwards above
// Fc = 20 (u > 23 / 35.15 - 3 / 35.15 = 0.4836) and backwards below -Fc (u < -0.6543): the
// offset makes the stuck band asymmetric.
TEST(HybridPlant, FrictionBreaksAwayAtTheCoulombForceAndOnlyThere) {
  const HybridPlant plant(emps_like());
  const Mode rest = plant.initial_mode(start_state({}));
  EXPECT_EQ(rest.fric, Fric::stick);
  EXPECT_EQ(plant.initial_mode(start_state({0.0, 0.1})).fric, Fric::pos);
  EXPECT_EQ(plant.initial_mode(start_state({0.0, -0.1})).fric, Fric::neg);
  for (double u : {0.0, 0.45, 0.48, -0.3, -0.65}) {
    std::vector<SwitchEvent> events;
    EXPECT_EQ(settle(plant, rest, u, events).fric, Fric::stick) << u;
    EXPECT_TRUE(events.empty()) << u;
  }
  for (auto [u, fric] : {std::pair{0.49, Fric::pos}, std::pair{2.0, Fric::pos},
                         std::pair{-0.66, Fric::neg}, std::pair{-2.0, Fric::neg}}) {
    std::vector<SwitchEvent> events;
    EXPECT_EQ(settle(plant, rest, u, events).fric, fric) << u;
    ASSERT_EQ(events.size(), 1u) << u;
    EXPECT_EQ(events[0].kind, SwitchKind::slip);
  }
}

// While stuck the velocity's row of z' = M z is zero; sliding forwards at w = 0 the
// acceleration is (K u - offset - Fc) / M, and the viscous term takes Fv / M per unit of w.
TEST(HybridPlant, EachFrictionModeHasItsOwnMechanics) {
  const HybridPlant plant(emps_like());
  Mode stick;
  stick.fric = Fric::stick;
  EXPECT_TRUE(plant.data(stick).M.row(W).isZero());
  Mode pos;
  pos.fric = Fric::pos;
  Vec z = start_state({});
  z(U) = 1.0;
  const double a0 = plant.data(pos).M.row(W).dot(z);
  EXPECT_NEAR(a0, (35.15 * 1.0 + 3.0 - 20.0) / 95.0, 1e-12);
  z(W) = 0.5;
  EXPECT_NEAR(plant.data(pos).M.row(W).dot(z), a0 - 200.0 / 95.0 * 0.5, 1e-12);
  EXPECT_NEAR(plant.data(pos).M.row(Q).dot(z), 0.5, 1e-15);  // q' = w
  // Every mode is affine in the augmented state: the constant 1 does not change.
  for (const Mode& m : {stick, pos}) EXPECT_TRUE(plant.data(m).M.row(ONE).isZero());
}

TEST(HybridPlant, TheCurrentLimitHoldsTheCurrentAndReleasesBelowIt) {
  const HybridPlant plant(emps_like(10.0));
  Vec z = start_state({});
  z(U) = 1.0;  // K u = 35.15 A > 10
  const Mode hi = plant.initial_mode(z);
  EXPECT_EQ(hi.sat, Sat::hi);
  EXPECT_DOUBLE_EQ(plant.current(z, hi), 10.0);
  z(U) = -1.0;
  EXPECT_EQ(plant.initial_mode(z).sat, Sat::lo);
  EXPECT_DOUBLE_EQ(plant.current(z, plant.initial_mode(z)), -10.0);

  std::vector<SwitchEvent> events;
  Mode unsaturated;
  unsaturated.fric = Fric::pos;
  EXPECT_EQ(settle(plant, unsaturated, 1.0, events).sat, Sat::hi);
  ASSERT_FALSE(events.empty());
  EXPECT_EQ(events[0].kind, SwitchKind::saturation);
  events.clear();
  Mode held = unsaturated;
  held.sat = Sat::hi;
  EXPECT_EQ(settle(plant, held, 0.1, events).sat, Sat::none);  // 3.5 A: released
  ASSERT_FALSE(events.empty());
  EXPECT_EQ(events[0].kind, SwitchKind::saturation);
}

// The paper's axis (second-order current loop, play and dead zone, first-order mechanics): the
// play state holds in `hold` and follows the current (p' = i') in `up`; the force is zero inside
// the dead zone and p - d/2 above it.
TEST(HybridPlant, PlayHoldsOrFollowsAndTheDeadZoneShiftsTheForce) {
  const HybridPlant plant(AxisModel::paper());
  ASSERT_TRUE(plant.has_play());
  ASSERT_TRUE(plant.deadzone());
  EXPECT_DOUBLE_EQ(plant.play_width(), 75.0);
  Vec z = start_state({});
  z(X1) = 0.3;
  z(X2) = -0.2;
  z(P) = 120.0;
  z(U) = 400.0;
  Mode hold;
  hold.play = Play::hold;
  hold.zone = Zone::above;
  EXPECT_TRUE(plant.data(hold).M.row(P).isZero());
  Mode up = hold;
  up.play = Play::up;
  const ModeData& d = plant.data(up);
  EXPECT_NEAR(d.M.row(P).dot(z), (d.row_i * d.M).dot(z), 1e-9);
  EXPECT_NEAR(plant.force(z, hold), 120.0 - 115.0 / 2, 1e-12);
  Mode inside = hold;
  inside.zone = Zone::inside;
  EXPECT_EQ(plant.force(z, inside), 0.0);
  // At rest the play holds; p inside the dead zone starts the zone `inside`.
  Vec rest = start_state({});
  rest(P) = 10.0;
  const Mode m0 = plant.initial_mode(rest);
  EXPECT_EQ(m0.play, Play::hold);
  EXPECT_EQ(m0.zone, Zone::inside);
}

// phi(m, dt) = exp(M dt), cached per mode: it agrees with the Taylor propagation of the same
// mode, and a second step length replaces the cached one.
TEST(HybridPlant, TheCachedPropagatorIsTheMatrixExponential) {
  const HybridPlant plant(AxisModel::paper());
  Vec z = start_state({0.1, 0.2});
  z(X1) = 0.5;
  z(P) = 80.0;
  z(U) = 300.0;
  Mode m;
  m.play = Play::up;
  m.zone = Zone::above;
  for (double dt : {1e-3, 2.5e-4, 1e-3}) {
    const Vec exact = plant.phi(m, dt) * z;
    const Vec taylor = propagate_taylor(plant.data(m).M, z, dt);
    EXPECT_LT((exact - taylor).norm(), 1e-10 * z.norm()) << dt;
    EXPECT_DOUBLE_EQ(exact(ONE), 1.0);
  }
}

}  // namespace

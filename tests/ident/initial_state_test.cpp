// Tests of libident/src/initial_state.cpp, the start values and search boxes of a log's initial
// position and velocity (`--initial-state estimate`): q0 is the first encoder reading, w0 the
// slope at sample 0 of the quadratic through the first samples (exact for a quadratic motion,
// whatever the logged velocity estimate reads), and the boxes follow the signals' spreads.
#include "initial_state.hpp"

#include <gtest/gtest.h>

#include <Eigen/Core>

#include <algorithm>
#include <cmath>

namespace {

using axisid::ident::detail::guess_initial_state;

TEST(InitialStateGuess, VelocityIsTheSlopeOfTheFirstSamplesNotTheLoggedEstimate) {
  const double Ts = 1e-3;
  const int n = 500;
  Eigen::VectorXd q(n), w(n);
  for (int k = 0; k < n; ++k) {
    const double t = k * Ts;
    q[k] = 0.2 + 0.5 * t + 0.3 * t * t;
    w[k] = k == 0 ? 0.0 : (q[k] - q[k - 1]) / Ts;  // an encoder estimate reads 0 at sample 0
  }
  const auto g = guess_initial_state(&q, &w, Ts);
  EXPECT_TRUE(g.has_q);
  EXPECT_TRUE(g.has_w);
  EXPECT_EQ(g.q0, 0.2);
  EXPECT_NEAR(g.w0, 0.5, 1e-9);
  // The box: a tenth of the spread of q, at least 1e-3.
  const double q_sd = std::sqrt((q.array() - q.mean()).square().mean());
  EXPECT_DOUBLE_EQ(g.q_span, std::max(1e-3, 0.1 * q_sd));
  EXPECT_GE(g.w_span, 0.5 * std::abs(g.w0));
}

TEST(InitialStateGuess, WithoutPositionTheFirstVelocitySampleIsTakenAndWithoutEitherNothing) {
  Eigen::VectorXd w = Eigen::VectorXd::LinSpaced(100, 3.0, 1.0);
  const auto g = guess_initial_state(nullptr, &w, 1e-3);
  EXPECT_FALSE(g.has_q);
  EXPECT_TRUE(g.has_w);
  EXPECT_EQ(g.w0, 3.0);
  EXPECT_GE(g.w_span, 1.5);  // half of |w0|
  const auto none = guess_initial_state(nullptr, nullptr, 1e-3);
  EXPECT_FALSE(none.has_q);
  EXPECT_FALSE(none.has_w);
}

TEST(InitialStateGuess, AStandingAxisGetsTheFloorBoxes) {
  const Eigen::VectorXd q = Eigen::VectorXd::Constant(50, 1.25);
  const auto g = guess_initial_state(&q, nullptr, 1e-3);
  EXPECT_EQ(g.q0, 1.25);
  EXPECT_NEAR(g.w0, 0.0, 1e-9);
  EXPECT_EQ(g.w_span, 1e-3);
  // The spread of a constant is its RMS (1.25): a tenth of it.
  EXPECT_DOUBLE_EQ(g.q_span, 0.125);
}

}  // namespace

// Tests of libident/src/lm_backend.cpp, Ceres behind libident's door: the bounded
// Levenberg-Marquardt run finds the minimum of a residual with the caller's Jacobian, stays in
// the box (an active bound is met exactly), starts from x0 clamped into the box, reports the cost
// as the plain sum of squares, and shrinks its step past points the residual cannot evaluate.
#include "lm_backend.hpp"

#include <gtest/gtest.h>

#include <Eigen/Core>

#include <cmath>

namespace {

using axisid::ident::Termination;
using axisid::ident::detail::JacobianMap;
using axisid::ident::detail::minimize_least_squares;

// Rosenbrock as residuals r = (10 (x1 - x0^2), 1 - x0): minimum 0 at (1, 1).
bool rosenbrock(const Eigen::VectorXd& x, Eigen::Map<Eigen::VectorXd>& r, JacobianMap* J) {
  r(0) = 10.0 * (x(1) - x(0) * x(0));
  r(1) = 1.0 - x(0);
  if (J) {
    (*J)(0, 0) = -20.0 * x(0);
    (*J)(0, 1) = 10.0;
    (*J)(1, 0) = -1.0;
    (*J)(1, 1) = 0.0;
  }
  return true;
}

TEST(LmBackend, FindsTheMinimumWithTheCallersJacobian) {
  const Eigen::Vector2d lo(-5, -5), hi(5, 5);
  const auto r =
      minimize_least_squares(rosenbrock, 2, Eigen::Vector2d(-1.2, 1.0), lo, hi, 200, 1e-12, 1e-14);
  EXPECT_EQ(r.termination, Termination::converged) << r.message;
  EXPECT_NEAR(r.x(0), 1.0, 1e-6);
  EXPECT_NEAR(r.x(1), 1.0, 1e-6);
  EXPECT_LT(r.cost, 1e-12);
  EXPECT_GT(r.iterations, 0);
  EXPECT_GT(r.jacobian_evaluations, 0);
}

// With x0 <= 0.5 the minimum (1, 1) is outside the box: the run ends on the bound x0 = 0.5 at
// the best x1 there (x1 = x0^2 = 0.25), with the cost the sum of squares (1 - 0.5)^2 = 0.25.
TEST(LmBackend, StaysInTheBoxAndStartsFromTheClampedStart) {
  const Eigen::Vector2d lo(-2, -2), hi(0.5, 2);
  const auto r =
      minimize_least_squares(rosenbrock, 2, Eigen::Vector2d(3.0, 1.0), lo, hi, 200, 1e-12, 1e-14);
  EXPECT_NE(r.termination, Termination::failure) << r.message;
  EXPECT_LE(r.x(0), 0.5);
  EXPECT_NEAR(r.x(0), 0.5, 1e-9);
  EXPECT_NEAR(r.x(1), 0.25, 1e-6);
  EXPECT_NEAR(r.cost, 0.25, 1e-9);
}

// A residual that cannot be evaluated below x1 = -2 (a diverging model): from (-1.2, 1) the
// Gauss-Newton step lands at (1, -3.84), so the solver must refuse it, shrink its step, and
// still reach the minimum at (1, 1).
TEST(LmBackend, ShrinksItsStepPastPointsThatCannotBeEvaluated) {
  int refused = 0;
  const auto f = [&](const Eigen::VectorXd& x, Eigen::Map<Eigen::VectorXd>& r, JacobianMap* J) {
    if (x(1) < -2.0) {
      ++refused;
      return false;
    }
    return rosenbrock(x, r, J);
  };
  const Eigen::Vector2d lo(-5, -5), hi(5, 5);
  const auto r =
      minimize_least_squares(f, 2, Eigen::Vector2d(-1.2, 1.0), lo, hi, 200, 1e-12, 1e-14);
  EXPECT_GT(refused, 0) << "no trial point below x1 = -2: the test did not test the refusal";
  EXPECT_NEAR(r.x(0), 1.0, 1e-6) << r.message << " (" << refused << " points refused)";
  EXPECT_NEAR(r.x(1), 1.0, 1e-6);
}

}  // namespace

// Tests of libident/src/lm_backend.cpp, Ceres behind libident's door: the bounded
// Levenberg-Marquardt run finds the minimum of a residual with the caller's Jacobian, stays in
// the box (an active bound is met exactly), starts from x0 clamped into the box, reports the cost
// as the plain sum of squares, and shrinks its step past points the residual cannot evaluate.
// Ceres sees a tall residual compressed to n + 1 entries: a tall problem with noise (a non-zero
// residual at the optimum) still ends at its least-squares solution with its own cost, and a
// rank-deficient Jacobian does not stop it, nor do columns of very different sizes (free or
// held). A checkpoint stops a run or lets it go on unchanged.
#include "lm_backend.hpp"

#include <dlfcn.h>
#include <gtest/gtest.h>
#include <link.h>

#include <Eigen/Core>

#include <Eigen/QR>

#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <utility>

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

// A residual function that returns true but writes a NaN or an infinity, into a residual or
// into one entry of the Jacobian: such a point is one that cannot be evaluated, never a cost or
// a curvature. At the start the run fails with the documented infinite start cost (a NaN
// residual squared is no cost); a bad Jacobian where the valley nears the minimum (x0 > 0.9, a
// point the run accepts on its way) stops the run on a failure instead of stepping with it.
// Only the NaN case depends on the backend's own checks (an infinity also makes the cost or the
// compressed Jacobian infinite, which later tests refuse): it fails without either check. The
// checks' fallback (the entries tested one by one when a sum of squares overflows) cannot be
// seen from outside: finite entries beyond 1e154 end in the same failure either way.
TEST(LmBackend, RefusesPointsWhoseResidualsOrJacobianAreNotFinite) {
  const double inf = std::numeric_limits<double>::infinity();
  const Eigen::Vector2d lo(-5, -5), hi(5, 5), x0(-1.2, 1.0);
  for (const double bad : {std::numeric_limits<double>::quiet_NaN(), inf, -inf}) {
    const auto in_r = [&](const Eigen::VectorXd& x, Eigen::Map<Eigen::VectorXd>& r,
                          JacobianMap* J) {
      rosenbrock(x, r, J);
      if (x(0) < 0) r(1) = bad;
      return true;
    };
    const auto a = minimize_least_squares(in_r, 2, x0, lo, hi, 200, 1e-12, 1e-14);
    EXPECT_EQ(a.termination, Termination::failure) << bad << ": " << a.message;
    EXPECT_EQ(a.initial_cost, inf) << bad;

    int with_jacobian = 0;
    const auto in_j = [&](const Eigen::VectorXd& x, Eigen::Map<Eigen::VectorXd>& r,
                          JacobianMap* J) {
      rosenbrock(x, r, J);
      if (J && x(0) > 0.9) {
        ++with_jacobian;
        (*J)(1, 1) = bad;
      }
      return true;
    };
    const auto b = minimize_least_squares(in_j, 2, x0, lo, hi, 200, 1e-12, 1e-14);
    ASSERT_GT(with_jacobian, 0) << bad << ": no accepted point with x0 > 0.9, nothing tested";
    EXPECT_EQ(b.termination, Termination::failure) << bad << ": " << b.message;
    EXPECT_LE(b.x(0), 0.9) << bad << ": the run stepped from a point with a bad Jacobian";
    EXPECT_TRUE(b.x.allFinite()) << bad;
  }
}

// y = a exp(-b t) + c on 2 000 samples with noise: a residual far from zero at the optimum, whose
// part outside the Jacobian's range (sqrt(|r|^2 - |r1|^2) in the compressed vector) is most of
// the cost. The optimum is checked against an independent Gauss-Newton iteration (Householder
// QR on the full residual), and the cost reported against the sum of squares there.
struct Decay {
  Eigen::VectorXd t, y;
  Decay() : t(2000), y(2000) {
    std::mt19937 gen(7);
    std::normal_distribution<double> noise(0.0, 0.05);
    for (int k = 0; k < t.size(); ++k) {
      t(k) = 0.005 * k;
      y(k) = 2.0 * std::exp(-1.3 * t(k)) + 0.4 + noise(gen);
    }
  }
  bool operator()(const Eigen::VectorXd& x, Eigen::Map<Eigen::VectorXd>& r, JacobianMap* J) const {
    for (int k = 0; k < t.size(); ++k) {
      const double e = std::exp(-x(1) * t(k));
      r(k) = x(0) * e + x(2) - y(k);
      if (J) {
        (*J)(k, 0) = e;
        (*J)(k, 1) = -x(0) * t(k) * e;
        (*J)(k, 2) = 1.0;
      }
    }
    return true;
  }
};

TEST(LmBackend, ATallNoisyProblemEndsAtItsLeastSquaresSolutionWithItsCost) {
  const Decay f;
  const int m = static_cast<int>(f.t.size());
  // The reference: Gauss-Newton on the full residual, to convergence.
  Eigen::VectorXd ref(3);
  ref << 1.0, 1.0, 0.0;
  Eigen::VectorXd r(m);
  Eigen::MatrixXd J(m, 3);
  for (int it = 0; it < 50; ++it) {
    Eigen::Map<Eigen::VectorXd> rm(r.data(), m);
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> Jr(m, 3);
    JacobianMap Jm(Jr.data(), m, 3);
    f(ref, rm, &Jm);
    J = Jr;
    ref -= J.householderQr().solve(r);
  }
  Eigen::Map<Eigen::VectorXd> rm(r.data(), m);
  f(ref, rm, nullptr);
  const double ref_cost = r.squaredNorm();
  ASSERT_GT(ref_cost, 4.0) << "the noise should leave a residual of about 2000 x 0.05^2 = 5";

  const Eigen::Vector3d lo(0, 0, -5), hi(10, 10, 5);
  const auto res =
      minimize_least_squares(f, m, Eigen::Vector3d(1.0, 1.0, 0.0), lo, hi, 200, 1e-14, 1e-15);
  EXPECT_NE(res.termination, Termination::failure) << res.message;
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(res.x(k), ref(k), 1e-7 * (1 + std::abs(ref(k)))) << k;
  EXPECT_NEAR(res.cost, ref_cost, 1e-10 * ref_cost);
  f(res.x, rm, nullptr);
  EXPECT_NEAR(res.cost, r.squaredNorm(), 1e-12 * ref_cost) << "the cost is not |r|^2 at the end";
}

// r = (x0 + x1 - 3, ...) on 500 samples: J has rank 1 (the two columns are equal). The run must
// still reach the minimum of the line x0 + x1 = 3, not fail.
TEST(LmBackend, ARankDeficientJacobianStillReachesTheMinimum) {
  const auto f = [](const Eigen::VectorXd& x, Eigen::Map<Eigen::VectorXd>& r, JacobianMap* J) {
    for (int k = 0; k < r.size(); ++k) {
      const double s = 1.0 + 0.01 * k;
      r(k) = s * (x(0) + x(1) - 3.0);
      if (J) (*J)(k, 0) = (*J)(k, 1) = s;
    }
    return true;
  };
  const Eigen::Vector2d lo(-10, -10), hi(10, 10);
  const auto res =
      minimize_least_squares(f, 500, Eigen::Vector2d(0.0, 0.0), lo, hi, 100, 1e-14, 1e-15);
  EXPECT_NE(res.termination, Termination::failure) << res.message;
  EXPECT_NEAR(res.x(0) + res.x(1), 3.0, 1e-9);
  EXPECT_LT(res.cost, 1e-16);
}

// A checkpoint after 3 iterations: told to stop, the run ends there, flagged; told to go on, the
// run is the one without a checkpoint, bit for bit.
TEST(LmBackend, ACheckpointStopsTheRunOrLetsItGoOnUnchanged) {
  const Eigen::Vector2d lo(-5, -5), hi(5, 5), x0(-1.2, 1.0);
  double seen = -1.0;
  axisid::ident::detail::LeastSquaresCheckpoint stop{3, [&](double cost) {
                                                       seen = cost;
                                                       return false;
                                                     }};
  const auto a = minimize_least_squares(rosenbrock, 2, x0, lo, hi, 200, 1e-12, 1e-14, &stop);
  EXPECT_TRUE(a.stopped_at_checkpoint);
  EXPECT_EQ(a.iterations, 4);  // Ceres counts the start as one
  EXPECT_EQ(a.termination, Termination::max_iterations);
  EXPECT_DOUBLE_EQ(seen, a.cost) << "the checkpoint saw another cost than the run's end";
  axisid::ident::detail::LeastSquaresCheckpoint go{3, [](double) { return true; }};
  const auto b = minimize_least_squares(rosenbrock, 2, x0, lo, hi, 200, 1e-12, 1e-14, &go);
  const auto c = minimize_least_squares(rosenbrock, 2, x0, lo, hi, 200, 1e-12, 1e-14);
  EXPECT_FALSE(b.stopped_at_checkpoint);
  EXPECT_EQ(b.iterations, c.iterations);
  EXPECT_EQ(b.x(0), c.x(0));
  EXPECT_EQ(b.x(1), c.x(1));
}

// Linear residuals r = A (x - x*) + noise on 300 samples, with one column scaled by `big`:
// the run must end at the least-squares solution (Householder QR of the same matrix). A held
// column 1e7 times the others must not weigh on the free ones (it is left out of the
// compressed factor), and a free column 1e-7 times the others must keep its curvature (the
// factor is formed from unit-norm columns).
struct Linear {
  Eigen::MatrixXd A;
  Eigen::VectorXd noise, x_star;
  explicit Linear(int scaled_column, double big) : A(300, 3), noise(300), x_star(3) {
    std::mt19937 gen(3);
    std::normal_distribution<double> n01(0.0, 1.0);
    for (int k = 0; k < 300; ++k) {
      A(k, 0) = 1.0 + 0.01 * k;
      A(k, 1) = std::sin(0.05 * k);
      A(k, 2) = std::cos(0.031 * k) + 0.2;
      noise(k) = 0.01 * n01(gen);
    }
    A.col(scaled_column) *= big;
    x_star << 1.0, 2.0, 3.0;
  }
  bool operator()(const Eigen::VectorXd& x, Eigen::Map<Eigen::VectorXd>& r, JacobianMap* J) const {
    r = A * (x - x_star) + noise;
    if (J) *J = A;
    return true;
  }
};

TEST(LmBackend, AHeldColumnFarLargerThanTheOthersDoesNotWeighOnThem) {
  const Linear f(2, 1e7);
  // x2 held at its x* (a zero-width box): the free ones' optimum is the least-squares solution
  // of the first two columns.
  const Eigen::Vector2d ref =
      Eigen::Vector2d(1.0, 2.0) - f.A.leftCols(2).householderQr().solve(f.noise);
  const Eigen::Vector3d lo(-10, -10, 3), hi(10, 10, 3);
  const auto res =
      minimize_least_squares(f, 300, Eigen::Vector3d(0.0, 0.0, 3.0), lo, hi, 100, 1e-14, 1e-15);
  EXPECT_NE(res.termination, Termination::failure) << res.message;
  EXPECT_NEAR(res.x(0), ref(0), 1e-8);
  EXPECT_NEAR(res.x(1), ref(1), 1e-8);
  EXPECT_EQ(res.x(2), 3.0);
}

TEST(LmBackend, AFreeColumnFarSmallerThanTheOthersKeepsItsCurvature) {
  const Linear f(1, 1e-7);
  const Eigen::Vector3d ref = f.x_star - f.A.householderQr().solve(f.noise);
  const Eigen::Vector3d lo(-1e9, -1e9, -1e9), hi(1e9, 1e9, 1e9);
  const auto res =
      minimize_least_squares(f, 300, Eigen::Vector3d(0.0, 0.0, 0.0), lo, hi, 100, 1e-15, 1e-16);
  EXPECT_NE(res.termination, Termination::failure) << res.message;
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(res.x(k), ref(k), 1e-6 * (1 + std::abs(ref(k)))) << k;
}

}  // namespace

// A residual with a kink at x = k, r = x - 1 below and x - 1 + (s - 1)(x - k) above, from x0 = 0;
// with `rest` non-zero, a second residual of that constant value (a cost the model cannot lower).
struct Kink {
  int calls = 0;
  double at = 0.8, slope_above = 6.0, rest = 0.0;
  axisid::ident::detail::ResidualFunction function() {
    return [this](const Eigen::VectorXd& x, Eigen::Map<Eigen::VectorXd>& r, JacobianMap* J) {
      if (!J) ++calls;
      const bool above = x(0) >= at;
      r(0) = x(0) - 1.0 + (above ? (slope_above - 1.0) * (x(0) - at) : 0.0);
      if (r.size() > 1) r(1) = rest;
      if (J) {
        (*J)(0, 0) = above ? slope_above : 1.0;
        if (r.size() > 1) (*J)(1, 0) = 0.0;
      }
      return true;
    };
  }
  double minimum() const { return (1.0 + (slope_above - 1.0) * at) / slope_above; }
};

// Kink at 0.8, slope 11: the Gauss-Newton step to 1 raises the cost from 1 to 4, and the next
// three trials (at a trust region still far larger than the curvature: steps 0.9998, 0.9992,
// 0.9936) land within 5 % of it. They are rejected without a call (`skipped`), and the run is the
// one that evaluates every trial: the same end, bit for bit, the same iterations, with that many
// fewer calls; the fourth (0.907) is evaluated and accepted.
TEST(LmBackend, ATrialNextToOneThatRaisedTheCostIsRejectedWithoutACall) {
  const Eigen::VectorXd lo = Eigen::VectorXd::Constant(1, -2.0), hi = -lo,
                        x0 = Eigen::VectorXd::Zero(1);
  Kink with, without;
  with.slope_above = without.slope_above = 11.0;
  const auto f_with = with.function(), f_without = without.function();
  const auto a = minimize_least_squares(f_with, 1, x0, lo, hi, 100, 1e-12, 1e-14);
  const auto b = minimize_least_squares(f_without, 1, x0, lo, hi, 100, 1e-12, 1e-14, nullptr,
                                        /*skip_like_rejected=*/false);
  EXPECT_EQ(a.skipped, 3);
  EXPECT_EQ(b.skipped, 0);
  EXPECT_EQ(with.calls + a.skipped, without.calls);
  EXPECT_EQ(a.x(0), b.x(0)) << "skipping changed the run";
  EXPECT_EQ(a.iterations, b.iterations);
  EXPECT_EQ(a.cost, b.cost);
  EXPECT_NEAR(a.x(0), with.minimum(), 1e-9);
}

// The rule's limit: a kink between the rejected trial and the next (at 0.995, slope 400: the step
// to 1 raises the cost to 4, the third shrink, 0.9936, is below the kink and would be accepted) is
// skipped all the same. The run shrinks once more than it needed to and takes another path (here
// to the minimum, 0.99501; evaluating every trial, the run accepts 0.9936 and stalls there, every
// step from it crossing the kink).
TEST(LmBackend, AKinkBetweenARejectedTrialAndTheNextCostsOneMoreShrink) {
  const Eigen::VectorXd lo = Eigen::VectorXd::Constant(1, -2.0), hi = -lo,
                        x0 = Eigen::VectorXd::Zero(1);
  Kink with, without;
  with.at = without.at = 0.995;
  with.slope_above = without.slope_above = 400.0;
  const auto f_with = with.function(), f_without = without.function();
  const auto a = minimize_least_squares(f_with, 1, x0, lo, hi, 100, 1e-12, 1e-14);
  const auto b = minimize_least_squares(f_without, 1, x0, lo, hi, 100, 1e-12, 1e-14, nullptr,
                                        /*skip_like_rejected=*/false);
  EXPECT_GT(a.skipped, 0);
  EXPECT_NE(a.x(0), b.x(0)) << "the skipped trial was to be accepted: the runs differ";
  EXPECT_NEAR(a.x(0), with.minimum(), 1e-9);
}

// Trials next to a rejected one are evaluated when that one raised the cost by less than half
// the predicted decrease (slope 6.7: the step to 1 costs 1.3 against 1) or when the prediction
// was below 1 % of the cost (slope 11 again, with a second residual of 10 the model cannot
// lower: a decrease of 1 predicted on a cost of 101). Each run is the one that evaluates every
// trial, with as many calls.
TEST(LmBackend, AMildRiseOrASmallPredictionSkipsNothing) {
  const Eigen::VectorXd lo = Eigen::VectorXd::Constant(1, -2.0), hi = -lo,
                        x0 = Eigen::VectorXd::Zero(1);
  for (const auto& [slope, rest] : {std::pair{6.7, 0.0}, std::pair{11.0, 10.0}}) {
    Kink with, without;
    with.slope_above = without.slope_above = slope;
    with.rest = without.rest = rest;
    const int m = rest != 0.0 ? 2 : 1;
    const auto f_with = with.function(), f_without = without.function();
    const auto a = minimize_least_squares(f_with, m, x0, lo, hi, 100, 1e-12, 1e-14);
    const auto b = minimize_least_squares(f_without, m, x0, lo, hi, 100, 1e-12, 1e-14, nullptr,
                                          /*skip_like_rejected=*/false);
    EXPECT_EQ(a.skipped, 0) << "slope " << slope << ", rest " << rest;
    EXPECT_GT(a.rejected, 1) << "slope " << slope << ": no rejected trial to skip after";
    EXPECT_EQ(with.calls, without.calls);
    EXPECT_EQ(a.x(0), b.x(0));
    EXPECT_NEAR(a.x(0), with.minimum(), 1e-9);
  }
}

// The settled stop. A line fitted through an encoder (the residual quantised to steps of q, the
// Jacobian that of the smooth line, as the fit takes quantisation for the identity) to
// autocorrelated noise: the cost is a staircase, and near its end the run creeps, its short
// trial steps raising the cost. Given the noise unit m (the variance per residual times the
// Bartlett factor), the run ends converged, rough, "settled", once within five iterations a
// trial shorter than a tenth of a standard error raised the cost and the best cost improved by
// less than m / 10: no later than the plain rules, within half a standard error of their end,
// the unit asked for at the iterate and not at every one. The same line without the encoder
// (a smooth cost, the same noise) never settles: the run is the plain one, bit for bit.
struct EncoderLine {
  Eigen::VectorXd t, y;
  double q = 0;  // 0: no encoder
  EncoderLine(int m, double step) : t(m), y(m), q(step) {
    std::mt19937 gen(11);
    std::normal_distribution<double> noise(0.0, 0.02);
    double e = 0;
    for (int k = 0; k < m; ++k) {
      t(k) = static_cast<double>(k) / m;
      e = 0.95 * e + noise(gen);  // AR(1): Bartlett factor about 39
      y(k) = 1.0 + 2.0 * t(k) + e;
    }
  }
  bool operator()(const Eigen::VectorXd& x, Eigen::Map<Eigen::VectorXd>& r, JacobianMap* J) const {
    for (int k = 0; k < t.size(); ++k) {
      const double v = x(0) + x(1) * t(k);
      r(k) = (q > 0 ? q * std::floor(v / q) : v) - y(k);
      if (J) {
        (*J)(k, 0) = 1.0;
        (*J)(k, 1) = t(k);
      }
    }
    return true;
  }
};

double bartlett_for_test(const Eigen::VectorXd& y) {
  const auto n = y.size();
  const Eigen::VectorXd e = y.array() - y.mean();
  const double c0 = e.squaredNorm();
  const Eigen::Index L = std::min<Eigen::Index>(200, n / 10);
  double c = 1.0;
  for (Eigen::Index l = 1; l <= L; ++l)
    c += 2.0 * (1.0 - static_cast<double>(l) / (L + 1)) * e.head(n - l).dot(e.tail(n - l)) / c0;
  return std::max(c, 1.0);
}

TEST(LmBackend, ARunSettlesOnlyWhereTheCostIsRoughBelowTheDataResolution) {
  constexpr int m = 4000;
  const Eigen::Vector2d lo(-10, -10), hi(10, 10), x0(0.0, 0.0);
  int calls = 0;
  Eigen::VectorXd asked_at;
  const axisid::ident::detail::NoiseUnit unit{
      [&](const Eigen::VectorXd& r) {
        ++calls;
        asked_at = r;
        return bartlett_for_test(r) * r.squaredNorm() / m;
      },
      [](const Eigen::VectorXd& r) { return 201.0 * r.squaredNorm() / m; }};

  const EncoderLine rough(m, 0.01);
  const auto plain = minimize_least_squares(rough, m, x0, lo, hi, 500, 1e-12, 1e-12);
  const auto settled =
      minimize_least_squares(rough, m, x0, lo, hi, 500, 1e-12, 1e-12, nullptr, true, &unit);
  ASSERT_TRUE(settled.settled) << settled.message;
  EXPECT_FALSE(settled.stalled);
  EXPECT_TRUE(settled.rough);
  EXPECT_EQ(settled.termination, Termination::converged);
  EXPECT_NE(settled.message.find("settled"), std::string::npos) << settled.message;
  EXPECT_LE(settled.iterations, plain.iterations);
  // Within half a standard error of the plain end: |J dx|^2 <= m / 4, J'J = sum (1, t)(1, t)'.
  const Eigen::Vector2d dx = settled.x - plain.x;
  double jdx2 = 0;
  for (int k = 0; k < m; ++k) {
    const double v = dx(0) + dx(1) * rough.t(k);
    jdx2 += v * v;
  }
  EXPECT_LE(jdx2, 0.25 * settled.settle_unit) << plain.message;
  // The unit was asked for at the end point, and lazily.
  Eigen::VectorXd r_end(m);
  Eigen::Map<Eigen::VectorXd> rm(r_end.data(), m);
  rough(settled.x, rm, nullptr);
  ASSERT_EQ(asked_at.size(), m);
  EXPECT_EQ((asked_at - r_end).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_LT(calls, settled.jacobian_evaluations);

  const EncoderLine smooth(m, 0.0);
  const auto a = minimize_least_squares(smooth, m, x0, lo, hi, 500, 1e-12, 1e-12);
  const auto b =
      minimize_least_squares(smooth, m, x0, lo, hi, 500, 1e-12, 1e-12, nullptr, true, &unit);
  EXPECT_FALSE(b.settled) << b.message;
  EXPECT_EQ(a.iterations, b.iterations);
  EXPECT_EQ(a.x(0), b.x(0));
  EXPECT_EQ(a.x(1), b.x(1));
}

namespace {

// The programs link libunwind (glog's, through Ceres) as well as libgcc_s, and both define the
// C++ unwinder's entry points: the first of the two in the program's list of loaded libraries
// serves every throw (a sanitizer's runtime, loaded first, intercepts them and hands them on to
// that one). libunwind's took 0.1-1 ms per exception in these programs, libgcc's about a
// microsecond, so the build names libgcc_s first (CMakeLists.txt, axisid_ceres_static).
TEST(ProgramLinking, ExceptionsUnwindThroughLibgcc) {
  void* self = dlopen(nullptr, RTLD_NOW);
  ASSERT_NE(self, nullptr);
  link_map* map = nullptr;
  ASSERT_EQ(dlinfo(self, RTLD_DI_LINKMAP, &map), 0);
  std::string order;
  int gcc = -1, unwind = -1;
  for (int k = 0; map != nullptr; map = map->l_next, ++k) {
    const std::string name = map->l_name != nullptr ? map->l_name : "";
    order += name + " ";
    if (gcc < 0 && name.find("/libgcc_s.so") != std::string::npos) gcc = k;
    if (unwind < 0 && name.find("/libunwind.so") != std::string::npos) unwind = k;
  }
  dlclose(self);
  ASSERT_GE(gcc, 0) << order;
  if (unwind >= 0) {
    EXPECT_LT(gcc, unwind) << order;
  }
}

}  // namespace

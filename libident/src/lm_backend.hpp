// Ceres Solver behind one door: bounded trust-region Levenberg-Marquardt on a residual vector
// whose Jacobian the caller provides (forward sensitivities or differences). No Ceres type
// leaves this pair of files. Private to libident.
#pragma once

#include <Eigen/Core>

#include <functional>
#include <string>

#include "axisid/ident/fit.hpp"

namespace axisid::ident::detail {

/// Row-major m x n Jacobian in the solver's own buffer (filled in place: no copy of a matrix
/// that is megabytes for a long log).
using JacobianMap =
    Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>;

/// Fills r (m entries) at x and, when J is non-null, its Jacobian. Returns false when the trial
/// point cannot be evaluated (a diverging model): the solver then shrinks its step. A point whose
/// residuals or Jacobian entries are not all finite is refused the same way, by the solver.
using ResidualFunction =
    std::function<bool(const Eigen::VectorXd& x, Eigen::Map<Eigen::VectorXd>& r, JacobianMap* J)>;

struct LeastSquaresResult {
  Eigen::VectorXd x;
  double cost = 0.0;  ///< sum of squared residuals at x (not Ceres's half of it)
  /// Sum of squared residuals at the start (x0 clamped into the box), from the run's first
  /// evaluation; infinity when that evaluation failed.
  double initial_cost = 0.0;
  int iterations = 0;  ///< as Ceres counts them: its start (and an active-set re-solve's) is one
  int residual_evaluations = 0, jacobian_evaluations = 0;
  Termination termination = Termination::failure;
  std::string message;
  /// Stopped because the cost no longer decreased beyond 1e-5 relative over five iterations:
  /// a cost that is rough at small scales, or several shallow minima.
  bool stalled = false;
  /// Stopped (converged, and rough) because within five iterations a trial step shorter than a
  /// tenth of a standard error raised the cost and the best cost improved by less than a tenth
  /// of the noise unit (NoiseUnit; lm_backend.cpp, Crawl). Only with a NoiseUnit.
  bool settled = false;
  /// The noise unit m that settled the run (0 when it did not settle).
  double settle_unit = 0.0;
  /// Stalled, or at least half of six or more steps rejected: the local quadratic model keeps
  /// missing the cost (kinks), so the end may be one of several shallow minima.
  bool rough = false;
  int rejected = 0;  ///< steps the trust region rejected
  /// Of those, trial steps rejected without evaluating them: next to a trial that raised the
  /// cost by at least half the predicted decrease (lm_backend.cpp, Residuals).
  int skipped = 0;
  /// Stopped by its checkpoint's decision (LeastSquaresCheckpoint).
  bool stopped_at_checkpoint = false;
};

/// A pause of a run after `iteration` iterations (counted over the whole run): `decide` gets
/// the cost at the iterate then and returns whether the run goes on. The starts of a stall round
/// race this way (fit.cpp): each waits there for the others' costs.
struct LeastSquaresCheckpoint {
  int iteration = 0;
  std::function<bool(double cost)> decide;
};

/// The unit of the "settled" stop (lm_backend.cpp, Crawl): m, the variance per residual of the
/// residual vector r at an iterate, inflated by its autocorrelation (the Bartlett factor of the
/// fit's sandwich covariance), the smallest over its channels, so that the reported covariance
/// is at least m (J'J)^-1 and a step d is at most sqrt(|J d|^2 / m) reported standard errors
/// long. `at` computes it; `upper` is a cheap upper bound of it, asked first (once per iterate).
struct NoiseUnit {
  std::function<double(const Eigen::VectorXd&r)> at, upper;
};

/// Minimises |r(x)|^2 over lower <= x <= upper from x0 (clamped into the box), at most
/// `max_iterations` iterations; stops when the relative cost decrease falls below ftol_rel or
/// the step below xtol_rel (relative to |x|). The problem should be scaled so that the
/// entries of x are of order one. A non-null checkpoint is consulted once, after its number of
/// iterations (a run that ends before never reaches it). skip_like_rejected: reject a trial
/// step next to one that raised the cost without evaluating it (false: evaluate every trial;
/// the run is the same unless such a trial would have decreased the cost, or changed it by less
/// than the function tolerance). A non-null noise unit adds the "settled" stop (NoiseUnit).
LeastSquaresResult minimize_least_squares(const ResidualFunction& f, int residuals,
                                          const Eigen::VectorXd& x0, const Eigen::VectorXd& lower,
                                          const Eigen::VectorXd& upper, int max_iterations,
                                          double xtol_rel, double ftol_rel,
                                          const LeastSquaresCheckpoint* checkpoint = nullptr,
                                          bool skip_like_rejected = true,
                                          const NoiseUnit* noise = nullptr);

}  // namespace axisid::ident::detail

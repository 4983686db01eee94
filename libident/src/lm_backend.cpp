#include "lm_backend.hpp"

#include <ceres/ceres.h>
#include <ceres/manifold.h>
#include <fmt/format.h>
#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

namespace axisid::ident::detail {
namespace {

// Whether every residual is finite, and *cost their sum of squares: that sum is finite only
// when every residual is, so they are tested one by one only when it is not (a NaN, an infinity,
// or residuals beyond 1e154).
bool finite_cost(const Eigen::Ref<const Eigen::VectorXd>& r, double* cost) {
  *cost = r.squaredNorm();
  return std::isfinite(*cost) || r.allFinite();
}

// The residual vector as Ceres sees it: compressed to n + 1 entries. Levenberg-Marquardt on
// |r(x)|^2 only ever uses the cost |r|^2, the Gram matrix J'J and the gradient J'r of the free
// parameters (the normal equations of DENSE_NORMAL_CHOLESKY, Jacobi scaling from the column
// norms; held parameters are projected out by their SubsetManifold). So at a point where the
// Jacobian is asked for, r and J (m rows, m the samples of the logs: 24 841 for DATA_EMPS) are
// replaced by a factor R of the free columns with R'R = J'J there, a part r1 of the residual
// with R'r1 = J'r, |r1|^2 = r'J (J'J)^-1 J'r (the part in the range of J), and the norm of the
// rest, sqrt(|r|^2 - |r1|^2): the same cost, gradient and Gauss-Newton model, without Ceres's
// passes over an m x n matrix (its validation, copy, scaling and product; half a millisecond
// per Jacobian on DATA_EMPS, and fresh pages for its buffers on every run). A point where only
// the cost is asked for (a trial step) is the vector (|r|, 0, ..., 0).
// R = Lambda^1/2 V' D from the eigen-decomposition V Lambda V' of D^-1 J'J D^-1, the free
// columns scaled to unit norm by D (as Ceres's Jacobi scaling would: a column far smaller or
// larger than the others keeps its curvature); a direction with an eigenvalue below 1e-14 of
// the largest (rank deficiency) gets no curvature, as in Ceres's regularised solve. Held and
// all-zero columns are left out (zero in R). Valid because the problem has no loss function: a
// robust loss acts on every entry of r.
//
// A trial point next to a rejected one is rejected without evaluating it (*skipped counts them):
// when the last trial raised the cost by at least half the decrease the Gauss-Newton model
// predicted, and that prediction was at least 1 % of the cost, a trial within 5 % of that step's
// length of it is taken for rejected too. Levenberg-Marquardt then shrinks its trust region as for
// any rejected step (Ceres takes a trial that cannot be evaluated for one with an infinite cost),
// so the run goes on as if the trial had been evaluated, unless it would have decreased the cost
// (a kink between the two points): then the run shrinks once more than it needed to; or unless
// it would have changed the cost by less than Ceres's function tolerance, which ends a run as
// converged (a cost that rose by half a prediction of 1 % cannot come back that close within 5 %
// of a step but across a kink). After a
// rejection with a large trust region the next steps are nearly the same (their length barely
// shrinks until the region's damping reaches the curvature): on the open-loop EMPS fit, 5 of its
// 45 plain simulations. Measured over the fits of the test suite: of the 69 trials the rule
// skips, none would have decreased the cost; it needs the 1 % (within 5 % of a step, three
// trials did decrease it when the prediction was smaller, on costs rough at the scale of
// rounding, f ~ 1e-7).
class Residuals final : public ceres::CostFunction {
 public:
  Residuals(const ResidualFunction& f, int m, int n, const std::vector<int>& held, bool skip,
            int* skipped, double* first_cost, bool keep_iterate_residual)
      : f_(f),
        m_(m),
        n_(n),
        held_(held),
        skip_(skip),
        skipped_(skipped),
        first_cost_(first_cost),
        keep_(keep_iterate_residual) {
    set_num_residuals(n + 1);
    mutable_parameter_block_sizes()->push_back(n);
  }
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    const Eigen::VectorXd x = Eigen::Map<const Eigen::VectorXd>(parameters[0], n_);
    // The full-size r and J, allocated once per run (Ceres evaluates on one thread).
    r_full_.resize(m_);
    Eigen::Map<Eigen::VectorXd> r(r_full_.data(), m_);
    Eigen::Map<Eigen::VectorXd> out(residuals, n_ + 1);
    out.setZero();
    if (jacobians == nullptr || jacobians[0] == nullptr) {
      if (skip_ && like_rejected(x)) {
        ++*skipped_;
        return false;
      }
      rejected_.valid = false;
      double f = 0;
      const bool ok = f_(x, r, nullptr) && finite_cost(r, &f);
      if (!ok) f = std::numeric_limits<double>::infinity();
      note_first(f);
      if (!ok) return false;
      out(0) = std::sqrt(f);
      remember_trial(x, f);
      return true;
    }
    j_full_.resize(static_cast<std::size_t>(m_) * static_cast<std::size_t>(n_));
    JacobianMap J(j_full_.data(), m_, n_);
    // J'J has a non-finite diagonal entry when a column of J has a non-finite entry, so J is
    // tested entry by entry only when J'J is not finite (Eigen's allFinite() on r and J alone
    // was about 50 us per Jacobian on DATA_EMPS).
    double f = 0;
    const bool r_ok = f_(x, r, &J) && finite_cost(r, &f);
    const Eigen::MatrixXd gram = r_ok ? Eigen::MatrixXd(J.transpose() * J) : Eigen::MatrixXd();
    const bool ok = r_ok && (gram.allFinite() || J.allFinite());
    if (!ok) f = std::numeric_limits<double>::infinity();
    note_first(f);
    if (!ok) return false;
    const Eigen::VectorXd g = J.transpose() * r;
    iterate_ = {x, f, gram, g};
    if (keep_) {  // for the noise unit of the settled stop (Crawl)
      kept_r_ = r;
      ++kept_version_;
    }
    rejected_.valid = false;
    std::vector<int> free;
    for (int k = 0; k < n_; ++k) {
      if (gram(k, k) > 0 && std::find(held_.begin(), held_.end(), k) == held_.end())
        free.push_back(k);
    }
    const auto nf = static_cast<Eigen::Index>(free.size());
    Eigen::VectorXd d(nf), gs(nf);
    Eigen::MatrixXd gs_gram(nf, nf);
    for (Eigen::Index a = 0; a < nf; ++a) d(a) = std::sqrt(gram(free[a], free[a]));
    for (Eigen::Index a = 0; a < nf; ++a) {
      gs(a) = g(free[a]) / d(a);
      for (Eigen::Index b = 0; b < nf; ++b) gs_gram(a, b) = gram(free[a], free[b]) / (d(a) * d(b));
    }
    Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> Jc(
        jacobians[0], n_ + 1, n_);
    Jc.setZero();
    double r1_norm2 = 0;
    if (nf > 0) {
      const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(gs_gram);
      if (eig.info() != Eigen::Success) return false;
      const Eigen::VectorXd& lambda = eig.eigenvalues();
      const Eigen::MatrixXd& V = eig.eigenvectors();
      const double floor = 1e-14 * std::max(lambda.maxCoeff(), 0.0);
      const Eigen::VectorXd proj = V.transpose() * gs;
      for (Eigen::Index k = 0; k < nf; ++k) {
        if (!(lambda(k) > floor)) continue;
        const double sl = std::sqrt(lambda(k));
        out(k) = proj(k) / sl;
        r1_norm2 += out(k) * out(k);
        for (Eigen::Index a = 0; a < nf; ++a) Jc(k, free[a]) = sl * V(a, k) * d(a);
      }
    }
    out(n_) = std::sqrt(std::max(f - r1_norm2, 0.0));
    return out.allFinite() && Jc.allFinite();
  }

  // The residual vector at the last point with a Jacobian (the iterate: Ceres asks for the
  // Jacobian at every accepted point) when that point is x, else null; and a count of the points
  // kept, so that a value derived from it is computed once per iterate.
  const Eigen::VectorXd* residual_at(const Eigen::VectorXd& x) const {
    return keep_ && iterate_.x.size() == x.size() && iterate_.x == x ? &kept_r_ : nullptr;
  }
  long kept_version() const { return kept_version_; }
  // Trials evaluated so far, and |J d|^2 of the last one that raised the cost (d its step from
  // the iterate) when that was the last trial, else infinity.
  long trials() const { return trials_; }
  double last_trial_failed_dGd() const {
    return failed_at_ == trials_ ? failed_dGd_ : std::numeric_limits<double>::infinity();
  }

 private:
  const ResidualFunction& f_;
  int m_, n_;
  const std::vector<int>& held_;  // the run's held parameters (the active set grows them)
  mutable Eigen::VectorXd r_full_;
  mutable std::vector<double> j_full_;

  // The Gauss-Newton model at the last point with a Jacobian: |r + J d|^2 = f + 2 g'd + d'G d.
  struct Iterate {
    Eigen::VectorXd x;
    double f = 0;
    Eigen::MatrixXd G;
    Eigen::VectorXd g;
  };
  // The last trial evaluated since then, when it raised the cost by at least half the predicted
  // decrease of at least 1 % of the cost (a later Jacobian call at it means it was accepted).
  struct Rejected {
    bool valid = false;
    Eigen::VectorXd x;
  };
  void remember_trial(const Eigen::VectorXd& x, double f) const {
    if (iterate_.x.size() != x.size()) return;
    const Eigen::VectorXd d = x - iterate_.x;
    const double dGd = d.dot(iterate_.G * d);
    const double predicted = -(2.0 * iterate_.g.dot(d) + dGd);
    if (predicted >= 0.01 * iterate_.f && f - iterate_.f >= 0.5 * predicted) rejected_ = {true, x};
    ++trials_;
    if (f >= iterate_.f) {  // the model predicted a decrease (Levenberg-Marquardt's step)
      failed_dGd_ = dGd;
      failed_at_ = trials_;
    }
  }
  bool like_rejected(const Eigen::VectorXd& x) const {
    return rejected_.valid && (x - rejected_.x).norm() <= 0.05 * (rejected_.x - iterate_.x).norm();
  }
  // The cost of the run's first evaluation: Ceres's first is at the start.
  void note_first(double cost) const {
    if (first_done_) return;
    first_done_ = true;
    *first_cost_ = cost;
  }
  const bool skip_;
  int* skipped_;
  double* first_cost_;
  const bool keep_;
  mutable Eigen::VectorXd kept_r_;  // at iterate_.x
  mutable long kept_version_ = 0;
  mutable long trials_ = 0, failed_at_ = -1;
  mutable double failed_dGd_ = 0;
  mutable bool first_done_ = false;
  mutable Iterate iterate_;
  mutable Rejected rejected_;
};

// Two ways a bounded Levenberg-Marquardt run wastes iterations, stopped here:
// - crawling: the box is handled by projecting each step onto it, so when the optimum lies on
//   a bound (a current loop without zero, tau_z = 0) the steps keep being cut and the model
//   keeps over-predicting (step quality below 1/4), for dozens of tiny decreases. The run is
//   stopped when an iterate sits on a bound and two successful steps in a row were of that
//   quality; the caller fixes the parameters on their bounds and solves again (an active set).
// - stalling: a cost that is rough at small scales (an encoder quantising the position in a
//   closed loop, kinks where a stick phase appears or vanishes) has no smooth minimum to
//   converge to; once the best cost has improved by less than 1e-5 relative over five
//   iterations the run is over (a change of the parameters of about a third of a standard
//   error for 10 000 white residuals).
// - settling (given a NoiseUnit): near an optimum a move of a standard errors changes the cost
//   |r|^2 by about a^2 m, m the variance per residual inflated by the residuals'
//   autocorrelation (the Bartlett factor of the fit's sandwich covariance, whose standard
//   errors the fit reports: Cov >= m (J'J)^-1 with m the smallest such variance over the
//   channels), and a step d is at most sqrt(|J d|^2 / m) of those standard errors long. A run
//   ends, converged and rough, once within five iterations (1) a trial step shorter than a tenth
//   of a standard error raised the cost, and (2) the best cost improved by less than m / 10.
//   (1) is the evidence that the cost is rough below what the data resolve: on a smooth cost the
//   quadratic model is exact at that scale and such a step lowers the cost; without it a slow
//   window is a crawl along a curved valley, which two reviews showed can be many standard
//   errors from its end (a window rule on the gain alone, 1e-5 c or 0.1 c / N relative, ended
//   1.4-7.7 standard errors short). (2) bounds what the window still moved. On the open-loop
//   EMPS fit (position residuals drifting over seconds, c ~ 200) the race winner crept on over
//   kinks for ten iterations after its last useful step; it now ends there. m is computed only
//   when a cheap upper bound of it lets both tests pass, once per iterate.
class Crawl final : public ceres::IterationCallback {
 public:
  Crawl(const Eigen::VectorXd& x, const Eigen::VectorXd& lo, const Eigen::VectorXd& hi)
      : x_(x), lo_(lo), hi_(hi) {}
  static constexpr double kStall = 1e-5;
  static constexpr double kSettleGain = 0.1;   // of m, over the window
  static constexpr double kSettleStep = 0.01;  // |J d|^2 / m: a tenth of a standard error
  ceres::CallbackReturnType operator()(const ceres::IterationSummary& s) override {
    best_.push_back(best_.empty() ? s.cost : std::min(best_.back(), s.cost));
    // The trial of this iteration when it was evaluated and raised the cost: its |J d|^2.
    double failed = std::numeric_limits<double>::infinity();
    if (residuals != nullptr && residuals->trials() != trials_seen_) {
      trials_seen_ = residuals->trials();
      failed = residuals->last_trial_failed_dGd();
    }
    failed_.push_back(failed);
    if (s.iteration == 0 || s.step_is_successful) current_ = s.cost;  // the iterate's cost
    if (s.iteration == 0) return ceres::SOLVER_CONTINUE;
    if (checkpoint != nullptr && done + s.iteration == checkpoint->iteration) {
      if (!checkpoint->decide(2.0 * current_)) {
        at_checkpoint = true;
        return ceres::SOLVER_TERMINATE_SUCCESSFULLY;
      }
    }
    // Rejected steps count too: on a cost with kinks most trial steps are rejected, and that
    // is the case to stop (measured on the open-loop EMPS fit: requiring accepted steps in the
    // window ran 40 iterations to a worse end). So five rejections in a row stop the run
    // wherever they come, right after the start too (the start's cost is the window's first
    // best): Ceres's Levenberg-Marquardt has then divided its trust region by 2 x 4 x 8 x 16 x 32,
    // about 3e4.
    if (best_.size() > 5) {
      const double gain = best_[best_.size() - 6] - best_.back();
      if (gain < kStall * best_.back()) {
        stalled = true;
        return ceres::SOLVER_TERMINATE_SUCCESSFULLY;
      }
      if (settle(gain)) {
        settled = true;
        return ceres::SOLVER_TERMINATE_SUCCESSFULLY;
      }
    }
    if (!s.step_is_successful) return ceres::SOLVER_CONTINUE;
    poor_ = s.relative_decrease < 0.25 ? poor_ + 1 : 0;
    if (poor_ >= 2 && !on_bound().empty()) {
      stopped = true;
      return ceres::SOLVER_TERMINATE_SUCCESSFULLY;
    }
    return ceres::SOLVER_CONTINUE;
  }
  // Free parameters (not in `held`) on one of their bounds.
  std::vector<int> on_bound() const {
    std::vector<int> out;
    for (Eigen::Index k = 0; k < x_.size(); ++k) {
      const double tol = 1e-10 * std::max(hi_(k) - lo_(k), 1e-300);
      if (std::find(held.begin(), held.end(), k) != held.end()) continue;
      if (lo_(k) < hi_(k) && (x_(k) <= lo_(k) + tol || x_(k) >= hi_(k) - tol))
        out.push_back(static_cast<int>(k));
    }
    return out;
  }
  std::vector<int> held;  // parameters held constant (a zero-width box, the active set)
  bool stopped = false, stalled = false, settled = false, at_checkpoint = false;
  const LeastSquaresCheckpoint* checkpoint = nullptr;
  const NoiseUnit* noise = nullptr;
  const Residuals* residuals = nullptr;
  double settle_unit = 0;                   // m when the run settled
  double settle_gain = 0, settle_step = 0;  // the window's gain / m and its shortest failed step
  int done = 0;  // iterations of the run's earlier solves (the active set's re-solve)
  void reset() {
    stopped = false;
    poor_ = 0;
    best_.clear();
    failed_.clear();
  }

 private:
  // Over the window: the best cost's decrease `gain` (Ceres's half of |r|^2) below m / 10, and a
  // trial shorter than a tenth of a standard error that raised the cost; m at the iterate (the
  // point of the best cost).
  bool settle(double gain) {
    if (noise == nullptr || residuals == nullptr) return false;
    double shortest = std::numeric_limits<double>::infinity();
    for (std::size_t k = failed_.size() - 5; k < failed_.size(); ++k)
      shortest = std::min(shortest, failed_[k]);
    if (!std::isfinite(shortest)) return false;
    const Eigen::VectorXd* r = residuals->residual_at(x_);
    if (r == nullptr) return false;    // no residual at the iterate
    const double change = 2.0 * gain;  // of |r|^2
    if (bound_version_ != residuals->kept_version()) {
      bound_ = noise->upper(*r);
      bound_version_ = residuals->kept_version();
    }
    if (!(change < kSettleGain * bound_ && shortest < kSettleStep * bound_)) return false;
    if (unit_version_ != residuals->kept_version()) {
      unit_ = noise->at(*r);
      unit_version_ = residuals->kept_version();
    }
    if (!(unit_ > 0 && change < kSettleGain * unit_ && shortest < kSettleStep * unit_))
      return false;
    settle_unit = unit_;
    settle_gain = change / unit_;
    settle_step = std::sqrt(shortest / unit_);
    return true;
  }
  const Eigen::VectorXd& x_;
  const Eigen::VectorXd &lo_, &hi_;
  double unit_ = 0, bound_ = 0;
  long unit_version_ = -1, bound_version_ = -1, trials_seen_ = 0;
  std::vector<double> failed_;  // per iteration, beside best_
  int poor_ = 0;
  double current_ = 0;
  std::vector<double> best_;
};

}  // namespace

LeastSquaresResult minimize_least_squares(const ResidualFunction& f, int m,
                                          const Eigen::VectorXd& x0, const Eigen::VectorXd& lower,
                                          const Eigen::VectorXd& upper, int max_iterations,
                                          double xtol_rel, double ftol_rel,
                                          const LeastSquaresCheckpoint* checkpoint,
                                          bool skip_like_rejected, const NoiseUnit* noise) {
  const int n = static_cast<int>(x0.size());
  Eigen::VectorXd x = x0.cwiseMax(lower).cwiseMin(upper);
  ceres::Problem::Options po;
  po.cost_function_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem problem(po);
  Crawl crawl(x, lower, upper);
  crawl.checkpoint = checkpoint;
  int skipped = 0;
  double first_cost = std::numeric_limits<double>::infinity();
  auto* residuals = new Residuals(f, m, n, crawl.held, skip_like_rejected, &skipped, &first_cost,
                                  noise != nullptr);
  problem.AddResidualBlock(residuals, nullptr, x.data());  // the problem owns it
  crawl.noise = noise;
  crawl.residuals = residuals;
  for (int k = 0; k < n; ++k) {
    if (lower(k) == upper(k)) {
      crawl.held.push_back(k);  // a zero-width box: the parameter is held
      continue;
    }
    problem.SetParameterLowerBound(x.data(), k, lower(k));
    problem.SetParameterUpperBound(x.data(), k, upper(k));
  }
  if (static_cast<int>(crawl.held.size()) == n) {
    LeastSquaresResult r;
    r.x = x;
    r.termination = Termination::converged;
    r.message = "every parameter is held";
    Eigen::VectorXd res(m);
    Eigen::Map<Eigen::VectorXd> rm(res.data(), m);
    r.cost = f(x, rm, nullptr) ? res.squaredNorm() : std::numeric_limits<double>::infinity();
    r.initial_cost = r.cost;
    return r;
  }
  if (!crawl.held.empty()) problem.SetManifold(x.data(), new ceres::SubsetManifold(n, crawl.held));
  ceres::Solver::Options so;
  so.minimizer_type = ceres::TRUST_REGION;
  so.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  so.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;  // J is tall and thin: J'J is p x p
  so.max_num_iterations = max_iterations;
  so.function_tolerance = ftol_rel;
  so.parameter_tolerance = xtol_rel;
  so.gradient_tolerance = 1e-4 * ftol_rel;
  so.logging_type = ceres::SILENT;
  so.minimizer_progress_to_stdout = false;
  so.num_threads = 1;
  // With bounds, Ceres follows an infeasible step by a projected line search that evaluates the
  // Jacobian at every trial point (two to three Jacobians per iteration here); the projected
  // step alone serves as well at a third of the cost.
  so.max_num_line_search_step_size_iterations = 0;
  so.callbacks.push_back(&crawl);
  so.update_state_every_iteration = true;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  int iterations = summary.num_successful_steps + summary.num_unsuccessful_steps;
  int rejected = summary.num_unsuccessful_steps;
  int residual_evaluations = summary.num_residual_evaluations;
  int jacobian_evaluations = summary.num_jacobian_evaluations;
  if (crawl.stopped && !crawl.at_checkpoint) {
    const std::vector<int> on_bound = crawl.on_bound();
    std::vector<int> fixed = crawl.held;
    fixed.insert(fixed.end(), on_bound.begin(), on_bound.end());
    std::sort(fixed.begin(), fixed.end());
    if (!on_bound.empty() && static_cast<int>(fixed.size()) < n) {
      problem.SetManifold(x.data(), new ceres::SubsetManifold(n, fixed));
      crawl.held = fixed;
      crawl.reset();
      crawl.done = iterations - 1;  // its iteration 0 is the start, not an iteration
      so.max_num_iterations = std::max(1, max_iterations - iterations);
      ceres::Solve(so, &problem, &summary);
      iterations += summary.num_successful_steps + summary.num_unsuccessful_steps;
      rejected += summary.num_unsuccessful_steps;
      residual_evaluations += summary.num_residual_evaluations;
      jacobian_evaluations += summary.num_jacobian_evaluations;
    }
  }
  LeastSquaresResult r;
  r.x = x;
  r.cost = 2.0 * summary.final_cost;
  r.iterations = iterations;
  r.residual_evaluations = residual_evaluations;
  r.jacobian_evaluations = jacobian_evaluations;
  r.message =
      crawl.stalled
          ? std::string(
                "stalled: the best cost improved by less than 1e-5 relative over 5 iterations")
      : crawl.settled
          ? fmt::format(
                "settled: a step of {:.2g} standard errors raised the cost (rough below "
                "what the data resolve) and the best cost improved by {:.2g} of the "
                "noise unit {:.3g} over 5 iterations",
                crawl.settle_step, crawl.settle_gain, crawl.settle_unit)
          : summary.message;
  r.stalled = crawl.stalled;
  r.settled = crawl.settled;
  r.settle_unit = crawl.settle_unit;
  // Most steps rejected over a run of some length: the quadratic model keeps missing, as on a
  // cost with kinks (the same signal as a stall, whatever criterion ended the run).
  r.rough = crawl.stalled || crawl.settled || (iterations >= 6 && 2 * rejected >= iterations);
  r.rejected = rejected;
  r.skipped = skipped;
  r.initial_cost = first_cost;
  r.stopped_at_checkpoint = crawl.at_checkpoint;
  switch (summary.termination_type) {
    case ceres::CONVERGENCE:
    case ceres::USER_SUCCESS: r.termination = Termination::converged; break;
    case ceres::NO_CONVERGENCE: r.termination = Termination::max_iterations; break;
    default: r.termination = Termination::failure; break;
  }
  if (crawl.at_checkpoint) {
    r.termination = Termination::max_iterations;  // stopped by the caller, not converged
    r.message =
        "stopped at its checkpoint after " + std::to_string(checkpoint->iteration) + " iterations";
  }
  if (r.termination == Termination::failure) r.cost = std::numeric_limits<double>::infinity();
  return r;
}

}  // namespace axisid::ident::detail

#include "lm_backend.hpp"

#include <ceres/ceres.h>

#include <algorithm>

namespace axisid::ident::detail {
namespace {

class Residuals final : public ceres::CostFunction {
 public:
  Residuals(const ResidualFunction& f, int m, int n) : f_(f), n_(n) {
    set_num_residuals(m);
    mutable_parameter_block_sizes()->push_back(n);
  }
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    const Eigen::VectorXd x = Eigen::Map<const Eigen::VectorXd>(parameters[0], n_);
    // Reused from call to call on this thread (fresh memory of this size costs page faults).
    thread_local Eigen::VectorXd r;
    thread_local Eigen::MatrixXd J;
    const bool want_j = jacobians != nullptr && jacobians[0] != nullptr;
    // Ceres asks again for the Jacobian at a point it has just evaluated with one (the accepted
    // candidate): the last Jacobian evaluation is kept and served again for the same point.
    if (want_j && has_last_ && x == last_x_) {
      r = last_r_;
      J = last_J_;
    } else if (!f_(x, r, want_j ? &J : nullptr)) {
      return false;
    } else if (want_j) {
      last_x_ = x;
      last_r_ = r;
      last_J_ = J;
      has_last_ = true;
    }
    if (r.size() != num_residuals() || !r.allFinite()) return false;
    Eigen::Map<Eigen::VectorXd>(residuals, r.size()) = r;
    if (want_j) {
      if (J.rows() != r.size() || J.cols() != n_ || !J.allFinite()) return false;
      Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
          jacobians[0], J.rows(), J.cols()) = J;
    }
    return true;
  }

 private:
  const ResidualFunction& f_;
  int n_;
  mutable bool has_last_ = false;
  mutable Eigen::VectorXd last_x_, last_r_;
  mutable Eigen::MatrixXd last_J_;
};

}  // namespace

LeastSquaresResult minimize_least_squares(const ResidualFunction& f, int m,
                                          const Eigen::VectorXd& x0, const Eigen::VectorXd& lower,
                                          const Eigen::VectorXd& upper, int max_iterations,
                                          double xtol_rel, double ftol_rel) {
  const int n = static_cast<int>(x0.size());
  Eigen::VectorXd x = x0.cwiseMax(lower).cwiseMin(upper);
  ceres::Problem::Options po;
  po.cost_function_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem problem(po);
  problem.AddResidualBlock(new Residuals(f, m, n), nullptr, x.data());
  for (int k = 0; k < n; ++k) {
    if (lower(k) == upper(k)) continue;
    problem.SetParameterLowerBound(x.data(), k, lower(k));
    problem.SetParameterUpperBound(x.data(), k, upper(k));
  }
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
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  LeastSquaresResult r;
  r.x = x;
  r.cost = 2.0 * summary.final_cost;
  r.iterations = summary.num_successful_steps + summary.num_unsuccessful_steps;
  r.residual_evaluations = summary.num_residual_evaluations;
  r.jacobian_evaluations = summary.num_jacobian_evaluations;
  r.message = summary.message;
  switch (summary.termination_type) {
    case ceres::CONVERGENCE:
    case ceres::USER_SUCCESS: r.termination = Termination::converged; break;
    case ceres::NO_CONVERGENCE: r.termination = Termination::max_iterations; break;
    default: r.termination = Termination::failure; break;
  }
  if (r.termination == Termination::failure) r.cost = std::numeric_limits<double>::infinity();
  return r;
}

}  // namespace axisid::ident::detail

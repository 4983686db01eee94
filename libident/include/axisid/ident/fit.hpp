/// @file
/// Estimation of axis models from logs, like MATLAB's nlgreyest: bounded parameters (value,
/// unit, min, max, fixed), a global stage then a local one with NLopt (multi-start), an initial
/// guess derived from the data (no hand-given start needed), the paper's stages (electronic
/// u -> i, electromechanical i -> w, then the whole axis u -> w, q and, in closed loop, the
/// controller's output: input-error criterion), several experiments each with its own initial
/// state, and parameter uncertainty from the Jacobian at the optimum. See docs/identification.md.
#pragma once

#include <Eigen/Core>

#include <array>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "axisid/axis/model_file.hpp"
#include "axisid/ident/dataset.hpp"

namespace axisid::ident {

/// How each experiment's initial state (q, w at its first sample) is set.
enum class FitInitialStatePolicy {
  zero,      ///< at rest at q = 0
  model,     ///< the template's `initial_state`, else at rest
  log,       ///< q and w of the log's first sample (w from q differences when no w channel)
  estimate,  ///< q0 and w0 estimated with the parameters (two extra unknowns per experiment)
};
std::string_view to_string(FitInitialStatePolicy p) noexcept;
FitInitialStatePolicy parse_fit_initial_state_policy(std::string_view s);

/// Global stage algorithm (NLopt, bounded, derivative-free).
enum class GlobalAlgorithm {
  none,      ///< skip the global stage
  crs2,      ///< controlled random search with local mutation (GN_CRS2_LM): default
  isres,     ///< improved stochastic ranking evolution strategy (GN_ISRES)
  direct_l,  ///< DIRECT-L (GN_DIRECT_L), deterministic
};
/// Local stage algorithm (NLopt, bounded, derivative-free).
enum class LocalAlgorithm {
  bobyqa,  ///< LN_BOBYQA: quadratic trust-region model; default, fast on piecewise-smooth costs
  sbplx,   ///< LN_SBPLX: Subplex (Nelder-Mead on subspaces), most robust to kinks
  neldermead,
};
std::string_view to_string(GlobalAlgorithm a) noexcept;
std::string_view to_string(LocalAlgorithm a) noexcept;
GlobalAlgorithm parse_global_algorithm(std::string_view s);
LocalAlgorithm parse_local_algorithm(std::string_view s);

/// Options of fit(). Every field has a default; check() validates.
struct FitOptions {
  GlobalAlgorithm global = GlobalAlgorithm::crs2;
  LocalAlgorithm local = LocalAlgorithm::bobyqa;
  int global_max_evaluations = 400;  ///< per stage, >= 0
  int local_max_evaluations = 1500;  ///< per start, >= 1
  int multistart = 3;                ///< local starts from the best distinct points, >= 1
  /// Extra local starts of the joint stage, offset from its start, whose spread gives the
  /// numerical part of the standard errors (the cost of a closed loop with a quantising encoder
  /// is rough at small scales), >= 0.
  int dispersion_starts = 4;
  double xtol_rel = 1e-7;            ///< local stopping tolerance on the (scaled) parameters, > 0
  double ftol_rel = 1e-10;           ///< local stopping tolerance on the cost, > 0
  /// Width of the global search box around the initial guess when the template gives no bounds
  /// for a parameter: [guess / f, guess * f] for positive parameters. > 1.
  double box_factor = 3.0;
  bool staged = true;  ///< run the paper's stages before the joint fit
  FitInitialStatePolicy initial_state = FitInitialStatePolicy::model;
  /// Weights of the residual channels in the cost (each channel is normalised by its standard
  /// deviation in the log), >= 0.
  double weight_u = 1.0, weight_i = 1.0, weight_w = 1.0, weight_q = 0.2;
  std::uint64_t seed = 42;  ///< seed of the stochastic global algorithms
  axis::IntegratorKind integrator = axis::IntegratorKind::exact;
  /// Called after every stage and periodically during long ones (library code never prints).
  std::function<void(std::string_view message)> progress;
  std::string check() const;
};

/// One estimated (or fixed) parameter.
struct ParameterEstimate {
  axis::Param id;
  std::string name, unit;
  double value = 0.0;
  double lower = 0.0, upper = 0.0;  ///< search bounds
  bool fixed = false;
  /// Standard error, sqrt(std_statistical^2 + std_numerical^2) (0 for fixed).
  double std_error = 0.0;
  double std_statistical = 0.0;  ///< sandwich covariance from the Jacobian at the optimum
  double std_numerical = 0.0;    ///< spread of the joint stage's local ends
  double ci_low = 0.0, ci_high = 0.0;  ///< 95 % interval (value -+ 1.96 std, clipped to bounds)
  bool at_bound = false;            ///< the optimum lies on a bound
};

/// What one stage of the fit did.
struct StageSummary {
  std::string name;      ///< "electronic", "electromechanical", "joint"
  std::vector<std::string> parameters;  ///< free parameters of the stage
  double initial_cost = 0.0, final_cost = 0.0;
  int evaluations = 0;
  double seconds = 0.0;
  std::string termination;  ///< NLopt's reason ("xtol reached", "max evaluations", ...)
};

/// Result summary, like Ceres's Summary: a non-converged fit is a status here, not an exception.
struct FitSummary {
  bool converged = false;
  std::string termination;  ///< of the last local stage
  double initial_cost = 0.0, final_cost = 0.0;
  int evaluations = 0;      ///< cost evaluations, all stages
  int iterations = 0;       ///< local-stage evaluations of the final stage
  double seconds = 0.0;
  std::vector<StageSummary> stages;
  std::vector<std::string> warnings;  ///< identifiability and bound warnings
  std::vector<std::string> notes;     ///< how the initial guess was derived
  std::string brief_report() const;
  std::string full_report() const;
};

struct FitResult {
  axis::ModelFile model;                 ///< the template with estimated values, std, ci95
  std::vector<ParameterEstimate> parameters;  ///< in structure order
  Eigen::MatrixXd correlation;           ///< of the free parameters (order of `free_names`)
  std::vector<std::string> free_names;
  /// Per experiment: initial state used (q0, w0) and the channels compared.
  std::vector<axis::InitialState> initial_states;
  std::vector<std::vector<std::string>> residual_channels;
  FitSummary summary;
};

/// Fits the template's free parameters to the experiments.
/// Experiments are classified automatically: a fast log with u and i and no reference
/// (Ts <= 2e-4 s) is a current-loop log (residual i); a log with the template controller's
/// reference (w_ref for velocity_pi, else q_ref) is closed loop (residuals u, w, q: input error);
/// any other log with u is open loop (residuals w, q, and i when logged).
/// @throws std::invalid_argument on bad options or template, axisid::InputError when a log
/// lacks the channels its kind needs (naming the log and channel).
FitResult fit(const axis::ModelFile& model_template, const DataSet& data,
              const FitOptions& options = {});

}  // namespace axisid::ident

/// @file
/// Estimation of axis models from logs, like MATLAB's nlgreyest: bounded parameters (value,
/// unit, min, max, fixed), an initial guess derived from the data (no hand-given start needed),
/// a bounded trust-region Levenberg-Marquardt solver (Ceres) on the residual vector with exact
/// Jacobians from the simulation's forward sensitivities, NLopt's global search only when the
/// data-derived start does not reach a good fit, the paper's stages (electronic u -> i,
/// electromechanical i -> w, then the whole axis u -> w, q and, in closed loop, the
/// controller's output: input-error criterion), several experiments each with its own initial
/// state, and parameter uncertainty from the Jacobian at the optimum. See docs/identification.md.
#pragma once

#include <Eigen/Core>
#include <cstdint>

#include <array>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "axisid/axis/model_file.hpp"
#include "axisid/ident/dataset.hpp"

namespace axisid::ident {

using ::axisid::to_string;

/// How each experiment's initial state (q, w at its first sample) is set.
enum class FitInitialStatePolicy {
  zero,      ///< at rest at q = 0
  model,     ///< the template's `initial_state`, else at rest
  log,       ///< q and w of the log's first sample (at rest, w = 0, without a w channel)
  estimate,  ///< q0 and w0 estimated with the parameters (two extra unknowns per experiment)
};
inline constexpr EnumNames<FitInitialStatePolicy, 4> kFitInitialStatePolicyNames{
    "initial-state policy",
    {{{FitInitialStatePolicy::zero, "zero"},
      {FitInitialStatePolicy::model, "model"},
      {FitInitialStatePolicy::log, "log"},
      {FitInitialStatePolicy::estimate, "estimate"}}}};
static_assert(kFitInitialStatePolicyNames.well_formed());
constexpr const auto& enum_names(FitInitialStatePolicy) noexcept {
  return kFitInitialStatePolicyNames;
}

/// When the global search runs.
enum class GlobalPolicy {
  automatic,  ///< "auto": only when the local solver from the data-derived start ends above
              ///< `good_fit_cost` and a cheap multi-start of the local solver does not fix it
  always,     ///< every stage that has no prepared start (the pre-1.0 behaviour)
  never,
};
// clang-format off
inline constexpr EnumNames<GlobalPolicy, 3> kGlobalPolicyNames{
    "global-search policy",
    {{{GlobalPolicy::automatic, "auto"},
      {GlobalPolicy::always, "always"},
      {GlobalPolicy::never, "never"}}}};
// clang-format on
static_assert(kGlobalPolicyNames.well_formed());
constexpr const auto& enum_names(GlobalPolicy) noexcept { return kGlobalPolicyNames; }

/// Global stage algorithm (NLopt, bounded, derivative-free).
enum class GlobalAlgorithm {
  none,      ///< skip the global stage
  crs2,      ///< controlled random search with local mutation (GN_CRS2_LM): default
  isres,     ///< improved stochastic ranking evolution strategy (GN_ISRES)
  direct_l,  ///< DIRECT-L (GN_DIRECT_L), deterministic
};
/// Local stage algorithm.
enum class LocalAlgorithm {
  /// Ceres Solver's bounded trust-region Levenberg-Marquardt on the residual vector, Jacobian
  /// from the forward sensitivities (exact integrator) or central differences (cvode, odeint).
  /// Default.
  levenberg_marquardt,
  bobyqa,  ///< NLopt LN_BOBYQA on the scalar cost: quadratic trust-region model
  sbplx,   ///< LN_SBPLX: Subplex (Nelder-Mead on subspaces), most robust to kinks
  neldermead,
};
inline constexpr EnumNames<GlobalAlgorithm, 4> kGlobalAlgorithmNames{
    "global algorithm",
    {{{GlobalAlgorithm::none, "none"},
      {GlobalAlgorithm::crs2, "crs2"},
      {GlobalAlgorithm::isres, "isres"},
      {GlobalAlgorithm::direct_l, "direct_l"}}}};
static_assert(kGlobalAlgorithmNames.well_formed());
constexpr const auto& enum_names(GlobalAlgorithm) noexcept { return kGlobalAlgorithmNames; }
inline constexpr EnumNames<LocalAlgorithm, 4> kLocalAlgorithmNames{
    "local algorithm",
    {{{LocalAlgorithm::levenberg_marquardt, "lm"},
      {LocalAlgorithm::bobyqa, "bobyqa"},
      {LocalAlgorithm::sbplx, "sbplx"},
      {LocalAlgorithm::neldermead, "neldermead"}}}};
static_assert(kLocalAlgorithmNames.well_formed());
constexpr const auto& enum_names(LocalAlgorithm) noexcept { return kLocalAlgorithmNames; }

/// Why a local solver (or a stage) stopped.
enum class Termination {
  converged,       ///< a tolerance on the cost, the step or the gradient was met
  max_iterations,  ///< the iteration or evaluation budget ran out
  failure,         ///< the solver could not make progress (every trial model failed, ...)
};
inline constexpr EnumNames<Termination, 3> kTerminationNames{
    "termination",
    {{{Termination::converged, "converged"},
      {Termination::max_iterations, "max iterations"},
      {Termination::failure, "failure"}}}};
static_assert(kTerminationNames.well_formed());
constexpr const auto& enum_names(Termination) noexcept { return kTerminationNames; }

/// Options of fit(). Every field has a default; check() validates.
struct FitOptions {
  GlobalPolicy global_policy = GlobalPolicy::automatic;
  GlobalAlgorithm global = GlobalAlgorithm::crs2;
  LocalAlgorithm local = LocalAlgorithm::levenberg_marquardt;
  int global_max_evaluations = 400;  ///< per global search, >= 0
  int max_iterations = 200;          ///< Levenberg-Marquardt iterations per local start, >= 1
  int local_max_evaluations = 1500;  ///< NLopt local algorithms: evaluations per start, >= 1
  /// Local starts of the cheap multi-start (space-filling points of the search box) that decides
  /// whether a global search is needed, and starts from the global search's best points, >= 1.
  int multistart = 4;
  int threads = 2;  ///< threads of the multi-start (no shared mutable state), >= 1
  /// The cost below which the data-derived start's local optimum is accepted without a search:
  /// the cost is sum over residual channels of weight * (normalised RMS error)^2, so 0.01 per
  /// unit weight is a channel fitted to within 10 % of its spread (fit about 90 %). > 0.
  double good_fit_cost = 0.01;
  /// Extra local starts of the joint stage, offset from its end, whose spread gives a numerical
  /// part of the standard errors (for rough costs: a quantising encoder with the derivative-free
  /// solvers), >= 0. 0 by default: the exact Jacobian's end point is reproducible.
  int dispersion_starts = 0;
  double xtol_rel = 1e-8;   ///< local stopping tolerance on the (scaled) parameters, > 0
  double ftol_rel = 1e-10;  ///< local stopping tolerance on the cost, > 0
  /// Levenberg-Marquardt also ends when an accepted step lowers the cost by less than
  /// step_tolerance_se^2 / N relative (N residuals). Near the optimum a displacement of a
  /// standard errors (Mahalanobis) raises the cost by about a^2 cost / N, so the step just
  /// taken moved the parameters by about this fraction of their standard errors: further
  /// digits are below the data's resolution. 0 leaves only ftol_rel. In [0, 1].
  double step_tolerance_se = 0.1;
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
  double std_statistical = 0.0;        ///< sandwich covariance from the Jacobian at the optimum
  double std_numerical = 0.0;          ///< spread of the dispersion starts' ends (0 without them)
  double ci_low = 0.0, ci_high = 0.0;  ///< 95 % interval (value -+ 1.96 std, clipped to bounds)
  bool at_bound = false;               ///< the optimum lies on a bound
};

/// Whether a stage's global search ran, and if not, why.
enum class GlobalSearchState {
  ran,         ///< it ran (policy 'always', or the local starts ended above good_fit_cost)
  not_needed,  ///< the fit decided it was not needed: the local solver from the data-derived
               ///< start (or the multi-start) reached good_fit_cost, or the stages prepared
               ///< the joint stage's start
  not_run,     ///< switched off by the options: policy 'never', algorithm 'none' or 0 evaluations
};
/// The words of the fit report's "global search" column.
inline constexpr EnumNames<GlobalSearchState, 3> kGlobalSearchStateNames{
    "global-search state",
    {{{GlobalSearchState::ran, "ran"},
      {GlobalSearchState::not_needed, "not needed"},
      {GlobalSearchState::not_run, "not run"}}}};
static_assert(kGlobalSearchStateNames.well_formed());
constexpr const auto& enum_names(GlobalSearchState) noexcept { return kGlobalSearchStateNames; }

/// The fit's stages: the paper's electronic (u -> i) and electromechanical (i -> w) stages, then
/// the joint stage over every unknown and channel.
enum class FitStage : std::uint8_t { electronic, electromechanical, joint };
inline constexpr EnumNames<FitStage, 3> kFitStageNames{
    "fit stage",
    {{{FitStage::electronic, "electronic"},
      {FitStage::electromechanical, "electromechanical"},
      {FitStage::joint, "joint"}}}};
static_assert(kFitStageNames.well_formed());
constexpr const auto& enum_names(FitStage) noexcept { return kFitStageNames; }

/// What one stage of the fit did.
struct StageSummary {
  FitStage stage = FitStage::joint;
  std::vector<std::string> parameters;  ///< free parameters of the stage
  double initial_cost = 0.0, final_cost = 0.0;
  int evaluations = 0;           ///< simulations (residual vectors), Jacobians included
  int jacobian_evaluations = 0;  ///< of which with sensitivities (or difference Jacobians)
  int iterations = 0;            ///< local-solver iterations of the best start
  double seconds = 0.0;
  Termination termination = Termination::failure;
  std::string solver_message;  ///< the solver's own words (Ceres's or NLopt's)
  bool global_search = false;  ///< the global search ran (search == GlobalSearchState::ran)
  GlobalSearchState search = GlobalSearchState::not_run;  ///< ran, not needed, or not run
  std::string decision;                                   ///< why the global search ran or did not
};

/// Result summary, like Ceres's Summary: a non-converged fit is a status here, not an exception.
struct FitSummary {
  bool converged = false;
  Termination termination = Termination::failure;  ///< of the last stage
  double initial_cost = 0.0, final_cost = 0.0;
  int evaluations = 0;  ///< cost evaluations, all stages
  int iterations = 0;   ///< local-solver iterations of the final stage
  double seconds = 0.0;
  std::vector<StageSummary> stages;
  std::vector<std::string> warnings;  ///< identifiability and bound warnings
  std::vector<std::string> notes;     ///< how the initial guess was derived
  /// How each log was classified (current loop, closed loop, open loop) and why, one per log in
  /// order, e.g. "log 'steps' (1 kHz): open loop on u: it has u and i but Ts = 0.001 s is above
  /// the current-loop rule Ts <= 0.0002 s, and no q_ref for the controller".
  std::vector<std::string> logs;
  std::string brief_report() const;
  std::string full_report() const;
};

struct FitResult {
  axis::ModelFile model;                      ///< the template with estimated values, std, ci95
  std::vector<ParameterEstimate> parameters;  ///< in structure order
  Eigen::MatrixXd correlation;                ///< of the free parameters (order of `free_names`)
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

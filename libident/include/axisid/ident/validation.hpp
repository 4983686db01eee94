/// @file
/// Validation of an axis model on a log: the model is simulated on the log's input (open loop: the
/// logged command u; closed loop: the model's own controller on the logged reference, plus a logged
/// command disturbance d) and compared with the measured channels by the metrics of
/// docs/data-formats.md ("Metrics (exact definitions)"), with residual whiteness and input-residual
/// independence tests. Every result records the criterion and the initial-state policy that
/// produced it. Definitions, conventions and measured figures: docs/validation.md. The HTML report
/// of a validation: axisid/report/validation_report.hpp (libreport).
#pragma once

#include <Eigen/Core>

#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "axisid/axis/model_file.hpp"
#include "axisid/axis/simulator.hpp"
#include "axisid/ident/dataset.hpp"
#include "axisid/ident/metrics.hpp"
#include "axisid/ident/residual_analysis.hpp"

namespace axisid::ident {

using ::axisid::to_string;

/// How the model output is produced from the log. Only simulation (the model runs on the
/// log's input alone, never corrected by the measured outputs) is implemented.
enum class ValidationCriterion {
  simulation,  ///< free-run simulation over the whole log ("simulation" in reports)
};
inline constexpr EnumNames<ValidationCriterion, 1> kValidationCriterionNames{
    "validation criterion", {{{ValidationCriterion::simulation, "simulation"}}}};
static_assert(kValidationCriterionNames.well_formed());
constexpr const auto& enum_names(ValidationCriterion) noexcept { return kValidationCriterionNames; }

/// Where the simulation starts.
enum class InitialStatePolicy {
  zero,   ///< q = 0, w = 0
  model,  ///< the model file's `initial_state`, else at rest (zero)
  log,    ///< the first sample of the log: q(0) and w(0) (w derived from q when the log has none)
  /// ValidationOptions::given_initial_state, e.g. the initial state a fit estimated for the log
  /// (validate_fitted_logs). Not a command-line choice: its name is written, never read.
  given,
};
/// "zero", "model" and "log" are read; "given" is only written (it needs a state).
inline constexpr EnumNames<InitialStatePolicy, 4> kInitialStatePolicyNames{
    "initial-state policy",
    {{{InitialStatePolicy::zero, "zero"},
      {InitialStatePolicy::model, "model"},
      {InitialStatePolicy::log, "log"},
      {InitialStatePolicy::given, "given", false}}}};
static_assert(kInitialStatePolicyNames.well_formed());
constexpr const auto& enum_names(InitialStatePolicy) noexcept { return kInitialStatePolicyNames; }

/// Which model signals are compared with the logged q and w.
enum class ModelOutputs {
  /// What the model's sensors report (default): the encoder position q_m (quantised by the
  /// controller's SensorConfig, if any) and the velocity estimate w_m (what synthetic logs
  /// record as w).
  sensor,
  /// The plant states q and w themselves.
  state,
};
inline constexpr EnumNames<ModelOutputs, 2> kModelOutputsNames{
    "model outputs", {{{ModelOutputs::sensor, "sensor"}, {ModelOutputs::state, "state"}}}};
static_assert(kModelOutputsNames.well_formed());
constexpr const auto& enum_names(ModelOutputs) noexcept { return kModelOutputsNames; }

/// The model velocity compared with a measured velocity derived from q (log without w).
enum class DerivedVelocityModel {
  /// The plant velocity w (default): the EMPS benchmark's convention (filtered measurement
  /// against the simulated velocity); reproduces the README's clean-loop figures.
  state,
  /// The model's encoder position q_m through the same filter and differences as the
  /// measurement: both sides processed alike (filter lag and attenuation cancel).
  filtered,
};
inline constexpr EnumNames<DerivedVelocityModel, 2> kDerivedVelocityModelNames{
    "derived-velocity model",
    {{{DerivedVelocityModel::state, "state"}, {DerivedVelocityModel::filtered, "filtered"}}}};
static_assert(kDerivedVelocityModelNames.well_formed());
constexpr const auto& enum_names(DerivedVelocityModel) noexcept {
  return kDerivedVelocityModelNames;
}

/// Options of validate_model(). Every field has a usable default (open loop, model initial state,
/// nothing skipped, EMPS velocity convention when the log has no w, 25 lags, exact integrator).
struct ValidationOptions {
  /// Run the model's controller on the logged reference (w_ref for velocity_pi, else q_ref) plus
  /// the logged disturbance `d` (if present) added after saturation; compare u too.
  /// Default false: replay the logged command u open loop.
  bool closed_loop = false;
  /// Initial state of the simulation. Default `model`.
  InitialStatePolicy initial_state = InitialStatePolicy::model;
  /// The state used by the policy `given` (ignored by the others). Must be finite.
  axis::InitialState given_initial_state{};
  /// Samples left out of the metrics and correlations at the start (the simulation still starts
  /// at sample 0). Default 0; the EMPS benchmark drops 50. Must be >= 0.
  Eigen::Index skip = 0;
  /// When the log has no `w` but has `q`: measured velocity = emps_velocity(q, Ts, cutoff) (zero-
  /// phase 4th-order Butterworth + central differences, EMPS convention). Default true.
  bool derive_velocity = true;
  /// Cut-off of that filter in Hz, 0 < cutoff < 0.5/Ts. Default 100 (EMPS at 1 kHz). A log whose
  /// Nyquist frequency is at or below the cut-off gets no derived velocity (a note says so).
  double velocity_cutoff_hz = 100.0;
  /// Model signals compared with the logged q and w. Default `sensor`.
  ModelOutputs outputs = ModelOutputs::sensor;
  /// Model velocity compared with a velocity derived from q. Default `state` (EMPS benchmark).
  DerivedVelocityModel derived_velocity_model = DerivedVelocityModel::state;
  /// Residual whiteness and input-residual cross-correlation tests (max_lag = M, 99 % bound).
  CorrelationOptions correlation{};
  /// Integrator and its tolerances. Default: the exact (matrix exponential) path.
  axis::SimulationOptions simulation{};

  /// Empty when usable, else what is wrong.
  std::string check() const;
};

/// One compared channel: metrics, signals and residual tests.
struct ChannelValidation {
  /// fit %, relerr %, RMSE, max |error| over samples skip..N-1; `unit` is the log's unit of the
  /// channel (or the model file's when the log gives none).
  ChannelMetrics metrics;
  Eigen::VectorXd measured;   ///< the measured signal, all N samples (derived velocity if so)
  Eigen::VectorXd simulated;  ///< the model's signal, all N samples
  /// Where `measured` comes from: "log", or "emps_velocity(q, 100 Hz)" when derived.
  std::string measured_from;
  /// Which model signal `simulated` is ("q_m", "w_m", "w", "u", "emps_velocity(q_m, 100 Hz)").
  std::string simulated_from;
  /// Autocorrelation of the residual measured - simulated (samples skip..N-1), lags 0..M.
  /// Empty when it cannot be computed (zero residual or too few samples; see `note`).
  std::optional<CorrelationResult> whiteness;
  /// Cross-correlation of the residual with `cross_input` (the logged u in open loop, the
  /// reference in closed loop), lags -M..M. Empty like `whiteness`.
  std::optional<CorrelationResult> cross;
  std::string cross_input;  ///< channel name of the input of `cross`
  std::string note;         ///< why a correlation is missing; empty otherwise
};

/// Validation of one model on one log.
struct ValidationResult {
  std::string experiment;  ///< the log's experiment name
  std::string source;      ///< the log's file
  ValidationCriterion criterion = ValidationCriterion::simulation;
  InitialStatePolicy initial_policy = InitialStatePolicy::model;  ///< the policy used
  axis::InitialState initial_state{};                             ///< the initial state it gave
  ModelOutputs outputs = ModelOutputs::sensor;
  bool closed_loop = false;
  /// The simulation input: "u" in open loop, "w_ref" or "q_ref" in closed loop.
  std::string input_name;
  Eigen::VectorXd input;              ///< its logged values
  bool disturbance = false;           ///< closed loop: the log's `d` was added after saturation
  Eigen::Index skip = 0;              ///< samples left out at the start
  double Ts = 0.0;                    ///< the log's nominal sample time, s
  Eigen::VectorXd t;                  ///< the log's time instants, s
  axis::SimulationResult simulation;  ///< all simulated trajectories
  /// Compared channels, in the order w, q, u, i (those present; u in closed loop only).
  std::vector<ChannelValidation> channels;
  /// Remarks on what was done (derived velocity, missing channels, skipped tests).
  std::vector<std::string> notes;
  /// Units of the model file (for labels when the log gives none).
  axis::Units units;

  /// The channel's validation, or nullptr when it was not compared.
  const ChannelValidation* find(std::string_view channel) const noexcept;
};

/// Simulates `model` on `log` and compares (see ValidationOptions).
/// @throws std::invalid_argument on invalid options, an invalid model, or closed-loop validation
/// of a model without controller; axisid::InputError naming the log when a needed channel is
/// missing (u in open loop, the reference in closed loop), when it has neither q nor w (nothing
/// to compare) or fewer samples than skip + 2; axisid::NumericalError when the simulation
/// diverges.
ValidationResult validate_model(const axis::ModelFile& model, const Experiment& log,
                                const ValidationOptions& options = {});

/// Validation of a fitted model on the logs it was fitted on (the fit report's "model against
/// the fitted logs"), with validate_model() per experiment of `data`, in order:
/// - closed loop (the model's controller on the logged reference, plus d) when the model has a
///   controller and the log has its reference (w_ref for velocity_pi, else q_ref), otherwise
///   open loop on the logged u; a log with neither is left out (the result names each log);
/// - starting from `initial_states[e]` (policy `given`; FitResult::initial_states), or by
///   `options.initial_state` when `initial_states` is empty.
/// The other fields of `options` apply to every log (`closed_loop` is overridden as above).
/// @throws std::invalid_argument when `initial_states` is neither empty nor one per experiment,
/// otherwise as validate_model().
std::vector<ValidationResult> validate_fitted_logs(
    const axis::ModelFile& model, const DataSet& data,
    const std::vector<axis::InitialState>& initial_states, const ValidationOptions& options = {});

}  // namespace axisid::ident

/// @file
/// Model files (docs/user-guide.md, "Model files and templates"): JSON with `structure`,
/// `parameters` (after a fit also `std`, `ci95`), `controller`, `units`, `initial_state`,
/// `provenance`; templates for fitting may give partial parameters, `fixed` and `bounds`. libaxis
/// reads and writes them so that the wrist's closed loop can load identified axes without libident.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "axisid/axis/axis_model.hpp"
#include "axisid/axis/controllers.hpp"
#include "axisid/axis/simulator.hpp"

namespace axisid::axis {

/// Units of the log signals; parameter units are derived from them (parameter_unit()).
struct Units {
  std::string u = "mA", i = "mA", w = "rad/s", q = "rad";
};

/// What a model file says about one parameter beyond its value.
struct ParameterRecord {
  bool given = false;                           ///< the file gave a value
  bool fixed = false;                           ///< listed in "fixed"
  std::optional<double> std;                    ///< standard error (after a fit)
  std::optional<std::array<double, 2>> ci95;    ///< 95 % interval (after a fit)
  std::optional<std::array<double, 2>> bounds;  ///< search bounds (templates)
};

/// An input file a fit read: its path as given and the SHA-256 (64 lower-case hexadecimal digits)
/// of the bytes parsed. `provenance.template` and every `provenance.logs[k]`.
struct InputFileRecord {
  std::string path;
  std::string sha256;
  bool operator==(const InputFileRecord&) const = default;
};

/// The weight of each residual channel (`provenance.options.weights`).
struct ChannelWeights {
  double u = 1.0, i = 1.0, w = 1.0, q = 1.0;
  bool operator==(const ChannelWeights&) const = default;
};

/// The options a fit ran with (`provenance.options`), as `axisid fit` records them. Every field
/// is optional: files from older versions lack the later ones (`global_search`, `max_iterations`,
/// `threads`, `good_fit_cost`, `dispersion_starts`), and hand-written files may hold none. The
/// names of libident's enums (global, global_search, local, initial_state) are kept as written:
/// libaxis does not know them.
struct FitOptionsRecord {
  std::optional<std::string> global;         ///< global algorithm name, e.g. "crs2"
  std::optional<std::string> global_search;  ///< when the global search runs: auto, always, never
  std::optional<std::string> local;          ///< local solver name, e.g. "lm"
  std::optional<int> global_max_evaluations, local_max_evaluations, max_iterations, multistart,
      threads, dispersion_starts;
  std::optional<double> good_fit_cost;
  std::optional<bool> staged;
  std::optional<std::string> initial_state;  ///< the initial-state policy, e.g. "model"
  std::optional<IntegratorKind> integrator;
  std::optional<std::uint64_t> seed;
  std::optional<ChannelWeights> weights;
  std::optional<std::vector<std::string>> map;  ///< the --map arguments as given (name=column)
  std::optional<std::vector<std::string>> fix;  ///< the --fix arguments as given (name=value)
  /// Keys this version does not know, each with its value's compact JSON text, written back as
  /// they were (a file from a later version keeps them through a load and save).
  std::map<std::string, std::string> other;
  bool operator==(const FitOptionsRecord&) const = default;
};

/// Where a fitted model came from (the `provenance` object): the program and its version, the
/// date, the command line, the template and every log with their SHA-256, the options. `axisid
/// fit` fills every field; older files lack `command`, and hand-written files (e.g.
/// datasets/emps/idim_ls_reference.json) hold only keys of their own, kept in `other`.
struct Provenance {
  std::optional<std::string> tool;                   ///< "axisid"
  std::optional<std::string> version;                ///< the toolkit's version, e.g. "0.1.0"
  std::optional<std::string> date;                   ///< UTC, "YYYY-MM-DDTHH:MM:SSZ"
  std::optional<std::string> command;                ///< the command line, quoted for a POSIX shell
  std::optional<InputFileRecord> template_file;      ///< key `template`
  std::optional<std::vector<InputFileRecord>> logs;  ///< in the order given
  std::optional<FitOptionsRecord> options;
  /// Other keys (e.g. `source`, `note`), each with its value's compact JSON text.
  std::map<std::string, std::string> other;
  bool operator==(const Provenance&) const = default;
};

/// Where one log's simulation started in a fit (`fit.initial_states[k]`).
struct LogInitialState {
  std::string log;  ///< the log's path as given
  InitialState state;
  bool operator==(const LogInitialState& o) const {
    return log == o.log && state.q == o.state.q && state.w == o.state.w;
  }
};

/// What a fit found (the `fit` object), as `axisid fit` records it: the costs, the evaluations,
/// the wall time, the termination, the warnings, the free parameters with their correlation
/// matrix and the initial state of every log. Every field is optional (older files lack
/// `initial_states`). A cost or correlation that is not a finite number is written as JSON
/// `null` and reads back as NaN.
struct FitRecord {
  std::optional<double> cost;          ///< final cost
  std::optional<double> initial_cost;  ///< cost at the start of the first stage
  std::optional<int> evaluations;      ///< simulations, all stages
  std::optional<double> seconds;       ///< wall time
  std::optional<bool> converged;
  /// How the last stage ended: libident's termination name (e.g. "converged"; files of the
  /// first version hold NLopt's words, e.g. "success").
  std::optional<std::string> termination;
  std::optional<std::vector<std::string>> warnings;
  std::optional<std::vector<Param>> free_parameters;           ///< the order of `correlation`
  std::optional<std::vector<LogInitialState>> initial_states;  ///< one per log, in order
  /// Correlation of the free parameters, one row per parameter (square).
  std::optional<std::vector<std::vector<double>>> correlation;
  /// Other keys, each with its value's compact JSON text.
  std::map<std::string, std::string> other;
  bool operator==(const FitRecord&) const = default;
};

struct ModelFile {
  AxisModel model;
  std::array<ParameterRecord, kParamCount> records{};
  std::optional<ControllerConfig> controller;
  Units units;
  std::optional<InitialState> initial_state;
  /// The `provenance` object (written by fit; absent in templates and hand-made models).
  std::optional<Provenance> provenance;
  /// The `fit` object (written by fit).
  std::optional<FitRecord> fit;

  ParameterRecord& record(Param p) { return records[static_cast<int>(p)]; }
  const ParameterRecord& record(Param p) const { return records[static_cast<int>(p)]; }
};

/// Parses a model file's text. With `partial` (fit templates) missing parameters keep neutral
/// defaults and are flagged as not given; otherwise every parameter of the structure is required.
/// @throws axisid::InputError naming `source`, the key (or line and column of a JSON syntax
/// error) and the problem: unknown structure names (listing the valid ones), unknown or unused
/// parameters, non-numeric or out-of-range values, bad controller settings, a malformed
/// `provenance` or `fit` field (e.g. `provenance.logs[1].sha256` not 64 hexadecimal digits).
ModelFile parse_model_file(std::string_view text, const std::string& source, bool partial = false);

/// Reads and parses a model file. @throws axisid::InputError as parse_model_file().
ModelFile load_model_file(const std::filesystem::path& path, bool partial = false);

/// Formats a model file (pretty JSON, stable key order). Parameters of the structure only; the
/// provenance and fit records' fields that have a value, and their `other` keys (a key the
/// record names is written from its field).
std::string format_model_file(const ModelFile& file);

}  // namespace axisid::axis

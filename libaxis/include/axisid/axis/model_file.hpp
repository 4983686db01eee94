/// @file
/// Model files (docs/user-guide.md, "Model files and templates"): JSON with `structure`,
/// `parameters` (after a fit also `std`, `ci95`), `controller`, `units`, `initial_state`,
/// `provenance`; templates for fitting may give partial parameters, `fixed` and `bounds`. libaxis
/// reads and writes them so that the wrist's closed loop can load identified axes without libident.
#pragma once

#include <array>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>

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
  bool given = false;                          ///< the file gave a value
  bool fixed = false;                          ///< listed in "fixed"
  std::optional<double> std;                   ///< standard error (after a fit)
  std::optional<std::array<double, 2>> ci95;   ///< 95 % interval (after a fit)
  std::optional<std::array<double, 2>> bounds; ///< search bounds (templates)
};

struct ModelFile {
  AxisModel model;
  std::array<ParameterRecord, kParamCount> records{};
  std::optional<ControllerConfig> controller;
  Units units;
  std::optional<InitialState> initial_state;
  /// Free-form JSON object text kept as is (tool version, input files with SHA-256, options,
  /// date); empty when absent.
  std::string provenance_json;
  /// Free-form JSON object text of fit results (cost, metrics, correlations); empty when absent.
  std::string fit_json;

  ParameterRecord& record(Param p) { return records[static_cast<int>(p)]; }
  const ParameterRecord& record(Param p) const { return records[static_cast<int>(p)]; }
};

/// Parses a model file's text. With `partial` (fit templates) missing parameters keep neutral
/// defaults and are flagged as not given; otherwise every parameter of the structure is required.
/// @throws axisid::InputError naming `source`, the key (or line and column of a JSON syntax
/// error) and the problem: unknown structure names (listing the valid ones), unknown or unused
/// parameters, non-numeric or out-of-range values, bad controller settings.
ModelFile parse_model_file(std::string_view text, const std::string& source, bool partial = false);

/// Reads and parses a model file. @throws axisid::InputError as parse_model_file().
ModelFile load_model_file(const std::filesystem::path& path, bool partial = false);

/// Formats a model file (pretty JSON, stable key order). Parameters of the structure only.
std::string format_model_file(const ModelFile& file);

}  // namespace axisid::axis

// The options by which `axisid validate` and `axisid compare` replay models on logs, bound to
// the command line once for both (docs/validation.md): the logs and their column map, open or
// closed loop, the initial state, the integrator, the compared signals and the derived velocity.
#pragma once

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <string>
#include <string_view>
#include <vector>

#include "axisid/axis/model_file.hpp"
#include "axisid/axis/simulator.hpp"
#include "axisid/ident/log_io.hpp"
#include "axisid/ident/validation.hpp"

namespace axisid::app {

struct ReplayOptions {
  std::vector<std::string> logs, map;
  axis::IntegratorKind integrator = axis::IntegratorKind::exact;
  ident::InitialStatePolicy initial = ident::InitialStatePolicy::model;
  ident::ModelOutputs outputs = ident::ModelOutputs::sensor;
  ident::DerivedVelocityModel derived = ident::DerivedVelocityModel::state;
  bool closed_loop = false, no_derived_velocity = false;
  long skip = 0;
  double velocity_cutoff = 100.0;
};

/// Adds --log, --map, --closed-loop, --initial-state, --skip, --integrator, --outputs,
/// --derived-velocity-model, --velocity-cutoff and --no-derived-velocity to `c`; `whose` names
/// the replayed model in the help ("the model's", "each model's").
void add_replay_options(CLI::App* c, ReplayOptions& o, std::string_view whose);

/// The library's validation options from the command line's (not yet checked: a command sets its
/// own fields, then calls check()).
ident::ValidationOptions validation_options(const ReplayOptions& o);

/// The log reader's options: the parsed --map (UsageError naming --map when it is malformed).
ident::LogReadOptions log_read_options(const ReplayOptions& o);

/// With --closed-loop the model file must hold a controller (InputError naming its key).
void check_replay_controller(const axis::ModelFile& mf, const std::string& path, bool closed_loop);

/// A number for --json, null when it is not finite.
nlohmann::json number_or_null(double v);

}  // namespace axisid::app

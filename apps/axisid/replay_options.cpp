#include "replay_options.hpp"

#include <fmt/format.h>

#include <cmath>
#include <stdexcept>

#include "app_support.hpp"
#include "axisid/axis/errors.hpp"

namespace axisid::app {

void add_replay_options(CLI::App* c, ReplayOptions& o, std::string_view whose) {
  // Input files are not checked by the parser: a missing one is bad data, refused by its reader
  // with exit 1 like every other input option (docs/reliability.md).
  c->add_option("--log", o.logs, "Log (CSV or .mat); repeat for several logs")->required();
  c->add_option("--map", o.map, "Column mapping name=column (e.g. u=vir,q=qm,q_ref=qg,d=pulses_N)");
  c->add_flag("--closed-loop", o.closed_loop,
              fmt::format("Run {} controller on the logged reference (w_ref for velocity_pi, "
                          "else q_ref), adding a logged disturbance d after saturation; compares "
                          "u too",
                          whose));
  add_enum_option(c, "--initial-state", o.initial,
                  "Start of each simulation: the model file's initial_state, else rest (model), "
                  "the first sample of q and w (log), or rest (zero)");
  c->add_option("--skip", o.skip, "Samples left out of the metrics at the start (EMPS: 50)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  add_enum_option(c, "--integrator", o.integrator, "Integrator of the simulations");
  add_enum_option(c, "--outputs", o.outputs,
                  "Model signals compared with the logged q and w: the encoder q_m and velocity "
                  "estimate w_m (sensor) or the plant's q and w (state)");
  add_enum_option(c, "--derived-velocity-model", o.derived,
                  "Model velocity against a velocity derived from q: the simulated velocity "
                  "(state, the EMPS benchmark's) or the model's q through the same filter "
                  "(filtered)");
  c->add_option("--velocity-cutoff", o.velocity_cutoff,
                "Cut-off (Hz) of the zero-phase Butterworth that derives w from q when the log "
                "has no w (EMPS: 100)")
      ->capture_default_str();
  c->add_flag("--no-derived-velocity", o.no_derived_velocity,
              "Do not derive w from q when the log has no w");
}

ident::ValidationOptions validation_options(const ReplayOptions& o) {
  ident::ValidationOptions vo;
  vo.simulation.integrator = o.integrator;
  vo.initial_state = o.initial;
  vo.outputs = o.outputs;
  vo.derived_velocity_model = o.derived;
  vo.closed_loop = o.closed_loop;
  vo.skip = o.skip;
  vo.derive_velocity = !o.no_derived_velocity;
  vo.velocity_cutoff_hz = o.velocity_cutoff;
  return vo;
}

ident::LogReadOptions log_read_options(const ReplayOptions& o) {
  ident::LogReadOptions ro;
  try {
    ro.column_map = ident::parse_column_map(o.map);
  } catch (const std::invalid_argument& e) {
    throw UsageError(fmt::format("--map: {}", e.what()));
  }
  return ro;
}

void check_replay_controller(const axis::ModelFile& mf, const std::string& path, bool closed_loop) {
  if (closed_loop && (!mf.controller || mf.controller->type == axis::ControllerType::none)) {
    throw InputError(path, "key 'controller'",
                     "--closed-loop needs a controller in the model file");
  }
}

nlohmann::json number_or_null(double v) {
  return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
}

}  // namespace axisid::app

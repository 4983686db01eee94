// axisid generate: synthetic identification logs from a model file (see docs/datasets.md).
#include <chrono>
#include <memory>

#include <fmt/format.h>

#include "app_support.hpp"
#include "axisid/axis/model_file.hpp"
#include "axisid/ident/log_io.hpp"
#include "axisid/ident/synthetic.hpp"

namespace axisid::app {
namespace {

struct GenerateCmd {
  std::string model, out;
  ident::GenerateOptions gen;
  bool force = false, json = false;
};

int run_generate(GenerateCmd& o) {
  const auto t0 = std::chrono::steady_clock::now();
  if (auto msg = o.gen.check(); !msg.empty()) throw UsageError(msg);
  check_output_file(o.out, o.force);
  const auto mf = axis::load_model_file(o.model);
  ident::Experiment e = ident::generate_log(mf, o.gen);
  e.set_metadata("model", o.model);
  // Every setting the numbers depend on, so that the recorded command makes the same log (the
  // values used, defaults resolved: generate_log records them).
  std::string command = fmt::format(
      "axisid generate --model {} --kind {} --duration {} --rate {} --amplitude {} "
      "--step-period {} --noise-i {} --noise-w {} --seed {}",
      o.model, to_string(o.gen.kind), o.gen.duration, tidy(1.0 / e.Ts()),
      *e.find_metadata("amplitude"), *e.find_metadata("step_period"), o.gen.noise_i, o.gen.noise_w,
      o.gen.seed);
  if (o.gen.kind == ident::Excitation::chirp) {
    command += fmt::format(" --chirp-f0 {} --chirp-f1 {}", o.gen.chirp_f0, o.gen.chirp_f1);
  }
  if (o.gen.simulation.integrator != axis::IntegratorKind::exact) {
    command += fmt::format(" --integrator {}", to_string(o.gen.simulation.integrator));
  }
  e.set_metadata("command", command);
  ident::write_log_csv(o.out, e, o.force);
  if (o.json) {
    print_json({{"out", o.out},
                {"samples", e.size()},
                {"sample_time", e.Ts()},
                {"channels", e.channel_names()},
                {"seconds", seconds_since(t0)}});
  } else {
    fmt::print(stderr, "axisid generate: {} samples at {} Hz ({}) -> {}\n", e.size(),
               tidy(1.0 / e.Ts()), to_string(o.gen.kind), o.out);
  }
  return 0;
}

}  // namespace

void add_generate(CLI::App& app) {
  auto o = std::make_shared<GenerateCmd>();
  auto* c = app.add_subcommand("generate", "Generate a synthetic identification log from a model");
  c->add_option("--model", o->model, "Model file (JSON); closed-loop kinds use its controller")
      ->required();
  c->add_option("--out", o->out, "Output CSV log")->required();
  add_enum_option(c, "--kind", o->gen.kind,
                  "Excitation (current_steps: open loop at 10 kHz; the others closed loop when the "
                  "model has a controller)");
  c->add_option("--duration", o->gen.duration, "Length in s");
  c->add_option("--rate", o->gen.rate_hz,
                "Sample rate in Hz (default: 10 kHz for current_steps, "
                "else the controller's 1/Ts)");
  c->add_option("--amplitude", o->gen.amplitude, "Reference or command amplitude (0: default)");
  c->add_option("--step-period", o->gen.step_period, "Step / PRBS hold length in s (0: default)");
  c->add_option("--chirp-f0", o->gen.chirp_f0, "Chirp start frequency in Hz");
  c->add_option("--chirp-f1", o->gen.chirp_f1, "Chirp end frequency in Hz");
  c->add_option("--noise-i", o->gen.noise_i, "Standard deviation of the current noise");
  c->add_option("--noise-w", o->gen.noise_w, "Standard deviation of the velocity noise");
  c->add_option("--seed", o->gen.seed, "Random seed")->check(whole_number());
  add_enum_option(c, "--integrator", o->gen.simulation.integrator, "Integrator");
  c->add_flag("--force", o->force, "Overwrite an existing output");
  c->add_flag("--json", o->json, "Print a JSON summary on stdout");
  c->callback([o] { run_generate(*o); });
}

}  // namespace axisid::app

// axisid validate: simulates a model on one or more logs (open loop on the logged u, or closed
// loop with the model's controller on the logged reference) and reports fit %, relerr %, RMSE,
// max |error| per channel, residual whiteness and input-residual cross-correlation; optionally
// an HTML report with figures. Conventions: docs/validation.md.
#include <chrono>
#include <cmath>
#include <memory>

#include <fmt/format.h>

#include "app_support.hpp"
#include "axisid/axis/errors.hpp"
#include "axisid/axis/model_file.hpp"
#include "axisid/axis/simulator.hpp"
#include "axisid/ident/compare.hpp"
#include "axisid/ident/log_io.hpp"
#include "axisid/ident/validation.hpp"
#include "axisid/report/validation_report.hpp"
#include "replay_options.hpp"

namespace axisid::app {
namespace {

struct ValidateOptions {
  std::string model, report;
  ReplayOptions replay;
  std::vector<std::string> out;
  bool force = false, json = false;
  int max_lag = 25;
};

nlohmann::json correlation_json(const std::optional<ident::CorrelationResult>& c,
                                const std::string& note) {
  if (!c) return {{"computed", false}, {"note", note}};
  return {{"computed", true},
          {"passed", c->passed},
          {"bound", c->bound},
          {"lags_tested", c->lags_tested},
          {"lags_outside", c->lags_outside},
          {"fraction_outside", c->fraction_outside},
          {"peak_lag", c->peak_lag},
          {"peak_value", number_or_null(c->peak_value)}};
}

nlohmann::json result_json(const ident::ValidationResult& r, const std::string& path) {
  nlohmann::json fit = nlohmann::json::object(), rel = nlohmann::json::object(),
                 rms = nlohmann::json::object(), mx = nlohmann::json::object(),
                 white = nlohmann::json::object(), cross = nlohmann::json::object(),
                 units = nlohmann::json::object(), from = nlohmann::json::object();
  for (const auto& c : r.channels) {
    const auto& m = c.metrics;
    fit[m.channel] = number_or_null(m.fit_percent);
    rel[m.channel] = number_or_null(m.relerr_percent);
    rms[m.channel] = number_or_null(m.rmse);
    mx[m.channel] = number_or_null(m.max_abs_error);
    units[m.channel] = m.unit;
    from[m.channel] = {{"measured", c.measured_from}, {"model", c.simulated_from}};
    white[m.channel] = correlation_json(c.whiteness, c.note);
    auto x = correlation_json(c.cross, c.note);
    x["input"] = c.cross_input;
    cross[m.channel] = std::move(x);
  }
  return {{"log", path},
          {"experiment", r.experiment},
          {"samples", r.t.size()},
          {"samples_compared", r.t.size() - r.skip},
          {"skip", r.skip},
          {"criterion", std::string(to_string(r.criterion))},
          {"initial_state",
           {{"policy", std::string(to_string(r.initial_policy))},
            {"q", r.initial_state.q},
            {"w", r.initial_state.w}}},
          {"closed_loop", r.closed_loop},
          {"input", r.input_name},
          {"disturbance", r.disturbance},
          {"model_outputs", std::string(to_string(r.outputs))},
          {"fit_percent", fit},
          {"relerr_percent", rel},
          {"rmse", rms},
          {"max_abs_error", mx},
          {"units", units},
          {"signals", from},
          {"whiteness", white},
          {"cross_correlation", cross},
          {"notes", r.notes}};
}

std::string verdict(const std::optional<ident::CorrelationResult>& c) {
  if (!c) return "-";
  return fmt::format("{} {:.0f}%", c->passed ? "pass" : "FAIL", 100.0 * c->fraction_outside);
}

void print_table(const ident::ValidationResult& r, const std::string& path) {
  fmt::print(
      "{}: {} samples, {}, model outputs {}, criterion {}, initial state {} (q0 = {:g}, "
      "w0 = {:g}), skip {}\n",
      path, r.t.size(),
      r.closed_loop ? fmt::format("closed loop on {}{}", r.input_name, r.disturbance ? " + d" : "")
                    : std::string("open loop on u"),
      to_string(r.outputs), to_string(r.criterion), to_string(r.initial_policy), r.initial_state.q,
      r.initial_state.w, r.skip);
  fmt::print("  {:<3} {:>10} {:>12} {:>12} {:>12} {:<8}  {:>10} {:>10}\n", "ch", "fit %",
             "relerr %", "RMSE", "max |err|", "unit", "white", "cross");
  for (const auto& c : r.channels) {
    const auto& m = c.metrics;
    fmt::print("  {:<3} {:>10.3f} {:>12.5g} {:>12.5g} {:>12.5g} {:<8}  {:>10} {:>10}\n", m.channel,
               m.fit_percent, m.relerr_percent, m.rmse, m.max_abs_error, m.unit,
               verdict(c.whiteness), verdict(c.cross));
  }
  for (const auto& n : r.notes) fmt::print("  note: {}\n", n);
}

int run_validate(const ValidateOptions& o) {
  using namespace axisid::axis;
  const auto t_start = std::chrono::steady_clock::now();
  const ReplayOptions& rp = o.replay;
  ident::ValidationOptions vo = validation_options(rp);
  vo.correlation.max_lag = o.max_lag;
  if (const std::string why = vo.check(); !why.empty()) throw UsageError(why);
  const ident::LogReadOptions ro = log_read_options(rp);
  // The outputs (report, per-sample files) are checked before any work and committed together
  // at the end (docs/reliability.md, "Outputs").
  OutputSet outputs(o.force);
  check_outputs(outputs, o.out, rp.logs.size(), o.report);

  const ModelFile mf = load_model_file(o.model);
  check_replay_controller(mf, o.model, rp.closed_loop);
  std::vector<ident::ValidationResult> results;
  std::vector<ident::Experiment> per_sample;  // with --out: model, measured, residual columns
  for (const auto& path : rp.logs) {
    const ident::Experiment log = ident::read_log(path, ro);
    results.push_back(ident::validate_model(mf, log, vo));
    if (!o.out.empty())
      per_sample.push_back(ident::per_sample_log(log, {results.back()}, {o.model}));
  }
  std::string index;
  if (!o.report.empty()) {
    report::ValidationReportOptions rep;
    rep.model_label = o.model;
    rep.overwrite = true;  // the staging folder
    report::write_validation_report(outputs.add_folder(o.report), results, rep);
    index = (std::filesystem::path(o.report) / "index.html").string();
  }
  for (std::size_t k = 0; k < per_sample.size(); ++k) {
    outputs.add_file(o.out[k], ident::format_log_csv(per_sample[k]));
  }
  outputs.commit();
  const double secs = seconds_since(t_start);
  if (o.json) {
    // Top-level metrics are those of the first log; "logs" lists every log's.
    nlohmann::json j = result_json(results.front(), rp.logs.front());
    nlohmann::json all = nlohmann::json::array();
    for (std::size_t k = 0; k < results.size(); ++k)
      all.push_back(result_json(results[k], rp.logs[k]));
    j["logs"] = std::move(all);
    j["model"] = o.model;
    j["integrator"] = std::string(to_string(vo.simulation.integrator));
    j["seconds"] = secs;
    if (!index.empty()) j["report"] = index;
    if (!o.out.empty()) j["out"] = o.out;
    print_json(j);
  } else {
    for (std::size_t k = 0; k < results.size(); ++k) print_table(results[k], rp.logs[k]);
    if (!index.empty()) fmt::print("report: {}\n", index);
    for (const auto& p : o.out) fmt::print("per-sample output: {}\n", p);
    fmt::print(stderr, "axisid validate: {} log(s), {} integrator, {:.3f} s\n", results.size(),
               to_string(vo.simulation.integrator), secs);
  }
  return 0;
}

}  // namespace

void add_validate(CLI::App& app) {
  auto o = std::make_shared<ValidateOptions>();
  auto* c = app.add_subcommand(
      "validate",
      "Validate a model on logs: simulation (open loop on u, or --closed-loop with the model's "
      "controller on the logged reference), fit %, relerr %, RMSE, max |error| per channel, "
      "residual whiteness and cross-correlation; --report writes an HTML page with figures");
  c->add_option("--model", o->model, "Model file (JSON)")->required();
  add_replay_options(c, o->replay, "the model's");
  c->add_option("--max-lag", o->max_lag, "Lags of the residual tests (default 25)");
  c->add_option("--report", o->report, "Folder for index.html and the figures (SVG and PNG)");
  c->add_option("--out", o->out,
                "Per-sample CSV, one per --log in order: t, inputs, ch, ch_model, ch_residual "
                "(measured - model) per compared channel, with units (docs/data-formats.md)");
  c->add_flag("--force", o->force, "Overwrite existing outputs");
  c->add_flag("--json", o->json,
              "Print one JSON object: fit_percent, relerr_percent, rmse, max_abs_error by "
              "channel for the first log, and \"logs\" with every log's");
  c->callback([o] { run_validate(*o); });
}

}  // namespace axisid::app

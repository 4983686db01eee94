// axisid compare: several models on the same logs (MATLAB's compare(z, m1, m2, ...)): one table
// with the parameter count, AIC, BIC and FPE per model and fit %, relerr %, RMSE per log and
// channel; --report draws every model over the measured trace, --out writes per-sample CSV.
// Conventions: docs/validation.md, "Comparing models".
#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>

#include <fmt/format.h>

#include "app_support.hpp"
#include "axisid/axis/errors.hpp"
#include "axisid/axis/model_file.hpp"
#include "axisid/ident/compare.hpp"
#include "axisid/ident/log_io.hpp"
#include "axisid/report/compare_report.hpp"
#include "replay_options.hpp"

namespace axisid::app {
namespace {

struct CompareOptions {
  std::string report;
  std::vector<std::string> models, out;
  ReplayOptions replay;
  bool force = false, json = false;
};

// Ranks (1 = lowest) of the AIC values, ties sharing the better rank.
std::vector<int> ranks(const std::vector<ident::InformationCriteria>& c) {
  std::vector<int> r(c.size(), 1);
  for (std::size_t a = 0; a < c.size(); ++a) {
    for (std::size_t b = 0; b < c.size(); ++b) {
      if (c[b].aic < c[a].aic) ++r[a];
    }
  }
  return r;
}

int run_compare(const CompareOptions& o) {
  using namespace axisid::axis;
  const auto t_start = std::chrono::steady_clock::now();
  const ReplayOptions& rp = o.replay;
  const ident::ValidationOptions vo = validation_options(rp);
  if (const std::string why = vo.check(); !why.empty()) throw UsageError(why);
  if (o.models.size() < 2) throw UsageError("--model: compare needs at least two models");
  const ident::LogReadOptions ro = log_read_options(rp);
  // The outputs (report, per-sample files) are checked before any work and committed together
  // at the end (docs/reliability.md, "Outputs").
  OutputSet outputs(o.force);
  check_outputs(outputs, o.out, rp.logs.size(), o.report);

  std::vector<ident::ComparedModel> models;
  for (const auto& path : o.models) {
    const ModelFile mf = load_model_file(path);
    check_replay_controller(mf, path, rp.closed_loop);
    for (const auto& m : models) {
      if (m.label == path) throw UsageError(fmt::format("--model '{}' is given twice", path));
    }
    models.push_back({path, mf});
  }
  ident::DataSet data;
  for (const auto& path : rp.logs) data.experiments.push_back(ident::read_log(path, ro));
  const ident::ModelComparison cmp = ident::compare_models(models, data, vo);

  std::string index;
  if (!o.report.empty()) {
    report::ValidationReportOptions rep;
    rep.title = "axisid model comparison";
    rep.overwrite = true;  // the staging folder
    report::write_comparison_report(outputs.add_folder(o.report), cmp, rep);
    index = (std::filesystem::path(o.report) / "index.html").string();
  }
  for (std::size_t l = 0; l < o.out.size(); ++l) {
    std::vector<ident::ValidationResult> per_model;
    for (const auto& r : cmp.results) per_model.push_back(r[l]);
    outputs.add_file(o.out[l], ident::format_log_csv(ident::per_sample_log(data.experiments[l],
                                                                           per_model, o.models)));
  }
  outputs.commit();
  const double secs = seconds_since(t_start);
  const auto rank = ranks(cmp.criteria);
  if (o.json) {
    nlohmann::json jm = nlohmann::json::array();
    for (std::size_t m = 0; m < models.size(); ++m) {
      const auto& ic = cmp.criteria[m];
      nlohmann::json per_log = nlohmann::json::array();
      for (std::size_t l = 0; l < rp.logs.size(); ++l) {
        nlohmann::json fit = nlohmann::json::object(), rel = fit, rms = fit;
        for (const auto& ch : cmp.channels[l]) {
          const auto& mt = cmp.results[m][l].find(ch)->metrics;
          fit[ch] = number_or_null(mt.fit_percent);
          rel[ch] = number_or_null(mt.relerr_percent);
          rms[ch] = number_or_null(mt.rmse);
        }
        per_log.push_back(
            {{"log", rp.logs[l]}, {"fit_percent", fit}, {"relerr_percent", rel}, {"rmse", rms}});
      }
      jm.push_back({{"model", o.models[m]},
                    {"parameters", cmp.parameter_counts[m]},
                    {"residuals", ic.samples},
                    {"aic", number_or_null(ic.aic)},
                    {"bic", number_or_null(ic.bic)},
                    {"fpe", number_or_null(ic.fpe)},
                    {"rank_aic", rank[m]},
                    {"logs", per_log}});
    }
    nlohmann::json j = {{"models", jm},
                        {"closed_loop", rp.closed_loop},
                        {"skip", rp.skip},
                        {"criterion", "simulation"},
                        {"integrator", std::string(to_string(vo.simulation.integrator))},
                        {"seconds", secs}};
    nlohmann::json units = nlohmann::json::array();
    for (std::size_t l = 0; l < rp.logs.size(); ++l) {
      nlohmann::json u = nlohmann::json::object();
      for (const auto& ch : cmp.channels[l]) u[ch] = cmp.results[0][l].find(ch)->metrics.unit;
      units.push_back(u);
    }
    j["units"] = units;
    if (!index.empty()) j["report"] = index;
    if (!o.out.empty()) j["out"] = o.out;
    print_json(j);
  } else {
    const auto& r0 = cmp.results.front().front();
    fmt::print("{} models on {} log(s), {}, criterion simulation, skip {}\n", models.size(),
               rp.logs.size(),
               r0.closed_loop
                   ? fmt::format("closed loop on {}{}", r0.input_name, r0.disturbance ? " + d" : "")
                   : std::string("open loop on u"),
               rp.skip);
    std::size_t wl = 5;
    for (const auto& m : o.models) wl = std::max(wl, m.size());
    fmt::print("  {:<2} {:<{}} {:>6} {:>10} {:>14} {:>14} {:>11}  {}\n", "#", "model", wl, "params",
               "residuals", "AIC", "BIC", "FPE", "rank (AIC)");
    for (std::size_t m = 0; m < models.size(); ++m) {
      const auto& ic = cmp.criteria[m];
      fmt::print("  {:<2} {:<{}} {:>6} {:>10} {:>14.1f} {:>14.1f} {:>11.4g}  {}\n", m + 1,
                 o.models[m], wl, cmp.parameter_counts[m], ic.samples, ic.aic, ic.bic, ic.fpe,
                 rank[m]);
    }
    for (std::size_t l = 0; l < rp.logs.size(); ++l) {
      fmt::print("{}: {} samples\n", rp.logs[l], data.experiments[l].size());
      fmt::print("  {:<3} {:<2} {:>10} {:>12} {:>12}  {}\n", "ch", "#", "fit %", "relerr %", "RMSE",
                 "unit");
      for (const auto& ch : cmp.channels[l]) {
        for (std::size_t m = 0; m < models.size(); ++m) {
          const auto& mt = cmp.results[m][l].find(ch)->metrics;
          fmt::print("  {:<3} {:<2} {:>10.3f} {:>12.4g} {:>12.4g}  {}\n", ch, m + 1, mt.fit_percent,
                     mt.relerr_percent, mt.rmse, mt.unit);
        }
      }
    }
    if (!index.empty()) fmt::print("report: {}\n", index);
    for (const auto& p : o.out) fmt::print("per-sample output: {}\n", p);
    fmt::print(stderr, "axisid compare: {} models, {} log(s), {:.3f} s\n", models.size(),
               rp.logs.size(), secs);
  }
  return 0;
}

}  // namespace

void add_compare(CLI::App& app) {
  auto o = std::make_shared<CompareOptions>();
  auto* c = app.add_subcommand(
      "compare",
      "Compare several models on the same logs (open loop on u, or --closed-loop): fit %, "
      "relerr %, RMSE per channel, parameter count, AIC, BIC, FPE; --report draws every model "
      "over the measured traces, --out writes model, measured and residual columns per sample");
  c->add_option("--model", o->models, "Model file (JSON); repeat: --model A.json --model B.json")
      ->required();
  add_replay_options(c, o->replay, "each model's");
  c->add_option("--report", o->report, "Folder for index.html and the figures (SVG and PNG)");
  c->add_option("--out", o->out,
                "Per-sample CSV, one per --log in order: t, inputs, ch, ch_model<k>, "
                "ch_residual<k> (docs/data-formats.md)");
  c->add_flag("--force", o->force, "Overwrite existing outputs");
  c->add_flag("--json", o->json,
              "Print one JSON object: per model parameters, aic, bic, fpe, rank_aic and per log "
              "fit_percent, relerr_percent, rmse by channel");
  c->callback([o] { run_compare(*o); });
}

}  // namespace axisid::app

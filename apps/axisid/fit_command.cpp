// axisid fit: estimates a model's parameters from one or more logs (docs/identification.md).
#include <algorithm>
#include <chrono>
#include <ctime>
#include <filesystem>
#include <memory>
#include <optional>
#include <stdexcept>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "app_support.hpp"
#include "axisid/axis/errors.hpp"
#include "axisid/axis/file_io.hpp"
#include "axisid/axis/model_file.hpp"
#include "axisid/ident/fit.hpp"
#include "axisid/ident/log_io.hpp"
#include "axisid/ident/version.hpp"
#include "fit_report.hpp"

namespace axisid::app {
namespace {

struct FitCmd {
  std::string tmpl, out, report, truth;
  std::vector<std::string> logs, map, fix;
  ident::FitOptions fit;
  bool force = false, json = false, quiet = false, no_stages = false;
};

std::string utc_now() {
  const std::time_t t = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
  return buf;
}

/// The --json summary's initial states, as the model file's fit record holds them.
nlohmann::json initial_states_json(const std::vector<axis::LogInitialState>& states) {
  nlohmann::json a = nlohmann::json::array();
  for (const auto& e : states) a.push_back({{"log", e.log}, {"q", e.state.q}, {"w", e.state.w}});
  return a;
}

int run_fit(FitCmd& o) {
  using nlohmann::json;
  o.fit.staged = !o.no_stages;
  if (auto msg = o.fit.check(); !msg.empty()) throw UsageError(msg);
  // The outputs (model, report) are checked before the fit, which can take minutes, and
  // committed together at the end (docs/reliability.md, "Outputs").
  OutputSet outputs(o.force);
  outputs.check_file(o.out);
  if (!o.report.empty()) outputs.check_folder(o.report);
  // The template and the logs are read once; their hashes are of the bytes parsed.
  const std::string tmpl_bytes = read_input(o.tmpl, limits::json_bytes);
  axis::ModelFile tmpl = axis::parse_model_file(tmpl_bytes, o.tmpl, /*partial=*/true);
  if (auto msg = tmpl.model.check(); !msg.empty()) throw InputError(o.tmpl, "parameters", msg);
  // --truth: a known model (synthetic round trip), read before the fit.
  std::optional<axis::ModelFile> truth;
  if (!o.truth.empty()) {
    truth = axis::load_model_file(o.truth);
    if (!(truth->model.structure() == tmpl.model.structure())) {
      throw InputError(o.truth, "key 'structure'", "--truth must have the template's structure");
    }
  }
  std::vector<std::string> fixed_names;
  for (const auto& item : o.fix) {
    const auto eq = item.find('=');
    if (eq == std::string::npos)
      throw UsageError(fmt::format("--fix '{}': expected name=value", item));
    const std::string name = item.substr(0, eq);
    const auto p = axis::parse_parameter(name);
    if (!p) {
      throw UsageError(fmt::format("--fix: unknown parameter '{}' (valid: {})", name,
                                   axis::parameter_names_list()));
    }
    if (std::find(fixed_names.begin(), fixed_names.end(), name) != fixed_names.end()) {
      throw UsageError(fmt::format("--fix: parameter '{}' given twice", name));
    }
    fixed_names.push_back(name);
    const auto v = parse_numbers(item.substr(eq + 1), "--fix " + name, 1);
    tmpl.model.set(*p, v[0]);
    tmpl.record(*p).fixed = true;
    tmpl.record(*p).given = true;
    if (auto msg = tmpl.model.check(); !msg.empty()) throw UsageError("--fix " + item + ": " + msg);
  }

  ident::LogReadOptions ro;
  try {
    ro.column_map = ident::parse_column_map(o.map);
  } catch (const std::invalid_argument& e) {
    throw UsageError(fmt::format("--map: {}", e.what()));
  }
  std::vector<std::filesystem::path> paths(o.logs.begin(), o.logs.end());
  std::vector<std::string> log_hashes;
  const ident::DataSet data = ident::read_logs(paths, ro, &log_hashes);
  if (!o.quiet) {
    o.fit.progress = [](std::string_view msg) { fmt::print(stderr, "axisid fit: {}\n", msg); };
  }
  const ident::FitResult r = ident::fit(tmpl, data, o.fit);

  axis::ModelFile out = r.model;
  axis::Provenance prov;
  prov.tool = "axisid";
  prov.version = axisid::version();
  prov.date = utc_now();
  prov.command = command_line();
  prov.template_file = axis::InputFileRecord{o.tmpl, sha256_hex(tmpl_bytes)};
  prov.logs.emplace();
  for (std::size_t k = 0; k < o.logs.size(); ++k) prov.logs->push_back({o.logs[k], log_hashes[k]});
  axis::FitOptionsRecord& opt = prov.options.emplace();
  opt.global = std::string(to_string(o.fit.global));
  opt.global_search = std::string(to_string(o.fit.global_policy));
  opt.local = std::string(to_string(o.fit.local));
  opt.global_max_evaluations = o.fit.global_max_evaluations;
  opt.local_max_evaluations = o.fit.local_max_evaluations;
  opt.max_iterations = o.fit.max_iterations;
  opt.multistart = o.fit.multistart;
  opt.threads = o.fit.threads;
  opt.good_fit_cost = o.fit.good_fit_cost;
  opt.dispersion_starts = o.fit.dispersion_starts;
  opt.staged = o.fit.staged;
  opt.initial_state = std::string(to_string(o.fit.initial_state));
  opt.integrator = o.fit.integrator;
  opt.seed = o.fit.seed;
  opt.weights =
      axis::ChannelWeights{o.fit.weight_u, o.fit.weight_i, o.fit.weight_w, o.fit.weight_q};
  opt.map = o.map;
  opt.fix = o.fix;
  out.provenance = std::move(prov);

  axis::FitRecord& rec = out.fit.emplace();
  rec.cost = r.summary.final_cost;
  rec.initial_cost = r.summary.initial_cost;
  rec.evaluations = r.summary.evaluations;
  rec.seconds = r.summary.seconds;
  rec.converged = r.summary.converged;
  rec.termination = std::string(ident::to_string(r.summary.termination));
  rec.warnings = r.summary.warnings;
  rec.free_parameters.emplace();
  for (const auto& name : r.free_names) {
    const auto p = axis::parse_parameter(name);
    if (!p) throw std::logic_error("fit: free parameter '" + name + "' is not a parameter name");
    rec.free_parameters->push_back(*p);
  }
  // Where each log's simulation started (estimated with --initial-state estimate).
  rec.initial_states.emplace();
  for (std::size_t e = 0; e < r.initial_states.size(); ++e) {
    rec.initial_states->push_back({o.logs.at(e), r.initial_states[e]});
  }
  auto& corr = rec.correlation.emplace();
  for (Eigen::Index a = 0; a < r.correlation.rows(); ++a) {
    auto& row = corr.emplace_back();
    for (Eigen::Index b = 0; b < r.correlation.cols(); ++b) row.push_back(r.correlation(a, b));
  }
  outputs.add_file(o.out, axis::format_model_file(out));
  if (!o.report.empty()) {
    write_fit_report(outputs.add_folder(o.report), out, o.out, r, data, /*overwrite=*/true);
  }
  outputs.commit();

  if (o.json) {
    json params = json::object(), stds = json::object(), stat = json::object(),
         num = json::object(), errs = json::object();
    for (const auto& p : r.parameters) {
      params[p.name] = p.value;
      stds[p.name] = p.std_error;
      stat[p.name] = p.std_statistical;
      num[p.name] = p.std_numerical;
      if (truth) errs[p.name] = p.value - truth->model[p.id];
    }
    print_json({{"parameters", params},
                {"std", stds},
                {"std_statistical", stat},
                {"std_numerical", num},
                {"cost", r.summary.final_cost},
                {"seconds", r.summary.seconds},
                {"evaluations", r.summary.evaluations},
                {"converged", r.summary.converged},
                {"warnings", r.summary.warnings},
                {"initial_states", initial_states_json(*rec.initial_states)},
                {"out", o.out},
                {"truth_error", truth ? errs : json(nullptr)}});
  } else {
    fmt::print("{}", r.summary.full_report());
    fmt::print("{:<8} {:>14} {:>11} {:>11} {:>11} {:>28}  {}\n", "param", "value", "std",
               "(statist.", "numeric.)", "95 % interval", "unit");
    for (const auto& p : r.parameters) {
      fmt::print("{:<8} {:>14.7g} {:>11.4g} {:>11.4g} {:>11.4g} [{:>12.6g}, {:>12.6g}]  {}{}\n",
                 p.name, p.value, p.std_error, p.std_statistical, p.std_numerical, p.ci_low,
                 p.ci_high, p.unit, p.fixed ? " (fixed)" : "");
    }
    if (truth) {
      fmt::print("against --truth {}:\n{:<8} {:>14} {:>14} {:>12} {:>10}\n", o.truth, "param",
                 "estimate", "truth", "error", "error/std");
      for (const auto& p : r.parameters) {
        const double tv = truth->model[p.id], err = p.value - tv;
        fmt::print("{:<8} {:>14.7g} {:>14.7g} {:>12.4g} {:>10}\n", p.name, p.value, tv, err,
                   p.std_error > 0 ? fmt::format("{:.2f}", err / p.std_error) : "-");
      }
    }
    if (o.fit.initial_state != ident::FitInitialStatePolicy::model) {
      for (std::size_t e = 0; e < r.initial_states.size(); ++e) {
        fmt::print("initial state ({}) of {}: q0 = {:.9g}, w0 = {:.9g}\n",
                   to_string(o.fit.initial_state), o.logs.at(e), r.initial_states[e].q,
                   r.initial_states[e].w);
      }
    }
    fmt::print("model written to {}\n", o.out);
  }
  return 0;
}

}  // namespace

void add_fit(CLI::App& app) {
  auto o = std::make_shared<FitCmd>();
  auto* c = app.add_subcommand("fit",
                               "Estimate a model's parameters from logs (least squares on exact "
                               "sensitivities, NLopt's global search when the data call for it, "
                               "staged as in the paper, with uncertainty)");
  c->add_option("--template", o->tmpl,
                "Model file whose parameters may be partial (starting values), with optional "
                "\"fixed\" and \"bounds\"")
      ->required();
  c->add_option("--log", o->logs, "Log (CSV or .mat); repeat for several experiments")->required();
  c->add_option("--map", o->map, "Column mapping name=column (e.g. u=vir,q=qm,q_ref=qg)");
  c->add_option("--fix", o->fix, "Fix a parameter: name=value (repeatable)");
  c->add_option("--out", o->out, "Output model file (JSON)")->required();
  c->add_option("--report", o->report, "Write an HTML report with figures into this folder");
  c->add_option("--truth", o->truth,
                "A known model file (e.g. the one a synthetic log was generated from): print each "
                "estimate's error against it, and error/std");
  add_enum_option(c, "--initial-state", o->fit.initial_state,
                  "Initial state of each log: the template's initial_state, else rest (model), "
                  "rest (zero), the log's first sample (log), or fitted (estimate)");
  add_enum_option(c, "--global-search", o->fit.global_policy,
                  "When the global search runs (auto: only when the local solver from the "
                  "data-derived start and a multi-start over the box end above --good-fit)");
  add_enum_option(c, "--global", o->fit.global, "Global algorithm (NLopt)");
  add_enum_option(c, "--local", o->fit.local,
                  "Local solver: Ceres Levenberg-Marquardt on the residuals, exact Jacobian (lm), "
                  "or NLopt on the scalar cost");
  c->add_option("--global-evals", o->fit.global_max_evaluations, "Global evaluations per search");
  c->add_option("--max-iterations", o->fit.max_iterations,
                "Levenberg-Marquardt iterations per local start (default 200)");
  c->add_option("--local-evals", o->fit.local_max_evaluations,
                "Evaluations per local start of the NLopt local algorithms (default 1500)");
  c->add_option("--multistart", o->fit.multistart,
                "Local starts of the multi-start over the box and after a global search");
  c->add_option("--threads", o->fit.threads, "Threads of the multi-start (default 2)");
  c->add_option("--dispersion", o->fit.dispersion_starts,
                "Extra local starts around the joint stage's end whose spread is added to the "
                "standard errors (std_numerical; default 0)");
  c->add_option("--good-fit", o->fit.good_fit_cost,
                "Cost per unit weight under which no global search is needed (default 0.01)");
  c->add_option("--seed", o->fit.seed, "Seed of the global stage")->check(whole_number());
  add_enum_option(c, "--integrator", o->fit.integrator, "Integrator of the simulations");
  c->add_option("--weight-u", o->fit.weight_u, "Weight of the command residual (closed loop)");
  c->add_option("--weight-i", o->fit.weight_i, "Weight of the current residual");
  c->add_option("--weight-w", o->fit.weight_w, "Weight of the velocity residual");
  c->add_option("--weight-q", o->fit.weight_q, "Weight of the position residual");
  c->add_flag("--no-stages", o->no_stages, "Skip the electronic/electromechanical stages");
  c->add_flag("--quiet", o->quiet, "No progress on stderr");
  c->add_flag("--force", o->force, "Overwrite existing outputs");
  c->add_flag("--json", o->json, "Print {parameters, std, cost, seconds} as JSON on stdout");
  c->callback([o] { run_fit(*o); });
}

}  // namespace axisid::app

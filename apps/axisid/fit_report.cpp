#include "fit_report.hpp"

#include <cmath>

#include <fmt/format.h>

#include "axisid/axis/simulator.hpp"
#include "axisid/ident/metrics.hpp"
#include "axisid/ident/plot.hpp"
#include "axisid/ident/report.hpp"

namespace axisid::app {

void write_fit_report(const std::filesystem::path& dir, const axis::ModelFile& mf,
                      const ident::FitResult& r, const ident::DataSet& data, bool overwrite) {
  std::filesystem::create_directories(dir);
  ident::HtmlReport rep("axisid fit report");
  rep.add_section("Summary");
  rep.add_paragraph(r.summary.brief_report());
  for (const auto& w : r.summary.warnings) rep.add_paragraph(w);
  std::vector<std::vector<std::string>> stage_rows;
  for (const auto& s : r.summary.stages) {
    stage_rows.push_back({s.name, fmt::format("{}", fmt::join(s.parameters, ", ")),
                          fmt::format("{:.6g}", s.initial_cost), fmt::format("{:.6g}", s.final_cost),
                          std::to_string(s.evaluations), fmt::format("{:.2f}", s.seconds),
                          s.termination});
  }
  rep.add_table("Stages (cost: weighted sum of squared normalised residuals)",
                {"stage", "parameters", "initial cost", "final cost", "evaluations", "s",
                 "termination"},
                stage_rows);
  std::vector<ident::ParameterRow> rows;
  for (const auto& p : r.parameters) {
    ident::ParameterRow row;
    row.name = p.name;
    row.unit = p.unit;
    row.value = p.value;
    row.fixed = p.fixed;
    if (!p.fixed) {
      row.std = p.std_error;
      row.ci_low = p.ci_low;
      row.ci_high = p.ci_high;
    }
    rows.push_back(row);
  }
  rep.add_section("Parameters");
  rep.add_parameter_table("Estimates with standard errors and 95 % intervals (from the Jacobian "
                          "at the optimum, residuals assumed white)", rows);
  if (r.correlation.rows() > 1) {
    std::vector<std::string> header{""};
    for (const auto& n : r.free_names) header.push_back(n);
    std::vector<std::vector<std::string>> crow;
    for (Eigen::Index a = 0; a < r.correlation.rows(); ++a) {
      std::vector<std::string> row{r.free_names[a]};
      for (Eigen::Index b = 0; b < r.correlation.cols(); ++b)
        row.push_back(fmt::format("{:.3f}", r.correlation(a, b)));
      crow.push_back(row);
    }
    rep.add_table("Correlation of the estimates", header, crow);
  }

  rep.add_section("Model against the fitted logs");
  const bool has_ctl = mf.controller && mf.controller->type != axis::ControllerType::none;
  const char* ref = has_ctl && mf.controller->type == axis::ControllerType::velocity_pi ? "w_ref"
                                                                                        : "q_ref";
  for (std::size_t e = 0; e < data.experiments.size(); ++e) {
    const auto& x = data.experiments[e];
    const auto x0 = e < r.initial_states.size() ? r.initial_states[e] : axis::InitialState{};
    axis::SimulationResult s;
    const bool closed = has_ctl && x.has(ref);
    if (closed) {
      s = axis::simulate_closed_loop(mf.model, *mf.controller, x.t(), x.channel(ref),
                                     x.has("d") ? x.channel("d") : Eigen::VectorXd(), {}, x0);
    } else if (x.has("u")) {
      s = axis::simulate_open_loop(mf.model, x.t(), x.channel("u"), {}, x0,
                                   has_ctl ? mf.controller->sensor : axis::SensorConfig{});
    } else {
      continue;
    }
    std::vector<ident::ChannelMetrics> metrics;
    struct Ch { const char* name; const Eigen::VectorXd* sim; const char* label; };
    const Ch chans[] = {{"w", &s.w_m, "velocity"}, {"q", &s.q_m, "position"},
                        {"u", &s.u, "command"}, {"i", &s.i, "current"}};
    rep.add_paragraph(fmt::format("Log '{}' ({}, {} samples at {} Hz): {}", x.name(), x.source(),
                                  x.size(), 1.0 / x.Ts(),
                                  closed ? "closed loop on the logged reference"
                                         : "open loop on the logged command"));
    for (const auto& c : chans) {
      if (!x.has(c.name)) continue;
      if (!closed && std::string(c.name) == "u") continue;
      metrics.push_back(ident::channel_metrics(c.name, x.channel(c.name), *c.sim));
      const auto stem = dir / fmt::format("log{}_{}", e + 1, c.name);
      ident::FigureOptions fo;
      fo.title = fmt::format("{}: measured and model {} ({})", x.name(), c.label, c.name);
      fo.xlabel = "t [s]";
      fo.ylabel = fmt::format("{} [{}]", c.name, x.unit(c.name));
      const auto files = ident::plot_time_series(
          stem, {{"measured", x.t(), x.channel(c.name), false}, {"model", x.t(), *c.sim, false}},
          fo);
      rep.add_figure(files, fo.title);
    }
    rep.add_metrics_table(fmt::format("Simulation fit of '{}' (initial state q0 = {:.6g}, w0 = "
                                      "{:.6g})", x.name(), x0.q, x0.w),
                          metrics);
  }
  rep.write(dir, overwrite);
}

}  // namespace axisid::app

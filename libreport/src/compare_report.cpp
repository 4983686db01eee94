// The comparison report (docs/validation.md, "Comparing models"): the table and figures of what
// axisid::ident::compare_models() computed.
#include "axisid/report/compare_report.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "axisid/axis/errors.hpp"
#include "axisid/report/plot.hpp"
#include "axisid/report/report.hpp"

namespace axisid::report {

namespace fs = std::filesystem;
using namespace axisid::ident;

namespace {

std::string file_token(const std::string& s) {
  std::string out;
  for (const char c : s) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '-' || c == '_';
    out += ok ? c : '_';
  }
  return out.empty() ? std::string("log") : out;
}

std::string with_unit(const std::string& what, const std::string& unit) {
  return unit.empty() ? what : what + " [" + unit + "]";
}

std::string channel_label(const std::string& ch) { return ident::channel_names::label(ch); }

std::string g4(double v) {
  if (std::isnan(v)) return "-";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  return fmt::format("{:.4g}", v);
}

}  // namespace

fs::path write_comparison_report(const fs::path& dir, const ModelComparison& cmp,
                                 const ValidationReportOptions& ro) {
  if (cmp.results.empty() || cmp.results.front().empty()) {
    throw std::invalid_argument("comparison report: no results");
  }
  if (auto m = ro.check(); !m.empty()) throw std::invalid_argument("comparison report: " + m);
  const fs::path index = dir / "index.html";
  if (!ro.overwrite && fs::exists(index)) {
    throw InputError(index.string(), "", "output exists; pass --force to overwrite it");
  }
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw InputError(dir.string(), "", "cannot create the report folder: " + ec.message());

  const std::size_t M = cmp.labels.size();
  HtmlReport page(ro.title == "axisid validation report" ? "axisid model comparison" : ro.title);
  const ValidationResult& first = cmp.results.front().front();
  page.add_paragraph(fmt::format(
      "{} models on {} log(s), criterion {}, {}; the same options for every model. fit% = 100 "
      "(1 - ||y - y_sim|| / ||y - mean(y)||), relerr% = 100 ||y - y_sim|| / ||y||. AIC, BIC and "
      "FPE from the residuals of every compared channel and log (each channel its own noise "
      "variance; lower is better; meaningful on the logs the models were fitted on). See "
      "docs/validation.md, \"Comparing models\".",
      M, cmp.results.front().size(), to_string(first.criterion),
      first.closed_loop ? "closed loop" : "open loop"));

  std::vector<std::vector<std::string>> crit;
  for (std::size_t m = 0; m < M; ++m) {
    const auto& ic = cmp.criteria[m];
    crit.push_back({std::to_string(m + 1), cmp.labels[m], std::to_string(cmp.parameter_counts[m]),
                    std::to_string(ic.samples), fmt::format("{:.1f}", ic.aic),
                    fmt::format("{:.1f}", ic.bic), g4(ic.fpe)});
  }
  page.add_table("Models", {"#", "model", "parameters", "residuals N", "AIC", "BIC", "FPE"}, crit);

  FigureOptions base;
  base.width_px = ro.width_px;
  base.height_px = ro.height_px * 4 / 3;
  base.overwrite = ro.overwrite;
  const auto P = ro.max_plot_points;
  for (std::size_t l = 0; l < cmp.results.front().size(); ++l) {
    const ValidationResult& r = cmp.results.front()[l];
    page.add_section(fmt::format("Log {}: {} ({})", l + 1, r.experiment, r.source));
    std::vector<std::vector<std::string>> rows;
    for (const auto& ch : cmp.channels[l]) {
      for (std::size_t m = 0; m < M; ++m) {
        const auto& mt = cmp.results[m][l].find(ch)->metrics;
        rows.push_back({ch, std::to_string(m + 1), cmp.labels[m],
                        std::isfinite(mt.fit_percent) ? fmt::format("{:.3f}", mt.fit_percent) : "-",
                        g4(mt.relerr_percent), g4(mt.rmse), mt.unit});
      }
    }
    page.add_table(fmt::format("Metrics, samples {} to {}", r.skip, r.t.size() - 1),
                   {"channel", "#", "model", "fit %", "relerr %", "RMSE", "unit"}, rows);
    const std::string prefix = fmt::format("{}_{}_", l + 1, file_token(r.experiment));
    for (const auto& ch : cmp.channels[l]) {
      const ChannelValidation* c0 = r.find(ch);
      std::vector<Curve> curves, residuals;
      Curve meas = envelope_curve("measured", r.t, c0->measured, P);
      meas.colour = kMeasuredColour;
      meas.line_width = kMeasuredWidth;
      curves.push_back(std::move(meas));
      constexpr std::size_t kColours = sizeof(kModelColours) / sizeof(kModelColours[0]);
      for (std::size_t m = 0; m < M; ++m) {
        const ChannelValidation* c = cmp.results[m][l].find(ch);
        Curve mc = envelope_curve(
            fmt::format("{} {}: fit {:.3f} %", m + 1, cmp.labels[m], c->metrics.fit_percent), r.t,
            c->simulated, P);
        mc.colour = kModelColours[m % kColours];
        // Each model a little wider than the next (drawn over it): where two models coincide,
        // the earlier one's colour still shows at the edges of the later one.
        mc.line_width =
            kModelWidth + 0.8 * static_cast<double>(std::min<std::size_t>(M - 1 - m, 3));
        mc.dashed = m >= kColours;
        Curve rc = envelope_curve(fmt::format("{}", m + 1), r.t, c0->measured - c->simulated, P);
        rc.colour = mc.colour;
        rc.line_width = mc.line_width;
        rc.dashed = mc.dashed;
        curves.push_back(std::move(mc));
        residuals.push_back(std::move(rc));
      }
      FigureOptions f = base;
      f.title = fmt::format("{}: measured and {} models ({}, {})", channel_label(ch), M,
                            r.experiment, r.closed_loop ? "closed loop" : "open loop");
      f.xlabel = "time [s]";
      f.ylabel = with_unit(channel_label(ch), c0->metrics.unit);
      page.add_figure(plot_with_residuals(dir / (prefix + file_token(ch)), curves, residuals, f,
                                          with_unit("measured - model", c0->metrics.unit)),
                      fmt::format("{} of {}: the measured trace (wide, light) under each model; "
                                  "below, each model's residual.",
                                  channel_label(ch), r.experiment));
    }
  }
  return page.write(dir, ro.overwrite);
}

}  // namespace axisid::report

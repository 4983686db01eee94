// The HTML page of a validation and its figures (docs/validation.md, "Report"): what
// validate_model() computed, drawn and tabled; nothing is computed here beyond the layout
// (thinned curves, the zoom window, the current-step window).
#include "axisid/report/validation_report.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <utility>

#include <fmt/format.h>

#include "axisid/axis/errors.hpp"
#include "axisid/report/plot.hpp"

namespace axisid::report {

namespace fs = std::filesystem;
using namespace axisid::ident;

namespace {

// Points (x, y), every k-th sample so that at most about `max_points` remain.
Curve thinned_points(std::string title, const Eigen::VectorXd& x, const Eigen::VectorXd& y,
                     Eigen::Index max_points) {
  Curve c;
  c.title = std::move(title);
  c.points = true;
  const Eigen::Index step = std::max<Eigen::Index>(1, (x.size() + max_points - 1) / max_points);
  const Eigen::Index m = (x.size() + step - 1) / step;
  c.x.resize(m);
  c.y.resize(m);
  for (Eigen::Index k = 0; k < m; ++k) {
    c.x(k) = x(k * step);
    c.y(k) = y(k * step);
  }
  return c;
}

std::string with_unit(const std::string& what, const std::string& unit) {
  return unit.empty() ? what : what + " [" + unit + "]";
}

std::string file_token(const std::string& s) {
  std::string out;
  for (const char c : s) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '-' || c == '_';
    out += ok ? c : '_';
  }
  return out.empty() ? std::string("log") : out;
}

std::string fmt_num(double v) {
  if (!std::isfinite(v)) return "-";
  return fmt::format("{:.6g}", v);
}

std::string channel_label(const std::string& ch) { return ident::channel_names::label(ch); }

std::string policy_text(const ValidationResult& r) {
  return fmt::format("{} (q0 = {:g}, w0 = {:g})", to_string(r.initial_policy), r.initial_state.q,
                     r.initial_state.w);
}

std::string correlation_cell(const std::optional<CorrelationResult>& c) {
  if (!c) return "-";
  return fmt::format("{} ({}/{} lags outside +-{:.3g}, peak {:.3g} at lag {})",
                     c->passed ? "pass" : "FAIL", c->lags_outside, c->lags_tested, c->bound,
                     c->peak_value, c->peak_lag);
}

// First command step of a fast current-loop log: from a little before the first change of u
// to the next change (at most 2000 samples).
std::pair<Eigen::Index, Eigen::Index> first_step_window(const Eigen::VectorXd& u) {
  const Eigen::Index n = u.size();
  const double scale = std::max(1e-300, u.cwiseAbs().maxCoeff());
  auto changes = [&](Eigen::Index k) { return std::abs(u(k) - u(k - 1)) > 1e-9 * scale; };
  Eigen::Index k0 = 1;
  while (k0 < n && !changes(k0)) ++k0;
  if (k0 >= n) return {0, std::min<Eigen::Index>(n, 2000)};
  Eigen::Index k1 = k0 + 1;
  while (k1 < n && !changes(k1)) ++k1;
  const Eigen::Index pre = std::max<Eigen::Index>(2, (k1 - k0) / 10);
  const Eigen::Index lo = std::max<Eigen::Index>(0, k0 - pre);
  const Eigen::Index hi = std::min<Eigen::Index>({n, k1, lo + 2000});
  return {lo, hi};
}

}  // namespace

std::string ValidationReportOptions::check() const {
  for (const auto& [name, px] :
       {std::pair{"width_px", width_px}, std::pair{"height_px", height_px}}) {
    if (px < 100 || px > 10000) {
      return fmt::format("{} must lie in 100..10000 pixels (got {})", name, px);
    }
  }
  if (max_plot_points < 100)
    return fmt::format("max_plot_points must be >= 100 (got {})", max_plot_points);
  return {};
}

FigureFiles plot_correlation(const fs::path& stem, const CorrelationResult& result,
                             const FigureOptions& options) {
  return plot_correlation(stem, result.lags, result.values, result.bound, options);
}

void add_metrics_table(HtmlReport& page, const std::string& caption,
                       const std::vector<ChannelMetrics>& rows) {
  std::vector<std::vector<std::string>> cells;
  cells.reserve(rows.size());
  for (const auto& m : rows) {
    cells.push_back({html_escape(m.channel), html_number(m.fit_percent, "%.4f"),
                     html_number(m.relerr_percent, "%.5g"), html_number(m.rmse),
                     html_number(m.max_abs_error), html_escape(m.unit), std::to_string(m.samples)});
  }
  page.add_html_table(
      caption, {"channel", "fit %", "relerr %", "RMSE", "max |error|", "unit", "samples"}, cells);
}

namespace {

void check_report_arguments(const std::vector<ValidationResult>& results,
                            const ValidationReportOptions& ro) {
  if (results.empty()) throw std::invalid_argument("validation report: no results");
  if (auto m = ro.check(); !m.empty()) throw std::invalid_argument("validation report: " + m);
}

void create_report_folder(const fs::path& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw InputError(dir.string(), "", "cannot create the report folder: " + ec.message());
}

}  // namespace

fs::path write_validation_report(const fs::path& dir, const std::vector<ValidationResult>& results,
                                 const ValidationReportOptions& ro) {
  check_report_arguments(results, ro);
  const fs::path index = dir / "index.html";
  if (!ro.overwrite && fs::exists(index)) {
    throw InputError(index.string(), "", "output exists; pass --force to overwrite it");
  }
  HtmlReport page(ro.title);
  add_validation_sections(page, dir, results, ro);
  return page.write(dir, ro.overwrite);
}

void add_validation_sections(HtmlReport& page, const fs::path& dir,
                             const std::vector<ValidationResult>& results,
                             const ValidationReportOptions& ro) {
  check_report_arguments(results, ro);
  create_report_folder(dir);
  page.add_paragraph(
      (ro.model_label.empty() ? std::string() : "Model: " + ro.model_label + ". ") +
      fmt::format("Criterion: {} (the model runs on the log's input alone, never corrected by "
                  "the measured outputs). Metrics: fit% = 100 (1 - ||y - y_sim|| / "
                  "||y - mean(y)||), relerr% = 100 ||y - y_sim|| / ||y||, RMSE, max |error|; "
                  "residual tests with 99 % bounds. See docs/validation.md.",
                  to_string(results.front().criterion)));

  FigureOptions base;
  base.width_px = ro.width_px;
  base.height_px = ro.height_px;
  base.overwrite = ro.overwrite;
  const auto P = ro.max_plot_points;

  for (std::size_t k = 0; k < results.size(); ++k) {
    const ValidationResult& r = results[k];
    const std::string prefix = fmt::format("{}_{}_", k + 1, file_token(r.experiment));
    auto stem = [&](const std::string& what) { return dir / (prefix + what); };
    auto opts = [&](std::string title, std::string xlabel, std::string ylabel) {
      FigureOptions f = base;
      f.title = std::move(title);
      f.xlabel = std::move(xlabel);
      f.ylabel = std::move(ylabel);
      return f;
    };
    const std::string tag = fmt::format("{}, {}, initial state {}", r.experiment,
                                        to_string(r.criterion), to_string(r.initial_policy));

    page.add_section(fmt::format("Log {}: {} ({})", k + 1, r.experiment, r.source));
    std::string mode =
        r.closed_loop
            ? fmt::format(
                  "Closed loop: the model's controller on the logged {}{}.", r.input_name,
                  r.disturbance ? ", plus the logged disturbance d added after saturation" : "")
            : "Open loop: the logged command u replayed (zero-order hold).";
    page.add_paragraph(fmt::format(
        "{} Criterion: {}. Initial state: {}. Model outputs compared: {}. Samples compared: "
        "{} to {} (first {} skipped), Ts = {:g} s.",
        mode, to_string(r.criterion), policy_text(r), to_string(r.outputs), r.skip, r.t.size() - 1,
        r.skip, r.Ts));
    for (const auto& note : r.notes) page.add_paragraph(note);

    std::vector<ChannelMetrics> rows;
    for (const auto& c : r.channels) rows.push_back(c.metrics);
    add_metrics_table(
        page, fmt::format("Metrics ({}, initial state {})", to_string(r.criterion), policy_text(r)),
        rows);
    std::vector<std::vector<std::string>> tests;
    for (const auto& c : r.channels) {
      tests.push_back({c.metrics.channel, c.measured_from, c.simulated_from,
                       correlation_cell(c.whiteness), c.cross_input, correlation_cell(c.cross),
                       c.note.empty() ? "-" : c.note});
    }
    page.add_table("Signals compared and residual tests (99 % bounds)",
                   {"channel", "measured", "model", "whiteness (lags 1..M)", "cross with",
                    "input-residual cross-correlation (lags -M..M)", "note"},
                   tests);

    const Eigen::VectorXd& t = r.t;
    // The whole run, then a zoom on the window around the largest residual (after the skipped
    // samples), where a difference between the curves can be seen.
    auto series = [&](const ChannelValidation& c, const std::string& fig, const std::string& what,
                      const std::string& caption, const std::string& meas_title,
                      const std::string& model_title) {
      const std::string ylabel = with_unit(channel_label(c.metrics.channel), c.metrics.unit);
      // The measured trace wide and light under the model, thin and dark; the residual
      // (measured - model) in a panel of its own scale below, where a 99.9 % fit still shows.
      auto overlay = [&](const fs::path& s, Eigen::Index lo, Eigen::Index m, FigureOptions f) {
        const auto tt = t.segment(lo, m);
        Curve meas = envelope_curve(meas_title, tt, c.measured.segment(lo, m), P);
        meas.colour = kMeasuredColour;
        meas.line_width = kMeasuredWidth;
        Curve model = envelope_curve(model_title, tt, c.simulated.segment(lo, m), P);
        model.colour = kModelColours[0];
        model.line_width = kModelWidth;
        Curve res = envelope_curve("measured - model", tt,
                                   c.measured.segment(lo, m) - c.simulated.segment(lo, m), P);
        res.colour = kModelColours[0];
        res.line_width = kModelWidth;
        return plot_with_residuals(s, {meas, model}, {res}, f,
                                   with_unit("residual", c.metrics.unit));
      };
      FigureOptions tall =
          opts(fmt::format("{}: measured vs model ({})", what, tag), "time [s]", ylabel);
      tall.height_px = ro.height_px * 4 / 3;
      page.add_figure(overlay(stem(fig), 0, t.size(), tall), caption);
      const Eigen::Index n = t.size();
      const Eigen::Index width = std::clamp<Eigen::Index>(n / 20, std::min<Eigen::Index>(n, 200),
                                                          std::min<Eigen::Index>(n, 2000));
      if (width >= n) return;
      Eigen::Index peak = 0;
      (c.measured.tail(n - r.skip) - c.simulated.tail(n - r.skip)).cwiseAbs().maxCoeff(&peak);
      peak += r.skip;
      const Eigen::Index lo = std::clamp<Eigen::Index>(peak - width / 2, 0, n - width);
      FigureOptions zoom = opts(
          fmt::format("{}, zoom on the largest error at t = {:.4g} s ({})", what, t(peak), tag),
          "time [s]", ylabel);
      zoom.height_px = tall.height_px;
      page.add_figure(
          overlay(stem(fig + "_zoom"), lo, width, zoom),
          fmt::format("{}: {:.4g} s around the largest error ({} {}); the lower panel shows the "
                      "difference at its own scale.",
                      what, static_cast<double>(width) * r.Ts, fmt_num(c.metrics.max_abs_error),
                      c.metrics.unit));
    };
    if (const auto* c = r.find(channel_names::velocity)) {
      series(*c, "velocity", "Velocity",
             fmt::format("Velocity, measured ({}) vs model ({}), cf. the paper's Fig. 11: fit "
                         "{:.2f} %, relerr {:.4g} %.",
                         c->measured_from, c->simulated_from, c->metrics.fit_percent,
                         c->metrics.relerr_percent),
             c->measured_from == "log" ? "measured w" : "measured (w from q)", "model w");
    }
    if (const auto* c = r.find(channel_names::position)) {
      series(*c, "position", "Position",
             fmt::format("Position, measured vs model ({}), cf. the paper's Fig. 12: fit {:.2f} "
                         "%, relerr {:.4g} %.",
                         c->simulated_from, c->metrics.fit_percent, c->metrics.relerr_percent),
             "measured q", "model q");
    }
    if (const auto* c = r.find(channel_names::command)) {
      series(*c, "command", "Command u",
             fmt::format("Controller output: logged u vs the model's controller in the loop ({}): "
                         "fit {:.2f} %, relerr {:.4g} %.",
                         c->simulated_from, c->metrics.fit_percent, c->metrics.relerr_percent),
             "logged u", r.disturbance ? "model loop u (+ d)" : "model loop u");
    }
    const ChannelValidation* ci = r.find(channel_names::current);
    if (ci != nullptr && r.input_name == channel_names::command && r.Ts <= 2e-4) {
      const auto [lo, hi] = first_step_window(r.input);
      const Eigen::Index m = hi - lo;
      if (m >= 3) {
        const Eigen::VectorXd tt = t.segment(lo, m).array() - t(lo);
        // u is drawn when it is in the unit of i (the paper's desired current in mA).
        std::vector<Curve> curves;
        if (r.units.u == ci->metrics.unit) {
          curves.push_back(envelope_curve("command u", tt * 1e3, r.input.segment(lo, m), P));
        }
        curves.push_back(envelope_curve("measured i", tt * 1e3, ci->measured.segment(lo, m), P));
        curves.push_back(envelope_curve("model i", tt * 1e3, ci->simulated.segment(lo, m), P));
        page.add_figure(
            plot_time_series(stem("current_step"), curves,
                             opts(fmt::format("Current-loop step response ({})", tag),
                                  fmt::format("time from t = {:.4g} s [ms]", t(lo)),
                                  with_unit("u, i", ci->metrics.unit))),
            "First command step of the fast current-loop log, measured current vs model (cf. "
            "the paper's Fig. 10).");
      }
    }
    if (ci != nullptr && r.find(channel_names::velocity) != nullptr) {
      const auto* cw = r.find(channel_names::velocity);
      const std::vector<Curve> curves{thinned_points("measured", ci->measured, cw->measured, P),
                                      thinned_points("model", ci->simulated, cw->simulated, P)};
      page.add_figure(
          plot_xy(stem("signature"), curves,
                  opts(fmt::format("Velocity-current signature ({})", tag),
                       with_unit("current i", ci->metrics.unit),
                       with_unit("velocity w", cw->metrics.unit))),
          "Velocity against current, measured and model (cf. the paper's Fig. 9): the dead "
          "zone and the play show as the flat band and the loop around i = 0.");
    }
    for (const auto& c : r.channels) {
      const Eigen::Index n = c.measured.size() - r.skip;
      const Eigen::VectorXd e = c.measured.tail(n) - c.simulated.tail(n);
      const std::vector<Curve> curves{envelope_curve("measured - model", t.tail(n), e, P)};
      page.add_figure(plot_time_series(stem("residual_" + c.metrics.channel), curves,
                                       opts(fmt::format("Residual of {} ({})",
                                                        channel_label(c.metrics.channel), tag),
                                            "time [s]", with_unit("residual", c.metrics.unit))),
                      fmt::format("Residual of {}: RMSE {} {}, max |error| {} {}.",
                                  c.metrics.channel, fmt_num(c.metrics.rmse), c.metrics.unit,
                                  fmt_num(c.metrics.max_abs_error), c.metrics.unit));
      if (c.whiteness) {
        page.add_figure(plot_correlation(stem("autocorrelation_" + c.metrics.channel), *c.whiteness,
                                         opts(fmt::format("Autocorrelation of the {} residual ({})",
                                                          c.metrics.channel, tag),
                                              "lag [samples]", "normalised autocorrelation")),
                        fmt::format("Whiteness of the {} residual, 99 % bounds: {}.",
                                    c.metrics.channel, correlation_cell(c.whiteness)));
      }
      if (c.cross) {
        page.add_figure(
            plot_correlation(
                stem("crosscorrelation_" + c.metrics.channel), *c.cross,
                opts(fmt::format("Cross-correlation of {} with the {} residual ({})", c.cross_input,
                                 c.metrics.channel, tag),
                     "lag [samples] (> 0: residual after input)", "normalised cross-correlation")),
            fmt::format("Independence of the {} residual from {}, 99 % bounds: {}.",
                        c.metrics.channel, c.cross_input, correlation_cell(c.cross)));
      }
    }
  }
}

}  // namespace axisid::report

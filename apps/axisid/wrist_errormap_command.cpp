// `axisid wrist errormap`: worst-case drill-tip error maps over two joints (paper Figs. 4-6),
// or, with --at, the worst case and Monte-Carlo distributions at one configuration.
#include <fmt/core.h>
#include <fmt/format.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "app_support.hpp"
#include "axisid/axis/errors.hpp"
#include "axisid/axis/file_io.hpp"
#include "axisid/report/plot.hpp"
#include "axisid/wrist/geometry.hpp"
#include "axisid/wrist/tolerance.hpp"
#include "commands.hpp"
#include "wrist_support.hpp"

namespace axisid::app {

namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

struct ErrorMapCliOptions {
  std::string geometry;
  wrist::JointPair pair = wrist::JointPair::t4t5;
  double step_deg = 2.0;
  std::string range;  // empty: each joint over its limits
  std::string out;
  std::string figure;
  std::string at;
  int samples = 100000;
  std::uint64_t seed = 1;
  bool vertices = false;
  double tol_mm = 0.1;
  double tol_deg = 0.1;
  bool force = false;
  bool json = false;
};

nlohmann::json distribution_json(const wrist::TipErrorDistribution& d) {
  return {
      {"mean_mm", d.mean_mm}, {"p99_mm", d.p99_mm}, {"max_mm", d.max_mm}, {"samples", d.samples}};
}

int run_at(const ErrorMapCliOptions& o, const wrist::WristGeometry& g,
           const wrist::ToleranceBox& box) {
  const wrist::Joints q = wrist_cli::parse_joints_deg(o.at, "--at");
  if (o.samples < 1) throw UsageError("--samples must be >= 1");
  const wrist::WorstCaseTipError w = wrist::worst_case_tip_error(g, box, q);
  wrist::MonteCarloOptions mc;
  mc.samples = o.samples;
  check_allocation(o.samples, sizeof(double), "--samples", "the Monte-Carlo draws");
  mc.seed = o.seed;
  const auto uni = wrist::monte_carlo_tip_error(g, box, q, mc);
  mc.distribution = wrist::ToleranceDistribution::normal;
  const auto nor = wrist::monte_carlo_tip_error(g, box, q, mc);
  nlohmann::json errs;
  for (int k = 0; k < wrist::kErrorCount; ++k) {
    const std::string name(wrist::error_names()[k]);
    errs[name] = wrist::is_length_error(k) ? w.worst_errors[k] : w.worst_errors[k] / kDeg;
  }
  nlohmann::json j = {{"joints_deg", wrist_cli::joints_deg_json(q)},
                      {"worst_mm", w.attained_mm},
                      {"linearised_mm", w.linearised_mm},
                      {"upper_bound_mm", w.upper_bound_mm},
                      {"worst_errors", errs},
                      {"uniform", distribution_json(uni)},
                      {"normal", distribution_json(nor)}};
  if (o.vertices) j["vertex_max_mm"] = wrist::vertex_max_tip_error(g, box, q);
  if (o.json) {
    print_json(j, JsonLayout::compact);
  } else {
    fmt::print("worst case  {:.6f} mm attained, bound {:.6f} mm (linearised {:.6f})\n",
               w.attained_mm, w.upper_bound_mm, w.linearised_mm);
    if (o.vertices)
      fmt::print("vertex max  {:.6f} mm (2^15 vertices, nonlinear)\n",
                 j["vertex_max_mm"].get<double>());
    fmt::print("uniform     mean {:.6f} mm, p99 {:.6f} mm, max {:.6f} mm ({} draws)\n", uni.mean_mm,
               uni.p99_mm, uni.max_mm, uni.samples);
    fmt::print("normal      mean {:.6f} mm, p99 {:.6f} mm, max {:.6f} mm (sigma = tol/3)\n",
               nor.mean_mm, nor.p99_mm, nor.max_mm);
  }
  return 0;
}

int run_wrist_errormap(const ErrorMapCliOptions& o) {
  const wrist::WristGeometry g = wrist_cli::load_geometry_option(o.geometry);
  if (!(o.tol_mm >= 0 && o.tol_mm <= 1000))
    throw UsageError("--tolerance-mm must lie in [0, 1000]");
  if (!(o.tol_deg >= 0 && o.tol_deg <= 90)) throw UsageError("--tolerance-deg must lie in [0, 90]");
  wrist::ToleranceBox box;
  box.length_mm = o.tol_mm;
  box.angle_rad = o.tol_deg * kDeg;
  if (!o.at.empty()) return run_at(o, g, box);
  wrist::ErrorMapOptions mo;
  mo.pair = o.pair;
  const std::string pair(to_string(o.pair));  // "t4t5": the joints' digits
  if (!(o.step_deg > 0)) throw UsageError("--step must be > 0");
  const int ja = pair[1] - '4', jb = pair[3] - '4';  // joint indices 0..2 of the pair
  const auto& L = g.limits();
  const wrist::JointRange lim[3] = {L.theta4, L.theta5, L.theta6};
  if (o.range.empty()) {  // each joint over its limits
    mo.lower = lim[ja].lower;
    mo.upper = lim[ja].upper;
    mo.second_lower = lim[jb].lower;
    mo.second_upper = lim[jb].upper;
  } else {
    const auto r = parse_numbers(o.range, "--range", 2);
    if (!(r[1] > r[0])) throw UsageError("--range LO,HI needs LO < HI");
    mo.lower = mo.second_lower = r[0] * kDeg;
    mo.upper = mo.second_upper = r[1] * kDeg;
  }
  mo.step = o.step_deg * kDeg;
  OutputSet outputs(o.force);  // the figure and --out, committed together
  if (!o.out.empty()) outputs.check_file(o.out);
  std::optional<FigureTarget> figure;
  if (!o.figure.empty()) figure = parse_figure_option(o.figure, o.force);
  const auto t0 = std::chrono::steady_clock::now();
  const wrist::ErrorMap m = wrist::worst_case_error_map(g, box, mo);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const std::string a = std::string("theta") + pair[1], b = std::string("theta") + pair[3];
  Eigen::Index imax = 0, jmax = 0, imin = 0, jmin = 0;
  m.worst_mm.maxCoeff(&imax, &jmax);
  m.worst_mm.minCoeff(&imin, &jmin);
  // The figure first: gnuplot is what most likely fails, and then nothing is written.
  if (figure) {
    const char third = pair == "t4t5" ? '6' : pair == "t4t6" ? '5' : '4';
    report::FigureOptions fo;
    fo.title =
        fmt::format("Worst-case drill-tip error (mm) over the tolerance box, theta{} = 0", third);
    fo.xlabel = a + " (deg)";
    fo.ylabel = b + " (deg)";
    // Equal axes: the height follows the map's aspect, plus room for the title and the key.
    const double aspect =
        (m.second[m.second.size() - 1] - m.second[0]) / (m.first[m.first.size() - 1] - m.first[0]);
    fo.width_px = 900;
    fo.height_px = std::clamp(static_cast<int>(640 * aspect) + 240, 450, 1000);
    fo.overwrite = true;  // the staged file
    fo.formats = figure->format;
    report::HeatmapOptions ho;
    ho.zlabel = "mm";
    ho.equal_axes = true;
    // The joint limits drawn (visible when --range goes beyond them; at the border otherwise).
    ho.x_marks = {tidy(lim[ja].lower / kDeg), tidy(lim[ja].upper / kDeg)};
    ho.y_marks = {tidy(lim[jb].lower / kDeg), tidy(lim[jb].upper / kDeg)};
    report::plot_heatmap(
        stage_figure(outputs, o.figure), m.first.unaryExpr([](double v) { return tidy(v / kDeg); }),
        m.second.unaryExpr([](double v) { return tidy(v / kDeg); }), m.worst_mm, fo, ho);
  }
  if (!o.out.empty()) {
    std::string csv = fmt::format("{}_deg,{}_deg,worst_mm,upper_bound_mm\n", a, b);
    for (Eigen::Index i = 0; i < m.first.size(); ++i) {
      for (Eigen::Index j = 0; j < m.second.size(); ++j) {
        csv += fmt::format("{:.6f},{:.6f},{:.9f},{:.9f}\n", m.first[i] / kDeg, m.second[j] / kDeg,
                           m.worst_mm(i, j), m.upper_bound_mm(i, j));
      }
    }
    outputs.add_file(o.out, csv);
  }
  outputs.commit();
  if (o.json) {
    print_json({{"min_mm", m.min_mm},
                {"max_mm", m.max_mm},
                {"pair", pair},
                {"points", m.first.size() * m.second.size()},
                {"step_deg", o.step_deg},
                {"argmax_deg", {tidy(m.first[imax] / kDeg), tidy(m.second[jmax] / kDeg)}},
                {"argmin_deg", {tidy(m.first[imin] / kDeg), tidy(m.second[jmin] / kDeg)}},
                {"range_deg",
                 {{tidy(m.first[0] / kDeg), tidy(m.first[m.first.size() - 1] / kDeg)},
                  {tidy(m.second[0] / kDeg), tidy(m.second[m.second.size() - 1] / kDeg)}}},
                {"max_gap_mm", m.max_gap_mm},
                {"seconds", seconds}},
               JsonLayout::compact);
  } else {
    fmt::print("{} x {} worst-case map over {}, {} in {:.3f} s\n", m.first.size(), m.second.size(),
               a, b, seconds);
    fmt::print("{} over [{}, {}] deg, {} over [{}, {}] deg\n", a, tidy(m.first[0] / kDeg),
               tidy(m.first[m.first.size() - 1] / kDeg), b, tidy(m.second[0] / kDeg),
               tidy(m.second[m.second.size() - 1] / kDeg));
    fmt::print("min {:.6f} mm at ({}, {}) deg, max {:.6f} mm at ({}, {}) deg\n", m.min_mm,
               tidy(m.first[imin] / kDeg), tidy(m.second[jmin] / kDeg), m.max_mm,
               tidy(m.first[imax] / kDeg), tidy(m.second[jmax] / kDeg));
    fmt::print("proven upper bound exceeds the attained worst case by at most {:.6f} mm\n",
               m.max_gap_mm);
  }
  return 0;
}

}  // namespace

void add_wrist_errormap(CLI::App& wrist) {
  auto o = std::make_shared<ErrorMapCliOptions>();
  CLI::App* c = wrist.add_subcommand(
      "errormap",
      "Worst-case drill-tip error over the tolerance box on a grid of two joints "
      "(third at 0), or at one configuration with --at (plus Monte Carlo)");
  c->add_option("--geometry", o->geometry, "Geometry file (JSON); default: built-in wrist");
  add_enum_option(c, "--pair", o->pair, "Joints swept");
  c->add_option("--step", o->step_deg, "Grid step, degrees")->capture_default_str();
  c->add_option("--range", o->range,
                "LO,HI of both sweeps, degrees (default: each joint over its limits, drawn on the "
                "figure)");
  c->add_option("--out", o->out, "Write the map as CSV (long format)");
  c->add_option("--figure", o->figure, "Write a heat map, .png or .svg (gnuplot)");
  c->add_option("--at", o->at, "T4,T5,T6 degrees: one configuration instead of a map");
  c->add_option("--samples", o->samples, "Monte-Carlo draws with --at")->capture_default_str();
  c->add_option("--seed", o->seed, "Monte-Carlo seed")
      ->check(whole_number())
      ->capture_default_str();
  c->add_flag("--vertices", o->vertices, "With --at: also enumerate the 2^15 box vertices");
  c->add_option("--tolerance-mm", o->tol_mm, "Length tolerance, mm")->capture_default_str();
  c->add_option("--tolerance-deg", o->tol_deg, "Orthogonality tolerance, degrees")
      ->capture_default_str();
  c->add_flag("--force", o->force, "Overwrite existing output files");
  c->add_flag("--json", o->json, "Print one JSON object {min_mm, max_mm, ...}");
  c->callback([o] { run_wrist_errormap(*o); });
}

}  // namespace axisid::app

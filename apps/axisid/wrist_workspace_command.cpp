// `axisid wrist workspace`: the reachable drill axes on the sphere for the joint limits
// (paper Fig. 14), as CSV data and a gnuplot figure (libident's plot_heatmap).
#include <fmt/core.h>

#include <nlohmann/json.hpp>

#include <cstddef>
#include <filesystem>
#include <limits>
#include <memory>
#include <optional>
#include <string>

#include "app_support.hpp"
#include "axisid/axis/errors.hpp"
#include "axisid/axis/file_io.hpp"
#include "axisid/report/plot.hpp"
#include "axisid/wrist/workspace.hpp"
#include "commands.hpp"
#include "wrist_support.hpp"

namespace axisid::app {

namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

struct WorkspaceCliOptions {
  std::string geometry;
  double step_deg = 2.0;
  std::string out;
  std::string figure;
  bool force = false;
  bool json = false;
};

void run_wrist_workspace(const WorkspaceCliOptions& o) {
  const wrist::WristGeometry g = wrist_cli::load_geometry_option(o.geometry);
  if (!(o.step_deg >= 0.01 && o.step_deg <= 90)) throw UsageError("--step must lie in [0.01, 90]");
  OutputSet outputs(o.force);  // the figure and --out, committed together
  if (!o.out.empty()) outputs.check_file(o.out);
  std::optional<FigureTarget> figure;
  if (!o.figure.empty()) figure = parse_figure_option(o.figure, o.force);
  wrist::WorkspaceOptions wo;
  wo.step = o.step_deg * kDeg;
  // The grid (and its CSV rows with --out) within the memory budget, before it is allocated.
  check_allocation((180.0 / o.step_deg + 1) * (360.0 / o.step_deg + 1),
                   sizeof(wrist::WorkspaceSample) + (o.out.empty() ? 0.0 : 100.0), "--step",
                   "the workspace grid");
  const wrist::Workspace w = wrist::reachable_workspace(g, wo);
  int reachable = 0;
  for (const auto& s : w.samples) reachable += s.reachable;
  // The figure first: gnuplot is what most likely fails, and then nothing is written.
  if (figure) {
    // Azimuth across, tilt down (0 at the top); unreachable directions are NaN (grey).
    const int nt = w.tilt_count, na = w.azimuth_count;
    Eigen::VectorXd azimuth(na), tilt(nt);
    Eigen::MatrixXd measure(na, nt);
    for (int i = 0; i < nt; ++i) {
      for (int j = 0; j < na; ++j) {
        const auto& p = w.samples[static_cast<std::size_t>(i) * na + j];
        if (i == 0) azimuth[j] = p.azimuth / kDeg;
        if (j == 0) tilt[i] = p.tilt / kDeg;
        measure(j, i) =
            p.reachable ? p.theta4_measure / kDeg : std::numeric_limits<double>::quiet_NaN();
      }
    }
    const auto& L = g.limits();
    report::FigureOptions fo;
    fo.title = fmt::format(
        "Reachable drill axes (grey: unreachable), {:.1f} % of the sphere\n"
        "limits theta4 [{:.0f},{:.0f}], theta5 [{:.0f},{:.0f}], theta6 [{:.0f},{:.0f}] deg",
        100 * w.reachable_fraction, L.theta4.lower / kDeg, L.theta4.upper / kDeg,
        L.theta5.lower / kDeg, L.theta5.upper / kDeg, L.theta6.lower / kDeg, L.theta6.upper / kDeg);
    fo.xlabel = "azimuth of the axis from +x towards +y (deg)";
    fo.ylabel = "tilt of the axis from +z (deg)";
    fo.width_px = 900;
    fo.height_px = 700;
    fo.overwrite = true;  // the staged file
    fo.formats = figure->format;
    report::HeatmapOptions ho;
    ho.zlabel = "feasible theta4 (deg)";
    ho.reverse_y = true;
    report::plot_heatmap(stage_figure(outputs, o.figure), azimuth, tilt, measure, fo, ho);
  }
  if (!o.out.empty()) {
    std::string csv = "tilt_deg,azimuth_deg,x,y,z,reachable,theta4_measure_deg\n";
    for (const auto& s : w.samples) {
      csv += fmt::format("{:.6f},{:.6f},{:.12f},{:.12f},{:.12f},{},{:.6f}\n", s.tilt / kDeg,
                         s.azimuth / kDeg, s.axis.x(), s.axis.y(), s.axis.z(), s.reachable ? 1 : 0,
                         s.theta4_measure / kDeg);
    }
    outputs.add_file(o.out, csv);
  }
  outputs.commit();
  if (o.json) {
    print_json({{"reachable_fraction", w.reachable_fraction},
                {"directions", w.samples.size()},
                {"reachable_directions", reachable},
                {"step_deg", o.step_deg}},
               JsonLayout::compact);
  } else {
    fmt::print("{} of {} grid directions reachable; {:.2f} % of the sphere (area-weighted)\n",
               reachable, w.samples.size(), 100 * w.reachable_fraction);
  }
}

}  // namespace

void add_wrist_workspace(CLI::App& wrist) {
  auto o = std::make_shared<WorkspaceCliOptions>();
  CLI::App* c = wrist.add_subcommand(
      "workspace", "Reachable drill axes on the sphere for the joint limits (paper Fig. 14)");
  c->add_option("--geometry", o->geometry, "Geometry file (JSON); default: built-in wrist");
  c->add_option("--step", o->step_deg, "Grid step in tilt and azimuth, degrees")
      ->capture_default_str();
  c->add_option("--out", o->out, "Write the grid as CSV");
  c->add_option("--figure", o->figure, "Write the map, .png or .svg (gnuplot)");
  c->add_flag("--force", o->force, "Overwrite existing output files");
  c->add_flag("--json", o->json, "Print one JSON object {reachable_fraction, ...}");
  c->callback([o] { run_wrist_workspace(*o); });
}

}  // namespace axisid::app

// `axisid wrist workspace`: the reachable drill axes on the sphere for the joint limits
// (paper Fig. 14), as CSV data and a gnuplot figure.
#include <fmt/core.h>

#include <nlohmann/json.hpp>

#include <filesystem>
#include <memory>
#include <string>

#include "axisid/axis/errors.hpp"
#include "axisid/axis/file_io.hpp"
#include "axisid/wrist/workspace.hpp"
#include "commands.hpp"

namespace axisid::app {

namespace wrist_cli {  // defined in wrist_command.cpp
wrist::WristGeometry load_geometry_option(const std::string& path);
void print_json(const nlohmann::json& j);
void render_figure(const std::filesystem::path& figure, const std::string& script, bool force);
}  // namespace wrist_cli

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
  if (!o.out.empty() && !o.force && std::filesystem::exists(o.out)) {
    throw InputError(o.out, "", "output exists; pass --force to overwrite it");
  }
  wrist::WorkspaceOptions wo;
  wo.step = o.step_deg * kDeg;
  const wrist::Workspace w = wrist::reachable_workspace(g, wo);
  int reachable = 0;
  for (const auto& s : w.samples) reachable += s.reachable;
  if (!o.out.empty()) {
    std::string csv = "tilt_deg,azimuth_deg,x,y,z,reachable,theta4_measure_deg\n";
    for (const auto& s : w.samples) {
      csv += fmt::format("{:.6f},{:.6f},{:.12f},{:.12f},{:.12f},{},{:.6f}\n", s.tilt / kDeg,
                         s.azimuth / kDeg, s.axis.x(), s.axis.y(), s.axis.z(),
                         s.reachable ? 1 : 0, s.theta4_measure / kDeg);
    }
    write_file_atomic(o.out, csv, o.force);
  }
  if (!o.figure.empty()) {
    std::string s = "$ws << EOD\n";
    for (int i = 0; i < w.tilt_count; ++i) {
      for (int j = 0; j < w.azimuth_count; ++j) {
        const auto& p = w.samples[static_cast<std::size_t>(i) * w.azimuth_count + j];
        s += fmt::format("{:.4f} {:.4f} {:.4f}\n", p.azimuth / kDeg, p.tilt / kDeg,
                         p.reachable ? p.theta4_measure / kDeg : -1.0);
      }
      s += "\n";
    }
    const auto& L = g.limits();
    s += fmt::format(
        "EOD\nset title \"Reachable drill axes (grey: unreachable), {:.1f} % of the sphere\\n"
        "limits theta4 [{:.0f},{:.0f}], theta5 [{:.0f},{:.0f}], theta6 [{:.0f},{:.0f}] deg\"\n"
        "set xlabel 'azimuth of the axis from +x towards +y (deg)'\n"
        "set ylabel 'tilt of the axis from +z (deg)'\nset cblabel 'feasible theta4 (deg)'\n"
        "set palette defined (-1 'grey80', -0.001 'grey80', 0 'dark-blue', 120 'cyan', 240 "
        "'yellow', 360 'red')\nset cbrange [-1:*]\nset xrange [-180:180]\nset yrange [180:0]\n"
        "plot $ws using 1:2:3 with image notitle\n",
        100 * w.reachable_fraction, L.theta4.lower / kDeg, L.theta4.upper / kDeg,
        L.theta5.lower / kDeg, L.theta5.upper / kDeg, L.theta6.lower / kDeg,
        L.theta6.upper / kDeg);
    wrist_cli::render_figure(o.figure, s, o.force);
  }
  if (o.json) {
    wrist_cli::print_json({{"reachable_fraction", w.reachable_fraction},
                           {"directions", w.samples.size()},
                           {"reachable_directions", reachable},
                           {"step_deg", o.step_deg}});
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

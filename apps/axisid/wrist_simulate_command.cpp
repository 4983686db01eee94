// `axisid wrist simulate`: the closed loop of docs/closed_loop.md. Runs a scenario
// (datasets/scenarios/) with the orientation controller commanding three axis models, prints the
// metrics, and optionally writes the time log (CSV) and a report (figures + HTML). Algorithms live
// in libaxis (axisid/wrist/closed_loop_simulation.hpp); figures through libident's plot.hpp.
#include <fmt/core.h>
#include <fmt/format.h>

#include <nlohmann/json.hpp>

#include <array>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <memory>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include "app_support.hpp"
#include "axisid/axis/errors.hpp"
#include "axisid/axis/file_io.hpp"
#include "axisid/axis/model_file.hpp"
#include "axisid/report/plot.hpp"
#include "axisid/report/report.hpp"
#include "axisid/wrist/closed_loop_simulation.hpp"
#include "axisid/wrist/scenario.hpp"
#include "commands.hpp"
#include "wrist_support.hpp"

namespace axisid::app {

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;
constexpr const char* kJoint[3] = {"theta4", "theta5", "theta6"};

struct SimulateCliOptions {
  std::string scenario;
  std::string axes;
  std::string geometry;
  std::string report;
  std::string out;
  axis::IntegratorKind integrator = axis::IntegratorKind::exact;
  std::optional<wrist::Theta4Strategy> strategy;  ///< the scenario's unless given
  std::optional<wrist::ControllerTiming> timing;  ///< the scenario's unless given
  bool force = false;
  bool json = false;
  bool no_prediction = false;
};

std::vector<std::string> split_paths(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) out.push_back(item);
  if (out.size() != 3 || out[0].empty() || out[1].empty() || out[2].empty()) {
    throw UsageError("--axes expects three model files A4,A5,A6 (theta4, theta5, theta6), got '" +
                     text + "'");
  }
  return out;
}

nlohmann::json per_joint(const std::array<double, 3>& v, double scale = 1.0) {
  nlohmann::json j = nlohmann::json::object();
  for (int k = 0; k < 3; ++k) j[kJoint[k]] = v[k] * scale;
  return j;
}

nlohmann::json metrics_json(const wrist::ClosedLoopResult& r, const wrist::Scenario& sc,
                            const std::vector<std::string>& axes, double wall) {
  const auto& m = r.metrics;
  nlohmann::json d = nlohmann::json::array();
  for (const auto& x : m.disturbances) {
    d.push_back({{"kind", std::string(wrist::to_string(x.kind))},
                 {"index", x.index},
                 {"start_s", x.start},
                 {"end_s", x.end},
                 {"time_to_within_s",
                  x.time_to_within ? nlohmann::json(*x.time_to_within) : nlohmann::json(nullptr)},
                 {"max_error_deg", x.max_error / kDeg}});
  }
  nlohmann::json ev = nlohmann::json::array();
  for (const auto& e : m.events) {
    ev.push_back(
        {{"t", e.time},
         {"kind", std::string(wrist::to_string(e.kind))},
         {"joint", e.joint >= 0 ? nlohmann::json(kJoint[e.joint]) : nlohmann::json(nullptr)},
         {"detail", e.detail}});
  }
  nlohmann::json range = nlohmann::json::object();
  nlohmann::json servo = nlohmann::json::object();
  for (int k = 0; k < 3; ++k) {
    range[kJoint[k]] = {m.joint_min[k] / kDeg, m.joint_max[k] / kDeg};
    const auto& c = r.servos[k].loop;
    const auto& comp = r.servos[k].compensation;
    servo[kJoint[k]] = {{"kpos", c.kpos},
                        {"kp", c.kp},
                        {"ki", c.ki},
                        {"u_max_pi", c.u_max},
                        {"command_limit", r.servos[k].command_limit},
                        {"w_max", c.w_max},
                        {"Ts", c.Ts},
                        {"play_half", comp.play_half},
                        {"dead_pos", comp.dead_pos},
                        {"dead_neg", comp.dead_neg}};
  }
  return {
      {"scenario", sc.name},
      {"duration_s", sc.duration},
      {"controller_hz", sc.controller.rate_hz},
      {"axis_hz", sc.axis_hz},
      {"axes", axes},
      {"error_deg",
       {{"rms", m.rms_error / kDeg}, {"max", m.max_error / kDeg}, {"final", m.final_error / kDeg}}},
      {"settle_threshold_deg", sc.settle_threshold / kDeg},
      {"disturbances", d},
      {"peak_speed_deg_s", per_joint(m.peak_speed, 1.0 / kDeg)},
      {"peak_speed_rad_s", per_joint(m.peak_speed)},
      {"peak_current", per_joint(m.peak_current)},
      {"peak_command", per_joint(m.peak_command)},
      {"speed_limit_deg_s", per_joint(sc.controller.speed_limit, 1.0 / kDeg)},
      {"current_limit", per_joint(sc.limits.current)},
      {"joint_range_deg", range},
      {"limits_respected",
       {{"joints", m.joint_limits_respected},
        {"speed", m.speed_limits_respected},
        {"current", m.current_limits_respected}}},
      {"safety_events", ev},
      {"steady_hold",
       {{"current_ripple", per_joint(m.current_ripple)},
        {"ripple_limit", sc.ripple_limit},
        {"ripple_within_limit", m.ripple_within_limit},
        {"max_error_deg", m.quiet_max_error / kDeg},
        {"seconds", m.quiet_seconds}}},
      {"prediction",
       {{"enabled", sc.controller.prediction.enabled},
        {"lead_s", sc.controller.prediction.lead},
        {"acceleration_noise_deg_s2", sc.controller.prediction.filter.acceleration_noise / kDeg}}},
      {"counts",
       {{"controller_steps", m.controller_steps},
        {"stale_steps", m.stale_steps},
        {"unreachable_steps", m.unreachable_steps},
        {"rate_limited_steps", m.rate_limited_steps},
        {"saturated_samples", m.saturated_samples},
        {"switching_events", m.switching_events}}},
      {"final_state", std::string(wrist::to_string(m.final_state))},
      {"initial_joints_deg",
       {r.initial_joints.theta4 / kDeg, r.initial_joints.theta5 / kDeg,
        r.initial_joints.theta6 / kDeg}},
      {"servo", servo},
      {"wall_seconds", wall},
      {"real_time_factor", wall > 0 ? sc.duration / wall : 0.0},
  };
}

Eigen::VectorXd column(const std::vector<double>& v, double scale = 1.0) {
  Eigen::VectorXd x(static_cast<Eigen::Index>(v.size()));
  for (std::size_t k = 0; k < v.size(); ++k) x(static_cast<Eigen::Index>(k)) = v[k] * scale;
  return x;
}

void write_report(const std::filesystem::path& dir, const wrist::ClosedLoopResult& r,
                  const wrist::Scenario& sc, const nlohmann::json& metrics,
                  const std::array<axis::ModelFile, 3>& axes, bool force) {
  if (!report::gnuplot_available()) {
    throw report::PlotError("--report needs gnuplot on PATH (Debian: apt-get install gnuplot)");
  }
  std::filesystem::create_directories(dir);
  const auto& L = r.log;
  const Eigen::VectorXd t = column(L.t);
  report::HtmlReport rep("axisid wrist simulate: " + sc.name);
  rep.add_section("Scenario");
  rep.add_paragraph(sc.description);
  rep.add_paragraph(fmt::format(
      "Duration {} s; orientation controller {} Hz, stepping {}; axis loops {} Hz; navigation "
      "{} Hz, latency {} ms, rotation noise {} deg, position noise {} mm, frame loss {} %.",
      sc.duration, sc.controller.rate_hz,
      sc.controller_timing == wrist::ControllerTiming::frame_arrival
          ? "as each frame arrives (timing frame-arrival)"
          : "at k / rate (timing clock)",
      sc.axis_hz, sc.navigation.rate_hz, sc.navigation.latency * 1e3,
      sc.navigation.rotation_noise / kDeg, sc.navigation.position_noise_mm,
      100 * sc.navigation.frame_loss_probability));

  report::FigureOptions fo;
  fo.overwrite = force;
  fo.xlabel = "t [s]";
  fo.title = "Drill-axis angular error";
  fo.ylabel = "error [deg]";
  const Eigen::VectorXd thr = Eigen::VectorXd::Constant(t.size(), sc.settle_threshold / kDeg);
  const auto err = report::plot_time_series(
      dir / "error",
      {{"angular error", t, column(L.error, 1.0 / kDeg), false}, {"threshold", t, thr, false}}, fo);
  // One colour per joint in every figure; a joint's set-point is its colour, dashed.
  constexpr const char* kColour[3] = {"#1f77b4", "#d62728", "#2ca02c"};
  std::vector<report::Curve> joints, speeds, currents;
  const bool same_unit = axes[0].units.i == axes[1].units.i && axes[1].units.i == axes[2].units.i;
  for (int j = 0; j < 3; ++j) {
    report::Curve q{std::string(kJoint[j]), t, column(L.q[j], 1.0 / kDeg), false};
    q.colour = kColour[j];
    report::Curve sp{std::string(kJoint[j]) + " set-point", t, column(L.setpoint[j], 1.0 / kDeg),
                     false};
    sp.colour = kColour[j];
    sp.dashed = true;
    joints.push_back(q);
    joints.push_back(sp);
    report::Curve w{std::string(kJoint[j]), t, column(L.w[j], 1.0 / kDeg), false};
    w.colour = kColour[j];
    speeds.push_back(w);
    // Currents in the model file's unit of i (the label says which when the axes differ).
    const std::string& unit = axes[j].units.i;
    report::Curve i{std::string(kJoint[j]) + (same_unit || unit.empty() ? "" : " [" + unit + "]"),
                    t, column(L.i[j]), false};
    i.colour = kColour[j];
    currents.push_back(i);
  }
  const std::string current_label = same_unit && !axes[0].units.i.empty()
                                        ? "current [" + axes[0].units.i + "]"
                                        : "current [unit of each axis, see key]";
  fo.title = "Joint angles and set-points";
  fo.ylabel = "angle [deg]";
  const auto jf = report::plot_time_series(dir / "joints", joints, fo);
  fo.title = "Joint speeds";
  fo.ylabel = "speed [deg/s]";
  const auto sf = report::plot_time_series(dir / "speeds", speeds, fo);
  fo.title = "Axis currents";
  fo.ylabel = current_label;
  const auto cf = report::plot_time_series(dir / "currents", currents, fo);

  rep.add_section("Metrics");
  const auto& e = metrics["error_deg"];
  rep.add_table("Drill-axis angular error", {"RMS [deg]", "max [deg]", "final [deg]"},
                {{fmt::format("{:.4f}", e["rms"].get<double>()),
                  fmt::format("{:.4f}", e["max"].get<double>()),
                  fmt::format("{:.4f}", e["final"].get<double>())}});
  std::vector<std::vector<std::string>> drows;
  for (const auto& d : r.metrics.disturbances) {
    drows.push_back({std::string(wrist::to_string(d.kind)), fmt::format("{}", d.index),
                     fmt::format("{:.3f}", d.start), fmt::format("{:.3f}", d.end),
                     d.time_to_within ? fmt::format("{:.3f}", *d.time_to_within) : "never",
                     fmt::format("{:.4f}", d.max_error / kDeg)});
  }
  rep.add_table(
      fmt::format("Disturbances: time to within {:.2f} deg after each", sc.settle_threshold / kDeg),
      {"kind", "index", "start [s]", "end [s]", "time to within [s]", "max error [deg]"}, drows);
  std::vector<std::vector<std::string>> prow;
  for (int j = 0; j < 3; ++j) {
    prow.push_back({kJoint[j], fmt::format("{:.3f}", r.metrics.peak_speed[j] / kDeg),
                    fmt::format("{:.3f}", sc.controller.speed_limit[j] / kDeg),
                    fmt::format("{:.2f} {}", r.metrics.peak_current[j], axes[j].units.i),
                    fmt::format("{:.2f} {}", sc.limits.current[j], axes[j].units.i),
                    fmt::format("[{:.3f}, {:.3f}]", r.metrics.joint_min[j] / kDeg,
                                r.metrics.joint_max[j] / kDeg)});
  }
  rep.add_table("Peaks and limits",
                {"joint", "peak speed [deg/s]", "limit", "peak current", "limit", "range [deg]"},
                prow);
  std::vector<std::vector<std::string>> erows;
  for (const auto& x : r.metrics.events) {
    erows.push_back({fmt::format("{:.3f}", x.time), std::string(wrist::to_string(x.kind)),
                     x.joint >= 0 ? kJoint[x.joint] : "", x.detail});
  }
  rep.add_table("Safety events", {"t [s]", "kind", "joint", "detail"}, erows);
  rep.add_section("Figures");
  rep.add_figure(err, "Drill-axis angular error (true axes), with the settling threshold");
  rep.add_figure(jf, "Joint angles (true) and the controller's set-points");
  rep.add_figure(sf, "Joint speeds");
  rep.add_figure(cf, "Axis currents");
  rep.write(dir, force);
}

void run_wrist_simulate(const SimulateCliOptions& o) {
  const auto paths = split_paths(o.axes);
  wrist::ClosedLoopOptions copt;
  copt.integrator = o.integrator;
  OutputSet outputs(o.force);  // --out and --report, committed together
  if (!o.out.empty()) outputs.check_file(o.out);
  if (!o.report.empty()) outputs.check_folder(o.report);
  wrist::Scenario sc = wrist::load_scenario(o.scenario);
  if (o.strategy) sc.controller.theta4.strategy = *o.strategy;
  if (o.timing) sc.controller_timing = *o.timing;
  if (o.no_prediction) sc.controller.prediction.enabled = false;
  const wrist::WristGeometry g = wrist_cli::load_geometry_option(o.geometry);
  std::array<axis::ModelFile, 3> axes;
  for (int j = 0; j < 3; ++j) axes[j] = axis::load_model_file(paths[j]);
  copt.log_every = (o.out.empty() && o.report.empty()) ? 0 : 1;

  const auto start = std::chrono::steady_clock::now();
  wrist::ClosedLoopResult r;
  try {
    r = wrist::run_closed_loop(sc, g, axes, copt);
  } catch (const std::invalid_argument& e) {
    // The scenario or an axis could not be set up: that is the input's fault.
    throw InputError(o.scenario, "", e.what());
  }
  const double wall =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const nlohmann::json metrics = metrics_json(r, sc, paths, wall);
  if (!o.out.empty()) outputs.add_file(o.out, wrist::format_log_csv(r, sc));
  if (!o.report.empty()) write_report(outputs.add_folder(o.report), r, sc, metrics, axes, true);
  outputs.commit();
  if (o.json) {
    print_json(metrics, JsonLayout::compact);
    return;
  }
  const auto& m = r.metrics;
  fmt::print("scenario {}: {} s in {:.3f} s ({:.0f}x real time)\n", sc.name, sc.duration, wall,
             sc.duration / wall);
  fmt::print("angular error: RMS {:.4f} deg, max {:.4f} deg, final {:.4f} deg\n",
             m.rms_error / kDeg, m.max_error / kDeg, m.final_error / kDeg);
  for (const auto& d : m.disturbances) {
    fmt::print("  {} {} ({:.2f}-{:.2f} s): max {:.3f} deg, within {:.2f} deg after {}\n",
               wrist::to_string(d.kind), d.index, d.start, d.end, d.max_error / kDeg,
               sc.settle_threshold / kDeg,
               d.time_to_within ? fmt::format("{:.3f} s", *d.time_to_within) : "never");
  }
  for (int j = 0; j < 3; ++j) {
    fmt::print("{}: peak speed {:.2f} deg/s (limit {:.0f}), peak current {:.1f} (limit {:.0f})\n",
               kJoint[j], m.peak_speed[j] / kDeg, sc.controller.speed_limit[j] / kDeg,
               m.peak_current[j], sc.limits.current[j]);
  }
  if (m.quiet_seconds > 0) {
    fmt::print(
        "steady hold ({:.2f} s): current ripple {:.1f}, {:.1f}, {:.1f} peak to peak "
        "(bound {:g}), max error {:.4f} deg\n",
        m.quiet_seconds, m.current_ripple[0], m.current_ripple[1], m.current_ripple[2],
        sc.ripple_limit, m.quiet_max_error / kDeg);
  }
  for (const auto& e : m.events) {
    fmt::print("event {:.3f} s {}: {}\n", e.time, wrist::to_string(e.kind), e.detail);
  }
  fmt::print("final state: {}\n", wrist::to_string(m.final_state));
}

}  // namespace

void add_wrist_simulate(CLI::App& wrist) {
  auto o = std::make_shared<SimulateCliOptions>();
  CLI::App* c = wrist.add_subcommand(
      "simulate",
      "Closed loop: the orientation controller (paper section 5.2) driving three "
      "axis models through a scenario; prints drill-axis error, peaks, safety events");
  c->add_option("--scenario", o->scenario, "Scenario file (JSON, datasets/scenarios/)")->required();
  c->add_option("--axes", o->axes, "Model files of theta4,theta5,theta6 (comma-separated)")
      ->required();
  c->add_option("--geometry", o->geometry, "Geometry file (JSON); default: built-in wrist");
  c->add_option("--report", o->report, "Write figures and index.html into this folder");
  c->add_option("--out", o->out, "Write the time log (CSV, 1 row per axis sample)");
  add_enum_option(c, "--integrator", o->integrator, "Integrator of the axes");
  add_enum_option(c, "--strategy", o->strategy, "Override the scenario's theta4 choice");
  add_enum_option(c, "--timing", o->timing,
                  "Override the scenario's controller timing: a step as each navigation frame "
                  "arrives (frame-arrival) or at k / controller_hz (clock)");
  c->add_flag("--no-prediction", o->no_prediction,
              "Use the newest poses as measured, without prediction or velocity feed-forward");
  c->add_flag("--force", o->force, "Overwrite existing output files");
  c->add_flag("--json", o->json, "Print the metrics as one JSON object");
  c->callback([o] { run_wrist_simulate(*o); });
}

}  // namespace axisid::app

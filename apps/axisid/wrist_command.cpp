// `axisid wrist ...`: the wrist's geometry (docs/wrist.md). This file registers the subcommand,
// holds the helpers shared by the wrist_*_command.cpp files (declared in wrist_support.hpp) and the
// `fk` and `ik` sub-subcommands. Algorithms live in libaxis (axisid/wrist/*.hpp).
#include <fmt/core.h>
#include <fmt/format.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <memory>
#include <numbers>
#include <optional>
#include <string>
#include <vector>

#include "app_support.hpp"
#include "axisid/axis/errors.hpp"
#include "axisid/wrist/geometry.hpp"
#include "axisid/wrist/inverse_kinematics.hpp"
#include "axisid/wrist/kinematics.hpp"
#include "commands.hpp"
#include "wrist_support.hpp"

namespace axisid::app {

namespace wrist_cli {

constexpr double kDeg = std::numbers::pi / 180.0;

wrist::WristGeometry load_geometry_option(const std::string& path) {
  if (path.empty()) return wrist::WristGeometry{};
  return wrist::load_geometry(path);
}

wrist::Joints parse_joints_deg(const std::string& text, const std::string& option) {
  const auto v = parse_numbers(text, option, 3);
  return {v[0] * kDeg, v[1] * kDeg, v[2] * kDeg};
}

nlohmann::json joints_deg_json(const wrist::Joints& q) {
  return nlohmann::json::array({q.theta4 / kDeg, q.theta5 / kDeg, q.theta6 / kDeg});
}

nlohmann::json vec_json(const Eigen::Vector3d& v) {
  return nlohmann::json::array({v.x(), v.y(), v.z()});
}

}  // namespace wrist_cli

void add_wrist_errormap(CLI::App& wrist);
void add_wrist_workspace(CLI::App& wrist);
void add_wrist_calibrate(CLI::App& wrist);
void add_wrist_simulate(CLI::App& wrist);  // wrist_simulate_command.cpp (docs/closed_loop.md)

namespace {

using namespace wrist_cli;

// ---- fk ----------------------------------------------------------------------------------
struct FkOptions {
  std::string geometry;
  std::string joints;
  bool json = false;
};

int run_wrist_fk(const FkOptions& o) {
  const wrist::WristGeometry g = load_geometry_option(o.geometry);
  const wrist::Joints q = parse_joints_deg(o.joints, "--joints");
  const wrist::WristPose p = wrist::forward_kinematics(g, q);
  if (o.json) {
    print_json({{"axis", vec_json(p.axis)},
                {"tip", vec_json(p.tip)},
                {"effector", vec_json(p.effector)},
                {"within_limits", g.limits().contains(q)}},
               JsonLayout::compact);
  } else {
    fmt::print("axis     {:.12f} {:.12f} {:.12f}\n", p.axis.x(), p.axis.y(), p.axis.z());
    fmt::print("tip      {:.6f} {:.6f} {:.6f} mm\n", p.tip.x(), p.tip.y(), p.tip.z());
    fmt::print("effector {:.6f} {:.6f} {:.6f} mm\n", p.effector.x(), p.effector.y(),
               p.effector.z());
    if (!g.limits().contains(q)) fmt::print("note: the joints are outside the joint limits\n");
  }
  return 0;
}

// ---- ik ----------------------------------------------------------------------------------
struct IkOptions {
  std::string geometry;
  std::string axis;
  std::optional<double> theta4_deg;
  std::string current = "0,0,0";
  wrist::Theta4Strategy strategy = wrist::Theta4Strategy::least_motion;
  bool json = false;
};

// An angle of the text output of `wrist ik`, in degrees to the micro-degree, like its feasible
// set (1e-6 deg turns a 100 mm tool by 2 nm; the joint encoders resolve about 2e-3 deg); a value
// that rounds to zero is "0.000000", never "-0.000000". --json keeps every digit.
std::string deg6(double v) {
  std::string s = fmt::format("{:.6f}", v);
  if (s.front() == '-' && s.find_first_not_of("-0.") == std::string::npos) s.erase(0, 1);
  return s;
}

int run_wrist_ik(const IkOptions& o) {
  const wrist::WristGeometry g = load_geometry_option(o.geometry);
  const auto a = parse_numbers(o.axis, "--axis", 3);
  Eigen::Vector3d axis(a[0], a[1], a[2]);
  // Typed directions carry rounding (0.3420, 0.9397): within 1e-3 of unit length they are
  // normalised; anything else is refused rather than silently reinterpreted.
  if (!(std::abs(axis.norm() - 1.0) <= 1e-3)) {
    throw UsageError(fmt::format("--axis must be a unit vector (within 1e-3); |({})| = {:.12g}",
                                 o.axis, axis.norm()));
  }
  axis.normalize();
  const wrist::Joints current = parse_joints_deg(o.current, "--current");
  wrist::Theta4ChoiceOptions copt;
  copt.strategy = o.strategy;
  double theta4 = 0.0;
  std::string status;
  if (o.theta4_deg) {
    theta4 = *o.theta4_deg * kDeg;
    if (!std::isfinite(theta4)) throw UsageError("--theta4 must be finite");
  } else {
    const wrist::Theta4Choice c = wrist::choose_theta4(g, axis, current, copt);
    theta4 = c.found ? c.joints.theta4 : current.theta4;
    if (!c.found) status = "unreachable_within_limits";
  }
  const wrist::IkResult r = wrist::inverse_kinematics(g, axis, theta4);
  nlohmann::json sols = nlohmann::json::array();
  nlohmann::json outside = nlohmann::json::array();
  for (int k = 0; k < r.count; ++k) {
    const auto& s = r.solutions[k];
    (s.within_limits ? sols : outside).push_back(joints_deg_json(s.joints));
  }
  const std::optional<wrist::Joints> chosen = wrist::nearest_within_limits(r, current);
  if (status.empty()) {
    status = r.count == 0 ? "unreachable" : !chosen ? "outside_limits" : to_string(r.status);
  }
  // Each interval with its IK branch (0: theta6 = asin(.), 1: theta6 = 180 deg - asin(.)):
  // both branches may be feasible on the same range.
  nlohmann::json feasible = nlohmann::json::array();
  const wrist::FeasibleTheta4 set = wrist::feasible_theta4(g, axis);
  for (int i = 0; i < set.count; ++i) {
    const wrist::Theta4Interval& f = set.intervals[i];
    feasible.push_back(
        {{"branch", f.branch}, {"lower", f.lower / kDeg}, {"upper", f.upper / kDeg}});
  }
  if (o.json) {
    print_json({{"solutions", sols},
                {"chosen", chosen ? joints_deg_json(*chosen) : nlohmann::json(nullptr)},
                {"status", status},
                {"theta4", theta4 / kDeg},
                {"outside_limits", outside},
                {"feasible_theta4", feasible},
                {"strategy", o.theta4_deg ? "given" : std::string(to_string(o.strategy))}},
               JsonLayout::compact);
  } else {
    const auto three = [](const nlohmann::json& s) {
      return fmt::format("{} {} {}", deg6(s[0].get<double>()), deg6(s[1].get<double>()),
                         deg6(s[2].get<double>()));
    };
    fmt::print("status  {}\ntheta4  {} deg\n", status, deg6(theta4 / kDeg));
    for (const auto& s : sols) fmt::print("solution  {} deg\n", three(s));
    for (const auto& s : outside) fmt::print("outside limits  {} deg\n", three(s));
    if (chosen) fmt::print("chosen    {} deg\n", three(joints_deg_json(*chosen)));
    for (const auto& f : feasible) {
      fmt::print("feasible theta4  [{}, {}] deg  branch {}\n", deg6(f["lower"].get<double>()),
                 deg6(f["upper"].get<double>()), f["branch"].get<int>());
    }
  }
  if (!chosen) {
    throw InputError("--axis " + o.axis, "",
                     "no solution within the joint limits (" + status + ")");
  }
  return 0;
}

}  // namespace

void add_wrist(CLI::App& app) {
  CLI::App* wrist = app.add_subcommand(
      "wrist",
      "Wrist geometry: forward and inverse kinematics, tolerance maps, workspace, "
      "calibration (angles in degrees, lengths in mm)");
  wrist->require_subcommand(1);

  auto fk = std::make_shared<FkOptions>();
  CLI::App* fkc = wrist->add_subcommand("fk", "Drill axis, tip and effector point of joints");
  fkc->add_option("--geometry", fk->geometry, "Geometry file (JSON); default: built-in wrist");
  fkc->add_option("--joints", fk->joints, "T4,T5,T6 in degrees")->required();
  fkc->add_flag("--json", fk->json, "Print one JSON object {axis, tip, effector}");
  fkc->callback([fk] { run_wrist_fk(*fk); });

  auto ik = std::make_shared<IkOptions>();
  CLI::App* ikc = wrist->add_subcommand(
      "ik",
      "Joint solutions pointing the drill along an axis (closed form; theta4 given or "
      "chosen)");
  ikc->add_option("--geometry", ik->geometry, "Geometry file (JSON); default: built-in wrist");
  ikc->add_option("--axis", ik->axis, "X,Y,Z unit drill axis in the flag frame")->required();
  ikc->add_option("--theta4", ik->theta4_deg, "theta4 in degrees; chosen when absent");
  ikc->add_option("--current", ik->current, "Current joints T4,T5,T6 in degrees")
      ->capture_default_str();
  add_enum_option(ikc, "--strategy", ik->strategy,
                  "theta4 choice (paper: 1-degree steps as in the paper)");
  ikc->add_flag("--json", ik->json, "Print one JSON object {solutions, chosen, status, ...}");
  ikc->callback([ik] { run_wrist_ik(*ik); });

  add_wrist_errormap(*wrist);
  add_wrist_workspace(*wrist);
  add_wrist_calibrate(*wrist);
  add_wrist_simulate(*wrist);
}

}  // namespace axisid::app

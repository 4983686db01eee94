// Helpers shared by the wrist subcommands, defined in wrist_command.cpp. Number lists, JSON
// output and --figure paths: app_support.hpp, as for the other subcommands.
#pragma once

#include <nlohmann/json.hpp>

#include <string>

#include "axisid/wrist/geometry.hpp"

namespace axisid::app::wrist_cli {

/// The geometry of `--geometry` (the built-in default when empty).
wrist::WristGeometry load_geometry_option(const std::string& path);
/// "T4,T5,T6" in degrees -> joints in rad; throws UsageError naming `option`.
wrist::Joints parse_joints_deg(const std::string& text, const std::string& option);
/// Joints as a JSON array of three angles in degrees.
nlohmann::json joints_deg_json(const wrist::Joints& q);

}  // namespace axisid::app::wrist_cli

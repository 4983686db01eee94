// Helpers shared by the wrist subcommands, defined in wrist_command.cpp.
#pragma once

#include <nlohmann/json.hpp>

#include <string>

#include "axisid/wrist/geometry.hpp"

namespace axisid::app::wrist_cli {

/// The geometry of `--geometry` (the built-in default when empty).
wrist::WristGeometry load_geometry_option(const std::string& path);
/// Prints one compact JSON object on stdout.
void print_json(const nlohmann::json& j);

}  // namespace axisid::app::wrist_cli

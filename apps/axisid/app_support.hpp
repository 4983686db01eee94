// Small helpers shared by the subcommands: option parsing, JSON output, file output.
#pragma once

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <chrono>
#include <filesystem>
#include <string>
#include <vector>

#include "commands.hpp"

namespace axisid::app {

/// "a,b,c" -> numbers; throws UsageError naming the option and the expected count.
std::vector<double> parse_numbers(const std::string& text, const std::string& option,
                                  std::size_t expected = 0);

/// Prints one JSON object on stdout (the --json contract).
void print_json(const nlohmann::json& j);

/// Elapsed wall time in seconds since `start` (steady clock).
double seconds_since(std::chrono::steady_clock::time_point start);

}  // namespace axisid::app

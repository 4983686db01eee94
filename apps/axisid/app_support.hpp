// Small helpers shared by the subcommands: option parsing, JSON output, file output.
#pragma once

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <chrono>
#include <filesystem>
#include <string>
#include <vector>

#include "axisid/ident/plot.hpp"
#include "commands.hpp"

namespace axisid::app {

/// "a,b,c" -> numbers (blanks around each number allowed); throws UsageError naming the option
/// when an item is not a finite number (an empty item included: "1,,2", "1,2,"), and, when
/// `expected` is not 0, when the count differs.
std::vector<double> parse_numbers(const std::string& text, const std::string& option,
                                  std::size_t expected = 0);

/// Layout of print_json's output.
enum class JsonLayout {
  indented,  ///< two-space indentation (fit, validate, simulate, generate)
  compact,   ///< one line (the wrist subcommands)
};

/// Prints one JSON object on stdout, followed by a line break (the --json contract).
void print_json(const nlohmann::json& j, JsonLayout layout = JsonLayout::indented);

/// Elapsed wall time in seconds since `start` (steady clock).
double seconds_since(std::chrono::steady_clock::time_point start);

/// Where a `--figure FILE` goes: FILE without its extension, and the one format it names.
struct FigureTarget {
  std::filesystem::path stem;
  ident::FigureFormats format = ident::FigureFormats::png;
};

/// Checks a `--figure` value before any work is done. @throws UsageError unless it ends in .png
/// or .svg, axisid::InputError when the file exists and !force.
FigureTarget parse_figure_option(const std::string& path, bool force,
                                 const std::string& option = "--figure");

}  // namespace axisid::app

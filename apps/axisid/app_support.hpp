// Small helpers shared by the subcommands: option parsing, JSON output, file output.
#pragma once

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <chrono>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "axisid/axis/enum_names.hpp"
#include "axisid/axis/file_io.hpp"
#include "axisid/report/plot.hpp"
#include "commands.hpp"

namespace axisid::app {

/// "a,b,c" -> numbers (blanks around each number allowed); throws UsageError naming the option
/// when an item is not a finite number (an empty item included: "1,,2", "1,2,"), and, when
/// `expected` is not 0, when the count differs.
std::vector<double> parse_numbers(const std::string& text, const std::string& option,
                                  std::size_t expected = 0);

/// Validator of an unsigned whole-number option (a seed): digits only, so that "-1" is refused
/// instead of wrapping to 2^64-1.
CLI::Validator whole_number();

/// Binds the option `name` to the enum field `field` through E's name table
/// (axisid/axis/enum_names.hpp): a value that is not one of the table's names is refused by
/// CLI11 with the table's message ("--integrator: unknown integrator 'rk45' (valid: cvode,
/// odeint, exact)", exit 2); the help shows the names as the option's type
/// ("{cvode,odeint,exact}") and the field's name before parsing as the default. Not
/// CLI::CheckedTransformer on a map made from the table: CLI11 2.1's also accepts the
/// enumerators' integers ("--integrator 2": its value_string of an enum is the integer) and
/// words its refusal "Check rk45 value in {...} OR {...} FAILED" instead of the table's line.
template <NamedEnum E, typename Field>
CLI::Option* add_enum_option_to(CLI::App* app, const std::string& name, Field& field,
                                const std::string& description,
                                std::function<std::string()> default_name) {
  CLI::Option* opt = app->add_option(
      name,
      [&field](const CLI::results_t& values) {
        field = parse_enum<E>(values.back());  // the validator let only a name through
        return true;
      },
      description, false, std::move(default_name));
  opt->type_name("{" + enum_names_list<E>(",") + "}");
  opt->check(CLI::Validator(
      [](std::string& value) {
        return find_enum<E>(value) ? std::string() : unknown_enum_message<E>(value);
      },
      ""));
  return opt;
}
template <NamedEnum E>
CLI::Option* add_enum_option(CLI::App* app, const std::string& name, E& field,
                             const std::string& description) {
  return add_enum_option_to<E>(app, name, field, description,
                               [&field] { return std::string(to_string(field)); });
}
/// The same for an optional choice (no default: unset unless given).
template <NamedEnum E>
CLI::Option* add_enum_option(CLI::App* app, const std::string& name, std::optional<E>& field,
                             const std::string& description) {
  return add_enum_option_to<E>(app, name, field, description, {});
}

/// Layout of print_json's output.
enum class JsonLayout {
  indented,  ///< two-space indentation (fit, validate, simulate, generate)
  compact,   ///< one line (the wrist subcommands)
};

/// Prints one JSON object on stdout, followed by a line break (the --json contract).
void print_json(const nlohmann::json& j, JsonLayout layout = JsonLayout::indented);

/// True once print_json() has printed: a failure after that (e.g. `wrist ik` reporting an
/// unreachable axis with exit 1) prints no second JSON object.
bool json_printed() noexcept;

/// `v` rounded to 12 significant digits, so that printed values carry no float noise
/// (-120.00000000000001 deg from a radian round trip prints as -120): far below the precision of
/// any input, far above the printed digits. Non-finite values are returned unchanged.
double tidy(double v);
/// Records the program's command line (main() calls it before parsing), for the provenance of
/// what a run writes.
void set_command_line(int argc, const char* const* argv);
/// The recorded command line: "axisid" and the arguments, each quoted for a POSIX shell when it
/// holds anything but letters, digits and `-_./=,:+@%` (empty before set_command_line).
const std::string& command_line();

/// Flushes stdout; on a write error (a full disk, a closed pipe) prints one line naming standard
/// output and returns 1, else 0.
int check_stdout();

/// Elapsed wall time in seconds since `start` (steady clock).
double seconds_since(std::chrono::steady_clock::time_point start);

/// Where a `--figure FILE` goes: FILE without its extension, and the one format it names.
struct FigureTarget {
  std::filesystem::path stem;
  report::FigureFormats format = report::FigureFormats::png;
};

/// Stages the figure `figure` (a .png or .svg path) in `outputs` and returns the stem to render
/// it to (the hidden staged file without its extension).
std::filesystem::path stage_figure(OutputSet& outputs, const std::string& figure);

/// Checks a `--figure` value before any work is done. @throws UsageError unless it ends in .png
/// or .svg, axisid::InputError when the file exists and !force.
FigureTarget parse_figure_option(const std::string& path, bool force,
                                 const std::string& option = "--figure");

/// Names what CLI11 would misreport before it parses (its requirement checks run before its
/// check for unexpected arguments): an unknown subcommand (`axisid fitt`: "unknown subcommand
/// 'fitt' (valid: ...)"), an unknown option of the chosen subcommand (`fit --bogus`: "fit: unknown
/// option '--bogus'"), and a single-valued option given twice (`validate --model A --model B`).
/// @throws UsageError (exit 2).
void check_command_line(const CLI::App& app, int argc, const char* const* argv);

/// Checks an output file before any work is done (OutputSet::check_file): @throws
/// axisid::InputError (exit 1) when it exists and !force, when it exists and is not a regular
/// file, or when its folder does not exist.
void check_output_file(const std::string& path, bool force);

/// The output checks of validate and compare, before any work: `outs` (per-sample CSV files)
/// must be one per log (UsageError otherwise) and pass outputs.check_file(); `report` must pass
/// outputs.check_folder() (absent, empty, or a previous report with --force).
void check_outputs(const OutputSet& outputs, const std::vector<std::string>& outs, std::size_t logs,
                   const std::string& report);

}  // namespace axisid::app

#include "app_support.hpp"

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <map>

#include <fmt/format.h>

#include "axisid/axis/errors.hpp"

namespace axisid::app {

namespace {
std::string& command_line_storage() {
  static std::string line;
  return line;
}

std::string shell_quoted(const std::string& a) {
  const bool plain = !a.empty() && a.find_first_not_of(
                                       "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ"
                                       "0123456789-_./=,:+@%") == std::string::npos;
  if (plain) return a;
  std::string q = "'";
  for (char c : a) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}
}  // namespace

void set_command_line(int argc, const char* const* argv) {
  std::string line = "axisid";
  for (int k = 1; k < argc; ++k) line += " " + shell_quoted(argv[k]);
  command_line_storage() = line;
}

const std::string& command_line() { return command_line_storage(); }

std::vector<double> parse_numbers(const std::string& text, const std::string& option,
                                  std::size_t expected) {
  std::vector<double> out;
  std::size_t start = 0;
  while (start <= text.size()) {
    const auto end = text.find(',', start);
    const std::string item =
        text.substr(start, end == std::string::npos ? std::string::npos : end - start);
    std::size_t used = 0;
    double v = 0;
    try {
      v = std::stod(item, &used);  // skips leading blanks
    } catch (const std::exception&) {
      used = 0;
    }
    if (used > 0) {
      while (used < item.size() && std::isspace(static_cast<unsigned char>(item[used]))) ++used;
    }
    if (used == 0 || used != item.size() || !std::isfinite(v)) {
      throw UsageError(fmt::format("{}: '{}' is not a number", option, item));
    }
    out.push_back(v);
    if (end == std::string::npos) break;
    start = end + 1;
  }
  if (expected != 0 && out.size() != expected) {
    throw UsageError(
        fmt::format("{} takes {} comma-separated numbers (got {})", option, expected, out.size()));
  }
  return out;
}

namespace {

/// The key path of the first number that is NaN or infinite (JSON would print null), or "".
std::string first_non_finite(const nlohmann::json& j, const std::string& path) {
  if (j.is_number_float()) return std::isfinite(j.get<double>()) ? "" : (path.empty() ? "." : path);
  if (j.is_object()) {
    for (const auto& [k, v] : j.items()) {
      if (auto p = first_non_finite(v, path.empty() ? k : path + "." + k); !p.empty()) return p;
    }
  } else if (j.is_array()) {
    for (std::size_t i = 0; i < j.size(); ++i) {
      if (auto p = first_non_finite(j[i], path + "[" + std::to_string(i) + "]"); !p.empty()) {
        return p;
      }
    }
  }
  return "";
}

bool g_json_printed = false;

}  // namespace

bool json_printed() noexcept { return g_json_printed; }

void print_json(const nlohmann::json& j, JsonLayout layout) {
  // A NaN is not a result: it would print as null and pass with exit 0.
  if (const auto p = first_non_finite(j, ""); !p.empty()) {
    throw NumericalError("result '" + p +
                         "' is not a finite number (NaN or infinite): the "
                         "options or inputs drive the computation out of range; nothing printed");
  }
  g_json_printed = true;
  std::cout << (layout == JsonLayout::compact ? j.dump() : j.dump(2)) << std::endl;
}

double tidy(double v) {
  if (!std::isfinite(v) || v == 0.0) return v;
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.12g", v);
  return std::strtod(buf, nullptr);
}

CLI::Validator whole_number() {
  return CLI::Validator(
      [](std::string& s) -> std::string {
        if (s.empty() || s.size() > 20 || s.find_first_not_of("0123456789") != std::string::npos) {
          return "'" + s.substr(0, 40) + "' is not a whole number in [0, 2^64)";
        }
        return {};
      },
      "UINT", "whole_number");
}

int check_stdout() {
  std::cout.flush();
  errno = 0;
  const bool failed = !std::cout || std::fflush(stdout) != 0 || std::ferror(stdout);
  if (!failed) return 0;
  const int e = errno;
  fmt::print(stderr, "axisid: error: <stdout>: cannot write the output: {}\n",
             e != 0 ? std::strerror(e) : "write error");
  return 1;
}

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

std::filesystem::path stage_figure(OutputSet& outputs, const std::string& figure) {
  std::filesystem::path staged = outputs.add_file_path(figure);
  staged.replace_extension();
  return staged;
}

FigureTarget parse_figure_option(const std::string& path, bool force, const std::string& option) {
  const std::filesystem::path p(path);
  const std::string ext = p.extension().string();
  FigureTarget t;
  if (ext == ".png") {
    t.format = report::FigureFormats::png;
  } else if (ext == ".svg") {
    t.format = report::FigureFormats::svg;
  } else {
    throw UsageError(option + " must end in .png or .svg, got '" + path + "'");
  }
  OutputSet(force).check_file(p);  // its folder exists; absent, or a regular file with --force
  t.stem = p;
  t.stem.replace_extension();
  return t;
}

namespace {

std::vector<const CLI::App*> named_subcommands(const CLI::App& app) {
  return app.get_subcommands([](const CLI::App* a) { return !a->get_name().empty(); });
}

std::string command_path(const CLI::App* app) {
  std::string path;
  for (const CLI::App* a = app; a != nullptr && a->get_parent() != nullptr; a = a->get_parent()) {
    path = a->get_name() + (path.empty() ? "" : " " + path);
  }
  return path;
}

}  // namespace

void check_command_line(const CLI::App& app, int argc, const char* const* argv) {
  const CLI::App* cur = &app;
  std::map<std::string, int> seen;
  bool after_values = false;  // past a "--": everything is a value
  for (int k = 1; k < argc; ++k) {
    const std::string tok = argv[k];
    if (tok == "--") after_values = true;
    if (after_values) continue;
    if (tok == "--help" || tok == "-h" || tok == "--version") return;  // CLI11 answers these
    const auto subs = named_subcommands(*cur);
    if (!subs.empty()) {
      if (tok.rfind("-", 0) == 0) continue;  // an option of the program or a command group
      const auto it = std::find_if(subs.begin(), subs.end(),
                                   [&](const CLI::App* a) { return a->check_name(tok); });
      if (it == subs.end()) {
        std::string valid;
        for (const auto* a : subs) valid += (valid.empty() ? "" : ", ") + a->get_name();
        const std::string where = command_path(cur);
        throw UsageError(fmt::format("unknown {}subcommand '{}' (valid: {})",
                                     where.empty() ? "" : where + " ", tok, valid));
      }
      cur = *it;
      continue;
    }
    if (tok.rfind("--", 0) != 0 || tok.size() == 2) continue;  // a value, or "-x"
    const std::string name = tok.substr(0, tok.find('='));
    const CLI::Option* opt = cur->get_option_no_throw(name);
    if (opt == nullptr) {
      throw UsageError(fmt::format("{}: unknown option '{}'", command_path(cur), name));
    }
    if (opt->get_items_expected_max() == 1 && ++seen[opt->get_name()] == 2) {
      throw UsageError(fmt::format("{}: {} is given twice; it takes one value{}", command_path(cur),
                                   name,
                                   command_path(cur) == "validate" && name == "--model"
                                       ? " (axisid compare --model A --model B compares several)"
                                       : ""));
    }
  }
}

void check_output_file(const std::string& path, bool force) { OutputSet(force).check_file(path); }

void check_outputs(const OutputSet& outputs, const std::vector<std::string>& outs, std::size_t logs,
                   const std::string& report) {
  if (!outs.empty() && outs.size() != logs) {
    throw UsageError(
        fmt::format("--out: one per-sample file per --log is needed ({} --out for {} "
                    "--log)",
                    outs.size(), logs));
  }
  for (const auto& p : outs) outputs.check_file(p);
  if (!report.empty()) outputs.check_folder(report);
}

}  // namespace axisid::app

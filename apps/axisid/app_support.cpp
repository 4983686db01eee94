#include "app_support.hpp"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <map>
#include <algorithm>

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
    const std::string item = text.substr(start, end == std::string::npos ? std::string::npos
                                                                         : end - start);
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
    throw UsageError(fmt::format("{} takes {} comma-separated numbers (got {})", option, expected,
                                 out.size()));
  }
  return out;
}

namespace {
bool g_json_printed = false;
}  // namespace

bool json_printed() noexcept { return g_json_printed; }

void print_json(const nlohmann::json& j, JsonLayout layout) {
  g_json_printed = true;
  std::cout << (layout == JsonLayout::compact ? j.dump() : j.dump(2)) << std::endl;
}

double tidy(double v) {
  if (!std::isfinite(v) || v == 0.0) return v;
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.12g", v);
  return std::strtod(buf, nullptr);
}

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

FigureTarget parse_figure_option(const std::string& path, bool force, const std::string& option) {
  const std::filesystem::path p(path);
  const std::string ext = p.extension().string();
  FigureTarget t;
  if (ext == ".png") {
    t.format = ident::FigureFormats::png;
  } else if (ext == ".svg") {
    t.format = ident::FigureFormats::svg;
  } else {
    throw UsageError(option + " must end in .png or .svg, got '" + path + "'");
  }
  if (!force && std::filesystem::exists(p)) {
    throw InputError(path, "", "output exists; pass --force to overwrite it");
  }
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

void check_output_file(const std::string& path, bool force) {
  const std::filesystem::path p(path);
  std::error_code ec;
  if (!force && std::filesystem::exists(p, ec)) {
    throw InputError(path, "", "output exists; pass --force to overwrite it");
  }
  const std::filesystem::path folder = p.parent_path().empty() ? "." : p.parent_path();
  if (!std::filesystem::is_directory(folder, ec)) {
    throw InputError(path, "",
                     fmt::format("the output folder '{}' does not exist", folder.string()));
  }
}

void check_outputs(const std::vector<std::string>& outs, std::size_t logs,
                   const std::string& report, bool force) {
  if (!outs.empty() && outs.size() != logs) {
    throw UsageError(fmt::format("--out: one per-sample file per --log is needed ({} --out for {} "
                                 "--log)",
                                 outs.size(), logs));
  }
  for (const auto& p : outs) check_output_file(p, force);
  if (!report.empty() && !force &&
      std::filesystem::exists(std::filesystem::path(report) / "index.html")) {
    throw InputError((std::filesystem::path(report) / "index.html").string(), "",
                     "output exists; pass --force to overwrite it");
  }
}

}  // namespace axisid::app

#include "app_support.hpp"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>

#include <fmt/format.h>

#include "axisid/axis/errors.hpp"

namespace axisid::app {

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

void print_json(const nlohmann::json& j, JsonLayout layout) {
  std::cout << (layout == JsonLayout::compact ? j.dump() : j.dump(2)) << std::endl;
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

}  // namespace axisid::app

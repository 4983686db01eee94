#include "app_support.hpp"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>

#include <fmt/format.h>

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
      v = std::stod(item, &used);
    } catch (const std::exception&) {
      used = 0;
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

void print_json(const nlohmann::json& j) { std::cout << j.dump(2) << std::endl; }

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace axisid::app

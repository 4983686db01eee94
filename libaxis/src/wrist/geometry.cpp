#include "axisid/wrist/geometry.hpp"

#include <nlohmann/json.hpp>

#include <fmt/format.h>

#include <cmath>
#include <numbers>
#include <stdexcept>
#include <utility>

#include "axisid/axis/errors.hpp"
#include "axisid/axis/file_io.hpp"
#include "json_input.hpp"

namespace axisid::wrist {

namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180.0;

std::string range_problem(const JointRange& r, const char* name) {
  if (!std::isfinite(r.lower) || !std::isfinite(r.upper))
    return std::string(name) + " is not finite";
  const double tol = 1e-12;
  if (!(r.lower < r.upper) || r.lower < -kPi - tol || r.upper > kPi + tol) {
    return std::string("limits of ") + name + " must satisfy -180 deg <= lower < upper <= 180 deg";
  }
  return {};
}

struct LengthKey {
  const char* key;
  double WristDimensions::*field;
};

constexpr LengthKey kLengthKeys[] = {
    {"Lx0", &WristDimensions::Lx0},   {"Ly0", &WristDimensions::Ly0},
    {"Lz0", &WristDimensions::Lz0},   {"Lx5", &WristDimensions::Lx5},
    {"Lz6", &WristDimensions::Lz6},   {"Lyca", &WristDimensions::Lyca},
    {"Lzca", &WristDimensions::Lzca}, {"Lztool", &WristDimensions::Lztool},
};

constexpr double kMaxLength = 10000.0;  // mm: a larger wrist is a unit mistake (um for mm)

double number_at(const nlohmann::json& j, const std::string& source, const std::string& key) {
  if (!j.is_number()) {
    throw InputError(source, "key '" + key + "'",
                     "must be a number, got " + json_input::describe(j));
  }
  const double v = j.get<double>();
  if (!std::isfinite(v)) throw InputError(source, "key '" + key + "'", "must be finite");
  return v;
}

}  // namespace

double wrap_angle(double a) noexcept {
  if (a > -kPi && a <= kPi) return a;
  a = std::remainder(a, 2.0 * kPi);
  if (a <= -kPi) a += 2.0 * kPi;
  return a;
}

std::string WristDimensions::check() const {
  for (const auto& k : kLengthKeys) {
    if (!std::isfinite(this->*k.field)) return std::string(k.key) + " is not finite";
  }
  if (!std::isfinite(alpha)) return "alpha is not finite";
  if (!(alpha > 0.0 && alpha < kPi / 2)) return "alpha must lie in (0, 90) deg";
  if (Lztool < 0.0) return "Lztool must be >= 0";
  for (const auto& [r, name] :
       {std::pair{&limits.theta4, "theta4"}, std::pair{&limits.theta5, "theta5"},
        std::pair{&limits.theta6, "theta6"}}) {
    if (auto m = range_problem(*r, name); !m.empty()) return m;
  }
  return {};
}

WristGeometry::WristGeometry(const WristDimensions& d) : d_(d) {
  if (auto m = d.check(); !m.empty()) throw std::invalid_argument("wrist geometry: " + m);
  d_.limits.theta4.lower = std::max(d_.limits.theta4.lower, -kPi);
  d_.limits.theta5.lower = std::max(d_.limits.theta5.lower, -kPi);
  d_.limits.theta6.lower = std::max(d_.limits.theta6.lower, -kPi);
  d_.limits.theta4.upper = std::min(d_.limits.theta4.upper, kPi);
  d_.limits.theta5.upper = std::min(d_.limits.theta5.upper, kPi);
  d_.limits.theta6.upper = std::min(d_.limits.theta6.upper, kPi);
  sin_alpha_ = std::sin(d.alpha);
  cos_alpha_ = std::cos(d.alpha);
}

WristGeometry parse_geometry(std::string_view json_text, const std::string& source) {
  // Strict JSON: empty text, syntax errors (line, column), duplicate keys, nesting deeper than
  // 64 levels and numbers beyond a double are refused (json_input.hpp).
  const nlohmann::json j = json_input::parse(json_text, source);
  if (!j.is_object()) {
    throw InputError(source, "",
                     "a geometry file must be a JSON object, got " + json_input::describe(j));
  }
  WristDimensions d;
  for (const auto& [key, value] : j.items()) {
    bool known = key == "alpha" || key == "limits" || key == "description";
    for (const auto& k : kLengthKeys) known = known || key == k.key;
    if (!known) {
      throw InputError(source, "key '" + json_input::printable(key) + "'",
                       "unknown key (valid: Lx0, Ly0, Lz0, Lx5, Lz6, Lyca, Lzca, Lztool, alpha, "
                       "limits, description)");
    }
  }
  for (const auto& k : kLengthKeys) {
    if (!j.contains(k.key))
      throw InputError(source, std::string("key '") + k.key + "'", "missing (mm)");
    d.*k.field = number_at(j[k.key], source, k.key);
    if (!(std::abs(d.*k.field) <= kMaxLength)) {
      throw InputError(source, std::string("key '") + k.key + "'",
                       fmt::format("length {} mm is out of range (must lie in [-{}, {}] mm)",
                                   d.*k.field, kMaxLength, kMaxLength));
    }
  }
  if (d.Lztool < 0.0) throw InputError(source, "key 'Lztool'", "drill length must be >= 0 mm");
  if (!j.contains("alpha")) throw InputError(source, "key 'alpha'", "missing (contra angle, deg)");
  const double alpha_deg = number_at(j["alpha"], source, "alpha");
  if (!(alpha_deg > 0.0 && alpha_deg < 90.0)) {
    throw InputError(source, "key 'alpha'",
                     fmt::format("contra angle must lie in (0, 90) deg, got {}", alpha_deg));
  }
  d.alpha = alpha_deg * kDeg;
  if (j.contains("description") && !j["description"].is_string()) {
    throw InputError(source, "key 'description'",
                     "must be a string, got " + json_input::describe(j["description"]));
  }
  if (j.contains("limits")) {
    const auto& lim = j["limits"];
    if (!lim.is_object()) {
      throw InputError(source, "key 'limits'",
                       "must be an object, got " + json_input::describe(lim));
    }
    for (const auto& [key, value] : lim.items()) {
      JointRange* r = key == "theta4"   ? &d.limits.theta4
                      : key == "theta5" ? &d.limits.theta5
                      : key == "theta6" ? &d.limits.theta6
                                        : nullptr;
      const std::string where = "key 'limits." + json_input::printable(key) + "'";
      if (r == nullptr)
        throw InputError(source, where, "unknown joint (valid: theta4, theta5, theta6)");
      if (!value.is_array() || value.size() != 2) {
        throw InputError(source, where,
                         "must be [lower, upper] in degrees, got " + json_input::describe(value));
      }
      const double lo = number_at(value[0], source, "limits." + key + "[0]");
      const double hi = number_at(value[1], source, "limits." + key + "[1]");
      if (!(lo < hi) || lo < -180.0 || hi > 180.0) {
        throw InputError(source, where,
                         fmt::format("must satisfy -180 <= lower < upper <= 180 (deg), got "
                                     "[{}, {}]",
                                     lo, hi));
      }
      r->lower = lo * kDeg;
      r->upper = hi * kDeg;
    }
  }
  try {
    return WristGeometry(d);
  } catch (const std::invalid_argument& e) {
    // Only reachable through rounding of the degree conversion; name the field it is about.
    const std::string m = e.what();
    std::string key;
    for (const char* k : {"alpha", "theta4", "theta5", "theta6"}) {
      if (m.find(k) != std::string::npos) key = k[0] == 't' ? std::string("limits.") + k : k;
    }
    throw InputError(source, key.empty() ? "" : "key '" + key + "'", m);
  }
}

WristGeometry load_geometry(const std::filesystem::path& path) {
  return parse_geometry(read_input(path, limits::json_bytes), path.string());
}

std::string geometry_to_json(const WristGeometry& g) {
  nlohmann::ordered_json j;
  const WristDimensions& d = g.dimensions();
  for (const auto& k : kLengthKeys) j[k.key] = d.*k.field;
  j["alpha"] = d.alpha / kDeg;
  auto range = [](const JointRange& r) {
    return nlohmann::ordered_json::array({r.lower / kDeg, r.upper / kDeg});
  };
  j["limits"] = {{"theta4", range(d.limits.theta4)},
                 {"theta5", range(d.limits.theta5)},
                 {"theta6", range(d.limits.theta6)}};
  return j.dump(2) + "\n";
}

}  // namespace axisid::wrist

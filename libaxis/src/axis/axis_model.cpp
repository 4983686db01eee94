#include "axisid/axis/axis_model.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>

#include <fmt/format.h>

namespace axisid::axis {

double parameter_upper_limit(Param p) noexcept {
  return p == Param::w0 ? 1e5 : std::numeric_limits<double>::infinity();
}

std::pair<double, double> parameter_valid_range(Param p) noexcept {
  constexpr double inf = std::numeric_limits<double>::infinity();
  switch (p) {
    case Param::K:
    case Param::k:
    case Param::offset: return {-inf, inf};
    default: return {0.0, inf};
  }
}

std::string parameter_unit(Param p, std::string_view u, std::string_view i, std::string_view w) {
  switch (p) {
    case Param::K: return fmt::format("{}/{}", i, u);
    case Param::w0: return "rad/s";
    case Param::xi: return "1";
    case Param::tau_z:
    case Param::T: return "s";
    case Param::i_max:
    case Param::h:
    case Param::d:
    case Param::d_pos:
    case Param::d_neg:
    case Param::Fc:
    case Param::Fc_pos:
    case Param::Fc_neg:
    case Param::offset: return std::string(i);
    case Param::k: return fmt::format("({})/{}", w, i);
    case Param::M: return fmt::format("{} s/({})", i, w);
    case Param::Fv:
    case Param::Fv_pos:
    case Param::Fv_neg: return fmt::format("{}/({})", i, w);
  }
  return "";
}

std::vector<Param> structure_parameters(const AxisStructure& s) {
  std::vector<Param> out;
  out.push_back(Param::K);
  if (s.electronic == Electronic::second_order) {
    out.insert(out.end(), {Param::w0, Param::xi, Param::tau_z});
  }
  switch (s.nonlinearity) {
    case Nonlinearity::none: break;
    case Nonlinearity::deadzone_hysteresis: out.insert(out.end(), {Param::h, Param::d}); break;
    case Nonlinearity::deadzone_hysteresis_asymmetric:
      out.insert(out.end(), {Param::h, Param::d_pos, Param::d_neg});
      break;
    case Nonlinearity::coulomb_viscous: out.insert(out.end(), {Param::Fc, Param::offset}); break;
    case Nonlinearity::coulomb_viscous_asymmetric:
      out.insert(out.end(), {Param::Fc_pos, Param::Fc_neg, Param::offset});
      break;
  }
  const bool asym_viscous = s.nonlinearity == Nonlinearity::coulomb_viscous_asymmetric;
  if (s.mechanics == Mechanics::first_order) {
    out.insert(out.end(), {Param::k, Param::T});
  } else if (asym_viscous) {
    out.insert(out.end(), {Param::M, Param::Fv_pos, Param::Fv_neg});
  } else {
    out.insert(out.end(), {Param::M, Param::Fv});
  }
  return out;
}

AxisModel::AxisModel(AxisStructure s) : structure_(s) {
  set(Param::K, 1.0);
  set(Param::w0, 1000.0);
  set(Param::xi, 0.7);
  set(Param::tau_z, 0.0);
  set(Param::i_max, std::numeric_limits<double>::infinity());
  set(Param::k, 1.0);
  set(Param::T, 1.0);
  set(Param::M, 1.0);
}

AxisModel AxisModel::paper() {
  AxisModel m(AxisStructure{Electronic::second_order, Nonlinearity::deadzone_hysteresis,
                            Mechanics::first_order});
  m.set(Param::K, 0.9955);
  m.set(Param::w0, 730.97);
  m.set(Param::xi, 0.4258);
  m.set(Param::tau_z, 0.0);
  m.set(Param::h, 75.0);
  m.set(Param::d, 115.0);
  m.set(Param::k, 0.5969);
  m.set(Param::T, 0.539);
  return m;
}

std::string AxisModel::check() const {
  auto params = structure_parameters(structure_);
  params.push_back(Param::i_max);
  for (Param p : params) {
    const double v = get(p);
    const auto name = parameter_name(p);
    if (std::isnan(v) || (std::isinf(v) && p != Param::i_max)) {
      return fmt::format("parameter '{}' must be a finite number (got {})", name, v);
    }
    if (v > parameter_upper_limit(p)) {
      return fmt::format(
          "parameter '{}' must be <= {} (got {}; larger values make the "
          "integration's work grow without bound)",
          name, parameter_upper_limit(p), v);
    }
    switch (p) {
      case Param::w0:
      case Param::xi:
      case Param::T:
      case Param::M:
      case Param::i_max:
        if (!(v > 0)) return fmt::format("parameter '{}' must be > 0 (got {})", name, v);
        break;
      case Param::K:
      case Param::k:
        if (v == 0) return fmt::format("parameter '{}' must be nonzero (got 0)", name);
        break;
      case Param::offset: break;
      default:
        if (v < 0) return fmt::format("parameter '{}' must be >= 0 (got {})", name, v);
    }
  }
  if (structure_.nonlinearity == Nonlinearity::coulomb_viscous_asymmetric &&
      structure_.mechanics != Mechanics::inertia) {
    return "nonlinearity 'coulomb_viscous_asymmetric' needs mechanics 'inertia' (its Fv_pos and "
           "Fv_neg replace Fv)";
  }
  return {};
}

void AxisModel::validate() const {
  if (auto msg = check(); !msg.empty()) throw std::invalid_argument(msg);
}

}  // namespace axisid::axis

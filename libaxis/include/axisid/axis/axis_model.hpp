/// @file
/// The axis model of docs/model.md ("Blocks, in series"): electronic device (u -> i), drive
/// nonlinearity, mechanics (-> w), integrator (-> q). Every block is selected by an enum and
/// described by named parameters stored in an enum-indexed table (no string maps inside the
/// library: names are parsed at the file and command-line boundary).
#pragma once

#include <array>
#include <limits>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "axisid/axis/enum_names.hpp"

namespace axisid::axis {

using ::axisid::to_string;

/// Electronic device (PWM + current loop), u -> i.
enum class Electronic {
  static_gain,   ///< i = K*u ("static" in model files)
  second_order,  ///< G_e(s) = K (1 + tau_z s) w0^2 / (s^2 + 2 xi w0 s + w0^2)
};
inline constexpr EnumNames<Electronic, 2> kElectronicNames{
    "electronic structure",
    {{{Electronic::static_gain, "static"}, {Electronic::second_order, "second_order"}}}};
static_assert(kElectronicNames.well_formed());
constexpr const auto& enum_names(Electronic) noexcept { return kElectronicNames; }

/// Drive nonlinearity between the current i and the mechanics.
enum class Nonlinearity {
  none,                            ///< force = i
  deadzone_hysteresis,             ///< play of total width h, then dead zone of total width d
  deadzone_hysteresis_asymmetric,  ///< play h, dead-zone edges at +d_pos and -d_neg
  coulomb_viscous,                 ///< force = i - offset - Fc sign(w), Karnopp stiction
  coulomb_viscous_asymmetric,      ///< Fc_pos/Fc_neg and (inertia) Fv_pos/Fv_neg
};
inline constexpr EnumNames<Nonlinearity, 5> kNonlinearityNames{
    "nonlinearity structure",
    {{{Nonlinearity::none, "none"},
      {Nonlinearity::deadzone_hysteresis, "deadzone_hysteresis"},
      {Nonlinearity::deadzone_hysteresis_asymmetric, "deadzone_hysteresis_asymmetric"},
      {Nonlinearity::coulomb_viscous, "coulomb_viscous"},
      {Nonlinearity::coulomb_viscous_asymmetric, "coulomb_viscous_asymmetric"}}}};
static_assert(kNonlinearityNames.well_formed());
constexpr const auto& enum_names(Nonlinearity) noexcept { return kNonlinearityNames; }

/// Mechanics, force -> velocity.
enum class Mechanics {
  first_order,  ///< T dw/dt = -w + k*force
  inertia,      ///< M dw/dt = force - Fv*w
};
inline constexpr EnumNames<Mechanics, 2> kMechanicsNames{
    "mechanics structure",
    {{{Mechanics::first_order, "first_order"}, {Mechanics::inertia, "inertia"}}}};
static_assert(kMechanicsNames.well_formed());
constexpr const auto& enum_names(Mechanics) noexcept { return kMechanicsNames; }

struct AxisStructure {
  Electronic electronic = Electronic::second_order;
  Nonlinearity nonlinearity = Nonlinearity::deadzone_hysteresis;
  Mechanics mechanics = Mechanics::first_order;
  bool operator==(const AxisStructure&) const = default;
};

/// Every named parameter of every block. Units are those of the log (see `parameter_unit`).
enum class Param : int {
  K,       ///< electronic gain [i/u]
  w0,      ///< current-loop natural frequency [rad/s], > 0
  xi,      ///< current-loop damping [-], > 0
  tau_z,   ///< zero time constant [s], >= 0
  i_max,   ///< current saturation [i], > 0 (infinite: none)
  h,       ///< play (hysteresis) total width [i], >= 0
  d,       ///< dead-zone total width [i], >= 0
  d_pos,   ///< dead-zone upper edge [i], >= 0 (asymmetric variant)
  d_neg,   ///< dead-zone lower edge magnitude [i], >= 0 (asymmetric variant)
  Fc,      ///< Coulomb friction [i], >= 0
  Fc_pos,  ///< Coulomb friction for w > 0 [i], >= 0
  Fc_neg,  ///< Coulomb friction for w < 0 [i], >= 0
  offset,  ///< force offset: the plant sees i - offset [i]
  k,       ///< mechanical gain [w/i], != 0
  T,       ///< mechanical time constant [s], > 0
  M,       ///< inertia [i s / w], > 0
  Fv,      ///< viscous friction [i / w], >= 0
  Fv_pos,  ///< viscous friction for w > 0 [i / w], >= 0
  Fv_neg,  ///< viscous friction for w < 0 [i / w], >= 0
};
inline constexpr int kParamCount = static_cast<int>(Param::Fv_neg) + 1;
// clang-format off
inline constexpr EnumNames<Param, kParamCount> kParamNames{
    "parameter",
    {{{Param::K, "K"},           {Param::w0, "w0"},         {Param::xi, "xi"},
      {Param::tau_z, "tau_z"},   {Param::i_max, "i_max"},   {Param::h, "h"},
      {Param::d, "d"},           {Param::d_pos, "d_pos"},   {Param::d_neg, "d_neg"},
      {Param::Fc, "Fc"},         {Param::Fc_pos, "Fc_pos"}, {Param::Fc_neg, "Fc_neg"},
      {Param::offset, "offset"}, {Param::k, "k"},           {Param::T, "T"},
      {Param::M, "M"},           {Param::Fv, "Fv"},         {Param::Fv_pos, "Fv_pos"},
      {Param::Fv_neg, "Fv_neg"}}}};
// clang-format on
static_assert(kParamNames.well_formed());
constexpr const auto& enum_names(Param) noexcept { return kParamNames; }

/// Name as written in model files ("w0", "Fc_pos", ...): to_string(p).
constexpr std::string_view parameter_name(Param p) noexcept { return to_string(p); }
/// Largest value a parameter may take (+infinity when unbounded above). It bounds the
/// integrators' work: the default integrator's steps grow with the current loop's natural
/// frequency, so w0 is limited to 1e5 rad/s (16 kHz, well above any PWM current loop;
/// w0 = 1e8 took 6.4 s on a 0.3 s log, 1e12 would take hours). Model files, fit bounds and the
/// fit's own search box all stay within it (docs/reliability.md, "Budgets").
double parameter_upper_limit(Param p) noexcept;
/// Parses a parameter name; std::nullopt when unknown (find_enum<Param>).
constexpr std::optional<Param> parse_parameter(std::string_view name) noexcept {
  return find_enum<Param>(name);
}
/// Every valid parameter name, comma-separated (for error messages).
inline std::string parameter_names_list() { return enum_names_list<Param>(); }
/// Unit of a parameter, composed from the log's units of u, i, w (e.g. "mA/mA", "(rad/s)/mA").
std::string parameter_unit(Param p, std::string_view u_unit, std::string_view i_unit,
                           std::string_view w_unit);

/// The closed range of values a parameter may take (the checks of AxisModel::check): [0, inf)
/// for the parameters that are > 0 or >= 0, (-inf, inf) for K, k and offset (K and k != 0 is
/// not a range). Used to clip confidence intervals.
std::pair<double, double> parameter_valid_range(Param p) noexcept;

/// The parameters a structure uses, in a fixed documented order (the order of `Param`).
/// i_max is not listed (optional saturation, never estimated by default).
std::vector<Param> structure_parameters(const AxisStructure& s);

/// The parameter values of an axis. A cheap value: fits rebuild it for every trial.
class AxisModel {
 public:
  /// The paper's axis (section 4): w0 = 730.97, xi = 0.4258, K = 0.9955, tau_z = 0, h = 75 mA,
  /// d = 115 mA, k = 0.5969, T = 0.539 s.
  static AxisModel paper();
  /// Structure with default (neutral) values: K = 1, w0 = 1000, xi = 0.7, k = 1, T = 1, M = 1.
  explicit AxisModel(AxisStructure s = {});

  const AxisStructure& structure() const noexcept { return structure_; }
  double operator[](Param p) const noexcept { return values_[static_cast<int>(p)]; }
  double get(Param p) const noexcept { return values_[static_cast<int>(p)]; }
  /// Sets a value (no check; call validate()).
  void set(Param p, double v) noexcept { values_[static_cast<int>(p)] = v; }

  /// Checks every parameter the structure uses (w0 > 0, xi > 0, K != 0, tau_z >= 0, h >= 0,
  /// d >= 0, k != 0, T > 0, M > 0, Fv >= 0, Fc >= 0, all finite; i_max > 0 or infinite) and the
  /// combination (asymmetric viscous friction needs inertia mechanics).
  /// @return an empty string when valid, otherwise the problem naming the parameter.
  std::string check() const;
  /// @throws std::invalid_argument with check()'s message when invalid.
  void validate() const;

 private:
  AxisStructure structure_;
  std::array<double, kParamCount> values_{};
};

}  // namespace axisid::axis

// The enum name tables (libaxis/include/axisid/axis/enum_names.hpp): every table has one entry
// per enumerator, its names round-trip, no two entries share a name or a value, and the refusal
// lists exactly the names that are read.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstddef>
#include <set>
#include <stdexcept>
#include <string>
#include <string_view>
#include <tuple>
#include <utility>
#include <vector>

#include "axisid/axis/axis_model.hpp"
#include "axisid/axis/controllers.hpp"
#include "axisid/axis/enum_names.hpp"
#include "axisid/axis/simulator.hpp"
#include "axisid/ident/fit.hpp"
#include "axisid/ident/synthetic.hpp"
#include "axisid/ident/validation.hpp"
#include "axisid/wrist/closed_loop_simulation.hpp"
#include "axisid/wrist/inverse_kinematics.hpp"
#include "axisid/wrist/orientation_controller.hpp"
#include "axisid/wrist/scenario.hpp"
#include "axisid/wrist/tolerance.hpp"

namespace {

namespace axis = axisid::axis;
namespace ident = axisid::ident;
namespace wrist = axisid::wrist;

// Every enum with a name table. A new table is added here.
using NamedEnums =
    std::tuple<axis::IntegratorKind, axis::InputHold, axis::SwitchKind, axis::ControllerType,
               axis::VelocityEstimate, axis::Electronic, axis::Nonlinearity, axis::Mechanics,
               axis::Param, wrist::IkStatus, wrist::Theta4Strategy, wrist::ToleranceDistribution,
               wrist::JointPair, wrist::ControllerState, wrist::MotionProfile,
               wrist::SafetyEventKind, wrist::DisturbanceKind, ident::ValidationCriterion,
               ident::InitialStatePolicy, ident::ModelOutputs, ident::DerivedVelocityModel,
               ident::FitInitialStatePolicy, ident::GlobalPolicy, ident::GlobalAlgorithm,
               ident::LocalAlgorithm, ident::Termination, ident::GlobalSearchState, ident::FitStage,
               ident::Excitation>;

// Whether the value V is a declared enumerator, from the compiler's name of the template
// argument: GCC and Clang print a declared one by its name ("V = axisid::axis::IntegratorKind::
// exact") and any other value as a cast ("V = (axisid::axis::IntegratorKind)3"). The values
// 0..kProbe-1 are looked at: every enum here counts from 0 with fewer enumerators than that.
template <auto V>
constexpr std::string_view pretty_name() {
  return __PRETTY_FUNCTION__;
}
template <auto V>
constexpr bool is_enumerator() {
  constexpr std::string_view s = pretty_name<V>();
  constexpr std::size_t at = s.find("V = ");
  static_assert(at != std::string_view::npos, "unexpected __PRETTY_FUNCTION__ layout");
  return s[at + 4] != '(';
}
constexpr int kProbe = 64;

template <typename E, int... I>
std::vector<int> enumerators(std::integer_sequence<int, I...>) {
  std::vector<int> out;
  ((is_enumerator<static_cast<E>(I)>() ? out.push_back(I) : void()), ...);
  return out;
}
template <typename E>
std::vector<int> enumerators() {
  return enumerators<E>(std::make_integer_sequence<int, kProbe>{});
}

template <typename F>
void for_each_enum(F&& f) {
  std::apply([&](auto... e) { (f(e), ...); }, NamedEnums{});
}

std::string what_of(std::string_view w) { return std::string(w); }

enum class Probe { a, b, c = 5 };

TEST(EnumNames, TheEnumeratorProbeSeesDeclaredValuesOnly) {
  // The probe the next test relies on: a, b and c = 5 are declared, 2, 3, 4 and 6.. are not.
  EXPECT_EQ(enumerators<Probe>(), (std::vector<int>{0, 1, 5}));
  EXPECT_EQ(enumerators<axis::IntegratorKind>(), (std::vector<int>{0, 1, 2}));
}

TEST(EnumNames, EveryTableHasOneEntryPerEnumerator) {
  for_each_enum([](auto e) {
    using E = decltype(e);
    const auto& t = axisid::names_of<E>();
    std::vector<int> values;
    for (const auto& entry : t.entries) values.push_back(static_cast<int>(entry.value));
    std::sort(values.begin(), values.end());
    // Also fails when an enumerator lies beyond the probe (the probe would need widening).
    EXPECT_EQ(values, enumerators<E>()) << "table of the " << what_of(t.what);
  });
}

TEST(EnumNames, EveryNameRoundTripsAndOnlyReadNamesParse) {
  for_each_enum([](auto e) {
    using E = decltype(e);
    for (const auto& entry : axisid::names_of<E>().entries) {
      const std::string_view name = axisid::to_string(entry.value);
      EXPECT_EQ(name, entry.name);
      if (entry.read) {
        EXPECT_EQ(axisid::parse_enum<E>(name), entry.value) << name;
      } else {
        EXPECT_FALSE(axisid::find_enum<E>(name).has_value()) << name;
        EXPECT_THROW(axisid::parse_enum<E>(name), std::invalid_argument) << name;
      }
    }
  });
}

TEST(EnumNames, NoTwoEntriesShareANameOrAValue) {
  for_each_enum([](auto e) {
    using E = decltype(e);
    const auto& t = axisid::names_of<E>();
    std::set<std::string_view> names;
    std::set<int> values;
    for (const auto& entry : t.entries) {
      EXPECT_FALSE(entry.name.empty()) << what_of(t.what);
      EXPECT_TRUE(names.insert(entry.name).second) << what_of(t.what) << ": " << entry.name;
      EXPECT_TRUE(values.insert(static_cast<int>(entry.value)).second) << what_of(t.what);
    }
    EXPECT_TRUE(t.well_formed()) << what_of(t.what);
  });
}

TEST(EnumNames, WellFormedRefusesADuplicateNameOrValue) {
  using axisid::EnumNames;
  constexpr EnumNames<Probe, 2> same_name{"probe", {{{Probe::a, "a"}, {Probe::b, "a"}}}};
  constexpr EnumNames<Probe, 2> same_value{"probe", {{{Probe::a, "a"}, {Probe::a, "b"}}}};
  constexpr EnumNames<Probe, 2> empty_name{"probe", {{{Probe::a, "a"}, {Probe::b, ""}}}};
  constexpr EnumNames<Probe, 2> fine{"probe", {{{Probe::a, "a"}, {Probe::b, "b"}}}};
  static_assert(!same_name.well_formed() && !same_value.well_formed() &&
                !empty_name.well_formed() && fine.well_formed());
}

TEST(EnumNames, TheRefusalListsExactlyTheNamesThatAreRead) {
  for_each_enum([](auto e) {
    using E = decltype(e);
    const auto& t = axisid::names_of<E>();
    std::string valid;
    for (const auto& entry : t.entries) {
      if (!entry.read) continue;
      valid += (valid.empty() ? "" : ", ") + std::string(entry.name);
    }
    const std::string expected =
        "unknown " + std::string(t.what) + " 'no such name' (valid: " + valid + ")";
    try {
      axisid::parse_enum<E>("no such name");
      ADD_FAILURE() << "accepted by the table of the " << what_of(t.what);
    } catch (const std::invalid_argument& x) {
      EXPECT_EQ(std::string(x.what()), expected);
    }
    EXPECT_EQ(axisid::enum_names_list<E>(), valid);
  });
}

TEST(EnumNames, TheWordsPrintedAndReadStayTheSame) {
  // The names files, JSON and reports carry (a change here changes outputs and old files).
  EXPECT_EQ(axisid::unknown_enum_message<axis::IntegratorKind>("rk45"),
            "unknown integrator 'rk45' (valid: cvode, odeint, exact)");
  EXPECT_EQ(axisid::enum_names_list<wrist::Theta4Strategy>(" | "),
            "paper | least-motion | largest-margin");
  EXPECT_EQ(axisid::enum_names_list<ident::InitialStatePolicy>(), "zero, model, log");
  EXPECT_EQ(axis::to_string(axis::Electronic::static_gain), "static");
  EXPECT_EQ(ident::to_string(ident::LocalAlgorithm::levenberg_marquardt), "lm");
  EXPECT_EQ(ident::to_string(ident::GlobalPolicy::automatic), "auto");
  EXPECT_EQ(ident::to_string(ident::GlobalSearchState::not_needed), "not needed");
  EXPECT_EQ(ident::to_string(ident::Termination::max_iterations), "max iterations");
  EXPECT_EQ(ident::to_string(ident::InitialStatePolicy::given), "given");
  EXPECT_EQ(axis::parameter_name(axis::Param::Fc_pos), "Fc_pos");
  EXPECT_EQ(axis::parse_parameter("tau_z"), axis::Param::tau_z);
  EXPECT_FALSE(axis::parse_parameter("tau").has_value());
  EXPECT_EQ(axis::to_string(static_cast<axis::IntegratorKind>(7)), "?");
}

}  // namespace

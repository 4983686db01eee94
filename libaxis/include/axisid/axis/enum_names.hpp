/// @file
/// One name table per enum, and from it everything that turns the enum into words and back:
/// to_string(), the parser with its "unknown X 'foo' (valid: a, b, c)" message, and the list of
/// names for help texts. The command line's CLI11 binding is made from the same table in the
/// apps (apps/axisid/app_support.hpp, add_enum_option), so that libaxis needs no CLI11.
///
/// An enum gets its names by a table beside it, found by argument-dependent lookup:
/// @code
/// enum class IntegratorKind { cvode, odeint, exact };
/// inline constexpr EnumNames<IntegratorKind, 3> kIntegratorKindNames{
///     "integrator", {{{IntegratorKind::cvode, "cvode"}, {IntegratorKind::odeint, "odeint"},
///                     {IntegratorKind::exact, "exact"}}}};
/// constexpr const auto& enum_names(IntegratorKind) noexcept { return kIntegratorKindNames; }
/// @endcode
/// Each enumerator has exactly one name: the one printed (JSON, CSV, reports, messages) and the
/// one read (model and scenario files, the command line, Python). An enumerator that is written
/// but never read (InitialStatePolicy::given) is marked `EnumName::read = false`: the parser
/// refuses it and the lists of valid names leave it out. The table's order is the order of those
/// lists. tests/axis/enum_names_test.cpp checks that every table has one entry per enumerator.
#pragma once

#include <array>
#include <concepts>
#include <cstddef>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>

namespace axisid {

/// One enumerator and its name.
template <typename E>
struct EnumName {
  E value;
  std::string_view name;
  /// False for a value that is printed but not accepted as input (it is not in the valid lists).
  bool read = true;
};

/// The names of the N enumerators of E.
template <typename E, std::size_t N>
struct EnumNames {
  /// What the value is, for messages: "integrator" gives "unknown integrator 'foo' (valid: ...)".
  std::string_view what;
  std::array<EnumName<E>, N> entries;

  /// True when no two entries share a value or a name and no name is empty (every table is
  /// static_assert'ed with it where it is defined).
  constexpr bool well_formed() const noexcept {
    for (std::size_t a = 0; a < N; ++a) {
      if (entries[a].name.empty()) return false;
      for (std::size_t b = a + 1; b < N; ++b) {
        if (entries[a].value == entries[b].value || entries[a].name == entries[b].name) {
          return false;
        }
      }
    }
    return !what.empty();
  }
};

/// An enum with a name table: `enum_names(E{})` (found by argument-dependent lookup) returns it.
template <typename E>
concept NamedEnum = std::is_enum_v<E> && requires(E e) {
  enum_names(e).entries;
};

/// The table of E.
template <NamedEnum E>
constexpr const auto& names_of() noexcept {
  return enum_names(E{});
}

/// The name of `e` ("?" for a value outside the enum, e.g. a cast of a wrong integer).
template <NamedEnum E>
constexpr std::string_view to_string(E e) noexcept {
  for (const auto& entry : names_of<E>().entries) {
    if (entry.value == e) return entry.name;
  }
  return "?";
}

/// The enumerator named `name` (only those that are read), or nothing.
template <NamedEnum E>
constexpr std::optional<E> find_enum(std::string_view name) noexcept {
  for (const auto& entry : names_of<E>().entries) {
    if (entry.read && entry.name == name) return entry.value;
  }
  return std::nullopt;
}

/// The names that are read, in the table's order, separated by `separator`: "cvode, odeint,
/// exact" for messages, enum_names_list<E>(" | ") for help texts.
template <NamedEnum E>
std::string enum_names_list(std::string_view separator = ", ") {
  std::string out;
  for (const auto& entry : names_of<E>().entries) {
    if (!entry.read) continue;
    if (!out.empty()) out += separator;
    out += entry.name;
  }
  return out;
}

/// "unknown integrator 'rk45' (valid: cvode, odeint, exact)". `shown` is the refused text as it
/// should be printed (a file reader passes it through its escaping of control characters).
template <NamedEnum E>
std::string unknown_enum_message(std::string_view shown) {
  std::string out = "unknown ";
  out += names_of<E>().what;
  out += " '";
  out += shown;
  out += "' (valid: ";
  out += enum_names_list<E>();
  out += ")";
  return out;
}

/// The enumerator named `name`. @throws std::invalid_argument with unknown_enum_message().
template <NamedEnum E>
E parse_enum(std::string_view name) {
  if (const auto e = find_enum<E>(name)) return *e;
  throw std::invalid_argument(unknown_enum_message<E>(name));
}

}  // namespace axisid

/// @file
/// The number rule shared by every text reader of axisid (CSV logs, measurement tables, option
/// lists; the JSON readers apply the same rule through their parser): a decimal number as
/// std::from_chars reads it (digits, optional fraction and exponent, a leading '-'); a value
/// beyond the range of a double is refused whether it is written with an exponent (1e400) or
/// not (a 400-digit integer); a value below the smallest double rounds to a subnormal or zero.
#pragma once

#include <string_view>

namespace axisid {

enum class NumberStatus {
  ok,            ///< a finite number (or inf/nan spelled out: the caller decides)
  not_a_number,  ///< not a number, or trailing characters
  overflow,      ///< beyond the range of a double
};

/// Parses the whole of `text` (no blanks) into `value` by the rule above.
NumberStatus parse_number(std::string_view text, double& value);

}  // namespace axisid

#include "axisid/axis/number.hpp"

#include <charconv>
#include <cmath>
#include <cstdlib>
#include <string>
#include <system_error>

namespace axisid {

NumberStatus parse_number(std::string_view text, double& value) {
  if (text.empty()) return NumberStatus::not_a_number;
  const auto r = std::from_chars(text.data(), text.data() + text.size(), value);
  if (r.ptr != text.data() + text.size() ||
      (r.ec != std::errc() && r.ec != std::errc::result_out_of_range)) {
    return NumberStatus::not_a_number;
  }
  if (r.ec == std::errc()) return NumberStatus::ok;
  // Out of range: from_chars leaves `value` alone and does not say which way. strtod does:
  // +-HUGE_VAL on overflow, the rounded (sub)normal or zero on underflow.
  const std::string copy(text);
  const double v = std::strtod(copy.c_str(), nullptr);
  if (std::isinf(v)) return NumberStatus::overflow;
  value = v;
  return NumberStatus::ok;
}

}  // namespace axisid

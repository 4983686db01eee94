// Tests of libaxis/src/axis/number.cpp: the one number rule every reader applies
// (docs/reliability.md).
#include "axisid/axis/number.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

namespace {

struct NumberCase {
  const char* text;
  axisid::NumberStatus status;
  double value;  // when ok
};

TEST(NumberRule, OneRuleForEveryReader) {
  const std::string big(400, '9');
  const std::string neg_big = "-" + big;
  const std::string tiny = "0." + std::string(400, '0') + "1";
  const NumberCase cases[] = {
      {"0", axisid::NumberStatus::ok, 0.0},
      {"-1.5", axisid::NumberStatus::ok, -1.5},
      {"1e308", axisid::NumberStatus::ok, 1e308},
      {"1e400", axisid::NumberStatus::overflow, 0},
      {"-1e400", axisid::NumberStatus::overflow, 0},
      {big.c_str(), axisid::NumberStatus::overflow, 0},  // no exponent: was read as 0
      {neg_big.c_str(), axisid::NumberStatus::overflow, 0},
      {"1e-400", axisid::NumberStatus::ok, 0.0},  // underflow rounds to zero
      {tiny.c_str(), axisid::NumberStatus::ok, 0.0},
      {"4.9e-324", axisid::NumberStatus::ok, 4.9e-324},  // subnormal kept
      {"", axisid::NumberStatus::not_a_number, 0},
      {"1.5x", axisid::NumberStatus::not_a_number, 0},
      {"abc", axisid::NumberStatus::not_a_number, 0},
      {"1,5", axisid::NumberStatus::not_a_number, 0},
  };
  for (const auto& c : cases) {
    double v = -123;
    EXPECT_EQ(axisid::parse_number(c.text, v), c.status) << std::string(c.text).substr(0, 30);
    if (c.status == axisid::NumberStatus::ok) {
      EXPECT_EQ(v, c.value) << c.text;
    }
  }
}

}  // namespace

// Assertions of the one validity idiom (docs/user-guide.md, "Using axisid from C++"), shared by
// the options_check tests of every library: `std::string check() const` is empty when usable,
// else one line naming the field; the entry function refuses with std::invalid_argument.
#pragma once

#include <gtest/gtest.h>

#include <stdexcept>
#include <string>
#include <vector>

namespace axisid::testing {

/// The check's message is one line that names `field`.
inline void expect_refused(const std::string& message, const std::string& field) {
  EXPECT_FALSE(message.empty()) << "accepted; expected a message naming " << field;
  EXPECT_NE(message.find(field), std::string::npos) << message;
  EXPECT_EQ(message.find('\n'), std::string::npos) << message;
}

/// `call` throws std::invalid_argument whose message holds every piece of `pieces`.
template <class F>
void expect_throws(F call, const std::vector<std::string>& pieces) {
  try {
    call();
    ADD_FAILURE() << "no exception; expected one naming " << pieces.front();
  } catch (const std::invalid_argument& e) {
    const std::string m = e.what();
    for (const auto& p : pieces) EXPECT_NE(m.find(p), std::string::npos) << m;
  }
}

}  // namespace axisid::testing

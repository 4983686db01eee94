// Shared by the bad-input tables of the JSON readers (model, geometry and scenario files): the
// edits that turn a valid file into a bad one, and the assertions every refusal must meet.
#pragma once

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <functional>
#include <ostream>
#include <set>
#include <string>
#include <vector>

#include "axisid/axis/errors.hpp"

namespace axisid::testing::json_cases {

using nlohmann::json;

/// `base` with `path` (a JSON pointer) set to `value`, as text.
inline std::string with(json base, const std::string& path, const json& value) {
  base[json::json_pointer(path)] = value;
  return base.dump();
}

/// `base` with `path` set to the raw JSON text `literal` (numbers a double cannot hold, a
/// duplicate key).
inline std::string with_raw(json base, const std::string& path, const std::string& literal) {
  base[json::json_pointer(path)] = "@@raw@@";
  std::string text = base.dump();
  text.replace(text.find("\"@@raw@@\""), 9, literal);
  return text;
}

/// `base` without `path` (a JSON pointer), as text.
inline std::string without(json base, const std::string& path) {
  const json::json_pointer p(path);
  base[p.parent_pointer()].erase(p.back());
  return base.dump();
}

/// One row of a bad-input table.
struct BadCase {
  std::string name;   ///< test name
  std::string text;   ///< file content
  std::string where;  ///< expected start of the location ("key 'arm.motions[0].duration'",
                      ///< "line 2"), or "" for none
  std::vector<std::string> problem;  ///< expected fragments of the problem
};

inline void PrintTo(const BadCase& c, std::ostream* os) { *os << c.name; }

/// `parse(text, source)` must throw an InputError that names `source` first, is located where
/// the case says (or nowhere), holds every expected fragment of the problem, and is one line
/// of fewer than 600 bytes. `what` names the file kind in the failure message.
inline void expect_refused(
    const BadCase& c, const std::string& source, const std::string& what,
    const std::function<void(const std::string&, const std::string&)>& parse) {
  try {
    parse(c.text, source);
    ADD_FAILURE() << "accepted a bad " << what << ": " << c.text.substr(0, 300);
  } catch (const InputError& e) {
    const std::string msg = e.what();
    EXPECT_EQ(e.source(), source);
    EXPECT_EQ(msg.rfind(source, 0), 0u) << msg;
    if (c.where.empty()) {
      EXPECT_EQ(e.location(), "") << msg;
    } else {
      EXPECT_EQ(e.location().rfind(c.where, 0), 0u) << "location: " << e.location() << " | " << msg;
    }
    for (const auto& p : c.problem) {
      EXPECT_NE(e.problem().find(p), std::string::npos) << p << " | " << msg;
    }
    EXPECT_LT(msg.size(), 600u) << "message too long: " << msg.substr(0, 600);
    EXPECT_EQ(msg.find_first_of("\r\n"), std::string::npos) << "not one line: " << msg;
  } catch (const std::exception& e) {
    ADD_FAILURE() << "expected axisid::InputError, got: " << e.what();
  }
}

/// Every case of a table has its own name and something to expect, and there are enough.
inline void expect_well_formed(const std::vector<BadCase>& table, std::size_t at_least) {
  std::set<std::string> names;
  for (const auto& c : table) {
    EXPECT_TRUE(names.insert(c.name).second) << c.name;
    EXPECT_FALSE(c.problem.empty()) << c.name;
  }
  EXPECT_GE(names.size(), at_least);
}

}  // namespace axisid::testing::json_cases

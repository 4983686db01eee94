// docs/behaviours.md ties each documented behaviour to the tests that hold it. This test reads
// the list and checks that every test it names exists in the test programs (their
// --gtest_list_tests), and that no row names none: a renamed or deleted test, or a row left
// without one, fails here.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "test_support.hpp"

namespace axisid {
namespace {

namespace fs = std::filesystem;

// Every test of the five test programs as "Suite.Name", with the parameterised decorations
// ("Prefix/Suite.Name/param") removed.
std::set<std::string> all_tests() {
  const fs::path tests_dir = fs::path(AXISID_BINARY).parent_path().parent_path() / "tests";
  std::set<std::string> names;
  for (const char* area : {"axis", "wrist", "ident", "report", "apps"}) {
    const fs::path bin = tests_dir / (std::string("axisid_") + area + "_tests");
    EXPECT_TRUE(fs::exists(bin)) << bin;
    const std::string cmd = "'" + bin.string() + "' --gtest_list_tests";
    FILE* p = popen(cmd.c_str(), "r");
    if (!p) continue;
    std::string out;
    char buf[4096];
    while (std::fgets(buf, sizeof buf, p)) out += buf;
    pclose(p);
    std::istringstream in(out);
    std::string line, suite;
    while (std::getline(in, line)) {
      if (line.empty()) continue;
      std::string name = line.substr(0, line.find_first_of(" #"));
      if (line[0] != ' ') {  // "Prefix/Suite."
        suite = name.substr(0, name.size() - 1);
        if (const auto slash = suite.rfind('/'); slash != std::string::npos)
          suite = suite.substr(slash + 1);
        continue;
      }
      name = line.substr(2, line.find_first_of(" #", 2) - 2);  // "Name/param"
      if (const auto slash = name.find('/'); slash != std::string::npos)
        name = name.substr(0, slash);
      names.insert(suite + "." + name);
      names.insert(suite + ".*");
    }
  }
  return names;
}

TEST(BehavioursList, EveryRowNamesTestsThatExist) {
  const fs::path list = testing::source_dir() / "docs/behaviours.md";
  std::ifstream in(list);
  ASSERT_TRUE(in) << list;
  const std::set<std::string> tests = all_tests();
  // distinct Suite.Name and Suite.* entries (730 tests with parameters)
  ASSERT_GT(tests.size(), 250u);
  // Table rows: | behaviour | documented in | held by |; the last column lists `Suite.Name`s.
  const std::regex name_re(R"(`([A-Za-z][A-Za-z0-9_]*\.(?:[A-Za-z0-9_]+|\*))`)");
  std::string line;
  int rows = 0, named = 0, lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    if (line.rfind("| ", 0) != 0 || line.find("---") != std::string::npos) continue;
    const auto last = line.rfind('|', line.size() - 2);
    if (last == std::string::npos || last == 0) continue;
    const std::string cell = line.substr(last + 1);
    if (cell.find("held by") != std::string::npos) continue;  // a header row
    ++rows;
    int in_row = 0;
    for (std::sregex_iterator it(cell.begin(), cell.end(), name_re), end; it != end; ++it) {
      const std::string name = (*it)[1];
      ++in_row;
      EXPECT_TRUE(tests.count(name)) << list << ":" << lineno << ": no test named " << name;
    }
    EXPECT_GT(in_row, 0) << list << ":" << lineno << ": a behaviour without a test: " << line;
    named += in_row;
  }
  EXPECT_GT(rows, 50) << "the list looks truncated";
  EXPECT_GE(named, rows);
}

}  // namespace
}  // namespace axisid

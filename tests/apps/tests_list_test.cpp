// docs/tests.md maps each library source to its test file. This test reads the page and the
// tree: every library source (a .cpp of libaxis/src, libident/src or libreport/src, a header
// there without a .cpp of its name, a public header without one) is listed either with its
// `tests/<area>/<name>_test.cpp` or with a reason; every test file of the GoogleTest areas is
// named after a listed source or listed itself; and every file the page names exists. A source
// or a test file added without its row fails here.
#include <gtest/gtest.h>

#include <filesystem>
#include <map>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "test_support.hpp"

namespace axisid {
namespace {

namespace fs = std::filesystem;

// A library source, relative to the source tree: "libaxis/src/axis/simulator.cpp".
std::set<std::string> library_sources() {
  const fs::path root = testing::source_dir();
  std::set<std::string> out;
  for (const char* lib : {"libaxis", "libident", "libreport"}) {
    std::set<std::string> cpp_stems;  // every .cpp of the library's src, by name
    std::vector<fs::path> headers;
    for (const auto& e : fs::recursive_directory_iterator(root / lib / "src")) {
      if (!e.is_regular_file()) continue;
      const auto ext = e.path().extension();
      if (ext == ".cpp") {
        out.insert(fs::relative(e.path(), root).generic_string());
        cpp_stems.insert(e.path().stem().string());
      } else if (ext == ".hpp") {
        headers.push_back(e.path());
      }
    }
    // A header of src/ or of include/ is a source of its own when no .cpp carries its name.
    if (fs::exists(root / lib / "include")) {
      for (const auto& e : fs::recursive_directory_iterator(root / lib / "include")) {
        if (e.is_regular_file() && e.path().extension() == ".hpp") headers.push_back(e.path());
      }
    }
    for (const auto& h : headers) {
      if (!cpp_stems.count(h.stem().string())) out.insert(fs::relative(h, root).generic_string());
    }
  }
  return out;
}

// The test files of the GoogleTest areas: "tests/axis/simulator_test.cpp".
std::set<std::string> test_files() {
  const fs::path root = testing::source_dir();
  std::set<std::string> out;
  for (const char* area : {"axis", "wrist", "ident", "report", "apps"}) {
    for (const auto& e : fs::directory_iterator(root / "tests" / area)) {
      const std::string name = e.path().filename().string();
      if (name.size() > 9 && name.compare(name.size() - 9, 9, "_test.cpp") == 0) {
        out.insert(fs::relative(e.path(), root).generic_string());
      }
    }
  }
  return out;
}

std::string stem_of(const std::string& path) { return fs::path(path).stem().string(); }

struct Page {
  std::map<std::string, std::string> tested_by;  // source -> its test file
  std::set<std::string> reasons;                 // sources with a reason instead
  std::set<std::string> listed_tests;            // test files of the other tables
  std::vector<std::string> problems;
};

// The tables of docs/tests.md: rows "| `first` | `second` or text |", by section.
Page read_page() {
  const fs::path page = testing::source_dir() / "docs/tests.md";
  Page p;
  std::istringstream in(testing::read_text(page));
  EXPECT_FALSE(in.str().empty()) << page;
  const std::regex row_re(R"(^\| `([^`]+)` \| (.*) \|$)");
  const std::regex test_re(R"(^`(tests/[^`]+)`$)");
  std::string line, section;
  int n = 0;
  while (std::getline(in, line)) {
    ++n;
    if (line.rfind("## ", 0) == 0) section = line.substr(3);
    std::smatch m;
    if (!std::regex_match(line, m, row_re)) continue;
    const std::string first = m[1], second = m[2];
    const std::string where = "docs/tests.md:" + std::to_string(n) + ": ";
    if (section == "Library sources and their tests") {
      std::smatch t;
      if (!std::regex_match(second, t, test_re)) {
        p.problems.push_back(where + "the second cell is not a `tests/...` file: " + line);
        continue;
      }
      p.tested_by[first] = t[1];
    } else if (section == "Sources without a test file of their own") {
      p.reasons.insert(first);
      if (second.size() < 20) p.problems.push_back(where + "a reason says nothing: " + line);
    } else {
      p.listed_tests.insert(first);
    }
  }
  EXPECT_GT(p.tested_by.size(), 30u) << "the page looks truncated";
  return p;
}

TEST(TestsList, EveryLibrarySourceHasItsTestFileOrAReason) {
  const fs::path root = testing::source_dir();
  const Page page = read_page();
  for (const auto& problem : page.problems) ADD_FAILURE() << problem;
  const auto sources = library_sources();
  ASSERT_GT(sources.size(), 40u) << "the library sources were not found";
  for (const auto& s : sources) {
    const bool tested = page.tested_by.count(s) > 0, reason = page.reasons.count(s) > 0;
    EXPECT_TRUE(tested || reason)
        << s << " has neither a test file nor a reason in docs/tests.md: write "
        << "tests/<area>/" << stem_of(s) << "_test.cpp and add its row, or say why not";
    EXPECT_FALSE(tested && reason) << s << " is listed both with a test file and a reason";
  }
  for (const auto& [source, test] : page.tested_by) {
    EXPECT_TRUE(sources.count(source))
        << "docs/tests.md names " << source << ", which is not a library source";
    EXPECT_EQ(fs::path(test).filename().string(), stem_of(source) + "_test.cpp")
        << source << " is tested by " << test << ", not named after it";
    EXPECT_TRUE(fs::is_regular_file(root / test)) << test << " (for " << source << ") is missing";
  }
  for (const auto& source : page.reasons) {
    EXPECT_TRUE(sources.count(source))
        << "docs/tests.md names " << source << ", which is not a library source";
  }
}

TEST(TestsList, EveryTestFileIsListed) {
  const fs::path root = testing::source_dir();
  const Page page = read_page();
  std::set<std::string> mapped;
  for (const auto& [source, test] : page.tested_by) mapped.insert(test);
  const auto files = test_files();
  ASSERT_GT(files.size(), 50u) << "the test files were not found";
  for (const auto& f : files) {
    EXPECT_TRUE(mapped.count(f) || page.listed_tests.count(f))
        << f << " is neither the test file of a source nor listed in docs/tests.md";
    EXPECT_FALSE(mapped.count(f) && page.listed_tests.count(f)) << f << " is listed twice";
  }
  for (const auto& t : page.listed_tests) {
    EXPECT_TRUE(fs::is_regular_file(root / t))
        << "docs/tests.md lists " << t << ", which does not exist";
  }
}

}  // namespace
}  // namespace axisid

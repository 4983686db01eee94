// The layering of docs/dependencies.md ("Layering"): libident computes, libreport draws and
// writes pages. No source or header of libaxis or libident includes a libreport header, and
// their CMakeLists do not name axisid::report (outside comments). Within libreport, the
// figures and the page builder (axisid::figures) use no libident header and do not link it.
#include <gtest/gtest.h>

#include <filesystem>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "test_support.hpp"

namespace axisid {
namespace {

namespace fs = std::filesystem;

TEST(ReportLayering, NeitherLibaxisNorLibidentUsesLibreport) {
  std::vector<std::string> offenders;
  std::size_t files = 0;
  for (const char* lib : {"libaxis", "libident"}) {
    const fs::path root = testing::source_dir() / lib;
    ASSERT_TRUE(fs::is_directory(root)) << root;
    for (const auto& e : fs::recursive_directory_iterator(root)) {
      if (!e.is_regular_file()) continue;
      const auto ext = e.path().extension();
      const bool cmake = e.path().filename() == "CMakeLists.txt";
      if (ext != ".cpp" && ext != ".hpp" && !cmake) continue;
      ++files;
      // Sources: an #include of a libreport header. CMakeLists: axisid::report or axisid_report
      // outside a comment. (Comments may point to libreport.)
      std::istringstream in(testing::read_text(e.path()));
      std::string line;
      int n = 0;
      while (std::getline(in, line)) {
        ++n;
        bool used = false;
        if (cmake) {
          const std::string code = line.substr(0, line.find('#'));
          used = code.find("axisid::report") != std::string::npos ||
                 code.find("axisid_report") != std::string::npos;
        } else {
          const auto first = line.find_first_not_of(" \t");
          used = first != std::string::npos && line.compare(first, 8, "#include") == 0 &&
                 line.find("axisid/report/") != std::string::npos;
        }
        if (used) offenders.push_back(e.path().string() + ":" + std::to_string(n) + ": " + line);
      }
    }
  }
  EXPECT_GT(files, 20u) << "the library sources were not found";
  for (const auto& f : offenders) ADD_FAILURE() << f << "  (uses libreport)";
}

// The quoted #include targets of a file, with their line numbers.
std::vector<std::pair<int, std::string>> quoted_includes(const fs::path& file) {
  std::vector<std::pair<int, std::string>> out;
  std::istringstream in(testing::read_text(file));
  std::string line;
  int n = 0;
  while (std::getline(in, line)) {
    ++n;
    const auto first = line.find_first_not_of(" \t");
    if (first == std::string::npos || line.compare(first, 8, "#include") != 0) continue;
    const auto open = line.find('"', first);
    const auto close = open == std::string::npos ? open : line.find('"', open + 1);
    if (close != std::string::npos) out.emplace_back(n, line.substr(open + 1, close - open - 1));
  }
  return out;
}

// The CMake command `command(target ...)` of `cmake` (comments removed), as its words.
std::vector<std::string> cmake_call(const std::string& cmake, const std::string& command,
                                    const std::string& target) {
  std::string code;
  std::istringstream in(cmake);
  std::string line;
  while (std::getline(in, line)) code += line.substr(0, line.find('#')) + "\n";
  const auto at = code.find(command + "(" + target);
  if (at == std::string::npos) return {};
  const auto end = code.find(')', at);
  std::istringstream words(code.substr(at + command.size() + 1, end - at - command.size() - 1));
  std::vector<std::string> out;
  for (std::string w; words >> w;) out.push_back(w);
  return out;
}

// The wrist commands' figures and pages (axisid::figures: plot.cpp, report.cpp) need no
// identification code: the target's sources, and every libreport header they include, include
// no axisid/ident/ header, the target links neither libident nor axisid::report, and the
// libreport headers the wrist commands include (and app_support.hpp, which they all include)
// are the figures' own.
TEST(ReportLayering, FiguresDoNotUseLibident) {
  const fs::path lib = testing::source_dir() / "libreport";
  const std::string cmake = testing::read_text(lib / "CMakeLists.txt");
  std::vector<fs::path> todo;
  for (const auto& w : cmake_call(cmake, "add_library", "axisid_figures")) {
    if (w.size() > 4 && w.substr(w.size() - 4) == ".cpp") todo.push_back(lib / w);
  }
  ASSERT_GE(todo.size(), 2u) << "add_library(axisid_figures ...) not found in " << lib;
  // The figures' files: the sources and, transitively, the libreport headers they include.
  std::set<fs::path> files;
  std::vector<std::string> offenders;
  while (!todo.empty()) {
    const fs::path f = todo.back();
    todo.pop_back();
    if (!files.insert(f).second) continue;
    ASSERT_TRUE(fs::is_regular_file(f)) << f;
    for (const auto& [n, inc] : quoted_includes(f)) {
      if (inc.rfind("axisid/report/", 0) == 0) todo.push_back(lib / "include" / inc);
      if (inc.rfind("axisid/ident/", 0) == 0 || inc.find("libident") != std::string::npos) {
        offenders.push_back(f.string() + ":" + std::to_string(n) + ": #include \"" + inc + "\"");
      }
    }
  }
  for (const char* h : {"plot.hpp", "report.hpp"}) {
    EXPECT_EQ(files.count(lib / "include/axisid/report" / h), 1u) << h << " is not the figures'";
  }
  for (const auto& f : offenders) ADD_FAILURE() << f << "  (a figures file uses libident)";

  const auto links = cmake_call(cmake, "target_link_libraries", "axisid_figures");
  ASSERT_FALSE(links.empty()) << "target_link_libraries(axisid_figures ...) not found";
  for (const auto& w : links) {
    EXPECT_TRUE(w.find("ident") == std::string::npos && w.find("report") == std::string::npos)
        << "axisid_figures links " << w;
  }

  std::size_t wrist = 0;
  for (const auto& e : fs::directory_iterator(testing::source_dir() / "apps" / "axisid")) {
    const std::string name = e.path().filename().string();
    if (name.rfind("wrist_", 0) != 0 && name != "app_support.hpp") continue;
    ++wrist;
    for (const auto& [n, inc] : quoted_includes(e.path())) {
      if (inc.rfind("axisid/report/", 0) != 0) continue;
      EXPECT_EQ(files.count(lib / "include" / inc), 1u)
          << e.path().string() << ":" << n << ": " << inc
          << " is not a header of axisid::figures (the wrist pages would need libident)";
    }
  }
  EXPECT_GT(wrist, 4u) << "the wrist commands were not found";
}

}  // namespace
}  // namespace axisid

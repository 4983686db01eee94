// The layering of docs/dependencies.md ("Layering"): libident computes, libreport draws and
// writes pages. No source or header of libaxis or libident includes a libreport header, and
// their CMakeLists do not name axisid::report (outside comments).
#include <gtest/gtest.h>

#include <filesystem>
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

}  // namespace
}  // namespace axisid

// The layering of docs/dependencies.md ("Layering"): libident computes, libreport draws and
// writes pages. No source or header of libaxis or libident includes a libreport header, and
// their CMakeLists do not link axisid::report.
#include <gtest/gtest.h>

#include <filesystem>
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
      const std::string text = testing::read_text(e.path());
      const char* needle = cmake ? "axisid::report" : "axisid/report/";
      if (text.find(needle) != std::string::npos) offenders.push_back(e.path().string());
      if (cmake && text.find("axisid_report") != std::string::npos)
        offenders.push_back(e.path().string());
    }
  }
  EXPECT_GT(files, 20u) << "the library sources were not found";
  for (const auto& f : offenders) ADD_FAILURE() << f << " uses libreport";
}

}  // namespace
}  // namespace axisid

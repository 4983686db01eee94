// Helpers shared by the test programs: locating ../shared data and running the axisid binary.
#pragma once

#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>
#include <array>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <system_error>
#include <vector>

namespace axisid::testing {

/// Path of a file under ../shared. When it is missing the test is skipped, unless the
/// environment sets AXISID_REQUIRE_SHARED=1 (CI), which turns the skip into a failure.
/// Use as: `AXISID_SHARED_FILE_OR_SKIP(path, "datasets/emps/DATA_EMPS.mat");`
inline std::filesystem::path shared_file(const std::string& relative) {
  return std::filesystem::path(AXISID_SHARED_DIR) / relative;
}

inline bool shared_required() {
  const char* v = std::getenv("AXISID_REQUIRE_SHARED");
  return v != nullptr && std::string(v) == "1";
}

#define AXISID_SHARED_FILE_OR_SKIP(var, relative)                                  \
  const std::filesystem::path var = ::axisid::testing::shared_file(relative);      \
  if (!std::filesystem::exists(var)) {                                             \
    if (::axisid::testing::shared_required()) {                                    \
      FAIL() << "required shared data missing (AXISID_REQUIRE_SHARED=1): " << var; \
    }                                                                              \
    GTEST_SKIP() << "shared data not present, skipping: " << var;                  \
  }

inline std::filesystem::path source_dir() { return AXISID_SOURCE_DIR; }

/// The folders temp_dir() made, removed when the test program exits (each test runs in a
/// program of its own under ctest; a folder left behind by every run had piled up in /tmp).
class TempDirs {
 public:
  static TempDirs& instance() {
    static TempDirs dirs;
    return dirs;
  }
  void add(const std::filesystem::path& dir) { dirs_.push_back(dir); }
  ~TempDirs() {
    std::error_code ec;
    for (const auto& d : dirs_) std::filesystem::remove_all(d, ec);
  }

 private:
  std::vector<std::filesystem::path> dirs_;
};

/// A fresh, empty temporary folder for one test, removed when the test program exits.
inline std::filesystem::path temp_dir(const std::string& name) {
  auto dir = std::filesystem::temp_directory_path() /
             ("axisid-test-" + name + "-" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  TempDirs::instance().add(dir);
  return dir;
}

inline std::string read_text(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

inline void write_text(const std::filesystem::path& p, const std::string& text) {
  std::ofstream out(p, std::ios::binary);
  out << text;
}

struct RunResult {
  int exit_code = -1;
  std::string out;  ///< stdout
  std::string err;  ///< stderr
};

/// Runs `axisid <args>` through the shell; stdout and stderr captured separately.
inline RunResult run_axisid(const std::string& args) {
  const auto dir = std::filesystem::temp_directory_path();
  const auto tag = std::to_string(::getpid()) + "-" + std::to_string(std::rand());
  const auto out_file = dir / ("axisid-out-" + tag);
  const auto err_file = dir / ("axisid-err-" + tag);
  const std::string cmd = std::string("'") + AXISID_BINARY + "' " + args + " >'" +
                          out_file.string() + "' 2>'" + err_file.string() + "' </dev/null";
  const int status = std::system(cmd.c_str());
  RunResult r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = read_text(out_file);
  r.err = read_text(err_file);
  std::filesystem::remove(out_file);
  std::filesystem::remove(err_file);
  return r;
}

}  // namespace axisid::testing

// The CLI's error messages (docs/reliability.md, "Messages"): whatever refuses the command line,
// CLI11's parser or the program itself, the message starts with "axisid: error: " and the exit
// code is 2; --help and --version still print on stdout and exit 0.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "test_support.hpp"

namespace {

namespace at = axisid::testing;
namespace fs = std::filesystem;

void expect_usage_error(const std::string& args, const std::string& words) {
  const auto r = at::run_axisid(args);
  EXPECT_EQ(r.exit_code, 2) << args << ": " << r.err;
  EXPECT_EQ(r.err.rfind("axisid: error: ", 0), 0u) << args << ": " << r.err;
  EXPECT_NE(r.err.find(words), std::string::npos) << args << ": " << r.err;
  EXPECT_TRUE(r.out.empty()) << args << ": " << r.out;
}

TEST(CliMessages, ParserErrorsCarryTheProgramPrefixAndExitTwo) {
  const auto dir = at::temp_dir("cli-messages");
  const std::string model = "'" + (dir / "absent.json").string() + "'";
  expect_usage_error("", "subcommand");
  expect_usage_error("simulte", "subcommand");
  expect_usage_error("wrist fk", "--joints is required");
  expect_usage_error("wrist fk --joints 0,0,0 --no-such-option", "--no-such-option");
  expect_usage_error("wrist errormap --step fast", "fast");
  expect_usage_error("validate --model " + model + " --log " + model, "absent.json");
  expect_usage_error("fit", "is required");
  fs::remove_all(dir);
}

TEST(CliMessages, TheProgramsOwnUsageErrorsHaveTheSamePrefix) {
  expect_usage_error("wrist ik --axis 0,0,2", "unit vector");
  expect_usage_error("wrist errormap --pair t1t2", "--pair");
}

TEST(CliMessages, HelpAndVersionAreNotErrors) {
  auto r = at::run_axisid("--help");
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("wrist"), std::string::npos) << r.out;
  EXPECT_TRUE(r.err.empty()) << r.err;
  r = at::run_axisid("validate --help");
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("--closed-loop"), std::string::npos) << r.out;
  r = at::run_axisid("--version");
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.out.rfind("axisid ", 0), 0u) << r.out;
}

}  // namespace

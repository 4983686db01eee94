// CLI contract on bad input (docs/reliability.md, "Exit codes"; docs/user-guide.md, "2. Conventions
// common to every subcommand"): exit 1 on bad input data with a message naming the file and the
// problem, exit 2 on bad usage, outputs never overwritten without --force, and a failed run leaves
// no output and no temporary file behind.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <set>
#include <string>

#include <nlohmann/json.hpp>

#include "test_support.hpp"

namespace {

namespace at = axisid::testing;
namespace fs = std::filesystem;

const char* const kModel = R"({"structure": {"electronic": "second_order",
                                  "nonlinearity": "deadzone_hysteresis", "mechanics": "first_order"},
 "parameters": {"K": 0.9955, "w0": 730.97, "xi": 0.4258, "tau_z": 0.0,
                "h": 75.0, "d": 115.0, "k": 0.5969, "T": 0.539},
 "controller": {"type": "velocity_pi", "Ts": 0.001, "kp": 2.0, "ki": 20.0, "u_max": 1500.0},
 "units": {"u": "mA", "i": "mA", "w": "rad/s", "q": "rad"}}
)";

/// A regular 1 kHz CSV log of `n` samples with the given columns (u a +-300 mA square wave,
/// w_ref a +-2 rad/s square wave, any other column zero).
std::string log_csv(const std::vector<std::string>& columns, int n = 200) {
  std::string s = "# sample_time: 0.001\nt";
  for (const auto& c : columns) s += "," + c;
  s += "\n";
  for (int k = 0; k < n; ++k) {
    s += std::to_string(k * 1e-3);
    for (const auto& c : columns) {
      const bool high = (k / 50) % 2 == 0;
      if (c == "u") s += high ? ",300" : ",-300";
      else if (c == "w_ref") s += high ? ",2" : ",-2";
      else s += ",0";
    }
    s += "\n";
  }
  return s;
}

std::string quoted(const fs::path& p) { return "'" + p.string() + "'"; }

/// Names of the files in `dir` (to prove that no temporary or partial file was left).
std::set<std::string> listing(const fs::path& dir) {
  std::set<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.insert(e.path().filename().string());
  return names;
}

class BadInputCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = at::temp_dir(std::string("cli-") +
                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    at::write_text(model(), kModel);
    at::write_text(log(), log_csv({"u", "w_ref"}));
  }
  void TearDown() override { fs::remove_all(dir_); }

  fs::path model() const { return dir_ / "theta4.json"; }
  fs::path log() const { return dir_ / "steps.csv"; }
  fs::path out() const { return dir_ / "sim.csv"; }

  at::RunResult simulate(const fs::path& m, const fs::path& l, const std::string& extra = "") {
    return at::run_axisid("simulate --model " + quoted(m) + " --input " + quoted(l) + " --out " +
                          quoted(out()) + " " + extra);
  }

  /// A failed run must leave the folder exactly as it was.
  void expect_unchanged_folder(const std::set<std::string>& before) {
    EXPECT_EQ(listing(dir_), before) << "a failed run left a file behind";
  }

  fs::path dir_;
};

TEST_F(BadInputCli, GoodRunSucceeds) {
  const auto r = simulate(model(), log());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(fs::exists(out()));
  const std::string text = at::read_text(out());
  EXPECT_NE(text.find("t,u,i,w,q"), std::string::npos) << text.substr(0, 300);
  const auto closed = simulate(model(), log(), "--closed-loop --force");
  EXPECT_EQ(closed.exit_code, 0) << closed.err;
}

TEST_F(BadInputCli, BadModelValueExitsOneNamingFileAndKey) {
  const fs::path bad = dir_ / "negative_xi.json";
  std::string text = kModel;
  text.replace(text.find("0.4258"), 6, "-0.4258");
  at::write_text(bad, text);
  const auto before = listing(dir_);
  const auto r = simulate(bad, log());
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("negative_xi.json"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("xi"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("> 0"), std::string::npos) << r.err;
  expect_unchanged_folder(before);
}

TEST_F(BadInputCli, ModelSyntaxErrorExitsOneWithLine) {
  const fs::path bad = dir_ / "broken.json";
  std::string text = kModel;
  text.replace(text.find("\"h\": 75.0,"), 10, "\"h\": 75.0,,");
  at::write_text(bad, text);
  const auto before = listing(dir_);
  const auto r = simulate(bad, log());
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("broken.json"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("line 4, column 27"), std::string::npos) << r.err;
  expect_unchanged_folder(before);
}

TEST_F(BadInputCli, MalformedProvenanceOrFitFieldExitsOneNamingTheKey) {
  // A model file written by `axisid fit` (tests/axis/data), one typed field of its records
  // spoilt at a time: the program refuses it (exit 1) in one line naming the file and the key.
  const auto fitted = nlohmann::json::parse(
      at::read_text(at::source_dir() / "tests/axis/data/fitted_by_c5bf688.json"));
  const fs::path good = dir_ / "fitted.json";
  at::write_text(good, fitted.dump());
  const auto ok = simulate(good, log());
  ASSERT_EQ(ok.exit_code, 0) << ok.err;
  fs::remove(out());
  struct Spoilt {
    const char* pointer;
    nlohmann::json value;
    const char* key;
  };
  for (const Spoilt& c :
       {Spoilt{"/provenance/logs/1/sha256", "not a hash", "provenance.logs[1].sha256"},
        Spoilt{"/provenance/options/seed", -1, "provenance.options.seed"},
        Spoilt{"/fit/evaluations", "many", "fit.evaluations"},
        Spoilt{"/fit/free_parameters/0", "Q", "fit.free_parameters[0]"}}) {
    auto j = fitted;
    j[nlohmann::json::json_pointer(c.pointer)] = c.value;
    const fs::path bad = dir_ / "spoilt.json";
    at::write_text(bad, j.dump(2));
    const auto before = listing(dir_);
    const auto r = simulate(bad, log());
    EXPECT_EQ(r.exit_code, 1) << c.key << ": " << r.err;
    EXPECT_EQ(r.err.rfind("axisid: error: " + bad.string() + ": key '" + c.key + "': ", 0), 0u)
        << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    expect_unchanged_folder(before);
  }
}

TEST_F(BadInputCli, UnknownStructureExitsOneListingValidNames) {
  const fs::path bad = dir_ / "typo.json";
  std::string text = kModel;
  text.replace(text.find("first_order"), 11, "firstorder");
  at::write_text(bad, text);
  const auto r = simulate(bad, log());
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("typo.json"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("structure.mechanics"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("inertia"), std::string::npos) << r.err;
}

TEST_F(BadInputCli, ModelUnitThatCannotBeWrittenIsBadInputNotBadUsage) {
  // A unit with a comma would corrupt the output's units line: refused as bad model data.
  const fs::path bad = dir_ / "comma_unit.json";
  std::string text = kModel;
  text.replace(text.find("\"u\": \"mA\""), 9, "\"u\": \"m,A\"");
  at::write_text(bad, text);
  const auto before = listing(dir_);
  const auto r = simulate(bad, log());
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("comma_unit.json"), std::string::npos) << r.err;
  expect_unchanged_folder(before);
}

TEST_F(BadInputCli, MissingLogColumnExitsOneNamingLogAndColumn) {
  const fs::path no_u = dir_ / "no_u.csv";
  at::write_text(no_u, log_csv({"w_ref"}));
  const auto before = listing(dir_);
  const auto r = simulate(model(), no_u);
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("no_u.csv"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("'u'"), std::string::npos) << r.err;
  expect_unchanged_folder(before);

  const fs::path no_ref = dir_ / "no_ref.csv";
  at::write_text(no_ref, log_csv({"u"}));
  const auto before2 = listing(dir_);
  const auto r2 = simulate(model(), no_ref, "--closed-loop");
  EXPECT_EQ(r2.exit_code, 1) << r2.err;
  EXPECT_NE(r2.err.find("no_ref.csv"), std::string::npos) << r2.err;
  EXPECT_NE(r2.err.find("w_ref"), std::string::npos) << r2.err;
  expect_unchanged_folder(before2);
}

TEST_F(BadInputCli, BadLogExitsOneNamingLine) {
  const fs::path bad = dir_ / "bad_row.csv";
  std::string text = log_csv({"u"}, 100);
  text.replace(text.find("0.049000,300"), 12, "0.049000,3O0");  // row 50
  at::write_text(bad, text);
  const auto before = listing(dir_);
  const auto r = simulate(model(), bad);
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("bad_row.csv"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("line 52"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("3O0"), std::string::npos) << r.err;
  expect_unchanged_folder(before);
}

TEST_F(BadInputCli, BinaryAndEmptyInputsExitOne) {
  const fs::path empty = dir_ / "empty.csv";
  at::write_text(empty, "");
  const fs::path binary = dir_ / "garbage.json";
  // clang-format off
  at::write_text(binary, std::string("\x7f" "ELF\x02\x01\x01\0\0\0", 10));
  // clang-format on
  const auto before = listing(dir_);
  const auto r1 = simulate(model(), empty);
  EXPECT_EQ(r1.exit_code, 1) << r1.err;
  EXPECT_NE(r1.err.find("empty.csv"), std::string::npos) << r1.err;
  const auto r2 = simulate(binary, log());
  EXPECT_EQ(r2.exit_code, 1) << r2.err;
  EXPECT_NE(r2.err.find("garbage.json"), std::string::npos) << r2.err;
  expect_unchanged_folder(before);
}

TEST_F(BadInputCli, BadOptionsExitTwo) {
  const auto before = listing(dir_);
  for (const std::string extra : {"--no-such-option", "--integrator rk45", "--hold cubic",
                                  "--rtol not-a-number", "--initial-state random"}) {
    const auto r = simulate(model(), log(), extra);
    EXPECT_EQ(r.exit_code, 2) << extra << ": " << r.err;
    EXPECT_FALSE(r.err.empty()) << extra;
  }
  // A required option missing, no subcommand, unknown subcommand (a missing input file is bad
  // data, exit 1: cli_messages_test.cpp).
  EXPECT_EQ(at::run_axisid("simulate --model " + quoted(model())).exit_code, 2);
  EXPECT_EQ(at::run_axisid("").exit_code, 2);
  EXPECT_EQ(at::run_axisid("simulte").exit_code, 2);
  expect_unchanged_folder(before);
}

TEST_F(BadInputCli, ExistingOutputIsNotOverwrittenWithoutForce) {
  const std::string precious = "t,w\n0,1\n# results of another run, must survive\n";
  at::write_text(out(), precious);
  const auto before = listing(dir_);
  const auto r = simulate(model(), log());
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("sim.csv"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("--force"), std::string::npos) << r.err;
  EXPECT_EQ(at::read_text(out()), precious);
  expect_unchanged_folder(before);

  // With --force it is replaced, atomically: no temporary file remains.
  const auto forced = simulate(model(), log(), "--force");
  ASSERT_EQ(forced.exit_code, 0) << forced.err;
  EXPECT_NE(at::read_text(out()), precious);
  EXPECT_NE(at::read_text(out()).find("t,u,i,w,q"), std::string::npos);
  expect_unchanged_folder(before);
}

TEST_F(BadInputCli, FailedRunWithForceKeepsTheOldOutput) {
  const std::string precious = "previous results\n";
  at::write_text(out(), precious);
  const fs::path bad = dir_ / "bad.json";
  std::string text = kModel;
  text.replace(text.find("0.539"), 5, "0");
  at::write_text(bad, text);
  const auto before = listing(dir_);
  const auto r = simulate(bad, log(), "--force");
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("bad.json"), std::string::npos) << r.err;
  EXPECT_EQ(at::read_text(out()), precious) << "a failed --force run destroyed the old output";
  expect_unchanged_folder(before);
}

TEST_F(BadInputCli, UnwritableOutputExitsOneAndLeavesNoTemporaryFile) {
  // The output path is an existing folder: even with --force the rename must fail cleanly.
  fs::create_directory(out());
  const auto before = listing(dir_);
  const auto r = simulate(model(), log(), "--force");
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("sim.csv"), std::string::npos) << r.err;
  EXPECT_TRUE(fs::is_directory(out()));
  expect_unchanged_folder(before);
  // An output in a folder that does not exist.
  const auto r2 = at::run_axisid("simulate --model " + quoted(model()) + " --input " +
                                 quoted(log()) + " --out " + quoted(dir_ / "no" / "such.csv"));
  EXPECT_EQ(r2.exit_code, 1) << r2.err;
  EXPECT_NE(r2.err.find("such.csv"), std::string::npos) << r2.err;
  expect_unchanged_folder(before);
}

TEST_F(BadInputCli, DivergingSimulationIsReportedNotAborted) {
  // An unstable but valid model (T huge, k huge) driven hard: the result overflows. The run
  // must either finish with finite values or fail with exit 1 and a message, never crash or
  // write non-finite numbers.
  const fs::path wild = dir_ / "wild.json";
  at::write_text(wild, R"({"structure": {"electronic": "static", "nonlinearity": "none",
                                         "mechanics": "first_order"},
                           "parameters": {"K": 1e300, "k": 1e300, "T": 1e-300}})");
  const auto before = listing(dir_);
  const auto r = simulate(wild, log());
  ASSERT_TRUE(r.exit_code == 0 || r.exit_code == 1) << r.exit_code << ": " << r.err;
  if (r.exit_code == 1) {
    EXPECT_FALSE(r.err.empty());
    expect_unchanged_folder(before);
  } else {
    const std::string text = at::read_text(out());
    EXPECT_EQ(text.find("inf"), std::string::npos) << "non-finite values written";
    EXPECT_EQ(text.find("nan"), std::string::npos) << "non-finite values written";
  }
}

}  // namespace

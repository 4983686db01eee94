// CLI tests of `axisid wrist ...` (runs the built binary).
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <fmt/format.h>

#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "axisid/report/plot.hpp"
#include "test_support.hpp"

extern char** environ;

namespace {

namespace fs = std::filesystem;
using axisid::testing::run_axisid;
using nlohmann::json;

/// Runs the axisid binary without a shell, in the folder `cwd`, with TMPDIR set to `tmpdir`;
/// stdout and stderr are captured through files in `cwd`.
axisid::testing::RunResult run_axisid_in(const fs::path& cwd, const fs::path& tmpdir,
                                         const std::vector<std::string>& args) {
  const fs::path out = cwd / "stdout.txt", err = cwd / "stderr.txt";
  std::vector<std::string> env_text;
  for (char** e = environ; *e != nullptr; ++e) {
    if (std::string(*e).rfind("TMPDIR=", 0) != 0) env_text.emplace_back(*e);
  }
  env_text.push_back("TMPDIR=" + tmpdir.string());
  std::vector<char*> envp;
  for (auto& e : env_text) envp.push_back(e.data());
  envp.push_back(nullptr);
  std::vector<std::string> argv_text{AXISID_BINARY};
  argv_text.insert(argv_text.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& a : argv_text) argv.push_back(a.data());
  argv.push_back(nullptr);
  const pid_t pid = ::fork();
  if (pid == 0) {
    const int o = ::open(out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
    const int e = ::open(err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
    if (o < 0 || e < 0 || ::dup2(o, 1) < 0 || ::dup2(e, 2) < 0 || ::chdir(cwd.c_str()) != 0) {
      ::_exit(127);
    }
    ::execve(argv[0], argv.data(), envp.data());
    ::_exit(127);
  }
  int status = 0;
  ::waitpid(pid, &status, 0);
  axisid::testing::RunResult r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = axisid::testing::read_text(out);
  r.err = axisid::testing::read_text(err);
  fs::remove(out);
  fs::remove(err);
  return r;
}

std::set<std::string> listing(const fs::path& dir) {
  std::set<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.insert(e.path().filename().string());
  return names;
}

TEST(WristCommand, FkPrintsTheAxisAndTipAsOneJsonObject) {
  const auto r = run_axisid("wrist fk --joints 0,0,0 --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json j = json::parse(r.out);
  const double sa = std::sin(20 * M_PI / 180), ca = std::cos(20 * M_PI / 180);
  EXPECT_NEAR(j["axis"][1].get<double>(), -sa, 1e-12);
  EXPECT_NEAR(j["axis"][2].get<double>(), ca, 1e-12);
  // Default wrist: tip = (Lx0 + Lx5, Ly0 + ca Lyca - sa (Lzca + Lztool), ...)
  EXPECT_NEAR(j["tip"][0].get<double>(), 70.0, 1e-9);
  EXPECT_NEAR(j["tip"][1].get<double>(), ca * 12 - sa * 95, 1e-9);
}

TEST(WristCommand, IkSolutionsPointTheDrillAlongTheAxisAndChosenIsOneOfThem) {
  const auto fk = json::parse(run_axisid("wrist fk --joints 15,-25,40 --json").out);
  const auto a = fk["axis"];
  const std::string axis = fmt::format("{:.17g},{:.17g},{:.17g}", a[0].get<double>(),
                                       a[1].get<double>(), a[2].get<double>());
  for (const std::string extra :
       {"--theta4 15", "--current 10,-20,30", "--strategy paper", "--strategy largest-margin"}) {
    const auto r = run_axisid("wrist ik --axis " + axis + " " + extra + " --json");
    ASSERT_EQ(r.exit_code, 0) << extra << ": " << r.err;
    const json j = json::parse(r.out);
    ASSERT_GE(j["solutions"].size(), 1u) << extra;
    for (const auto& s : j["solutions"]) {
      const auto back = json::parse(
          run_axisid(fmt::format("wrist fk --joints {:.17g},{:.17g},{:.17g} --json",
                                 s[0].get<double>(), s[1].get<double>(), s[2].get<double>()))
              .out);
      for (int k = 0; k < 3; ++k)
        EXPECT_NEAR(back["axis"][k].get<double>(), a[k].get<double>(), 1e-12);
    }
    EXPECT_EQ(j["chosen"].size(), 3u);
  }
  const json j = json::parse(run_axisid("wrist ik --axis " + axis + " --theta4 15 --json").out);
  EXPECT_NEAR(j["solutions"][0][1].get<double>(), -25, 1e-9);
  EXPECT_NEAR(j["solutions"][0][2].get<double>(), 40, 1e-9);
}

TEST(WristCommand, IkRefusesANonUnitAxisAsBadUsageAndReportsUnreachableAsExitOne) {
  auto r = run_axisid("wrist ik --axis 0,0,2 --json");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("unit vector"), std::string::npos);
  r = run_axisid("wrist ik --axis 0,0,0");
  EXPECT_EQ(r.exit_code, 2);
  r = run_axisid("wrist ik --axis 1,0,0 --theta4 0 --json");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(json::parse(r.out)["status"], "unreachable");
  EXPECT_TRUE(json::parse(r.out)["chosen"].is_null());
}

// The text output gives the angles to the micro-degree (the digits of its feasible-set lines),
// without float noise and without a "-0.000000"; --json keeps every digit for programs.
TEST(WristCommand, IkTextRoundsAnglesToTheMicroDegreeAndJsonKeepsEveryDigit) {
  const auto deg6 = [](double v) {
    std::string s = fmt::format("{:.6f}", v);
    return s == "-0.000000" ? std::string("0.000000") : s;
  };
  int reachable = 0;
  for (const char* axis :
       {"0,0.3420,0.9397", "0,0,1", "0.3,-0.4,0.8660254", "-0.2,0.1,0.97467943"}) {
    const auto jr = run_axisid(std::string("wrist ik --axis ") + axis + " --json");
    const auto tr = run_axisid(std::string("wrist ik --axis ") + axis);
    ASSERT_EQ(jr.exit_code, tr.exit_code) << axis;
    if (jr.exit_code != 0) continue;
    ++reachable;
    const json j = json::parse(jr.out);
    const auto& c = j["chosen"];
    const std::string chosen = "chosen    " + deg6(c[0].get<double>()) + " " +
                               deg6(c[1].get<double>()) + " " + deg6(c[2].get<double>()) + " deg\n";
    EXPECT_NE(tr.out.find(chosen), std::string::npos) << axis << "\n" << chosen << tr.out;
    EXPECT_NE(tr.out.find("theta4  " + deg6(j["theta4"].get<double>()) + " deg\n"),
              std::string::npos)
        << tr.out;
    EXPECT_EQ(tr.out.find("-0.000000"), std::string::npos) << tr.out;
    std::istringstream lines(tr.out);
    for (std::string line; std::getline(lines, line);) {
      // every number of the text has at most 6 decimals
      EXPECT_FALSE(std::regex_search(line, std::regex(R"(\.\d{7})"))) << line;
    }
  }
  EXPECT_GE(reachable, 3);
  // JSON: the full double, not the rounded text (theta5 of this axis is -39.998770869544...).
  const json j = json::parse(run_axisid("wrist ik --axis 0,0.3420,0.9397 --json").out);
  const double t5 = j["chosen"][1].get<double>();
  EXPECT_GT(std::abs(t5 - std::round(t5 * 1e6) / 1e6), 1e-9) << fmt::format("{:.17g}", t5);
}

TEST(WristCommand, ErrormapPrintsMinAndMaxAndWritesTheCsvAndFigure) {
  const auto dir = axisid::testing::temp_dir("wrist-errormap");
  const auto csv = dir / "m.csv", png = dir / "m.png";
  auto r = run_axisid("wrist errormap --pair t5t6 --step 10 --range -180,180 --out '" +
                      csv.string() + "' --figure '" + png.string() + "' --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json j = json::parse(r.out);
  EXPECT_GT(j["min_mm"].get<double>(), 1.0);
  EXPECT_LT(j["max_mm"].get<double>(), 1.5);
  const std::string text = axisid::testing::read_text(csv);
  EXPECT_EQ(text.rfind("theta5_deg,theta6_deg,worst_mm,upper_bound_mm\n", 0), 0u);
  EXPECT_EQ(std::count(text.begin(), text.end(), '\n'), 37 * 37 + 1);
  EXPECT_EQ(axisid::testing::read_text(png).rfind("\x89PNG", 0), 0u);
  r = run_axisid("wrist errormap --pair t5t6 --step 10 --out '" + csv.string() + "'");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("--force"), std::string::npos);
  EXPECT_EQ(run_axisid("wrist errormap --pair t1t2").exit_code, 2);
}

TEST(WristCommand, ErrormapAtOneConfigurationGivesTheBracketAndMonteCarlo) {
  const auto r = run_axisid("wrist errormap --at 10,20,0 --samples 2000 --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json j = json::parse(r.out);
  EXPECT_LE(j["worst_mm"].get<double>(), j["upper_bound_mm"].get<double>());
  EXPECT_LT(j["uniform"]["p99_mm"].get<double>(), j["worst_mm"].get<double>());
  EXPECT_LT(j["normal"]["mean_mm"].get<double>(), j["uniform"]["mean_mm"].get<double>());
}

TEST(WristCommand, BadGeometryFileIsRefusedWithExitOneNamingFileAndKey) {
  const auto dir = axisid::testing::temp_dir("wrist-geometry");
  const auto g = dir / "G.json";
  axisid::testing::write_text(g, R"({"Lx0": 1, "Ly0": 2, "Lz0": 3, "Lx5": 30, "Lz6": 40,
    "Lyca": 12, "Lzca": "far", "Lztool": 20, "alpha": 20})");
  const auto r = run_axisid("wrist fk --joints 0,0,0 --geometry '" + g.string() + "'");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("G.json"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("'Lzca'"), std::string::npos) << r.err;
}

TEST(WristCommand, WorkspaceWritesTheReachableDirections) {
  const auto dir = axisid::testing::temp_dir("wrist-workspace");
  const auto csv = dir / "w.csv", svg = dir / "w.svg";
  const auto r = run_axisid("wrist workspace --step 10 --out '" + csv.string() + "' --figure '" +
                            svg.string() + "' --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json j = json::parse(r.out);
  EXPECT_GT(j["reachable_fraction"].get<double>(), 0.5);
  EXPECT_LT(j["reachable_fraction"].get<double>(), 1.0);
  EXPECT_NE(axisid::testing::read_text(svg).find("<svg"), std::string::npos);
}

TEST(WristCommand, CalibrateOnASimulatedWristReportsIdentifiabilityAndTheImprovement) {
  const auto dir = axisid::testing::temp_dir("wrist-calibrate");
  const auto m = dir / "m.csv", e = dir / "e.json";
  auto r = run_axisid("wrist calibrate --simulate --seed 3 --write-measurements '" + m.string() +
                      "' --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  json j = json::parse(r.out);
  EXPECT_EQ(j["not_identifiable"].size(), 3u);
  EXPECT_LT(j["worst_after_mm"].get<double>(), 0.2);
  EXPECT_GT(j["worst_before_mm"].get<double>(), j["worst_after_mm"].get<double>());
  r = run_axisid("wrist calibrate --measurements '" + m.string() + "' --out '" + e.string() +
                 "' --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(json::parse(r.out)["rank"], 12);
  EXPECT_TRUE(json::parse(axisid::testing::read_text(e)).contains("errors"));
  axisid::testing::write_text(m,
                              "t4_deg,t5_deg,t6_deg,tip_x,tip_y,tip_z,axis_x,axis_y,axis_z\n"
                              "1,2,3,4,5,6,0,0,1\n1,2,x,4,5,6,0,0,1\n");
  r = run_axisid("wrist calibrate --measurements '" + m.string() + "'");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("line 3, column 't6_deg'"), std::string::npos) << r.err;
  EXPECT_EQ(run_axisid("wrist calibrate").exit_code, 2);
}

// The number lists of the wrist options are parsed like every other option (app_support):
// an empty item is refused, the count message is the common one, blanks around numbers pass.
TEST(WristCommand, NumberListsAreParsedLikeTheOtherSubcommands) {
  auto r = run_axisid("wrist fk --joints 10,20,30,");
  EXPECT_EQ(r.exit_code, 2) << r.out;
  EXPECT_NE(r.err.find("axisid: error: --joints: '' is not a number"), std::string::npos) << r.err;
  r = run_axisid("wrist ik --axis 0,1");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("axisid: error: --axis takes 3 comma-separated numbers (got 2)"),
            std::string::npos)
      << r.err;
  r = run_axisid("wrist errormap --range=-10,,10");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--range: '' is not a number"), std::string::npos) << r.err;
  r = run_axisid("wrist fk --joints '10 , 20,30 ' --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(json::parse(r.out), json::parse(run_axisid("wrist fk --joints 10,20,30 --json").out));
  // The wrist subcommands keep their one-line JSON.
  EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 1) << r.out;
}

// Both IK branches are feasible on the same theta4 range for this axis: every interval names
// its branch, so no two lines (or JSON entries) are the same.
TEST(WristCommand, IkFeasibleIntervalsNameTheirBranch) {
  const std::string axis = "--axis 0,0.3420,0.9397 --current 0,0,0";
  auto r = run_axisid("wrist ik " + axis + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json f = json::parse(r.out)["feasible_theta4"];
  ASSERT_GE(f.size(), 2u) << f;
  std::set<int> branches;
  std::set<std::string> entries;
  for (const auto& e : f) {
    ASSERT_TRUE(e.is_object()) << e;
    const int b = e["branch"].get<int>();
    EXPECT_TRUE(b == 0 || b == 1) << e;
    branches.insert(b);
    EXPECT_LT(e["lower"].get<double>(), e["upper"].get<double>()) << e;
    EXPECT_TRUE(entries.insert(e.dump()).second) << "repeated entry " << e;
  }
  EXPECT_EQ(branches, (std::set<int>{0, 1}));
  r = run_axisid("wrist ik " + axis);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::set<std::string> lines;
  std::size_t feasible = 0, at = 0;
  while ((at = r.out.find("feasible theta4", at)) != std::string::npos) {
    const std::string line = r.out.substr(at, r.out.find('\n', at) - at);
    ++feasible;
    EXPECT_TRUE(lines.insert(line).second) << "repeated line: " << line;
    EXPECT_NE(line.find("branch "), std::string::npos) << line;
    at += line.size();
  }
  EXPECT_EQ(feasible, f.size()) << r.out;
}

// --figure goes through libident's plot facility: gnuplot is started without a shell, its
// files live in a private temporary folder, and the figure is installed atomically. A TMPDIR
// with quotes and a command substitution in its name would run that command through a shell.
TEST(WristCommand, FiguresAreDrawnWithoutAShellAndWithPrivateTemporaryFiles) {
  if (!axisid::report::gnuplot_available()) GTEST_SKIP() << "gnuplot not installed";
  const auto dir = axisid::testing::temp_dir("wrist-figure-shell");
  const fs::path tmp = dir / "q'$(touch INJECTED)'q";
  const fs::path out = dir / "out";
  fs::create_directories(tmp);
  fs::create_directories(out);
  auto r = run_axisid_in(dir, tmp,
                         {"wrist", "errormap", "--pair", "t4t6", "--step", "20", "--figure",
                          (out / "map.png").string()});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  r = run_axisid_in(dir, tmp,
                    {"wrist", "workspace", "--step", "15", "--figure", (out / "ws.svg").string()});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_FALSE(fs::exists(dir / "INJECTED")) << "a shell ran the command in TMPDIR's name";
  EXPECT_TRUE(fs::is_empty(tmp)) << "temporary files left in TMPDIR";
  // Only the files asked for, no temporary or second-format file beside them.
  EXPECT_EQ(listing(out), (std::set<std::string>{"map.png", "ws.svg"}));
  EXPECT_EQ(axisid::testing::read_text(out / "map.png").rfind("\x89PNG", 0), 0u);
  const std::string svg = axisid::testing::read_text(out / "ws.svg");
  EXPECT_NE(svg.find("Reachable drill axes"), std::string::npos);
  EXPECT_NE(svg.find("feasible theta4 (deg)"), std::string::npos);
  fs::remove_all(dir);
}

// The --figure value is checked before anything is computed or written.
TEST(WristCommand, ABadOrExistingFigureIsRefusedBeforeAnyOutputIsWritten) {
  const auto dir = axisid::testing::temp_dir("wrist-figure-check");
  const auto csv = dir / "m.csv";
  auto r = run_axisid("wrist errormap --pair t5t6 --step 30 --out '" + csv.string() +
                      "' --figure '" + (dir / "m.pdf").string() + "'");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("axisid: error: --figure must end in .png or .svg"), std::string::npos)
      << r.err;
  EXPECT_FALSE(fs::exists(csv)) << "the CSV was written by a failed run";
  axisid::testing::write_text(dir / "ws.png", "keep");
  r = run_axisid("wrist workspace --step 30 --out '" + (dir / "ws.csv").string() + "' --figure '" +
                 (dir / "ws.png").string() + "'");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("--force"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "ws.csv"));
  EXPECT_EQ(axisid::testing::read_text(dir / "ws.png"), "keep");
  fs::remove_all(dir);
}

TEST(WristCommand, EverySubcommandHasHelp) {
  for (const std::string c : {"fk", "ik", "errormap", "workspace", "calibrate"}) {
    const auto r = run_axisid("wrist " + c + " --help");
    EXPECT_EQ(r.exit_code, 0) << c;
    EXPECT_NE(r.out.find("--geometry"), std::string::npos) << c;
  }
}

}  // namespace

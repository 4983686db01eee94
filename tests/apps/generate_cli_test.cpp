// `axisid generate` through the binary (docs/datasets.md): the --json summary, the signals the
// options ask for, the recorded command that makes the same log again, and the refusals.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "axisid/ident/log_io.hpp"
#include "test_support.hpp"

namespace axisid {
namespace {

namespace fs = std::filesystem;
using testing::run_axisid;

std::string model(const char* name) {
  return (testing::source_dir() / "datasets/models" / name).string();
}

// The `# command:` line of a generated log, without "axisid ".
std::string recorded_command(const fs::path& log) {
  std::istringstream in(testing::read_text(log));
  std::string line;
  const std::string key = "# command: axisid ";
  while (std::getline(in, line))
    if (line.rfind(key, 0) == 0) return line.substr(key.size());
  return "";
}

// The data rows and comment lines of a CSV log, apart.
std::pair<std::string, std::string> split_log(const fs::path& log) {
  std::istringstream in(testing::read_text(log));
  std::string line, comments, data;
  while (std::getline(in, line)) (line.rfind('#', 0) == 0 ? comments : data) += line + "\n";
  return {comments, data};
}

TEST(GenerateCli, PrintsItsSummaryAndWritesTheChirpItWasAskedFor) {
  const fs::path dir = testing::temp_dir("generate-cli-chirp");
  const fs::path out = dir / "chirp.csv";
  const auto r = run_axisid("generate --model " + model("theta4.json") +
                            " --kind chirp --duration 2 --amplitude 50 --chirp-f0 0.5 "
                            "--chirp-f1 3 --noise-i 1 --seed 9 --out '" +
                            out.string() + "' --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j.at("samples"), 2001);
  EXPECT_DOUBLE_EQ(j.at("sample_time").get<double>(), 0.001);
  EXPECT_EQ(j.at("channels"), (nlohmann::json{"w_ref", "u", "i", "w", "q"}));
  EXPECT_EQ(j.at("out"), out.string());
  const auto e = ident::read_log(out);
  ASSERT_EQ(e.size(), 2001);
  const auto& w_ref = e.channel("w_ref");
  for (Eigen::Index k = 0; k < e.size(); ++k) {
    const double t = e.t()(k);
    const double phase = 2 * std::numbers::pi * (0.5 * t + (3.0 - 0.5) * t * t / 4.0);
    ASSERT_NEAR(w_ref(k), 50.0 * std::sin(phase), 1e-9) << k;
  }
  EXPECT_EQ(*e.find_metadata("seed"), "9");
  EXPECT_EQ(*e.find_metadata("noise_i"), "1");
  EXPECT_EQ(*e.find_metadata("excitation"), "chirp");
  // Without --json: one summary line on stderr, nothing on stdout.
  const auto quiet =
      run_axisid("generate --model " + model("theta4.json") + " --kind prbs --duration 1 --out '" +
                 (dir / "p.csv").string() + "'");
  ASSERT_EQ(quiet.exit_code, 0) << quiet.err;
  EXPECT_EQ(quiet.out, "");
  EXPECT_EQ(quiet.err, "axisid generate: 1001 samples at 1000 Hz (prbs) -> " +
                           (dir / "p.csv").string() + "\n");
}

TEST(GenerateCli, TheRecordedCommandMakesTheSameLogAgain) {
  const fs::path dir = testing::temp_dir("generate-cli-repeat");
  const std::vector<std::string> runs = {
      "--model " + model("theta5.json") +
          " --kind chirp --duration 1.5 --amplitude 60 "
          "--chirp-f0 0.3 --chirp-f1 2.5 --noise-i 2 --seed 4",
      "--model " + model("theta6.json") +
          " --kind current_steps --duration 0.1 --noise-i 2 "
          "--seed 12",
      "--model " + model("theta4.json") +
          " --kind velocity_steps --duration 2 --amplitude 80 "
          "--step-period 0.3 --noise-w 0.5 --seed 3 --integrator cvode"};
  int n = 0;
  for (const auto& args : runs) {
    const fs::path a = dir / ("a" + std::to_string(n) + ".csv");
    const fs::path b = dir / ("b" + std::to_string(n) + ".csv");
    ++n;
    auto r = run_axisid("generate " + args + " --out '" + a.string() + "'");
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const std::string cmd = recorded_command(a);
    ASSERT_FALSE(cmd.empty()) << args;
    r = run_axisid(cmd + " --out '" + b.string() + "'");
    ASSERT_EQ(r.exit_code, 0) << cmd << "\n" << r.err;
    const auto [ca, da] = split_log(a);
    const auto [cb, db] = split_log(b);
    EXPECT_EQ(da, db) << "the recorded command made other numbers: " << cmd;
    EXPECT_EQ(ca, cb) << cmd;
  }
}

TEST(GenerateCli, BadOptionsExitTwoAndAnExistingOutputExitsOne) {
  const fs::path dir = testing::temp_dir("generate-cli-bad");
  const std::string out = " --out '" + (dir / "g.csv").string() + "'";
  auto r = run_axisid("generate --model " + model("theta4.json") + " --kind sine" + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("unknown excitation 'sine' (valid: current_steps, velocity_steps, prbs, "
                       "chirp)"),
            std::string::npos)
      << r.err;
  r = run_axisid("generate --model " + model("theta4.json") + " --noise-i -1" + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("noise"), std::string::npos) << r.err;
  r = run_axisid("generate --model " + model("theta4.json") +
                 " --kind chirp --chirp-f0 3 "
                 "--chirp-f1 1" +
                 out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("chirp needs 0 < f0 < f1"), std::string::npos) << r.err;
  r = run_axisid("generate --model " + model("theta4.json") + " --rate 500" + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("controller's rate"), std::string::npos) << r.err;
  const std::string no_ctl = (dir / "open.json").string();
  testing::write_text(no_ctl, R"({"structure": {"electronic": "static", "nonlinearity": "none",
    "mechanics": "first_order"}, "parameters": {"K": 1, "k": 1, "T": 0.5},
    "units": {"u": "mA", "i": "mA", "w": "rad/s", "q": "rad"}})");
  r = run_axisid("generate --model '" + no_ctl + "' --kind velocity_steps" + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("needs a controller"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "g.csv"));
  r = run_axisid("generate --model '" + no_ctl + "' --kind prbs --duration 1" + out);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = run_axisid("generate --model '" + no_ctl + "' --kind prbs --duration 1" + out);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("output exists; pass --force to overwrite it"), std::string::npos) << r.err;
  r = run_axisid("generate --model '" + no_ctl + "' --kind prbs --duration 1 --force" + out);
  EXPECT_EQ(r.exit_code, 0) << r.err;
}

}  // namespace
}  // namespace axisid

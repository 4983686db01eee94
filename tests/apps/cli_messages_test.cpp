// The CLI's error messages (docs/reliability.md, "Messages"): whatever refuses the command line,
// CLI11's parser or the program itself, the message starts with "axisid: error: " and the exit
// code is 2; --help and --version still print on stdout and exit 0.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>

#include <filesystem>
#include <sstream>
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
  expect_usage_error("fit", "is required");
  fs::remove_all(dir);
}

// Each message names what is wrong, not what CLI11 checked first (docs/reliability.md, "Exit
// codes" and "Messages").
TEST(CliMessages, AnUnknownSubcommandIsNamedAsSuch) {
  expect_usage_error("fitt",
                     "unknown subcommand 'fitt' (valid: simulate, generate, fit, validate, "
                     "compare, wrist)");
  expect_usage_error("wrist fkk", "unknown wrist subcommand 'fkk' (valid: fk, ik");
  const auto r = at::run_axisid("");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("subcommand is required"), std::string::npos) << r.err;
}

TEST(CliMessages, AnUnknownOptionIsNamedBeforeMissingRequiredOnes) {
  expect_usage_error("fit --bogus", "fit: unknown option '--bogus'");
  expect_usage_error("validate --bogus=3", "validate: unknown option '--bogus'");
  expect_usage_error("wrist errormap --pairs t4t5", "wrist errormap: unknown option '--pairs'");
  const auto r = at::run_axisid("fit --bogus");
  EXPECT_EQ(r.err.find("required"), std::string::npos) << r.err;
}

TEST(CliMessages, ARepeatedSingleOptionIsNamed) {
  expect_usage_error("validate --model a.json --model b.json --log l.csv",
                     "validate: --model is given twice; it takes one value (axisid compare "
                     "--model A --model B compares several)");
  expect_usage_error("fit --out a.json --out b.json", "fit: --out is given twice");
  // Repeatable options stay repeatable: no complaint about --log (the missing file is bad data).
  const auto r = at::run_axisid("validate --model a.json --log l1.csv --log l2.csv");
  EXPECT_EQ(r.err.find("twice"), std::string::npos) << r.err;
}

TEST(CliMessages, AMissingInputFileIsBadDataWhateverTheOption) {
  const auto dir = at::temp_dir("cli-missing-input");
  const std::string absent = "'" + (dir / "absent.file").string() + "'";
  const std::string src = at::source_dir().string();
  const std::string model = "'" + src + "/datasets/models/theta4.json'";
  const std::string log = "'" + src + "/datasets/theta4/validation_chirp.csv'";
  const std::string out = "'" + (dir / "out").string() + "'";
  for (const std::string& args :
       {"validate --model " + absent + " --log " + log,
        "validate --model " + model + " --log " + absent,
        "compare --model " + model + " --model " + absent + " --log " + log,
        "fit --template " + absent + " --log " + log + " --out " + out,
        "fit --template " + model + " --log " + absent + " --out " + out,
        "simulate --model " + absent + " --input " + log + " --out " + out,
        "generate --model " + absent + " --out " + out,
        "wrist simulate --scenario " + absent + " --axes " + model + "," + model + "," + model,
        "wrist simulate --scenario '" + src + "/datasets/scenarios/steady_hold.json' --axes " +
            absent + "," + model + "," + model,
        "wrist fk --joints 0,0,0 --geometry " + absent}) {
    const auto r = at::run_axisid(args);
    EXPECT_EQ(r.exit_code, 1) << args << ": " << r.err;
    EXPECT_EQ(r.err.rfind("axisid: error: ", 0), 0u) << args << ": " << r.err;
    EXPECT_NE(r.err.find("absent.file"), std::string::npos) << args << ": " << r.err;
  }
  fs::remove_all(dir);
}

TEST(CliMessages, AMissingOutputFolderIsReportedBeforeTheFit) {
  const std::string src = at::source_dir().string();
  const auto r =
      at::run_axisid("fit --template '" + src + "/datasets/templates/theta4.json' --log '" + src +
                     "/datasets/theta4/estimation_velocity.csv' --out "
                     "/nonexistent-folder/m.json");
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("/nonexistent-folder/m.json: the output folder '/nonexistent-folder' does "
                       "not exist"),
            std::string::npos)
      << r.err;
  // No fit ran: no progress line from a stage.
  EXPECT_EQ(r.err.find("stage"), std::string::npos) << r.err;
}

TEST(CliMessages, UnderJsonAFailureAlsoPrintsAJsonErrorObject) {
  const auto dir = at::temp_dir("cli-json-error");
  const std::string absent = (dir / "absent.json").string();
  auto r = at::run_axisid("validate --model '" + absent + "' --log '" + absent + "' --json");
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("axisid: error: " + absent), std::string::npos) << r.err;  // the line too
  auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["exit"], 1);
  EXPECT_EQ(j["file"], absent);
  EXPECT_NE(j["error"].get<std::string>().find("cannot open"), std::string::npos) << r.out;
  r = at::run_axisid("fit --bogus --json");
  EXPECT_EQ(r.exit_code, 2) << r.err;
  j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["exit"], 2);
  EXPECT_TRUE(j["file"].is_null());
  EXPECT_EQ(j["error"], "fit: unknown option '--bogus'");
  // Without --json, stdout stays empty on failure.
  r = at::run_axisid("fit --bogus");
  EXPECT_TRUE(r.out.empty()) << r.out;
  fs::remove_all(dir);
}

TEST(CliMessages, GenerateRecordsTheValuesItUsed) {
  const auto dir = at::temp_dir("cli-generate-record");
  const std::string src = at::source_dir().string();
  const auto first = dir / "a.csv", again = dir / "b.csv";
  auto r = at::run_axisid("generate --model '" + src +
                          "/datasets/models/theta4.json' --duration 2 "
                          "--noise-i 1 --out '" +
                          first.string() + "'");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string text = at::read_text(first);
  const auto cmd = text.find("# command: ");
  ASSERT_NE(cmd, std::string::npos);
  const std::string line = text.substr(cmd + 11, text.find('\n', cmd) - cmd - 11);
  EXPECT_EQ(line.find("--amplitude 0 "), std::string::npos) << line;  // not "the default"
  EXPECT_EQ(line.find("--step-period 0 "), std::string::npos) << line;
  EXPECT_NE(text.find("# amplitude: "), std::string::npos);
  // Running the recorded command (the model path was given absolute) gives the same samples.
  const std::string args = line.substr(line.find(' ') + 1);  // without "axisid"
  r = at::run_axisid(args + " --out '" + again.string() + "'");
  ASSERT_EQ(r.exit_code, 0) << args << ": " << r.err;
  const auto data = [](const std::string& t) { return t.substr(t.find("\nt,")); };
  EXPECT_EQ(data(at::read_text(again)), data(text)) << args;
  fs::remove_all(dir);
}

TEST(CliMessages, HelpShowsTheDefaults) {
  const auto r = at::run_axisid("validate --help");
  EXPECT_EQ(r.exit_code, 0) << r.err;
  // An enum option shows its names (from the table) as its type.
  EXPECT_NE(r.out.find("--integrator {cvode,odeint,exact}=exact"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("--max-lag INT=25"), std::string::npos) << r.out;
}

TEST(CliMessages, PrintedAnglesCarryNoFloatNoise) {
  const auto r = at::run_axisid("wrist errormap --pair t4t5 --step 20");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("theta4 over [-120, 120] deg, theta5 over [-60, 60] deg"), std::string::npos)
      << r.out;
  for (const char* noise : {"00000000", "99999999"}) {
    EXPECT_EQ(r.out.find(noise), std::string::npos) << r.out;
  }
  const auto j = at::run_axisid("wrist errormap --pair t4t5 --step 20 --json");
  ASSERT_EQ(j.exit_code, 0) << j.err;
  const auto v = nlohmann::json::parse(j.out);
  EXPECT_EQ(v["range_deg"], nlohmann::json::parse("[[-120, 120], [-60, 60]]")) << j.out;
  // Grid points at multiples of 20 deg: the arg-extremes print as whole numbers.
  for (const char* key : {"argmax_deg", "argmin_deg"}) {
    for (const auto& x : v[key]) {
      EXPECT_EQ(x.get<double>(), std::round(x.get<double>())) << key << ": " << j.out;
    }
  }
}

TEST(CliMessages, TheFitSaysHowItClassifiedEachLogAndWhy) {
  const auto dir = at::temp_dir("cli-classify");
  const std::string src = at::source_dir().string();
  const std::string log = (dir / "steps_1khz.csv").string();
  auto r = at::run_axisid("generate --model '" + src +
                          "/datasets/models/theta4.json' --kind "
                          "current_steps --rate 1000 --duration 1 --noise-i 2 --out '" +
                          log + "'");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = at::run_axisid("fit --template '" + src + "/datasets/templates/theta4.json' --log '" + log +
                     "' --log '" + src + "/datasets/theta4/estimation_velocity.csv' --out '" +
                     (dir / "m.json").string() + "'");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string why =
      "log 'steps_1khz' (Ts = 0.001 s): open loop on the logged u (it has u and i, but Ts = "
      "0.001 s is above the current-loop rule Ts <= 0.0002 s; the log has no w_ref for the "
      "template's controller)";
  EXPECT_NE(r.out.find(why), std::string::npos) << r.out;  // in the summary
  EXPECT_NE(r.err.find(why), std::string::npos) << r.err;  // and as progress, when decided
  EXPECT_NE(r.out.find("log 'estimation_velocity' (Ts = 0.001 s): closed loop on w_ref"),
            std::string::npos)
      << r.out;
  fs::remove_all(dir);
}

TEST(CliMessages, IntervalsAreClippedToTheValidRange) {
  const auto dir = at::temp_dir("cli-intervals");
  const std::string src = at::source_dir().string();
  const auto model = dir / "theta4.json";
  const auto r =
      at::run_axisid("fit --template '" + src + "/datasets/templates/theta4.json' --log '" + src +
                     "/datasets/theta4/estimation_current.csv' --log '" + src +
                     "/datasets/theta4/estimation_velocity.csv' --quiet --out '" + model.string() +
                     "' --truth '" + src + "/datasets/models/theta4.json'");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(at::read_text(model));
  ASSERT_TRUE(j.contains("ci95")) << j.dump();
  for (const char* p : {"w0", "xi", "tau_z", "h", "d", "T"}) {  // >= 0 or > 0
    ASSERT_TRUE(j["ci95"].contains(p)) << p;
    EXPECT_GE(j["ci95"][p][0].get<double>(), 0.0) << p << ": " << j["ci95"][p].dump();
    EXPECT_LE(j["ci95"][p][0].get<double>(), j["parameters"][p].get<double>()) << p;
  }
  // The printed table shows the clipped interval too: no negative low end for tau_z.
  const auto row = r.out.find("\ntau_z");
  ASSERT_NE(row, std::string::npos) << r.out;
  const std::string line = r.out.substr(row + 1, r.out.find('\n', row + 1) - row - 1);
  const auto open = line.find('[');
  ASSERT_NE(open, std::string::npos) << line;
  EXPECT_GE(std::stod(line.substr(open + 1)), 0.0) << line;
  // --truth: each estimate's error against the model the logs were made with (T = 0.539 s).
  const auto truth = r.out.find("against --truth");
  ASSERT_NE(truth, std::string::npos) << r.out;
  const auto trow = r.out.find("\nT ", truth);
  ASSERT_NE(trow, std::string::npos) << r.out;
  std::istringstream in(r.out.substr(trow + 1));
  std::string name;
  double estimate = 0, true_value = 0, error = 0;
  in >> name >> estimate >> true_value >> error;
  EXPECT_DOUBLE_EQ(true_value, 0.539);
  EXPECT_NEAR(error, estimate - 0.539, 1e-6);
  EXPECT_LT(std::abs(error), 1e-3) << r.out;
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

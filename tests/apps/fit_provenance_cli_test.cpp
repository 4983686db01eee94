// The provenance `axisid fit` writes into the model file, beyond what fit_cli_test.cpp checks
// (tool, version, date, one log's hash, the options): the command line itself, quoted so that a
// shell runs it again to the same fit, every log's hash in command-line order, the version the
// program reports, and the choices (--fix, --initial-state) in the options.
#include <gtest/gtest.h>

#include <filesystem>
#include <regex>
#include <string>

#include <nlohmann/json.hpp>

#include "axisid/axis/file_io.hpp"
#include "axisid/axis/model_file.hpp"
#include "axisid/ident/log_io.hpp"
#include "axisid/ident/synthetic.hpp"
#include "test_support.hpp"

namespace axisid {
namespace {

namespace fs = std::filesystem;
using testing::run_axisid;

TEST(FitProvenance, RecordsTheCommandEveryLogsHashAndTheVersionAndTheCommandRunsAgain) {
  // A folder with a blank and a quote in its name: the recorded command must quote it.
  const fs::path dir = testing::temp_dir("fit-provenance") / "logs of Bob's axis";
  fs::create_directories(dir);
  const auto truth = axis::load_model_file(testing::source_dir() / "datasets/models/theta4.json");
  ident::GenerateOptions cur;
  cur.kind = ident::Excitation::current_steps;
  cur.duration = 0.1;
  cur.noise_i = 2;
  ident::GenerateOptions vel;
  vel.kind = ident::Excitation::velocity_steps;
  vel.duration = 3;
  vel.amplitude = 100;
  vel.noise_i = 2;
  vel.seed = 2;
  const fs::path log1 = dir / "current.csv", log2 = dir / "velocity.csv";
  ident::write_log_csv(log1, ident::generate_log(truth, cur), true);
  ident::write_log_csv(log2, ident::generate_log(truth, vel), true);
  const fs::path tmpl = testing::source_dir() / "datasets/templates/theta4.json";
  const fs::path out = dir / "fitted.json";
  auto q = [](const fs::path& p) {  // quoted for a POSIX shell where needed, as the program does
    const std::string plain =
        "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789-_./=,:+@%";
    if (p.string().find_first_not_of(plain) == std::string::npos) return p.string();
    std::string s = "'";
    for (char c : p.string()) s += c == '\'' ? std::string("'\\''") : std::string(1, c);
    return s + "'";
  };
  const std::string args = "fit --template " + q(tmpl) + " --log " + q(log1) + " --log " + q(log2) +
                           " --fix h=75 --fix d=115 --initial-state log " +
                           "--threads 1 --quiet --out " + q(out);
  const auto r = run_axisid(args);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto model = nlohmann::json::parse(testing::read_text(out));
  const auto& prov = model.at("provenance");

  // The command: the program's name and every argument as given, quoted where needed.
  EXPECT_EQ(prov.at("command").get<std::string>(), "axisid " + args);
  // The version is the one `axisid --version` prints.
  const auto v = run_axisid("--version");
  ASSERT_EQ(v.exit_code, 0);
  EXPECT_EQ("axisid " + prov.at("version").get<std::string>() + "\n", v.out);
  EXPECT_TRUE(std::regex_match(prov.at("date").get<std::string>(),
                               std::regex(R"(\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ)")))
      << prov.at("date");
  // Every log with its SHA-256, in command-line order, and the template.
  ASSERT_EQ(prov.at("logs").size(), 2u);
  EXPECT_EQ(prov.at("logs")[0].at("path"), log1.string());
  EXPECT_EQ(prov.at("logs")[0].at("sha256"), sha256_hex(read_file(log1)));
  EXPECT_EQ(prov.at("logs")[1].at("path"), log2.string());
  EXPECT_EQ(prov.at("logs")[1].at("sha256"), sha256_hex(read_file(log2)));
  EXPECT_NE(prov.at("logs")[0].at("sha256"), prov.at("logs")[1].at("sha256"));
  EXPECT_EQ(prov.at("template").at("sha256"), sha256_hex(read_file(tmpl)));
  const auto& opt = prov.at("options");
  EXPECT_EQ(opt.at("fix"), (nlohmann::json{"h=75", "d=115"}));
  EXPECT_TRUE(opt.at("map").empty());
  EXPECT_EQ(opt.at("initial_state"), "log");
  EXPECT_EQ(opt.at("staged"), true);

  // The fit record says where each log's simulation started (--initial-state log: its first
  // q and w).
  const auto& starts = model.at("fit").at("initial_states");
  ASSERT_EQ(starts.size(), 2u);
  for (std::size_t e = 0; e < 2; ++e) {
    const auto log = ident::read_log(e == 0 ? log1 : log2);
    EXPECT_EQ(starts[e].at("log"), (e == 0 ? log1 : log2).string());
    EXPECT_EQ(starts[e].at("q").get<double>(), log.channel("q")(0));
    EXPECT_EQ(starts[e].at("w").get<double>(), log.channel("w")(0));
  }

  // The recorded command, run again by a shell (with --force, the output exists), makes the
  // same model.
  const std::string again =
      prov.at("command").get<std::string>().substr(std::string("axisid ").size());
  const auto r2 = run_axisid(again + " --force");
  ASSERT_EQ(r2.exit_code, 0) << again << "\n" << r2.err;
  const auto model2 = nlohmann::json::parse(testing::read_text(out));
  for (const auto& [name, value] : model.at("parameters").items()) {
    EXPECT_DOUBLE_EQ(model2.at("parameters").at(name).get<double>(), value.get<double>()) << name;
  }
  EXPECT_EQ(model2.at("provenance").at("command").get<std::string>(),
            prov.at("command").get<std::string>() + " --force");
}

}  // namespace
}  // namespace axisid

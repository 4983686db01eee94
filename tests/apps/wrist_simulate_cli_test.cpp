// CLI tests of `axisid wrist simulate` (runs the built binary).
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <filesystem>
#include <string>

#include "test_support.hpp"

namespace {

using axisid::testing::run_axisid;
using nlohmann::json;
namespace fs = std::filesystem;

std::string src(const std::string& rel) { return (axisid::testing::source_dir() / rel).string(); }

std::string axes() {
  return src("datasets/models/theta4.json") + "," + src("datasets/models/theta5.json") + "," +
         src("datasets/models/theta6.json");
}

TEST(WristSimulateCommand, PrintsTheMetricsAsOneJsonObject) {
  const auto r = run_axisid("wrist simulate --scenario " +
                            src("datasets/scenarios/surgeon_repositioning.json") + " --axes " +
                            axes() + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json j = json::parse(r.out);
  EXPECT_EQ(j["scenario"], "surgeon_repositioning");
  EXPECT_LT(j["error_deg"]["rms"].get<double>(), 1.0);
  ASSERT_EQ(j["disturbances"].size(), 1u);
  EXPECT_EQ(j["disturbances"][0]["kind"], "arm_motion");
  EXPECT_LE(j["disturbances"][0]["time_to_within_s"].get<double>(), 0.5);
  for (const char* joint : {"theta4", "theta5", "theta6"}) {
    EXPECT_TRUE(j["peak_speed_deg_s"].contains(joint));
    EXPECT_TRUE(j["peak_current"].contains(joint));
  }
  EXPECT_TRUE(j["limits_respected"]["speed"].get<bool>());
  EXPECT_TRUE(j["safety_events"].is_array());
  EXPECT_EQ(j["final_state"], "tracking");
}

TEST(WristSimulateCommand, UnreachablePlanReportsTheRefusalAndWhy) {
  const auto r =
      run_axisid("wrist simulate --scenario " + src("datasets/scenarios/unreachable_plan.json") +
                 " --axes " + axes() + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json j = json::parse(r.out);
  EXPECT_EQ(j["final_state"], "holding_unreachable");
  ASSERT_GE(j["safety_events"].size(), 1u);
  EXPECT_EQ(j["safety_events"][0]["kind"], "target_unreachable");
  EXPECT_NE(j["safety_events"][0]["detail"].get<std::string>().find("theta5"), std::string::npos);
}

TEST(WristSimulateCommand, WritesTheLogAndTheReportAndRefusesToOverwriteWithoutForce) {
  const fs::path dir = axisid::testing::temp_dir("wrist-simulate");
  const std::string log = (dir / "log.csv").string();
  const std::string args = "wrist simulate --scenario " +
                           src("datasets/scenarios/navigation_dropout.json") + " --axes " + axes() +
                           " --out " + log;
  auto r = run_axisid(args + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string csv = axisid::testing::read_text(log);
  EXPECT_NE(csv.find("t,error_deg,state,flags,nav_stale"), std::string::npos);
  r = run_axisid(args);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("--force"), std::string::npos) << r.err;
  EXPECT_EQ(run_axisid(args + " --force").exit_code, 0);
  if (std::system("gnuplot --version >/dev/null 2>&1") == 0) {
    const fs::path rep = dir / "report";
    r = run_axisid(args + " --force --report " + rep.string());
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_TRUE(fs::exists(rep / "index.html"));
    for (const char* f : {"error.svg", "error.png", "joints.svg", "joints.png"}) {
      EXPECT_TRUE(fs::exists(rep / f)) << f;
    }
  }
  fs::remove_all(dir);
}

// --timing overrides the scenario's controller.timing (docs/closed_loop.md, "When the controller
// steps"): the default steps as frames arrive; clock is the old schedule, which acts on a new
// motion 20 ms later and so lets the drill axis stray further on the ramp.
TEST(WristSimulateCommand, TimingOverridesTheScenarioAndClockStraysFurther) {
  const std::string args =
      "wrist simulate --scenario " + src("datasets/scenarios/surgeon_repositioning.json") +
      " --axes " + src("datasets/fitted/theta4.json") + "," + src("datasets/fitted/theta5.json") +
      "," + src("datasets/fitted/theta6.json") + " --json";
  const auto def = run_axisid(args);
  const auto arrival = run_axisid(args + " --timing frame-arrival");
  const auto clock = run_axisid(args + " --timing clock");
  ASSERT_EQ(def.exit_code, 0) << def.err;
  ASSERT_EQ(arrival.exit_code, 0) << arrival.err;
  ASSERT_EQ(clock.exit_code, 0) << clock.err;
  const double d = json::parse(def.out)["error_deg"]["max"].get<double>();
  const double a = json::parse(arrival.out)["error_deg"]["max"].get<double>();
  const double c = json::parse(clock.out)["error_deg"]["max"].get<double>();
  EXPECT_EQ(d, a);  // frame-arrival is the default
  EXPECT_GT(c, a + 0.1) << "clock " << c << " deg, frame-arrival " << a << " deg";
  const auto bad = run_axisid(args + " --timing sometimes");
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.err.find("--timing: unknown controller timing 'sometimes' (valid: frame-arrival, "
                         "clock)"),
            std::string::npos)
      << bad.err;
}

TEST(WristSimulateCommand, BadUsageExitsTwoAndBadInputExitsOneNamingTheFile) {
  auto r = run_axisid("wrist simulate --scenario " + src("datasets/scenarios/steady_hold.json") +
                      " --axes a.json,b.json");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--axes"), std::string::npos) << r.err;
  r = run_axisid("wrist simulate --axes " + axes());
  EXPECT_EQ(r.exit_code, 2);
  const fs::path dir = axisid::testing::temp_dir("wrist-simulate-bad");
  const fs::path bad = dir / "bad.json";
  axisid::testing::write_text(bad, R"({"planned_axis": {"direction": [0, 0, 1]},
                                       "navigation": {"latency": -0.1}})");
  r = run_axisid("wrist simulate --scenario " + bad.string() + " --axes " + axes());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("bad.json"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("navigation.latency"), std::string::npos) << r.err;
  r = run_axisid("wrist simulate --scenario " + src("datasets/scenarios/steady_hold.json") +
                 " --axes " + src("datasets/models/theta4.json") + "," + bad.string() + "," +
                 src("datasets/models/theta6.json"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("bad.json"), std::string::npos) << r.err;
  r = run_axisid("wrist simulate --scenario " + src("datasets/scenarios/steady_hold.json") +
                 " --axes " + axes() + " --integrator rk4");
  EXPECT_EQ(r.exit_code, 2);
  fs::remove_all(dir);
}

}  // namespace

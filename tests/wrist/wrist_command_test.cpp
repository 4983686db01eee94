// CLI tests of `axisid wrist ...` (runs the built binary).
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "test_support.hpp"

namespace {

using axisid::testing::run_axisid;
using nlohmann::json;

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
  for (const std::string extra : {"--theta4 15", "--current 10,-20,30", "--strategy paper",
                                  "--strategy largest-margin"}) {
    const auto r = run_axisid("wrist ik --axis " + axis + " " + extra + " --json");
    ASSERT_EQ(r.exit_code, 0) << extra << ": " << r.err;
    const json j = json::parse(r.out);
    ASSERT_GE(j["solutions"].size(), 1u) << extra;
    for (const auto& s : j["solutions"]) {
      const auto back = json::parse(
          run_axisid(fmt::format("wrist fk --joints {:.17g},{:.17g},{:.17g} --json",
                                 s[0].get<double>(), s[1].get<double>(), s[2].get<double>()))
              .out);
      for (int k = 0; k < 3; ++k) EXPECT_NEAR(back["axis"][k].get<double>(), a[k].get<double>(), 1e-12);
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

TEST(WristCommand, ErrormapPrintsMinAndMaxAndWritesTheCsvAndFigure) {
  const auto dir = axisid::testing::temp_dir("wrist-errormap");
  const auto csv = dir / "m.csv", png = dir / "m.png";
  auto r = run_axisid("wrist errormap --pair t5t6 --step 10 --out '" + csv.string() +
                      "' --figure '" + png.string() + "' --json");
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
  axisid::testing::write_text(m, "t4_deg,t5_deg,t6_deg,tip_x,tip_y,tip_z,axis_x,axis_y,axis_z\n"
                                 "1,2,3,4,5,6,0,0,1\n1,2,x,4,5,6,0,0,1\n");
  r = run_axisid("wrist calibrate --measurements '" + m.string() + "'");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("line 3, column 't6_deg'"), std::string::npos) << r.err;
  EXPECT_EQ(run_axisid("wrist calibrate").exit_code, 2);
}

TEST(WristCommand, EverySubcommandHasHelp) {
  for (const std::string c : {"fk", "ik", "errormap", "workspace", "calibrate"}) {
    const auto r = run_axisid("wrist " + c + " --help");
    EXPECT_EQ(r.exit_code, 0) << c;
    EXPECT_NE(r.out.find("--geometry"), std::string::npos) << c;
  }
}

}  // namespace

// The command line's enum options (apps/axisid/app_support.hpp, add_enum_option): a value not in
// the enum's name table is refused before any work with the table's one-line message, the help
// lists the table's names, and a valid name reaches the command.
#include <gtest/gtest.h>

#include <string>

#include "axisid/axis/simulator.hpp"
#include "axisid/wrist/inverse_kinematics.hpp"
#include "test_support.hpp"

namespace {

namespace at = axisid::testing;

std::string models() { return (at::source_dir() / "datasets/models").string(); }

TEST(EnumOptionsCli, AnUnknownNameIsRefusedWithTheTablesList) {
  const std::string model = "--model '" + models() + "/theta4.json'";
  const struct {
    std::string args, line;
  } cases[] = {
      {"simulate " + model + " --input x.csv --out y.csv --integrator rk45",
       "axisid: error: --integrator: unknown integrator 'rk45' (valid: cvode, odeint, exact)"},
      {"simulate " + model + " --input x.csv --out y.csv --hold cubic",
       "axisid: error: --hold: unknown command hold 'cubic' (valid: zoh, foh)"},
      {"simulate " + model + " --input x.csv --out y.csv --initial-state given",
       "axisid: error: --initial-state: unknown initial-state policy 'given' (valid: zero, "
       "model, log)"},
      {"fit --template t.json --log l.csv --out o.json --local newton",
       "axisid: error: --local: unknown local algorithm 'newton' (valid: lm, bobyqa, sbplx, "
       "neldermead)"},
      {"fit --template t.json --log l.csv --out o.json --global-search sometimes",
       "axisid: error: --global-search: unknown global-search policy 'sometimes' (valid: auto, "
       "always, never)"},
      {"generate " + model + " --out g.csv --kind sine",
       "axisid: error: --kind: unknown excitation 'sine' (valid: current_steps, velocity_steps, "
       "prbs, chirp)"},
      {"validate " + model + " --log l.csv --outputs plant",
       "axisid: error: --outputs: unknown model outputs 'plant' (valid: sensor, state)"},
      {"wrist ik --axis 0,0,1 --strategy least_motion",
       "axisid: error: --strategy: unknown strategy 'least_motion' (valid: paper, least-motion, "
       "largest-margin)"},
      {"wrist calibrate --simulate --choose best",
       "axisid: error: --choose: unknown configuration choice 'best' (valid: informative, "
       "random)"},
      {"wrist errormap --pair t1t2",
       "axisid: error: --pair: unknown pair 't1t2' (valid: t4t5, t4t6, t5t6)"},
  };
  for (const auto& c : cases) {
    const auto r = at::run_axisid(c.args);
    EXPECT_EQ(r.exit_code, 2) << c.args << ": " << r.err;
    EXPECT_EQ(r.err.substr(0, r.err.find('\n')), c.line) << c.args;
    EXPECT_TRUE(r.out.empty()) << c.args << ": " << r.out;
  }
}

TEST(EnumOptionsCli, TheHelpShowsTheNamesAndTheDefault) {
  const auto r = at::run_axisid("simulate --help");
  EXPECT_EQ(r.exit_code, 0) << r.err;
  const std::string names = axisid::enum_names_list<axisid::axis::IntegratorKind>(",");
  EXPECT_NE(r.out.find("--integrator {" + names + "}=exact"), std::string::npos) << r.out;
  const auto w = at::run_axisid("wrist ik --help");
  EXPECT_NE(w.out.find("--strategy {paper,least-motion,largest-margin}=least-motion"),
            std::string::npos)
      << w.out;
}

TEST(EnumOptionsCli, AValidNameReachesTheCommand) {
  // wrist ik echoes the strategy it used (its name from the table).
  const auto r = at::run_axisid("wrist ik --axis 0,0.3420,0.9397 --strategy largest-margin --json");
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("\"strategy\":\"largest-margin\""), std::string::npos) << r.out;
}

}  // namespace

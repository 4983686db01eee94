// The one validity idiom of libident's options structs (docs/user-guide.md, "Using axisid from
// C++"): `std::string check() const`, empty when usable, else one line naming the field and
// its allowed range; the function that takes the struct refuses it with that line. Every
// default passes; for each struct a bad value is refused naming its field.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "axisid/axis/model_file.hpp"
#include "axisid/ident/compare.hpp"
#include "axisid/ident/fit.hpp"
#include "axisid/ident/log_io.hpp"
#include "axisid/ident/residual_analysis.hpp"
#include "axisid/ident/synthetic.hpp"
#include "axisid/ident/validation.hpp"
#include "options_check.hpp"
#include "test_support.hpp"

namespace {

using axisid::testing::expect_refused;

using namespace axisid;
using namespace axisid::ident;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

axis::ModelFile theta4() {
  return axis::load_model_file(axisid::testing::source_dir() / "datasets/models/theta4.json");
}

TEST(IdentOptionsCheck, EveryDefaultPasses) {
  EXPECT_EQ(FitOptions{}.check(), "");
  EXPECT_EQ(GenerateOptions{}.check(), "");
  EXPECT_EQ(LogReadOptions{}.check(), "");
  EXPECT_EQ(CorrelationOptions{}.check(), "");
  EXPECT_EQ(ValidationOptions{}.check(), "");
}

TEST(IdentOptionsCheck, BadValuesAreRefusedNamingTheField) {
  {
    FitOptions o;
    o.multistart = 0;
    expect_refused(o.check(), "multistart");
    o = {};
    o.box_factor = 1;
    expect_refused(o.check(), "box_factor");
    o = {};
    o.weight_q = kNaN;
    expect_refused(o.check(), "weights");
  }
  {
    GenerateOptions o;
    o.duration = -1;
    expect_refused(o.check(), "duration");
    o = {};
    o.chirp_f0 = 3;
    o.chirp_f1 = 1;
    expect_refused(o.check(), "f0 < f1");
    o = {};
    o.chirp_f1 = kInf;  // made a log of NaN, refused as a numerical failure (exit 1)
    expect_refused(o.check(), "f1");
    o = {};
    o.simulation.rtol = 0;
    expect_refused(o.check(), "rtol");
  }
  {
    LogReadOptions o;
    o.max_relative_jitter = 0;
    expect_refused(o.check(), "max_relative_jitter");
    o = {};
    o.column_map = {{"u", "vir"}, {"u", "vir2"}};
    expect_refused(o.check(), "'u' mapped twice");
  }
  {
    CorrelationOptions o;
    o.max_lag = 0;
    expect_refused(o.check(), "max_lag");
    o = {};
    o.strong_factor = 0.5;
    expect_refused(o.check(), "strong_factor");
  }
  {
    ValidationOptions o;
    o.skip = -1;
    expect_refused(o.check(), "skip");
    o = {};
    o.velocity_cutoff_hz = kNaN;
    expect_refused(o.check(), "cut-off");
    o = {};
    o.correlation.z = -1;
    expect_refused(o.check(), "z must be positive");
  }
}

TEST(IdentOptionsCheck, EntryFunctionsRefuseWithTheChecksMessage) {
  const axis::ModelFile m = theta4();
  GenerateOptions g;
  g.kind = Excitation::chirp;
  g.chirp_f1 = kInf;
  try {
    generate_log(m, g);
    ADD_FAILURE() << "an infinite chirp end frequency was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("chirp f1 must be finite"), std::string::npos) << e.what();
  }
  // compare_models refuses bad options before it simulates anything.
  GenerateOptions ok;
  ok.duration = 0.2;
  DataSet logs;
  logs.experiments.push_back(generate_log(m, ok));
  ValidationOptions vo;
  vo.skip = -3;
  try {
    compare_models({{"theta4", m}}, logs, vo);
    ADD_FAILURE() << "a negative skip was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("validation options: skip must be >= 0 (got -3)"),
              std::string::npos)
        << e.what();
  }
}

}  // namespace

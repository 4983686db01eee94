// Tests of apps/axisid/compare_command.cpp and of validate --out through the axisid binary: the
// table and its ranking, the --json contract, the per-sample CSV (residual = measured - model),
// the report, and the refusals.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <filesystem>
#include <string>

#include "axisid/axis/model_file.hpp"
#include "axisid/ident/log_io.hpp"
#include "axisid/ident/synthetic.hpp"
#include "axisid/report/plot.hpp"
#include "test_support.hpp"

namespace axisid {
namespace {

namespace fs = std::filesystem;
using testing::run_axisid;

// The theta4 model, a slower variant of it, and a noisy closed-loop log made by the first.
class CompareCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::temp_dir("compare-cli");
    truth_ = dir_ / "truth.json";
    slow_ = dir_ / "slow.json";
    axis::ModelFile mf =
        axis::load_model_file(testing::source_dir() / "datasets/models/theta4.json");
    testing::write_text(truth_, axis::format_model_file(mf));
    ident::GenerateOptions g;
    g.duration = 3.0;
    g.noise_i = 3.0;
    g.noise_w = 0.02;
    log_ = dir_ / "steps.csv";
    ident::write_log_csv(log_, ident::generate_log(mf, g), true);
    mf.model.set(axis::Param::T, 1.3 * mf.model[axis::Param::T]);
    testing::write_text(slow_, axis::format_model_file(mf));
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string args(const std::string& extra) const {
    return "compare --model '" + slow_.string() + "' --model '" + truth_.string() + "' --log '" +
           log_.string() + "' --closed-loop " + extra;
  }
  static std::string q(const fs::path& p) { return "'" + p.string() + "'"; }

  fs::path dir_, truth_, slow_, log_;
};

TEST_F(CompareCli, JsonRanksTheModelThatMadeTheLogFirst) {
  const auto r = run_axisid(args("--json"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  ASSERT_EQ(j["models"].size(), 2u);
  const auto& slow = j["models"][0];
  const auto& truth = j["models"][1];
  EXPECT_EQ(truth["model"], truth_.string());
  EXPECT_EQ(truth["rank_aic"], 1);
  EXPECT_EQ(slow["rank_aic"], 2);
  // The log's q and u are noise-free: the true model's residual there is exactly zero, so its
  // AIC and BIC are -infinity (null in JSON) and its FPE 0.
  EXPECT_TRUE(truth["aic"].is_null()) << truth.dump();
  EXPECT_TRUE(truth["bic"].is_null()) << truth.dump();
  EXPECT_TRUE(slow["aic"].is_number()) << slow.dump();
  EXPECT_LT(truth["fpe"].get<double>(), slow["fpe"].get<double>());
  EXPECT_EQ(truth["parameters"], 8);
  for (const char* ch : {"w", "q", "u", "i"}) {
    EXPECT_GT(truth["logs"][0]["fit_percent"][ch].get<double>(),
              slow["logs"][0]["fit_percent"][ch].get<double>())
        << ch;
    EXPECT_TRUE(truth["logs"][0]["rmse"][ch].is_number()) << ch;
  }
  EXPECT_EQ(j["units"][0]["i"], "mA");
}

TEST_F(CompareCli, TableHasOneRowPerModelAndPerChannelAndModel) {
  const auto r = run_axisid(args(""));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("AIC"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("rank (AIC)"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find(slow_.string()), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("closed loop on w_ref"), std::string::npos) << r.out;
  for (const char* row : {"\n  w   1 ", "\n  w   2 ", "\n  i   1 ", "\n  u   2 "}) {
    EXPECT_NE(r.out.find(row), std::string::npos) << row << "\n" << r.out;
  }
}

TEST_F(CompareCli, PerSampleCsvHasResidualEqualToMeasuredMinusModel) {
  const fs::path out = dir_ / "per-sample.csv";
  const auto r = run_axisid(args("--out " + q(out)));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const ident::Experiment e = ident::read_log(out);
  for (const char* ch : {"w", "q", "u", "i"}) {
    for (const char* k : {"1", "2"}) {
      const std::string c = ch;
      const Eigen::VectorXd d =
          e.channel(c + "_residual" + k) - (e.channel(c) - e.channel(c + "_model" + k));
      EXPECT_LE(d.cwiseAbs().maxCoeff(), 0.0) << c << k;
    }
    EXPECT_EQ(e.unit(std::string(ch) + "_model1"), e.unit(ch));
  }
  EXPECT_TRUE(e.has("w_ref"));
  ASSERT_NE(e.find_metadata("model1"), nullptr);
  EXPECT_EQ(*e.find_metadata("model1"), slow_.string());
}

TEST_F(CompareCli, ValidateOutWritesTheSameColumnsForOneModel) {
  const fs::path out = dir_ / "validate.csv";
  const auto r = run_axisid("validate --model " + q(truth_) + " --log " + q(log_) +
                            " --closed-loop --out " + q(out));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("per-sample output: " + out.string()), std::string::npos) << r.out;
  const ident::Experiment e = ident::read_log(out);
  const ident::Experiment log = ident::read_log(log_);
  EXPECT_EQ(e.channel("w"), log.channel("w"));
  EXPECT_EQ(e.channel("w_ref"), log.channel("w_ref"));
  const Eigen::VectorXd d = e.channel("i_residual") - (e.channel("i") - e.channel("i_model"));
  EXPECT_LE(d.cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ(e.unit("i_residual"), "mA");
  // Existing output refused without --force, and before the work: the file is untouched.
  const std::string before = testing::read_text(out);
  const auto again = run_axisid("validate --model " + q(truth_) + " --log " + q(log_) +
                                " --closed-loop --out " + q(out));
  EXPECT_EQ(again.exit_code, 1) << again.err;
  EXPECT_NE(again.err.find("--force"), std::string::npos) << again.err;
  EXPECT_EQ(testing::read_text(out), before);
  // One --out per --log.
  const auto two = run_axisid("validate --model " + q(truth_) + " --log " + q(log_) + " --log " +
                              q(log_) + " --out " + q(dir_ / "x.csv"));
  EXPECT_EQ(two.exit_code, 2) << two.err;
  EXPECT_NE(two.err.find("one per-sample file per --log"), std::string::npos) << two.err;
}

TEST_F(CompareCli, ReportHasOneFigurePerChannel) {
  if (!report::gnuplot_available()) GTEST_SKIP() << "gnuplot not installed";
  const fs::path rep = dir_ / "report";
  const auto r = run_axisid(args("--report " + q(rep)));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(fs::exists(rep / "index.html"));
  EXPECT_TRUE(fs::exists(rep / "1_steps_w.svg"));
  EXPECT_TRUE(fs::exists(rep / "1_steps_u.png"));
}

TEST_F(CompareCli, Refusals) {
  auto r = run_axisid("compare --model " + q(truth_) + " --log " + q(log_));
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("at least two models"), std::string::npos) << r.err;
  r = run_axisid("compare --model " + q(truth_) + " --model " + q(truth_) + " --log " + q(log_));
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("given twice"), std::string::npos) << r.err;
  r = run_axisid("compare --model " + q(truth_) + " --model " + q(dir_ / "absent.json") +
                 " --log " + q(log_));
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("absent.json"), std::string::npos) << r.err;
  r = run_axisid(args("--out " + q(dir_ / "no-such-folder" / "x.csv")));
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("does not exist"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace axisid

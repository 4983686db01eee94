// Tests of libident/src/compare.cpp: several models on one synthetic log made by one of them
// (the true model ranks first by every criterion and fit %), the information criteria against
// their definitions, the parameter count, the per-sample output (residual = measured - model,
// through the CSV writer and reader).
#include "axisid/ident/compare.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <limits>
#include <numbers>

#include "axisid/axis/errors.hpp"
#include "axisid/axis/model_file.hpp"
#include "axisid/ident/log_io.hpp"
#include "axisid/ident/synthetic.hpp"
#include "ident_fixtures.hpp"
#include "test_support.hpp"

namespace axisid::ident {
namespace {

using axisid::testing::fixtures::closed_loop;
using axisid::testing::fixtures::noisy_log;
using axisid::testing::fixtures::theta4;

namespace fs = std::filesystem;
using axis::Param;

TEST(Compare, TheModelThatMadeTheLogRanksFirst) {
  const auto truth = theta4();
  auto slow = truth;
  slow.model.set(Param::T, 1.3 * truth.model[Param::T]);
  auto no_play = truth;
  no_play.model.set(Param::h, 0.0);
  DataSet data;
  data.experiments.push_back(noisy_log());
  const auto cmp =
      compare_models({{"slow", slow}, {"truth", truth}, {"no_play", no_play}}, data, closed_loop());
  ASSERT_EQ(cmp.criteria.size(), 3u);
  ASSERT_EQ(cmp.channels.size(), 1u);
  EXPECT_NE(std::find(cmp.channels[0].begin(), cmp.channels[0].end(), "w"), cmp.channels[0].end());
  for (const std::size_t other : {0u, 2u}) {
    EXPECT_LT(cmp.criteria[1].aic, cmp.criteria[other].aic) << cmp.labels[other];
    EXPECT_LT(cmp.criteria[1].bic, cmp.criteria[other].bic) << cmp.labels[other];
    EXPECT_LT(cmp.criteria[1].fpe, cmp.criteria[other].fpe) << cmp.labels[other];
    for (const auto& ch : cmp.channels[0]) {
      EXPECT_GT(cmp.results[1][0].find(ch)->metrics.fit_percent,
                cmp.results[other][0].find(ch)->metrics.fit_percent)
          << cmp.labels[other] << " " << ch;
    }
  }
}

TEST(Compare, CriteriaFollowTheirDefinitions) {
  const auto truth = theta4();
  // Two perturbed models: the true one has an exactly zero residual on the noise-free channels
  // (q and u of a generated log), hence -infinity (tested below).
  auto slow = truth, fast = truth;
  slow.model.set(Param::T, 1.1 * truth.model[Param::T]);
  fast.model.set(Param::T, 0.9 * truth.model[Param::T]);
  DataSet data;
  data.experiments.push_back(noisy_log());
  ValidationOptions o = closed_loop();
  o.skip = 10;
  const auto cmp = compare_models({{"fast", fast}, {"slow", slow}}, data, o);
  for (std::size_t m = 0; m < 2; ++m) {
    double L = 0, sum_log = 0;
    Eigen::Index N = 0;
    const auto& r = cmp.results[m][0];
    for (const auto& ch : cmp.channels[0]) {
      const auto* c = r.find(ch);
      const Eigen::Index nb = c->measured.size() - 10;
      const Eigen::VectorXd e = c->measured.tail(nb) - c->simulated.tail(nb);
      const double s = e.squaredNorm() / static_cast<double>(nb);
      L += static_cast<double>(nb) * (std::log(2 * std::numbers::pi * s) + 1);
      sum_log += static_cast<double>(nb) * std::log(s);
      N += nb;
    }
    const auto& ic = cmp.criteria[m];
    const double d = cmp.parameter_counts[m];
    EXPECT_EQ(ic.samples, N);
    EXPECT_NEAR(ic.aic, L + 2 * d, 1e-6 * std::abs(L));
    EXPECT_NEAR(ic.bic, L + d * std::log(static_cast<double>(N)), 1e-6 * std::abs(L));
    const double Nd = static_cast<double>(N);
    EXPECT_NEAR(ic.fpe, std::exp(sum_log / Nd) * (1 + d / Nd) / (1 - d / Nd), 1e-9 * ic.fpe);
  }
}

TEST(Compare, AZeroResidualGivesMinusInfinity) {
  DataSet data;
  data.experiments.push_back(noisy_log());
  const auto cmp = compare_models({{"truth", theta4()}}, data, closed_loop());
  EXPECT_EQ(cmp.criteria[0].aic, -std::numeric_limits<double>::infinity());
  EXPECT_EQ(cmp.criteria[0].fpe, 0.0);
}

TEST(Compare, ParameterCountIsTheFittedFreeParametersOrTheUnfixedOnes) {
  auto mf = theta4();
  EXPECT_EQ(estimated_parameter_count(mf), 8);  // K w0 xi tau_z h d k T
  mf.record(Param::tau_z).fixed = true;
  EXPECT_EQ(estimated_parameter_count(mf), 7);
  mf.fit.emplace().free_parameters =
      std::vector<Param>{Param::K, Param::w0, Param::xi, Param::h, Param::d, Param::k};
  EXPECT_EQ(estimated_parameter_count(mf), 6);
  // The fitted model file in datasets/fitted records its free parameters.
  const auto fitted =
      axis::load_model_file(axisid::testing::source_dir() / "datasets/fitted/theta4.json");
  EXPECT_EQ(estimated_parameter_count(fitted), 8);
}

TEST(Compare, RefusesNoModelNoLogAndARepeatedLabel) {
  DataSet data;
  data.experiments.push_back(noisy_log());
  EXPECT_THROW(compare_models({}, data), std::invalid_argument);
  EXPECT_THROW(compare_models({{"a", theta4()}}, DataSet{}), std::invalid_argument);
  EXPECT_THROW(compare_models({{"a", theta4()}, {"a", theta4()}}, data), std::invalid_argument);
}

TEST(Compare, PerSampleResidualIsMeasuredMinusModelThroughTheCsv) {
  const auto truth = theta4();
  auto slow = truth;
  slow.model.set(Param::T, 1.2 * truth.model[Param::T]);
  const Experiment log = noisy_log();
  DataSet data;
  data.experiments.push_back(log);
  const auto cmp = compare_models({{"truth", truth}, {"slow", slow}}, data, closed_loop());
  const Experiment out =
      per_sample_log(log, {cmp.results[0][0], cmp.results[1][0]}, {"truth.json", "slow.json"});
  const Experiment back = parse_log_csv(format_log_csv(out), "per-sample.csv");
  ASSERT_EQ(back.size(), log.size());
  EXPECT_TRUE(back.has("w_ref"));  // the input
  ASSERT_NE(back.find_metadata("model2"), nullptr);
  EXPECT_EQ(*back.find_metadata("model2"), "slow.json");
  for (const auto& ch : cmp.channels[0]) {
    for (const int k : {1, 2}) {
      const auto& y = back.channel(ch);
      const auto& ym = back.channel(ch + "_model" + std::to_string(k));
      const auto& e = back.channel(ch + "_residual" + std::to_string(k));
      EXPECT_EQ((e - (y - ym)).cwiseAbs().maxCoeff(), 0.0) << ch << k;
      EXPECT_EQ(ym, cmp.results[k - 1][0].find(ch)->simulated) << ch << k;
      EXPECT_EQ(back.unit(ch + "_residual" + std::to_string(k)), log.unit(ch)) << ch;
    }
  }
  // One model: no number suffix.
  const Experiment one = per_sample_log(log, {cmp.results[0][0]}, {"truth.json"});
  EXPECT_TRUE(one.has("w_model"));
  EXPECT_TRUE(one.has("w_residual"));
  EXPECT_EQ(*one.find_metadata("model"), "truth.json");
  EXPECT_THROW(per_sample_log(log, {cmp.results[0][0]}, {}), std::invalid_argument);
}

}  // namespace
}  // namespace axisid::ident

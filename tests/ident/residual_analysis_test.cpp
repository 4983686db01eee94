// Tests of libident/src/residual_analysis.cpp: white noise passes, AR(1) fails, a delayed input
// shows its delay.
#include "axisid/ident/residual_analysis.hpp"

#include <gtest/gtest.h>

#include <random>

namespace {

using namespace axisid::ident;

Eigen::VectorXd white(int n, unsigned seed) {
  std::mt19937 gen(seed);
  std::normal_distribution<double> d(0.0, 1.0);
  Eigen::VectorXd x(n);
  for (int k = 0; k < n; ++k) x[k] = d(gen);
  return x;
}

TEST(ResidualAutocorrelation, WhiteNoisePassesForMostSeeds) {
  int passed = 0;
  for (unsigned seed = 1; seed <= 20; ++seed) {
    const auto r = residual_autocorrelation(white(5000, seed));
    EXPECT_DOUBLE_EQ(r.values[0], 1.0);
    EXPECT_NEAR(r.bound, 2.58 / std::sqrt(5000.0), 1e-15);
    EXPECT_EQ(r.lags_tested, 25);
    EXPECT_EQ(r.lags.size(), 26);
    passed += r.passed;
  }
  // With 25 lags at 99 %, P(2 or more outside) is about 2.6 %: at most two seeds may fail.
  EXPECT_GE(passed, 18);
}

TEST(ResidualAutocorrelation, Ar1ResidualFailsWithTheTheoreticalCorrelation) {
  const Eigen::VectorXd w = white(20000, 7);
  Eigen::VectorXd e(w.size());
  const double a = 0.6;
  e[0] = w[0];
  for (Eigen::Index k = 1; k < w.size(); ++k) e[k] = a * e[k - 1] + w[k];
  const auto r = residual_autocorrelation(e);
  EXPECT_FALSE(r.passed);
  EXPECT_NEAR(r.values[1], a, 0.02);
  EXPECT_NEAR(r.values[2], a * a, 0.03);
  EXPECT_EQ(r.peak_lag, 1);
  EXPECT_GE(r.lags_outside, 5);
}

TEST(ResidualAutocorrelation, MeanIsRemovedUnlessAskedNot) {
  const Eigen::VectorXd e = white(4000, 3).array() + 2.0;
  EXPECT_TRUE(residual_autocorrelation(e).passed);
  CorrelationOptions raw;
  raw.subtract_mean = false;
  EXPECT_FALSE(residual_autocorrelation(e, raw).passed);  // a bias is not white
}

TEST(InputResidualCrosscorrelation, DelayedCopyOfTheInputPeaksAtItsDelay) {
  const int n = 6000, delay = 7;
  const Eigen::VectorXd u = white(n, 11);
  Eigen::VectorXd e = 0.2 * white(n, 12);
  for (int k = delay; k < n; ++k) e[k] += 0.8 * u[k - delay];
  const auto r = input_residual_crosscorrelation(u, e);
  EXPECT_FALSE(r.passed);
  EXPECT_EQ(r.peak_lag, delay);
  EXPECT_GT(r.peak_value, 0.9);
  EXPECT_EQ(r.lags.size(), 51);
  EXPECT_EQ(r.lags[0], -25);
  EXPECT_EQ(r.lags_tested, 51);
  // The mirrored lag is not correlated.
  EXPECT_LT(std::abs(r.values[25 - delay]), r.bound);
}

TEST(InputResidualCrosscorrelation, IndependentNoisePasses) {
  const auto r = input_residual_crosscorrelation(white(8000, 21), white(8000, 22));
  EXPECT_TRUE(r.passed);
  EXPECT_LE(r.lags_outside, 2);
}

TEST(ResidualAnalysis, RefusesBadArguments) {
  EXPECT_THROW(residual_autocorrelation(Eigen::VectorXd::Zero(100)), std::invalid_argument);
  EXPECT_THROW(residual_autocorrelation(white(10, 1)), std::invalid_argument);
  CorrelationOptions bad;
  bad.max_lag = 0;
  EXPECT_THROW(residual_autocorrelation(white(100, 1), bad), std::invalid_argument);
  EXPECT_THROW(input_residual_crosscorrelation(white(100, 1), white(99, 2)), std::invalid_argument);
}

}  // namespace

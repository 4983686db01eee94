// Tests of libident/src/metrics.cpp: closed forms of the metrics, the EMPS velocity convention.
#include "axisid/ident/metrics.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "axisid/axis/errors.hpp"
#include "axisid/ident/filtering.hpp"
#include "axisid/ident/log_io.hpp"
#include "test_support.hpp"

namespace {

using namespace axisid::ident;
using std::numbers::pi;

Eigen::VectorXd vec(std::initializer_list<double> v) {
  Eigen::VectorXd x(static_cast<Eigen::Index>(v.size()));
  Eigen::Index i = 0;
  for (double d : v) x[i++] = d;
  return x;
}

TEST(Metrics, MatchClosedFormsForAConstantOffset) {
  const Eigen::VectorXd y = vec({1, 2, 3, 4});
  const double c = 0.25;
  const Eigen::VectorXd ys = y.array() + c;
  // ||e|| = 2c, ||y - mean|| = sqrt(5), ||y|| = sqrt(30).
  EXPECT_NEAR(fit_percent(y, ys), 100.0 * (1.0 - 2.0 * c / std::sqrt(5.0)), 1e-12);
  EXPECT_NEAR(relerr_percent(y, ys), 100.0 * 2.0 * c / std::sqrt(30.0), 1e-12);
  EXPECT_NEAR(rmse(y, ys), c, 1e-15);
  EXPECT_NEAR(max_abs_error(y, ys), c, 1e-15);
}

TEST(Metrics, PerfectMeanAndSignFlippedModels) {
  const Eigen::VectorXd y = vec({0.5, -1, 2, 7, 3});
  EXPECT_DOUBLE_EQ(fit_percent(y, y), 100.0);
  EXPECT_DOUBLE_EQ(relerr_percent(y, y), 0.0);
  EXPECT_NEAR(fit_percent(y, Eigen::VectorXd::Constant(5, y.mean())), 0.0, 1e-12);
  EXPECT_NEAR(relerr_percent(y, Eigen::VectorXd::Zero(5)), 100.0, 1e-12);
  EXPECT_NEAR(relerr_percent(y, -y), 200.0, 1e-12);
  const Eigen::VectorXd e = vec({0, 0, 0, -3, 1});
  EXPECT_DOUBLE_EQ(max_abs_error(y, y + e), 3.0);
  EXPECT_NEAR(rmse(y, y + e), std::sqrt(10.0 / 5.0), 1e-15);
}

TEST(Metrics, UndefinedRatiosAreNaN) {
  EXPECT_TRUE(std::isnan(fit_percent(Eigen::VectorXd::Constant(3, 2.0), vec({1, 2, 3}))));
  EXPECT_TRUE(std::isnan(relerr_percent(Eigen::VectorXd::Zero(3), vec({1, 2, 3}))));
}

TEST(Metrics, RefuseMismatchedOrEmptyInputs) {
  EXPECT_THROW(fit_percent(vec({1, 2}), vec({1, 2, 3})), std::invalid_argument);
  EXPECT_THROW(rmse(Eigen::VectorXd(), Eigen::VectorXd()), std::invalid_argument);
  EXPECT_THROW(channel_metrics("w", vec({1, 2}), vec({1, 2}), 2), std::invalid_argument);
  EXPECT_THROW(channel_metrics("w", vec({1, 2}), vec({1, 2}), -1), std::invalid_argument);
}

TEST(Metrics, SkipLeadingSamplesLeavesOutTheTransient) {
  const Eigen::VectorXd y = vec({100, -100, 1, 2, 3, 4});
  const Eigen::VectorXd ys = vec({0, 0, 1.25, 2.25, 3.25, 4.25});
  const auto m = channel_metrics("w", y, ys, 2);
  EXPECT_EQ(m.samples, 4);
  EXPECT_NEAR(m.fit_percent, 100.0 * (1.0 - 0.5 / std::sqrt(5.0)), 1e-12);
  EXPECT_NEAR(m.relerr_percent, 100.0 * 0.5 / std::sqrt(30.0), 1e-12);
  EXPECT_NEAR(m.rmse, 0.25, 1e-15);
  EXPECT_NEAR(m.max_abs_error, 0.25, 1e-15);
  EXPECT_GT(channel_metrics("w", y, ys).max_abs_error, 99.0);
}

TEST(Metrics, CompareExperimentsPerChannel) {
  Experiment meas("m", "m.csv", vec({0, 1, 2, 3}), 1.0);
  meas.add_channel({"w", "rad/s", vec({1, 2, 3, 4})});
  meas.add_channel({"q", "rad", vec({1, 1, 2, 2})});
  Experiment sim("s", "<sim>", vec({0, 1, 2, 3}), 1.0);
  sim.add_channel({"w", "rad/s", vec({1, 2, 3, 5})});
  sim.add_channel({"q", "rad", vec({1, 1, 2, 2})});
  const auto m = compare(meas, sim, {"w", "q"});
  ASSERT_EQ(m.size(), 2u);
  EXPECT_EQ(m[0].channel, "w");
  EXPECT_EQ(m[0].unit, "rad/s");
  EXPECT_DOUBLE_EQ(m[0].max_abs_error, 1.0);
  EXPECT_DOUBLE_EQ(m[1].fit_percent, 100.0);
  EXPECT_THROW(compare(meas, sim, {"i"}), axisid::InputError);
  EXPECT_THROW(compare(meas, sim.segment(0, 3), {"w"}), std::invalid_argument);
}

TEST(EmpsVelocity, RecoversTheDerivativeOfASlowSineAndRejectsFastNoise) {
  const double Ts = 1e-3;
  const int n = 5000;
  Eigen::VectorXd q(n), q_noisy(n);
  for (int k = 0; k < n; ++k) {
    const double t = k * Ts;
    q[k] = 0.1 * std::sin(2 * pi * 1.0 * t);
    q_noisy[k] = q[k] + 1e-4 * std::sin(2 * pi * 300.0 * t);
  }
  const Eigen::VectorXd v = emps_velocity(q_noisy, Ts);
  double worst = 0;
  for (int k = 100; k < n - 100; ++k) {
    worst = std::max(worst, std::abs(v[k] - 0.1 * 2 * pi * std::cos(2 * pi * k * Ts)));
  }
  // The raw difference of the 300 Hz ripple is 0.19 m/s; filtered it is below 1e-3 m/s.
  EXPECT_LT(worst, 1e-3);
  EXPECT_GT((central_difference(q_noisy, Ts) - central_difference(q, Ts)).cwiseAbs().maxCoeff(),
            0.1);
}

TEST(EmpsVelocity, OnTheEstimationRunIsCloseToTheRawDifference) {
  AXISID_SHARED_FILE_OR_SKIP(path, "datasets/emps/DATA_EMPS.mat");
  LogReadOptions o;
  o.column_map = parse_column_map({"q=qm"});
  const auto e = read_log(path, o);
  const Eigen::VectorXd v = emps_velocity(e.channel("q"), 1e-3);
  const Eigen::VectorXd raw = central_difference(e.channel("q"), 1e-3);
  // Low-pass at 100 Hz only removes encoder quantisation ripple: < 2 % of the RMS velocity.
  EXPECT_LT((v - raw).norm(), 0.02 * raw.norm());
  EXPECT_GT(v.cwiseAbs().maxCoeff(), 0.05);  // the axis moves at tenths of m/s
  EXPECT_LT(v.cwiseAbs().maxCoeff(), 1.0);
}

}  // namespace

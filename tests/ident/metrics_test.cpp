// Tests of libident/src/metrics.cpp and filtering.cpp: closed forms, the Butterworth design
// against its analytic response, zero phase of filtfilt, the EMPS velocity convention.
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

// ---- filtering ------------------------------------------------------------------------

double analytic_gain2(int n, double f, double fc, double Ts) {
  const double r = std::tan(pi * f * Ts) / std::tan(pi * fc * Ts);
  return 1.0 / (1.0 + std::pow(r, 2 * n));
}

TEST(Butterworth, MagnitudeMatchesTheAnalyticBilinearResponse) {
  const double Ts = 1e-3;
  for (int n = 1; n <= 8; ++n) {
    for (double fc : {20.0, 100.0, 333.0}) {
      const auto f = butterworth_lowpass(n, fc, Ts);
      EXPECT_NEAR(std::abs(frequency_response(f, 0.0, Ts)), 1.0, 1e-12);
      EXPECT_NEAR(std::abs(frequency_response(f, fc, Ts)), std::sqrt(0.5), 1e-12);
      for (double fr : {1.0, 10.0, 50.0, 99.0, 150.0, 250.0, 400.0, 499.0}) {
        const double g = std::abs(frequency_response(f, fr, Ts));
        EXPECT_NEAR(g * g, analytic_gain2(n, fr, fc, Ts), 1e-12) << n << " " << fc << " " << fr;
      }
    }
  }
}

TEST(Butterworth, FourthOrderAt0p2NyquistMatchesTheTransferFunctionOfButter) {
  // Polynomial coefficients of butter(4, 0.2) (100 Hz at 1 kHz), by the product of the sections.
  const auto f = butterworth_lowpass(4, 100.0, 1e-3);
  ASSERT_EQ(f.sections.size(), 2u);
  const auto& s1 = f.sections[0];
  const auto& s2 = f.sections[1];
  const double b[5] = {s1.b0 * s2.b0, s1.b0 * s2.b1 + s1.b1 * s2.b0,
                       s1.b0 * s2.b2 + s1.b1 * s2.b1 + s1.b2 * s2.b0,
                       s1.b1 * s2.b2 + s1.b2 * s2.b1, s1.b2 * s2.b2};
  const double a[5] = {1.0, s1.a1 + s2.a1, s1.a2 + s1.a1 * s2.a1 + s2.a2,
                       s1.a1 * s2.a2 + s1.a2 * s2.a1, s1.a2 * s2.a2};
  const double b_ref[5] = {0.004824343357716, 0.019297373430865, 0.028946060146297,
                           0.019297373430865, 0.004824343357716};
  const double a_ref[5] = {1.0, -2.369513007182038, 2.313988414415880, -1.054665405878568,
                           0.187379492368185};
  for (int k = 0; k < 5; ++k) {
    EXPECT_NEAR(b[k], b_ref[k], 1e-12) << k;
    EXPECT_NEAR(a[k], a_ref[k], 1e-12) << k;
  }
}

TEST(Butterworth, RefusesBadArguments) {
  EXPECT_THROW(butterworth_lowpass(0, 10, 1e-3), std::invalid_argument);
  EXPECT_THROW(butterworth_lowpass(4, 500, 1e-3), std::invalid_argument);
  EXPECT_THROW(butterworth_lowpass(4, 10, 0), std::invalid_argument);
}

/// Amplitude ratio and phase of y against x = sin(2 pi f t) over samples [a, b).
std::pair<double, double> gain_phase(const Eigen::VectorXd& y, double f, double Ts, int a, int b) {
  double s = 0, c = 0, ss = 0, cc = 0, sc = 0;
  for (int k = a; k < b; ++k) {
    const double w = 2 * pi * f * k * Ts;
    s += y[k] * std::sin(w);
    c += y[k] * std::cos(w);
    ss += std::sin(w) * std::sin(w);
    cc += std::cos(w) * std::cos(w);
    sc += std::sin(w) * std::cos(w);
  }
  // Least squares y ~ A sin + B cos.
  const double det = ss * cc - sc * sc;
  const double A = (s * cc - c * sc) / det, B = (c * ss - s * sc) / det;
  return {std::hypot(A, B), std::atan2(B, A)};
}

TEST(Filtfilt, HasSquaredMagnitudeAndZeroPhase) {
  const double Ts = 1e-3;
  const auto lp = butterworth_lowpass(4, 100.0, Ts);
  const int n = 20000;
  for (double f : {5.0, 50.0, 90.0, 100.0, 130.0, 200.0}) {
    Eigen::VectorXd x(n);
    for (int k = 0; k < n; ++k) x[k] = std::sin(2 * pi * f * k * Ts);
    const Eigen::VectorXd y = filtfilt(lp, x);
    const auto [g, ph] = gain_phase(y, f, Ts, 2000, 18000);
    EXPECT_NEAR(g, analytic_gain2(4, f, 100.0, Ts), 1e-6) << f;
    if (g > 1e-3) {
      EXPECT_NEAR(ph, 0.0, 1e-6) << f;
    }
    // A single forward pass does lag.
    const auto [g1, ph1] = gain_phase(filter_forward(lp, x), f, Ts, 2000, 18000);
    EXPECT_NEAR(g1 * g1, analytic_gain2(4, f, 100.0, Ts), 1e-6) << f;
    EXPECT_GT(std::abs(ph1), 0.05) << f;
  }
}

TEST(Filtfilt, KeepsConstantsAndCommutesWithTimeReversalInside) {
  const auto lp = butterworth_lowpass(4, 100.0, 1e-3);
  const Eigen::VectorXd c = Eigen::VectorXd::Constant(200, 3.5);
  EXPECT_LT((filtfilt(lp, c).array() - 3.5).abs().maxCoeff(), 1e-12);
  Eigen::VectorXd x(1000);
  for (int k = 0; k < 1000; ++k) x[k] = std::sin(0.05 * k) + 0.3 * std::cos(1.3 * k) + 0.01 * k;
  const Eigen::VectorXd y = filtfilt(lp, x);
  const Eigen::VectorXd yr = filtfilt(lp, x.reverse().eval()).reverse();
  // The passes commute away from the ends (their start-up transients differ at the ends).
  EXPECT_LT((y - yr).segment(200, 600).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_THROW(filtfilt(lp, Eigen::VectorXd::Zero(12)), std::invalid_argument);
}

TEST(CentralDifference, IsExactForQuadraticsInside) {
  const double Ts = 0.01;
  Eigen::VectorXd x(50);
  for (int k = 0; k < 50; ++k) x[k] = 3.0 * (k * Ts) * (k * Ts) - k * Ts;
  const Eigen::VectorXd d = central_difference(x, Ts);
  for (int k = 1; k < 49; ++k) EXPECT_NEAR(d[k], 6.0 * k * Ts - 1.0, 1e-10) << k;
  EXPECT_NEAR(d[0], (x[1] - x[0]) / Ts, 1e-12);
  EXPECT_THROW(central_difference(x, 0.0), std::invalid_argument);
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

// Tests of libident/src/filtering.cpp: the Butterworth design against its analytic response,
// zero phase of filtfilt, central differences.
#include "axisid/ident/filtering.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "axisid/axis/errors.hpp"
#include "test_support.hpp"

namespace {

using namespace axisid::ident;
using std::numbers::pi;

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
                       s1.b0 * s2.b2 + s1.b1 * s2.b1 + s1.b2 * s2.b0, s1.b1 * s2.b2 + s1.b2 * s2.b1,
                       s1.b2 * s2.b2};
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

}  // namespace

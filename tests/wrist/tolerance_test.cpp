#include "axisid/wrist/tolerance.hpp"

#include <gtest/gtest.h>

#include <numbers>
#include <random>

namespace axisid::wrist {
namespace {

using Eigen::Vector3d;
constexpr double kDeg = std::numbers::pi / 180.0;

TEST(WristTolerance, ZeroErrorsGiveTheNominalPose) {
  const WristGeometry g;
  const Joints q{0.3, -1.1, 2.0};
  const WristPose a = actual_pose(g, ErrorVector::Zero(), q);
  const WristPose n = forward_kinematics(g, q);
  EXPECT_LT((a.tip - n.tip).norm(), 1e-12);
  EXPECT_LT((a.axis - n.axis).norm(), 1e-15);
}

TEST(WristTolerance, AnalyticJacobiansMatchCentralDifferencesOfTheNonlinearModel) {
  const WristGeometry g;
  std::mt19937_64 rng(2);
  std::uniform_real_distribution<double> u(-3.0, 3.0);
  for (int t = 0; t < 50; ++t) {
    const Joints q{u(rng), u(rng), u(rng)};
    const auto Jt = tip_error_jacobian(g, q);
    const auto Ja = axis_error_jacobian(g, q);
    for (int k = 0; k < kErrorCount; ++k) {
      const double h = 1e-6;
      ErrorVector d = ErrorVector::Zero();
      d[k] = h;
      const WristPose p = actual_pose(g, d, q);
      d[k] = -h;
      const WristPose m = actual_pose(g, d, q);
      EXPECT_LT((Jt.col(k) - (p.tip - m.tip) / (2 * h)).norm(), 1e-6) << error_names()[k];
      EXPECT_LT((Ja.col(k) - (p.axis - m.axis) / (2 * h)).norm(), 1e-8) << error_names()[k];
    }
  }
}

TEST(WristTolerance, ErrorNamesAreTheSevenLengthsThenTheEightAngles) {
  EXPECT_EQ(error_names()[0], "lx0");
  EXPECT_EQ(error_names()[6], "lzca");
  EXPECT_EQ(error_names()[14], "e8");
  EXPECT_EQ(error_index("e3"), 9);
  EXPECT_EQ(error_index("nope"), -1);
  const ErrorVector h = ToleranceBox{}.half_widths();
  EXPECT_DOUBLE_EQ(h[6], 0.1);
  EXPECT_NEAR(h[7], 0.1 * kDeg, 1e-18);
}

/// Brute force: max over the 2^15 vertices of |J d| (the linearised model).
double linear_vertex_max(const WristGeometry& g, const ToleranceBox& box, const Joints& q) {
  const auto J = tip_error_jacobian(g, q);
  const ErrorVector h = box.half_widths();
  double best = 0;
  for (unsigned mask = 0; mask < (1u << kErrorCount); ++mask) {
    ErrorVector d;
    for (int k = 0; k < kErrorCount; ++k) d[k] = (mask >> k) & 1u ? h[k] : -h[k];
    best = std::max(best, (J * d).norm());
  }
  return best;
}

TEST(WristTolerance, LinearisedWorstCaseEqualsBruteForceOverAllVerticesIncludingDegenerateOnes) {
  const WristGeometry g;
  const ToleranceBox box;
  std::vector<Joints> qs = {{0, 0, 0},
                            {0, 0.5, 0},
                            {kDeg * 90, 0, 0},
                            {0, kDeg * 90, kDeg * 90},
                            {kDeg * 180, kDeg * -90, 0}};
  std::mt19937_64 rng(8);
  std::uniform_real_distribution<double> u(-3.1, 3.1);
  for (int i = 0; i < 15; ++i) qs.push_back({u(rng), u(rng), u(rng)});
  for (const Joints& q : qs) {
    const WorstCaseTipError w = worst_case_tip_error(g, box, q);
    EXPECT_NEAR(w.linearised_mm, linear_vertex_max(g, box, q), 1e-12)
        << q.theta4 << " " << q.theta5 << " " << q.theta6;
    const auto J = tip_error_jacobian(g, q);
    EXPECT_NEAR((J * w.worst_errors).norm(), w.linearised_mm, 1e-12);
    EXPECT_LE(w.worst_errors.cwiseAbs().maxCoeff(), 0.1 + 1e-15);
  }
}

TEST(WristTolerance, NonlinearVertexMaximumLiesInsideTheProvenBracket) {
  const WristGeometry g;
  const ToleranceBox box;
  for (const Joints q : {Joints{0, 0, 0}, Joints{0.3, -0.7, 1.1}, Joints{-2.0, 1.4, -0.4}}) {
    const WorstCaseTipError w = worst_case_tip_error(g, box, q);
    const double vmax = vertex_max_tip_error(g, box, q);
    EXPECT_GE(vmax, w.attained_mm - 1e-12);
    EXPECT_LE(vmax, w.upper_bound_mm);
    EXPECT_NEAR(vmax, w.attained_mm, 1e-3);  // the model is nearly affine in the errors
    EXPECT_LT(w.upper_bound_mm - w.attained_mm, 0.03);
  }
}

TEST(WristTolerance, MonteCarloIsSeededAndBelowTheWorstCase) {
  const WristGeometry g;
  const ToleranceBox box;
  const Joints q{0.3, -0.7, 1.1};
  MonteCarloOptions o;
  o.samples = 20000;
  const TipErrorDistribution a = monte_carlo_tip_error(g, box, q, o);
  const TipErrorDistribution b = monte_carlo_tip_error(g, box, q, o);
  EXPECT_EQ(a.mean_mm, b.mean_mm);
  const WorstCaseTipError w = worst_case_tip_error(g, box, q);
  EXPECT_LT(a.mean_mm, a.p99_mm);
  EXPECT_LE(a.p99_mm, a.max_mm);
  EXPECT_LE(a.max_mm, w.upper_bound_mm);
  o.distribution = ToleranceDistribution::normal;
  const TipErrorDistribution n = monte_carlo_tip_error(g, box, q, o);
  EXPECT_LT(n.mean_mm, a.mean_mm);  // sigma = tol/3 is tighter than uniform on [-tol, tol]
  o.samples = 0;
  EXPECT_THROW(monte_carlo_tip_error(g, box, q, o), std::invalid_argument);
}

TEST(WristTolerance,
     DefaultGeometryMapsShowThePaperFiguresAboveOneMillimetreUpToAboutOnePointFive) {
  const WristGeometry g;
  const ToleranceBox box;
  double lo = 1e9, hi = 0;
  for (const auto pair : {JointPair::t4t5, JointPair::t4t6, JointPair::t5t6}) {
    ErrorMapOptions o;
    o.pair = pair;
    o.step = 5 * kDeg;
    const ErrorMap m = worst_case_error_map(g, box, o);
    EXPECT_EQ(m.first.size(), 73);
    lo = std::min(lo, m.min_mm);
    hi = std::max(hi, m.max_mm);
    EXPECT_LT(m.max_gap_mm, 0.03);
  }
  EXPECT_GT(lo, 1.0);
  EXPECT_GT(hi, 1.4);
  EXPECT_LT(hi, 1.5);
}

TEST(WristTolerance, ErrorMapRefusesAnEmptyOrHugeGrid) {
  const WristGeometry g;
  ErrorMapOptions o;
  o.step = 0;
  EXPECT_THROW(worst_case_error_map(g, {}, o), std::invalid_argument);
  o.step = 1e-5;
  EXPECT_THROW(worst_case_error_map(g, {}, o), std::invalid_argument);
  o = {};
  o.lower = 1;
  o.upper = 0;
  EXPECT_THROW(worst_case_error_map(g, {}, o), std::invalid_argument);
}

}  // namespace
}  // namespace axisid::wrist

#include "axisid/wrist/calibration.hpp"

#include <gtest/gtest.h>

#include <algorithm>

namespace axisid::wrist {
namespace {

bool contains(const std::vector<int>& v, int k) {
  return std::find(v.begin(), v.end(), k) != v.end();
}

TEST(WristCalibration, NoiseFreeDataRecoverTheIdentifiableErrorsAndTheTipExactly) {
  const WristGeometry g;
  const ErrorVector truth = random_errors(ToleranceBox{}, 3);
  const auto qs = informative_configurations(g, 25, 4);
  MeasurementNoise zero;
  zero.tip_mm = 0;
  zero.axis_rad = 0;
  const auto ms = simulate_measurements(g, truth, qs, zero, 5);
  const CalibrationResult r = calibrate(g, ms);
  EXPECT_EQ(r.rank, 12);
  const auto check = random_configurations(g, 500, 6);
  EXPECT_LT(max_tip_discrepancy(g, truth, r.estimate, check), 1e-5);
  EXPECT_LT(r.rms_tip_mm, 1e-4);
}

TEST(WristCalibration, ReportsTheThreeStructurallyRedundantParametersAsNotIdentifiable) {
  // e3 and e6 turn about the same axis; e4 is a theta6 offset, the same as e7/e8 combined;
  // lz6 is the combination sin(alpha) lyca + cos(alpha) lzca (docs/wrist.md).
  const WristGeometry g;
  const auto ms =
      simulate_measurements(g, ErrorVector::Zero(), random_configurations(g, 30, 1), {}, 2);
  const CalibrationResult r = calibrate(g, ms);
  ASSERT_EQ(r.not_identifiable.size(), 3u);
  EXPECT_TRUE(contains(r.not_identifiable, error_index("e3")) ||
              contains(r.not_identifiable, error_index("e6")));
  EXPECT_TRUE(contains(r.not_identifiable, error_index("e4")) ||
              contains(r.not_identifiable, error_index("e7")) ||
              contains(r.not_identifiable, error_index("e8")));
  for (int k : r.not_identifiable) EXPECT_EQ(r.estimate[k], 0.0);
}

TEST(WristCalibration, NoisyMeasurementsBringTheWorstTipErrorBelowPointTwoMillimetres) {
  const WristGeometry g;
  const auto check = random_configurations(g, 1000, 77);
  for (int t = 0; t < 5; ++t) {
    const ErrorVector truth = random_errors(ToleranceBox{}, 100 + t);
    const auto ms = simulate_measurements(g, truth, informative_configurations(g, 30, 7 + t),
                                          MeasurementNoise{}, 1000 + t);
    const CalibrationResult r = calibrate(g, ms);
    EXPECT_TRUE(r.converged);
    const double before = max_tip_discrepancy(g, truth, ErrorVector::Zero(), check);
    const double after = max_tip_discrepancy(g, truth, r.estimate, check);
    EXPECT_LT(after, 0.2) << "trial " << t;
    EXPECT_LT(after, before);
    EXPECT_NEAR(r.rms_tip_mm, 0.1, 0.03);  // the residual is the measurement noise
  }
}

TEST(WristCalibration, TooFewMeasurementsOrZeroWeightsAreRefused) {
  const WristGeometry g;
  const auto ms =
      simulate_measurements(g, ErrorVector::Zero(), random_configurations(g, 2, 1), {}, 2);
  EXPECT_THROW(calibrate(g, ms), std::invalid_argument);
  CalibrationOptions o;
  o.noise.tip_mm = 0;
  EXPECT_THROW(
      calibrate(
          g, simulate_measurements(g, ErrorVector::Zero(), random_configurations(g, 5, 1), {}, 2),
          o),
      std::invalid_argument);
}

}  // namespace
}  // namespace axisid::wrist

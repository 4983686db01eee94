/// @file
/// Calibration of the wrist's 15 geometric errors (tolerance.hpp) from measured drill-tip
/// positions and axes (optical navigation) at known joint configurations: weighted
/// Gauss-Newton least squares with a rank-revealing (column-pivoted QR) choice of the
/// identifiable parameters; the others are left out (kept at 0). docs/wrist.md, "Calibration".
#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "axisid/wrist/geometry.hpp"
#include "axisid/wrist/tolerance.hpp"

namespace axisid::wrist {

/// One measured pose: the commanded joints and what the navigation system saw.
struct Measurement {
  Joints joints;
  Eigen::Vector3d tip = Eigen::Vector3d::Zero();    ///< mm, flag frame
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();  ///< unit drill axis, flag frame
};

/// Parses a measurement table (CSV: a header naming t4_deg,t5_deg,t6_deg,tip_x,tip_y,tip_z,
/// axis_x,axis_y,axis_z in any order, `#` comment lines, one pose per row); `source` names it in
/// messages. Numbers follow the readers' rule (axisid/axis/number.hpp); joints within
/// [-360, 360] deg, tip coordinates within [-10000, 10000] mm, axes unit vectors (within 1e-3);
/// at least 3 poses. Linear in the size of the text. @throws axisid::InputError naming the
/// source, the line and the column.
std::vector<Measurement> parse_measurements(std::string_view text, const std::string& source);

/// Reads and parses a measurement table (axisid::read_input, at most limits::table_bytes).
std::vector<Measurement> load_measurements(const std::filesystem::path& path);

/// Measurement noise (standard deviations), also the weights of the least squares.
struct MeasurementNoise {
  double tip_mm = 0.1;  ///< mm per coordinate, >= 0 (> 0 for weighting)
  double axis_rad = 0.05 * 3.14159265358979323846 / 180.0;  ///< rad per direction, >= 0
  /// Empty when valid (both finite and >= 0), else the problem naming the field.
  std::string check() const;
};

/// Simulated measurements of a wrist whose true errors are `errors`, with Gaussian noise
/// (tip: isotropic per coordinate; axis: a random small rotation of the true axis).
/// @throws std::invalid_argument when noise.check() fails (prefixed "measurement noise: ").
std::vector<Measurement> simulate_measurements(const WristGeometry& geometry,
                                               const ErrorVector& errors,
                                               const std::vector<Joints>& configurations,
                                               const MeasurementNoise& noise, std::uint64_t seed);

/// Random errors uniform inside the tolerance box. @throws std::invalid_argument when
/// box.check() fails.
ErrorVector random_errors(const ToleranceBox& box, std::uint64_t seed);

/// `count` configurations within the joint limits chosen greedily from `candidates` random
/// ones to maximise log det of the information matrix of the (tolerance-scaled) errors
/// (D-optimal design), seeded. @throws std::invalid_argument when count < 1.
std::vector<Joints> informative_configurations(const WristGeometry& geometry, int count,
                                               std::uint64_t seed, int candidates = 2000);

/// `count` configurations uniform within the joint limits, seeded.
std::vector<Joints> random_configurations(const WristGeometry& geometry, int count,
                                          std::uint64_t seed);

struct CalibrationOptions {
  MeasurementNoise noise;        ///< weights: residuals are divided by these
  ToleranceBox scale;            ///< parameters are scaled by the tolerances for rank decisions
  double rank_tolerance = 1e-6;  ///< |R_ii| / |R_00| below this: not identifiable, in (0, 1)
  int max_iterations = 20;       ///< Gauss-Newton iterations, >= 1
  /// Empty when valid, else the problem naming the field: the noise levels finite and > 0
  /// (they divide the residuals), the scale's tolerances finite and > 0 (they divide the
  /// parameters), rank_tolerance in (0, 1), max_iterations >= 1.
  std::string check() const;
};

struct CalibrationResult {
  ErrorVector estimate = ErrorVector::Zero();        ///< mm and rad; 0 where not identified
  ErrorVector standard_error = ErrorVector::Zero();  ///< from the weighted Jacobian; 0 if left out
  std::vector<int> identified;                       ///< indices estimated
  std::vector<int> not_identifiable;  ///< indices the data cannot separate (left out)
  int rank = 0;
  int iterations = 0;
  bool converged = false;
  double rms_tip_mm = 0.0;    ///< RMS tip residual per coordinate after the fit
  double rms_axis_rad = 0.0;  ///< RMS axis residual per coordinate after the fit
  Eigen::VectorXd pivots;     ///< |R_ii| / |R_00| of the column-pivoted QR, in pivot order
};

/// @throws std::invalid_argument when options.check() fails (prefixed "calibration: ") or for
/// fewer than 3 measurements; axisid::NumericalError for a measurement that is not finite.
CalibrationResult calibrate(const WristGeometry& geometry,
                            const std::vector<Measurement>& measurements,
                            const CalibrationOptions& options = {});

/// Largest |tip(q, actual) - tip(q, model)| over the configurations (mm).
double max_tip_discrepancy(const WristGeometry& geometry, const ErrorVector& actual,
                           const ErrorVector& model, const std::vector<Joints>& configurations);

}  // namespace axisid::wrist

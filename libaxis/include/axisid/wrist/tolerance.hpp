/// @file
/// The wrist's geometric uncertainty model (paper eq. (4), mended as docs/wrist.md, "3. Uncertainty
/// model and worst case", says) and the tip error it causes: exact worst case of the linearised
/// model over the tolerance box with a proven bound for the nonlinear model, vertex enumeration,
/// Monte-Carlo distributions, and the paper's error maps (Figs. 4-6). Method and proofs:
/// docs/wrist.md.
#pragma once

#include <Eigen/Core>

#include <limits>

#include <array>
#include <cstdint>
#include <string>
#include <string_view>

#include "axisid/axis/enum_names.hpp"
#include "axisid/wrist/geometry.hpp"
#include "axisid/wrist/kinematics.hpp"

namespace axisid::wrist {

/// Number of geometric error parameters: 7 lengths then 8 orthogonality angles.
inline constexpr int kErrorCount = 15;
using ErrorVector = Eigen::Matrix<double, kErrorCount, 1>;

/// Names of the error parameters in ErrorVector order:
/// lx0 ly0 lz0 lx5 lz6 lyca lzca (mm), e1 ... e8 (rad).
const std::array<std::string_view, kErrorCount>& error_names() noexcept;

/// Index of an error parameter by name, or -1.
int error_index(std::string_view name) noexcept;

/// True for the 7 length errors (indices 0..6), false for the 8 angles.
constexpr bool is_length_error(int index) noexcept { return index < 7; }

/// The tolerance box: |length error| <= length_mm, |angle error| <= angle_rad.
struct ToleranceBox {
  double length_mm = 0.1;                                   ///< mm, >= 0 (paper: 0.1 mm)
  double angle_rad = 0.1 * 3.14159265358979323846 / 180.0;  ///< rad, >= 0 (paper: 0.1 deg)
  /// Half-width of the box along each error parameter (mm or rad).
  ErrorVector half_widths() const noexcept;
  /// Empty when valid (both half-widths finite and >= 0), else the problem naming the field.
  std::string check() const;
};

/// Pose of the actual wrist (eq. (5) mended) with geometric errors `errors`:
/// A1' = Trans(Lx0+lx0, Ly0+ly0, Lz0+lz0), A2' = RotX(e1) RotY(t4) RotZ(e2),
/// A3' = Trans(Lx5+lx5,0,0) RotX(t5) RotY(e3) RotZ(e4), A4' = RotX(e5) RotY(e6)
/// Trans(0,0,Lz6+lz6) RotZ(t6), A5' = RotX(alpha) RotY(e7) RotZ(e8),
/// A6' = Trans(0, Lyca+lyca, Lzca+lzca); tip = T' [0 0 Lztool 1].
WristPose actual_pose(const WristGeometry& geometry, const ErrorVector& errors,
                      const Joints& q) noexcept;

/// Jacobian of the drill tip (mm) with respect to the 15 errors at zero error (analytic),
/// column k in mm per unit of parameter k (mm/mm or mm/rad).
Eigen::Matrix<double, 3, kErrorCount> tip_error_jacobian(const WristGeometry& geometry,
                                                         const Joints& q) noexcept;

/// Jacobian of the drill axis (unit vector) with respect to the 15 errors at zero error.
Eigen::Matrix<double, 3, kErrorCount> axis_error_jacobian(const WristGeometry& geometry,
                                                          const Joints& q) noexcept;

/// Worst-case drill-tip error |E| = |tip(actual) - tip(ideal)| over the tolerance box.
struct WorstCaseTipError {
  /// Exact maximum of |J d| over the box (linearised model), mm.
  double linearised_mm = 0.0;
  /// |E| of the full nonlinear model at the box vertex maximising the linearised model, mm:
  /// an attained value, hence a lower bound of the true maximum.
  double attained_mm = 0.0;
  /// Proven upper bound of the true maximum: linearised_mm + bound of the second-order
  /// remainder over the box, mm. The true maximum lies in [attained_mm, upper_bound_mm].
  double upper_bound_mm = 0.0;
  /// The maximising vertex (errors at +-half width).
  ErrorVector worst_errors = ErrorVector::Zero();
};

/// Worst case at one configuration: zonotope vertex enumeration of the linearised model
/// (O(n^3), n <= 15 merged generators) plus the remainder bound. docs/wrist.md explains.
WorstCaseTipError worst_case_tip_error(const WristGeometry& geometry, const ToleranceBox& box,
                                       const Joints& q) noexcept;

/// Maximum of |E| for the full nonlinear model over the 2^15 vertices of the box (slow:
/// 32768 poses). Exact over the vertices; used to check worst_case_tip_error.
double vertex_max_tip_error(const WristGeometry& geometry, const ToleranceBox& box,
                            const Joints& q) noexcept;

/// Distribution of the tolerance draws for Monte Carlo.
enum class ToleranceDistribution {
  uniform,  ///< each error uniform in [-half width, +half width]
  normal,   ///< each error normal, sigma = half width / 3 (tolerance read as 3 sigma)
};
inline constexpr EnumNames<ToleranceDistribution, 2> kToleranceDistributionNames{
    "distribution",
    {{{ToleranceDistribution::uniform, "uniform"}, {ToleranceDistribution::normal, "normal"}}}};
static_assert(kToleranceDistributionNames.well_formed());
constexpr const auto& enum_names(ToleranceDistribution) noexcept {
  return kToleranceDistributionNames;
}

struct MonteCarloOptions {
  ToleranceDistribution distribution = ToleranceDistribution::uniform;
  int samples = 100000;    ///< number of draws, >= 1
  std::uint64_t seed = 1;  ///< seed of the std::mt19937_64 generator
  /// Empty when valid, else the problem naming the field.
  std::string check() const;
};

/// Statistics of |E| (mm) over random error draws at one configuration (nonlinear model).
struct TipErrorDistribution {
  double mean_mm = 0.0;
  double p99_mm = 0.0;  ///< 99th percentile
  double max_mm = 0.0;  ///< largest drawn value
  int samples = 0;
};

/// @throws std::invalid_argument when options.check() or box.check() fails (samples < 1, a
/// tolerance negative or not finite), the message prefixed "monte carlo: ".
TipErrorDistribution monte_carlo_tip_error(const WristGeometry& geometry, const ToleranceBox& box,
                                           const Joints& q, const MonteCarloOptions& options);

/// The pair of joints swept by an error map; the third joint stays at 0.
enum class JointPair { t4t5, t4t6, t5t6 };
inline constexpr EnumNames<JointPair, 3> kJointPairNames{
    "pair", {{{JointPair::t4t5, "t4t5"}, {JointPair::t4t6, "t4t6"}, {JointPair::t5t6, "t5t6"}}}};
static_assert(kJointPairNames.well_formed());
constexpr const auto& enum_names(JointPair) noexcept { return kJointPairNames; }

struct ErrorMapOptions {
  JointPair pair = JointPair::t4t5;
  double lower = -3.14159265358979323846;  ///< rad, start of both sweeps
  double upper = 3.14159265358979323846;   ///< rad, end of both sweeps (included), > lower
  double step = 2.0 * 3.14159265358979323846 / 180.0;  ///< rad, > 0 (default 2 deg: 181 x 181)
  /// rad, the second joint's sweep when it differs from the first's (e.g. each joint over its
  /// limits); NaN (default): the same as lower/upper.
  double second_lower = std::numeric_limits<double>::quiet_NaN();
  double second_upper = std::numeric_limits<double>::quiet_NaN();
  /// Empty when valid (step finite and > 0, each range finite with lower < upper, the grid at
  /// most 10^7 points), else the problem naming the field.
  std::string check() const;
};

/// Worst-case tip error (WorstCaseTipError::attained_mm) over a grid of two joints.
struct ErrorMap {
  Eigen::VectorXd first;           ///< rad, values of the first joint of the pair (rows)
  Eigen::VectorXd second;          ///< rad, values of the second joint of the pair (columns)
  Eigen::MatrixXd worst_mm;        ///< attained worst case, mm, rows x columns
  Eigen::MatrixXd upper_bound_mm;  ///< proven upper bound, mm
  double min_mm = 0.0;             ///< min of worst_mm
  double max_mm = 0.0;             ///< max of worst_mm
  double max_gap_mm = 0.0;         ///< largest upper_bound_mm - worst_mm
};

/// @throws std::invalid_argument when options.check() or box.check() fails (a non-positive
/// step, upper <= lower, a grid above 10^7 points, a bad tolerance), prefixed "error map: ".
ErrorMap worst_case_error_map(const WristGeometry& geometry, const ToleranceBox& box,
                              const ErrorMapOptions& options);

}  // namespace axisid::wrist

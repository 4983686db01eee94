/// @file
/// Closed-form inverse kinematics of the drill axis (orientation only, paper section 5, derived
/// again from eq. (2): docs/wrist.md). The axis has 2 degrees of freedom and the wrist 3, so
/// theta4 is free: for a given theta4 there are at most two real (theta5, theta6) solutions.
#pragma once

#include <Eigen/Core>

#include <array>
#include <optional>
#include <string>

#include "axisid/axis/enum_names.hpp"
#include "axisid/wrist/geometry.hpp"

namespace axisid::wrist {

using ::axisid::to_string;

/// What a fixed-theta4 inverse kinematics found.
enum class IkStatus {
  two_solutions,  ///< two distinct real solutions (theta6 and 180 deg - theta6)
  singular,       ///< one double solution, theta6 = +-90 deg: the axis is on the edge of what
                  ///< this theta4 reaches and d(axis)/d(theta5, theta6) has rank 1
  unreachable,    ///< no real solution for this theta4 (|x component after theta4| > sin alpha)
};
// clang-format off
inline constexpr EnumNames<IkStatus, 3> kIkStatusNames{
    "IK status",
    {{{IkStatus::two_solutions, "two_solutions"},
      {IkStatus::singular, "singular"},
      {IkStatus::unreachable, "unreachable"}}}};
// clang-format on
static_assert(kIkStatusNames.well_formed());
constexpr const auto& enum_names(IkStatus) noexcept { return kIkStatusNames; }

/// One real solution and whether it lies within the geometry's joint limits.
struct IkSolution {
  Joints joints;               ///< rad, theta5 and theta6 wrapped into (-pi, pi]
  bool within_limits = false;  ///< JointLimits::contains, exactly
};

struct IkResult {
  IkStatus status = IkStatus::unreachable;
  int count = 0;  ///< number of real solutions in `solutions` (0, 1 or 2)
  std::array<IkSolution, 2> solutions;
};

/// Every real (theta5, theta6) with drill_axis(q) = axis for q.theta4 = theta4.
/// Solution i belongs to branch i: theta6 = asin(.) in [-90, 90] deg, or 180 deg - asin(.).
/// @param axis unit vector in the flag frame. @param theta4 rad.
/// @throws std::invalid_argument when axis is not finite or |axis| differs from 1 by > 1e-9.
IkResult inverse_kinematics(const WristGeometry& geometry, const Eigen::Vector3d& axis,
                            double theta4);

/// A closed interval of theta4 (rad) on one branch where the solution exists and all three
/// joints are within their limits.
struct Theta4Interval {
  double lower = 0.0;  ///< rad
  double upper = 0.0;  ///< rad
  int branch = 0;      ///< 0: theta6 = asin(.), 1: theta6 = 180 deg - asin(.)
};

/// The feasible theta4 set of an axis: a union of at most 32 intervals. Their end points are
/// closed-form (branch edges, and where theta5 or theta6 meets a limit: docs/wrist.md).
struct FeasibleTheta4 {
  int count = 0;
  std::array<Theta4Interval, 32> intervals{};
  bool empty() const noexcept { return count == 0; }
  /// Measure (rad) of the union of the intervals over both branches.
  double measure() const noexcept;
};

/// @throws std::invalid_argument as inverse_kinematics.
FeasibleTheta4 feasible_theta4(const WristGeometry& geometry, const Eigen::Vector3d& axis);

/// How theta4 is chosen for a target axis.
enum class Theta4Strategy {
  paper_step,      ///< paper: from the current theta4, step by `paper_step` until a solution
                   ///< lies within the limits (wrapping from the upper to the lower limit)
  least_motion,    ///< continuous: least weighted joint motion from the current pose over
                   ///< the feasible set (Gauss-Newton on each feasible interval)
  largest_margin,  ///< continuous: largest distance of any joint to its limits
};
/// One spelling everywhere (`wrist ik --strategy`, `wrist simulate --strategy`, a scenario's
/// `controller.theta4_strategy`, Python's `strategy=`): "paper", "least-motion",
/// "largest-margin" (until this table, scenario files and Python spelled them paper_step,
/// least_motion, largest_margin; docs/closed_loop.md).
inline constexpr EnumNames<Theta4Strategy, 3> kTheta4StrategyNames{
    "strategy",
    {{{Theta4Strategy::paper_step, "paper"},
      {Theta4Strategy::least_motion, "least-motion"},
      {Theta4Strategy::largest_margin, "largest-margin"}}}};
static_assert(kTheta4StrategyNames.well_formed());
constexpr const auto& enum_names(Theta4Strategy) noexcept { return kTheta4StrategyNames; }

struct JointWeights {
  double theta4 = 1.0;  ///< >= 0
  double theta5 = 1.0;  ///< >= 0
  double theta6 = 1.0;  ///< >= 0
  /// Empty when valid (every weight finite and >= 0), else the problem naming the field.
  std::string check() const;
};

struct Theta4ChoiceOptions {
  Theta4Strategy strategy = Theta4Strategy::least_motion;
  double paper_step = 3.14159265358979323846 / 180.0;  ///< rad, > 0 (paper: 1 deg)
  JointWeights weights;     ///< least_motion: cost sum w_j (q_j - current_j)^2
  int max_iterations = 10;  ///< least_motion: Gauss-Newton iterations per interval, >= 1
  int margin_samples = 16;  ///< largest_margin: samples per interval before refinement, >= 2
  /// Empty when valid, else the problem naming the field: the weights always (every strategy
  /// ranks solutions by them), paper_step, max_iterations, margin_samples for the strategy
  /// that uses them (the others are ignored, as a controller's unused gains).
  std::string check() const;
};

struct Theta4Choice {
  bool found = false;   ///< false: no theta4 within the limits reaches the axis
  Joints joints;        ///< rad, within the limits when found
  int evaluations = 0;  ///< branch evaluations spent (IK work)
};

/// Chooses theta4 and the solution for `axis`, starting from the current joints.
/// @throws std::invalid_argument as inverse_kinematics, or when options.check() fails (the
/// message prefixed "theta4 choice: ").
Theta4Choice choose_theta4(const WristGeometry& geometry, const Eigen::Vector3d& axis,
                           const Joints& current, const Theta4ChoiceOptions& options = {});

/// Weighted squared joint distance with angle differences wrapped into (-pi, pi].
double joint_distance2(const Joints& a, const Joints& b, const JointWeights& w = {}) noexcept;

/// The solution of `result` within the joint limits nearest to `current` (least
/// joint_distance2 with weights `w`; the first on a tie), or std::nullopt when none is.
std::optional<Joints> nearest_within_limits(const IkResult& result, const Joints& current,
                                            const JointWeights& w = {});

}  // namespace axisid::wrist

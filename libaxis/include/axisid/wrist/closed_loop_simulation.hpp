/// @file
/// The closed loop of docs/closed_loop.md: a scenario (arm and jaw motion, navigation quality,
/// planned axis) run with the orientation controller at its rate commanding three joint servos at
/// the axis rate, each driving an axis model whose continuous dynamics AxisSimulator integrates
/// between samples. Produces a time log and metrics: drill-axis angular error (RMS, max, time to
/// within the threshold after each disturbance), peak joint speeds and currents, safety events.
/// Joint angle = the axis model's q (rad, no gear ratio): docs/closed_loop.md.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "axisid/axis/model_file.hpp"
#include "axisid/axis/simulator.hpp"
#include "axisid/wrist/geometry.hpp"
#include "axisid/wrist/orientation_controller.hpp"
#include "axisid/wrist/scenario.hpp"

namespace axisid::wrist {

/// Bound on sup|i| / sup|u| of the axis' electronic device over every input and time: the L1
/// norm of its impulse response, K * integral |g(t)| dt (|K| for the static variant), times
/// nothing else (the current is formed before the drive nonlinearity). A command limited to
/// I / gain can therefore never make |i| exceed I from rest.
double current_peak_gain(const axis::AxisModel& model);

/// The limits one joint's servo is designed within (no defaults: they come from the scenario's
/// SafetyLimits, the one place that holds them).
struct JointServoLimits {
  double speed = 0.0;                ///< joint speed limit [rad/s], > 0
  double speed_margin = 0.0;         ///< fraction of `speed` the set-points and the velocity
                                     ///< reference may use, in (0, 1]
  double current = 0.0;              ///< current limit [the model's current unit], > 0
  double encoder_jump_factor = 0.0;  ///< an encoder change above factor * speed * Ts is a
                                     ///< fault, > 1
  JointRange range;                  ///< joint range [rad]
};

/// The servo of one joint at period Ts: position_p_velocity_pi gains placed from the model
/// (docs/closed_loop.md, "Servo design") or taken from `tuning`; compensation of the model's
/// play and dead zone (or Coulomb friction and offset) by `tuning.compensation`; final command
/// limit limits.current / current_peak_gain (so |i| <= limits.current), the PI's own limit that
/// less the compensation; velocity-reference clamp and set-point slope limits.speed_margin *
/// limits.speed; encoder jump threshold limits.encoder_jump_factor * limits.speed * Ts (at least
/// 4 counts); encoder resolution from the model file's controller (else 2 pi / 200000).
/// @throws std::invalid_argument when a limit is out of its range, the model cannot be tuned
/// (k <= 0, K <= 0, a gain would not be positive) or the current limit leaves nothing beyond
/// the compensation.
JointServoOptions design_joint_servo(const axis::ModelFile& model, const ServoTuning& tuning,
                                     const JointServoLimits& limits, double Ts);

enum class SafetyEventKind : std::uint8_t {
  navigation_stale,     ///< hold and flag
  navigation_restored,  ///< tracking resumes
  target_unreachable,   ///< refused, hold; detail says why
  target_reachable,     ///< the target is reachable again
  encoder_jump,         ///< a servo or the controller saw an implausible encoder change
  stopped,              ///< drives disabled
  current_ripple,       ///< a joint's current swings more than the bound at steady hold
};
inline constexpr EnumNames<SafetyEventKind, 7> kSafetyEventKindNames{
    "safety event",
    {{{SafetyEventKind::navigation_stale, "navigation_stale"},
      {SafetyEventKind::navigation_restored, "navigation_restored"},
      {SafetyEventKind::target_unreachable, "target_unreachable"},
      {SafetyEventKind::target_reachable, "target_reachable"},
      {SafetyEventKind::encoder_jump, "encoder_jump"},
      {SafetyEventKind::stopped, "stopped"},
      {SafetyEventKind::current_ripple, "current_ripple"}}}};
static_assert(kSafetyEventKindNames.well_formed());
constexpr const auto& enum_names(SafetyEventKind) noexcept { return kSafetyEventKindNames; }

struct SafetyEvent {
  double time = 0.0;  ///< s
  SafetyEventKind kind = SafetyEventKind::stopped;
  int joint = -1;       ///< 0..2 when one joint is concerned
  std::string detail;   ///< a sentence
};

/// One disturbance of the scenario and how the loop recovered from it.
/// What disturbed the run: one of the scenario's lists.
enum class DisturbanceKind : std::uint8_t {
  arm_motion,          ///< a segment of arm.motions
  jaw_motion,          ///< a segment of jaw.motions
  navigation_dropout,  ///< an entry of navigation.dropouts
  encoder_fault,       ///< an entry of faults
};
/// The JSON and report words.
inline constexpr EnumNames<DisturbanceKind, 4> kDisturbanceKindNames{
    "disturbance kind",
    {{{DisturbanceKind::arm_motion, "arm_motion"},
      {DisturbanceKind::jaw_motion, "jaw_motion"},
      {DisturbanceKind::navigation_dropout, "navigation_dropout"},
      {DisturbanceKind::encoder_fault, "encoder_fault"}}}};
static_assert(kDisturbanceKindNames.well_formed());
constexpr const auto& enum_names(DisturbanceKind) noexcept { return kDisturbanceKindNames; }

struct DisturbanceMetric {
  DisturbanceKind kind = DisturbanceKind::arm_motion;
  int index = 0;      ///< position in its list in the scenario file
  double start = 0.0; ///< s
  double end = 0.0;   ///< s, when the disturbance stops
  /// Time from `end` until the error is within the threshold and stays there until the next
  /// disturbance starts (or the run ends); empty when it never is. 0 if it never left.
  std::optional<double> time_to_within;
  double max_error = 0.0;  ///< rad, from start to the next disturbance (or the end)
};

struct ClosedLoopMetrics {
  double rms_error = 0.0;    ///< rad, drill-axis angular error over the run
  double max_error = 0.0;    ///< rad
  double final_error = 0.0;  ///< rad, at the last sample
  std::vector<DisturbanceMetric> disturbances;
  std::array<double, 3> peak_speed{};    ///< rad/s, max |w| per joint
  std::array<double, 3> peak_current{};  ///< max |i| per joint (axis current units)
  std::array<double, 3> peak_command{};  ///< max |u| per joint
  std::array<double, 3> joint_min{}, joint_max{};  ///< rad, true joint angles' range
  bool joint_limits_respected = true;
  bool speed_limits_respected = true;
  bool current_limits_respected = true;
  long controller_steps = 0;
  long stale_steps = 0;        ///< controller steps holding for stale navigation
  long unreachable_steps = 0;  ///< controller steps refusing an unreachable target
  long rate_limited_steps = 0; ///< controller steps where a servo ramp was speed-limited
  long saturated_samples = 0;  ///< axis samples where a command was saturated
  long switching_events = 0;   ///< located by the integrators, all axes
  /// Steady hold (docs/closed_loop.md, "The hunting at steady hold, its cause and the fix"): per
  /// joint, the largest peak-to-peak current over the quiet windows (Scenario::quiet_after after
  /// t = 0 and after each disturbance's end, until the next disturbance); 0 when the scenario
  /// leaves no quiet window.
  std::array<double, 3> current_ripple{};
  /// Largest drill-axis error over the quiet windows, rad.
  double quiet_max_error = 0.0;
  double quiet_seconds = 0.0;      ///< total length of the quiet windows, s
  bool ripple_within_limit = true; ///< every current_ripple <= Scenario::ripple_limit
  ControllerState final_state = ControllerState::waiting_for_navigation;
  std::vector<SafetyEvent> events;
};

/// The time log, one row per logged axis sample (every `log_every`-th).
struct ClosedLoopLog {
  std::vector<double> t;      ///< s
  std::vector<double> error;  ///< rad, true drill-axis angular error
  std::vector<std::uint8_t> state;   ///< ControllerState
  std::vector<std::uint32_t> flags;  ///< controller_flag bits (controller and servos)
  std::array<std::vector<double>, 3> setpoint, reference, q, q_m, w, i, u;
  std::size_t size() const noexcept { return t.size(); }
};

struct ClosedLoopOptions {
  axis::IntegratorKind integrator = axis::IntegratorKind::exact;
  int log_every = 1;  ///< >= 0; 0: no time log, metrics only
  /// Empty when valid, else the problem naming the field.
  std::string check() const;
};

struct ClosedLoopResult {
  ClosedLoopLog log;
  ClosedLoopMetrics metrics;
  std::array<JointServoOptions, 3> servos;  ///< what the servos ran
  Joints initial_joints;
};

/// Runs a scenario. @param axes theta4, theta5, theta6 axis models (rad, rad/s; any current
/// unit). @throws std::invalid_argument for an inconsistent scenario/options or an axis that
/// cannot be tuned, axisid::NumericalError when an axis simulation diverges.
ClosedLoopResult run_closed_loop(const Scenario& scenario, const WristGeometry& geometry,
                                 const std::array<axis::ModelFile, 3>& axes,
                                 const ClosedLoopOptions& options = {});

/// The log as CSV: `# key: value` lines (scenario, units, flag bits), then a header row
/// t,error_deg,state,flags,nav_stale,unreachable,stopped,sp4..,ref4..,q4..,qm4..,w4..,i4..,u4..
/// (angles in degrees, speeds rad/s, currents in the axis units).
std::string format_log_csv(const ClosedLoopResult& result, const Scenario& scenario);

}  // namespace axisid::wrist

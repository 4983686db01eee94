/// @file
/// The closed loop of docs/closed_loop.md: a scenario (arm and jaw motion, navigation quality,
/// planned axis) run with the orientation controller at its rate commanding three joint servos at
/// the axis rate, each driving an axis model whose continuous dynamics AxisSimulator integrates
/// between samples. Produces a time log and metrics: drill-axis angular error (RMS, max, time to
/// within the threshold after each disturbance), peak joint speeds and currents, safety events.
/// Joint angle = the axis model's q (rad, no gear ratio): docs/closed_loop.md.
///
/// run_closed_loop is four steps, each usable on its own: ClosedLoop (the setup: servos,
/// controller, plant, navigation stream; then step() advances one axis sample),
/// SafetyEventRecorder (structured events from the controller's transitions and the servos'
/// stops; describe() makes their sentences once the run is over), ClosedLoopMetricsRecorder
/// (peaks, ranges, quiet windows, then the error statistics and the recovery after each
/// disturbance), and append_log (one row of the time log).
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <Eigen/Core>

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

/// The limits joint `joint` (0: theta4, 1: theta5, 2: theta6) of a scenario's servo is designed
/// within: its speed limit (Scenario::controller.speed_limit) and current limit
/// (Scenario::limits.current), the speed margin, the encoder jump factor, and its range in
/// `safe_geometry` (the joint limits less the controller's margin).
/// @throws std::invalid_argument when `joint` is not 0, 1 or 2.
JointServoLimits joint_servo_limits(const Scenario& scenario, const WristGeometry& safe_geometry,
                                    int joint);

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

/// A safety event as the loop records it: kind, time, joint and the values its sentence is made
/// of; `detail` is written from them by describe() when the run's result is assembled.
struct SafetyEvent {
  double time = 0.0;  ///< s
  SafetyEventKind kind = SafetyEventKind::stopped;
  int joint = -1;  ///< 0..2 when one joint is concerned
  /// navigation_stale: the controller_flag bits of the step (which markers went unseen).
  std::uint32_t flags = 0;
  /// navigation_restored: the state the controller resumed in.
  ControllerState state = ControllerState::waiting_for_navigation;
  /// target_unreachable: the planned axis in the flag frame, and bit j set when relaxing joint
  /// j's limits alone would reach it (ControllerOutput::blocking_joints).
  Eigen::Vector3d target_axis = Eigen::Vector3d::Zero();
  std::uint8_t blocking_joints = 0;
  /// encoder_jump: seen by the joint's servo (between two axis samples) rather than by the
  /// controller (between two of its periods).
  bool seen_by_servo = false;
  /// encoder_jump and stopped: the encoder change, rad; current_ripple: the peak-to-peak
  /// current at steady hold (axis current units).
  double value = 0.0;
  /// encoder_jump seen by a servo: the change it allows, rad; current_ripple: the scenario's
  /// ripple limit.
  double bound = 0.0;
  std::string detail;  ///< the sentence (describe)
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
  int index = 0;       ///< position in its list in the scenario file
  double start = 0.0;  ///< s
  double end = 0.0;    ///< s, when the disturbance stops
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
  std::array<double, 3> peak_speed{};              ///< rad/s, max |w| per joint
  std::array<double, 3> peak_current{};            ///< max |i| per joint (axis current units)
  std::array<double, 3> peak_command{};            ///< max |u| per joint
  std::array<double, 3> joint_min{}, joint_max{};  ///< rad, true joint angles' range
  bool joint_limits_respected = true;
  bool speed_limits_respected = true;
  bool current_limits_respected = true;
  long controller_steps = 0;
  long stale_steps = 0;         ///< controller steps holding for stale navigation
  long unreachable_steps = 0;   ///< controller steps refusing an unreachable target
  long rate_limited_steps = 0;  ///< controller steps where a servo ramp was speed-limited
  long saturated_samples = 0;   ///< axis samples where a command was saturated
  long switching_events = 0;    ///< located by the integrators, all axes
  /// Steady hold (docs/closed_loop.md, "The hunting at steady hold, its cause and the fix"): per
  /// joint, the largest peak-to-peak current over the quiet windows (Scenario::quiet_after after
  /// t = 0 and after each disturbance's end, until the next disturbance); 0 when the scenario
  /// leaves no quiet window.
  std::array<double, 3> current_ripple{};
  /// Largest drill-axis error over the quiet windows, rad.
  double quiet_max_error = 0.0;
  double quiet_seconds = 0.0;       ///< total length of the quiet windows, s
  bool ripple_within_limit = true;  ///< every current_ripple <= Scenario::ripple_limit
  ControllerState final_state = ControllerState::waiting_for_navigation;
  std::vector<SafetyEvent> events;
};

/// The time log, one row per logged axis sample (every `log_every`-th).
struct ClosedLoopLog {
  std::vector<double> t;             ///< s
  std::vector<double> error;         ///< rad, true drill-axis angular error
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

/// The sentence of a safety event (what SafetyEvent::detail holds after run_closed_loop), from
/// its values, the scenario (stale periods and rates) and `safe_geometry` (the joint limits less
/// the controller's margin, ClosedLoop::safe_geometry(): the limits an unreachable target is
/// blocked by).
std::string describe(const SafetyEvent& event, const Scenario& scenario,
                     const WristGeometry& safe_geometry);

/// Turns the controller's outputs and the servos' encoder jumps into SafetyEvents, without
/// text (describe() writes it after the run).
class SafetyEventRecorder {
 public:
  /// After a controller step at time t (s): a change of state records navigation_stale (or
  /// navigation_restored when it leaves that hold other than by stopping), target_unreachable
  /// (or target_reachable when it resumes tracking from that hold); the first stopped output
  /// records encoder_jump (seen by the controller) and stopped.
  void controller_step(double t, const ControllerOutput& out);
  /// A servo saw an encoder jump of `size` rad (it allows `allowed`) at time t: records
  /// encoder_jump and stopped for `joint`, unless a stop was recorded before (then nothing).
  /// @return whether it recorded, i.e. whether this is the loop's first stop.
  bool servo_jump(double t, int joint, double size, double allowed);
  /// A stop (by the controller or a servo) has been recorded: the loop is stopped for good.
  bool stop_recorded() const noexcept { return stop_recorded_; }
  const std::vector<SafetyEvent>& events() const noexcept { return events_; }

 private:
  std::vector<SafetyEvent> events_;
  ControllerState previous_ = ControllerState::waiting_for_navigation;
  bool stop_recorded_ = false;
};

/// One camera frame as the controller will receive it.
struct NavigationFrame {
  double arrival = 0.0;                      ///< s, capture time + latency
  bool flag_seen = false, jaw_seen = false;  ///< not lost, not in a dropout
  MarkerMeasurement flag, jaw;               ///< the measured poses (noise added), camera frame
};

/// The navigation stream of a scenario: a frame every 1 / navigation.rate_hz from t = 0 to the
/// duration, with the true marker poses plus Gaussian noise, random frame losses and the
/// dropouts (seeded by Scenario::seed; the noise is drawn for every frame, seen or not, so a
/// dropout does not shift the noise of the frames after it).
std::vector<NavigationFrame> navigation_frames(const Scenario& scenario);

/// What one axis sample of the closed loop produced (ClosedLoop::step): the values the time log
/// and the metrics are made of, read before the plant advances.
struct ClosedLoopSample {
  long index = 0;                ///< k, from 0
  double t = 0.0;                ///< s, k / axis_hz
  bool controller_step = false;  ///< the controller ran at this sample (every axis_hz / rate_hz)
  /// When controller_step: the state the controller output at this step (before a servo's
  /// stop in the same sample), and whether a servo ramp was speed-limited for its set-point.
  ControllerState controller_state = ControllerState::waiting_for_navigation;
  bool rate_limited = false;
  int saturated = 0;  ///< servos whose command saturated at this sample (not counting stopped)
  /// The controller's state after the sample and the log's flags: the controller's, the servo
  /// flags of the newest controller step, and saturated when a running servo saturated.
  ControllerState state = ControllerState::waiting_for_navigation;
  std::uint32_t flags = 0;
  std::array<double, 3> q_m{};        ///< rad, the encoders (quantised, faults added)
  std::array<double, 3> setpoint{};   ///< rad, each servo's target
  std::array<double, 3> reference{};  ///< rad, each servo's ramped reference
  std::array<double, 3> u{};          ///< the commands held until the next sample
  Joints q;                           ///< rad, the true joint angles
  std::array<double, 3> w{};          ///< rad/s, the true joint speeds
  std::array<double, 3> i{};          ///< the axis currents
  double error = 0.0;                 ///< rad, the true drill-axis angular error
};

/// The closed loop one axis sample at a time. The constructor is the setup; each step() runs
/// one sample and advances the plant to the next one; run_closed_loop steps it to the end.
/// Keeps a reference to the scenario, which must outlive it.
class ClosedLoop {
 public:
  /// Checks the scenario, builds the controller from Scenario::controller, chooses the initial
  /// joints (Scenario::initial_joints, else the IK solution of the target at t = 0), designs the
  /// three servos (joint_servo_limits, design_joint_servo), starts the three axis simulators at
  /// rest at the initial joints, draws the navigation frames (seeded), and resets the servos
  /// and the controller on the encoders at t = 0.
  /// @throws std::invalid_argument for an inconsistent scenario or an axis that cannot be
  /// tuned (the message names the joint), axisid::InputError when initial_joints lies outside
  /// the joint limits.
  ClosedLoop(const Scenario& scenario, const WristGeometry& geometry,
             const std::array<axis::ModelFile, 3>& axes,
             axis::IntegratorKind integrator = axis::IntegratorKind::exact);

  /// One axis sample k (see ClosedLoopSample): reads the encoders; on a controller sample,
  /// delivers the navigation frames arrived by then, steps the controller, hands the servos
  /// their set-points (or stops them) and records the events; steps the servos (the first
  /// servo to see an encoder jump stops the controller and every servo); holds the commands on
  /// the axes; computes the error; then advances the axes by one sample (not after the last).
  /// @throws std::logic_error when done(); axisid::NumericalError when an axis diverges.
  const ClosedLoopSample& step();
  bool done() const noexcept { return next_ >= samples_; }
  long samples() const noexcept { return samples_; }  ///< axis samples in the run
  const ClosedLoopSample& last_sample() const noexcept { return sample_; }

  const SafetyEventRecorder& event_recorder() const noexcept { return events_; }
  const OrientationController& controller() const noexcept { return controller_; }
  /// The geometry whose joint limits are shrunk by the controller's margin.
  const WristGeometry& safe_geometry() const noexcept { return controller_.safe_geometry(); }
  const JointServo& servo(int joint) const { return servos_.at(static_cast<std::size_t>(joint)); }
  const axis::AxisSimulator& plant(int joint) const {
    return axes_.at(static_cast<std::size_t>(joint));
  }
  const std::array<JointServoOptions, 3>& servo_options() const noexcept { return servo_options_; }
  const Joints& initial_joints() const noexcept { return initial_joints_; }
  long switching_events() const;                  ///< located by the integrators so far, all axes
  double period() const noexcept { return Ts_; }  ///< s, the axis sample period

 private:
  double encoder(int joint, double t) const;

  const Scenario& scenario_;
  WristGeometry geometry_;
  double Ts_;
  int ratio_;  ///< axis samples per controller period
  int phase_;  ///< the sample of each period at which the controller steps (controller_timing)
  long samples_;
  OrientationController controller_;
  Eigen::Vector3d planned_jaw_;  ///< R_JI a_I
  Joints initial_joints_;
  std::array<JointServoOptions, 3> servo_options_;
  std::vector<JointServo> servos_;
  std::vector<axis::AxisSimulator> axes_;
  std::vector<NavigationFrame> frames_;
  std::size_t next_frame_ = 0;
  std::uint32_t servo_flags_ = 0;  ///< rate_limited / setpoint_clamped of the newest step
  long next_ = 0;
  SafetyEventRecorder events_;
  ClosedLoopSample sample_;
};

/// The metrics of a run, sample by sample: add() every ClosedLoopSample in order, then finish().
class ClosedLoopMetricsRecorder {
 public:
  /// `samples`: the run's axis samples (ClosedLoop::samples()); q0: the initial joints (the
  /// joint ranges start there). Lays out the quiet windows (Scenario::quiet_after after t = 0
  /// and after each disturbance's end, until the next disturbance starts).
  ClosedLoopMetricsRecorder(const Scenario& scenario, long samples, const Joints& q0);
  /// Sample k = the number added so far: its error, peaks, ranges, counts and ripple.
  void add(const ClosedLoopSample& sample);
  /// The metrics once every sample is in: error RMS, max and final; the joint, speed and
  /// current limits respected (joint ranges against `limits`, the geometry's); current_ripple
  /// events (recorded here, with `events`, in time order, without text); the recovery after
  /// each disturbance.
  /// @throws std::logic_error unless every sample was added.
  ClosedLoopMetrics finish(const JointLimits& limits, ControllerState final_state,
                           long switching_events, std::vector<SafetyEvent> events) const;

 private:
  const Scenario& scenario_;
  long samples_;
  ClosedLoopMetrics m_;
  std::vector<double> error_;
  std::vector<std::pair<long, long>> quiet_;  ///< sample ranges [first, last]
  std::size_t quiet_index_ = 0;
  bool in_quiet_ = false;
  std::array<double, 3> quiet_min_{}, quiet_max_{};
};

/// Appends one row (the sample) to the time log.
void append_log(ClosedLoopLog& log, const ClosedLoopSample& sample);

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

/// @file
/// A closed-loop scenario of docs/closed_loop.md: how the surgeon moves the passive arm (the
/// robot's flag frame) and how the patient moves (the jaw marker), both in the camera frame; the
/// quality of the navigation; the planned implant axis in the jaw's image frame; rates, duration,
/// limits, servo tuning and injected faults. Read from a JSON scenario file (docs/closed_loop.md,
/// "Scenario files"). Angles are rad and lengths mm inside the library; the file uses degrees
/// (keys ending in `_deg`), seconds and mm.
#pragma once

#include <Eigen/Core>

#include <array>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "axisid/wrist/geometry.hpp"
#include "axisid/wrist/inverse_kinematics.hpp"
#include "axisid/wrist/orientation_controller.hpp"

namespace axisid::wrist {

/// Time law of one rotation segment, s = (t - start) / duration clipped to [0, 1].
enum class MotionProfile {
  ramp,    ///< angle * s: constant angular speed angle/duration ("rotates 10 deg in 1 s")
  smooth,  ///< angle * (1 - cos(pi s)) / 2: starts and stops at zero speed
  sine,    ///< angle * sin(2 pi f (t - start)) while start <= t <= start + duration, else 0
};
inline constexpr EnumNames<MotionProfile, 3> kMotionProfileNames{
    "profile",
    {{{MotionProfile::ramp, "ramp"},
      {MotionProfile::smooth, "smooth"},
      {MotionProfile::sine, "sine"}}}};
static_assert(kMotionProfileNames.well_formed());
constexpr const auto& enum_names(MotionProfile) noexcept { return kMotionProfileNames; }

/// When the orientation controller steps, against the navigation's frames (docs/closed_loop.md,
/// "When the controller steps").
enum class ControllerTiming {
  /// Each step offset from t = 0 by the navigation latency modulo the controller period (rounded
  /// to axis samples): with the camera and the controller at one rate, each step comes as a
  /// frame arrives, as a controller triggered by the camera's data runs.
  frame_arrival,
  clock,  ///< at t = k / rates.controller_hz, a frame waiting for the next step
};
inline constexpr EnumNames<ControllerTiming, 2> kControllerTimingNames{
    "controller timing",
    {{{ControllerTiming::frame_arrival, "frame-arrival"}, {ControllerTiming::clock, "clock"}}}};
static_assert(kControllerTimingNames.well_formed());
constexpr const auto& enum_names(ControllerTiming) noexcept { return kControllerTimingNames; }

/// A rotation about a fixed axis of the camera frame, applied about the marker's origin.
struct RotationSegment {
  double start = 0.0;                               ///< s, >= 0
  double duration = 1.0;                            ///< s, > 0
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();  ///< unit axis, camera frame
  double angle = 0.0;                               ///< rad (sine: amplitude)
  MotionProfile profile = MotionProfile::ramp;
  double frequency_hz = 1.0;  ///< sine only, > 0
  /// Rotation angle at time t, rad.
  double angle_at(double t) const noexcept;
  /// End of the segment's motion, s.
  double end() const noexcept { return start + duration; }
};

/// Pose history of one marker in the camera frame: R(t) = S_n(t) ... S_1(t) R0 (segments in
/// file order, each a rotation about a camera-frame axis); the position stays at p0.
struct MarkerMotion {
  Eigen::Matrix3d initial_rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d position_mm = Eigen::Vector3d::Zero();
  std::vector<RotationSegment> segments;
  Eigen::Matrix3d rotation_at(double t) const;
};

/// A marker hidden from the camera during [start, start + duration).
struct Dropout {
  double start = 0.0;     ///< s
  double duration = 0.0;  ///< s, > 0
  bool flag = true;       ///< the robot's flag marker is hidden
  bool jaw = true;        ///< the jaw marker is hidden
};

/// Optical navigation: camera frames at `rate_hz`, each delivered `latency` after capture, with
/// Gaussian noise (rotation: a random rotation vector with `rotation_noise` std per component;
/// position: `position_noise_mm` per component), random frame losses and dropouts.
struct NavigationQuality {
  double rate_hz = 20.0;                ///< camera frames per second, > 0
  double latency = 0.03;                ///< s, >= 0
  double rotation_noise = 0.0;          ///< rad, std per rotation-vector component, >= 0
  double position_noise_mm = 0.0;       ///< mm, std per component, >= 0
  double frame_loss_probability = 0.0;  ///< probability a frame (both markers) is lost, [0, 1)
  std::vector<Dropout> dropouts;
};

/// An encoder fault: from `time` on, joint `joint` (0: theta4, 1: theta5, 2: theta6) reads
/// `offset` more than the truth (a miscount or a slipped code wheel).
struct EncoderFault {
  int joint = 0;
  double time = 0.0;    ///< s
  double offset = 0.0;  ///< rad, != 0
};

/// The safety limits the scenario adds to its controller's (Scenario::controller holds the
/// joint margin, the speed limits, the encoder jump factor and the stale periods). Each command
/// is saturated so that the current can never exceed the current limit, and the servos ramp the
/// set-points and clamp their velocity references to `speed_margin` times the speed limit
/// (docs/closed_loop.md, "Safety").
struct SafetyLimits {
  std::array<double, 3> current = {1000.0, 1000.0, 1000.0};  ///< axis current units, > 0
  /// (0, 1]: set-point speed / speed limit. The same fraction caps the controller's velocity
  /// feed-forward: Scenario::check() requires controller.prediction.speed_fraction to equal it
  /// (the file's limits.speed_margin sets both).
  double speed_margin = 0.6;
};

/// Tuning of the three axis position loops (position_p_velocity_pi at the axis rate). By
/// default the gains are placed from each axis model: velocity loop characteristic polynomial
/// s^2 + 2 zeta wv s + wv^2 with the model's inertia and viscous friction, position gain kpos.
/// Explicit gains replace the designed ones for every axis.
struct ServoTuning {
  double velocity_bandwidth = 100.0;  ///< wv, rad/s, > 0
  double damping = 0.8;               ///< zeta, > 0
  double position_gain = 15.0;        ///< kpos, 1/s, > 0
  std::optional<double> kp;           ///< mA/(rad/s) (command units per velocity unit), > 0
  std::optional<double> ki;           ///< mA/rad, >= 0
  bool velocity_feedforward = true;   ///< feed the set-point ramp's slope forward
  /// Fraction of the identified play and dead zone (or Coulomb friction) compensated, [0, 1];
  /// 0 disables the compensation.
  double compensation = 0.9;
  /// Current units, > 0: the dead-zone inverse is linear for forces below this, and the play
  /// inverse reverses only when the wanted play output falls back by more than this.
  double compensation_smoothing = 5.0;
  /// In-position hold window, rad, >= 0 (0: off): JointServoOptions::hold_window. Default
  /// 0.01 deg, about 6 counts of the paper's encoder.
  double hold_window = 0.01 * 3.14159265358979323846 / 180.0;
};

/// The orientation controller's options as a scenario file without any key sets them:
/// OrientationControllerOptions' defaults with prediction on (docs/closed_loop.md, "Prediction,
/// feed-forward, no hunting") and the prediction's measurement noise at its floor, 0.002 deg (the
/// navigation's rotation noise, 0 by default, at least 0.002 deg).
OrientationControllerOptions scenario_controller_defaults();

struct Scenario {
  std::string name;         ///< file stem, for reports
  std::string source;       ///< the file it was read from, for messages (parse_scenario's source)
  std::string description;  ///< free text
  double duration = 5.0;    ///< s, > 0
  double axis_hz = 1000.0;  ///< axis loops' rate; an integer multiple of controller.rate_hz
  std::uint64_t seed = 1;   ///< navigation noise and frame losses
  /// The orientation controller exactly as the run builds it. The file's keys fill it:
  /// rates.controller_hz (rate_hz, paper: 20 Hz); planned_axis.direction and
  /// planned_axis.image_to_jaw_rpy_deg (planned_axis in the jaw's image frame, image_to_jaw:
  /// a_jaw = R * a_image); controller.theta4_strategy (theta4.strategy); limits.speed_deg_s,
  /// joint_margin_deg, encoder_jump_factor, stale_periods (speed_limit, joint_margin,
  /// encoder_jump_factor, stale_periods); limits.speed_margin (prediction.speed_fraction, with
  /// limits.speed_margin); prediction.enabled, lead, acceleration_noise_deg_s2 and
  /// measurement_noise_deg (prediction.filter.measurement_noise; default: the navigation's
  /// rotation noise, at least 0.002 deg, resolved by the reader). Defaults:
  /// scenario_controller_defaults().
  OrientationControllerOptions controller = scenario_controller_defaults();
  /// controller.timing: when the controller steps against the frames' arrivals.
  ControllerTiming controller_timing = ControllerTiming::frame_arrival;
  MarkerMotion arm;  ///< the robot's flag frame in the camera frame
  MarkerMotion jaw;  ///< the jaw marker in the camera frame
  NavigationQuality navigation;
  /// Joints at t = 0; default: the chosen IK solution of the target at t = 0 (the robot starts
  /// aligned), or zero when the target is unreachable.
  std::optional<Joints> initial_joints;
  SafetyLimits limits;
  ServoTuning servo;
  std::vector<EncoderFault> faults;
  double settle_threshold = 0.008726646259971648;  ///< rad (0.5 deg), for the metrics
  /// Current ripple bound at steady hold, axis current units, > 0 (10 mA by default:
  /// docs/closed_loop.md, "The hunting at steady hold, its cause and the fix"): a joint whose
  /// current swings more than this peak to peak in a quiet window is flagged.
  double ripple_limit = 10.0;
  /// s, >= 0: a quiet window starts this long after t = 0 and after each disturbance's end,
  /// and lasts until the next disturbance starts (or the run ends).
  double quiet_after = 0.5;

  /// Empty when consistent, else the problem naming the field (file key names).
  std::string check() const;
};

/// Parses a scenario file's text. Unknown keys are refused (a typo must not go unnoticed).
/// @param source file name used in messages.
/// @throws axisid::InputError naming `source`, the key (e.g. "key 'arm.motions[0].duration'")
/// or the JSON syntax position, and the problem.
Scenario parse_scenario(std::string_view json_text, const std::string& source);

/// Reads and parses a scenario file; the name defaults to the file stem.
/// @throws axisid::InputError as parse_scenario, or when the file cannot be read.
Scenario load_scenario(const std::filesystem::path& path);

/// Rotation about a unit axis by an angle (Rodrigues), rad.
Eigen::Matrix3d axis_angle_rotation(const Eigen::Vector3d& unit_axis, double angle);
/// R = Rz(yaw) Ry(pitch) Rx(roll), rad.
Eigen::Matrix3d rpy_rotation(double roll, double pitch, double yaw);

}  // namespace axisid::wrist

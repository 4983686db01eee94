/// @file
/// The paper's geometric orientation controller (section 5.2) and the joint servos it commands.
///
/// OrientationController runs at a configurable rate (paper: 20 Hz). Inputs: the navigation
/// system's newest poses of the robot's flag frame F and of the jaw marker J in the camera frame
/// C (each with its capture time), the planned implant axis a_I in the jaw's image frame, and
/// the encoder angles. It forms the desired drill axis in the flag frame,
/// v_F = R_CF^T R_CJ R_JI a_I (the paper's V_x0, V_y0, V_z0), chooses theta4 and solves for
/// theta5, theta6 in closed form (choose_theta4 on limits shrunk by a margin), and outputs joint
/// set-points. Safety: navigation stale for more than `stale_periods` periods -> hold and flag;
/// no solution within the limits -> refuse, hold, and say which limits block; an implausible
/// encoder change -> stop (latched). Conventions: docs/closed_loop.md.
///
/// JointServo is one axis's position loop at the axis rate (e.g. 1 kHz): it ramps its reference
/// to each new set-point over one controller period with the slope limited to the speed limit,
/// feeds the slope forward, runs a position_p_velocity_pi axis::Controller whose command is
/// saturated, and stops (zero command) on an encoder jump.
#pragma once

#include <Eigen/Core>

#include <array>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <string_view>

#include "axisid/axis/controllers.hpp"
#include "axisid/wrist/geometry.hpp"
#include "axisid/wrist/inverse_kinematics.hpp"
#include "axisid/wrist/pose_prediction.hpp"

namespace axisid::wrist {

/// One marker pose measured by the navigation system, in the camera frame.
struct MarkerMeasurement {
  double capture_time = 0.0;                               ///< s, when the camera saw it
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();  ///< R_C<marker>
  Eigen::Vector3d position_mm = Eigen::Vector3d::Zero();   ///< mm
};

/// What the navigation delivered since the previous controller step (newest of each marker);
/// an empty optional means nothing new arrived for that marker.
struct NavigationInput {
  std::optional<MarkerMeasurement> flag;  ///< the robot's flag frame F
  std::optional<MarkerMeasurement> jaw;   ///< the jaw marker J
};

enum class ControllerState : std::uint8_t {
  waiting_for_navigation,    ///< no pose of both markers yet: holding
  tracking,                  ///< set-points follow the planned axis
  holding_stale_navigation,  ///< a marker unseen for more than stale_periods periods: holding
  holding_unreachable,       ///< the planned axis has no solution within the limits: holding
  stopped,                   ///< encoder jump: drives disabled, latched until reset()
};
inline constexpr EnumNames<ControllerState, 5> kControllerStateNames{
    "controller state",
    {{{ControllerState::waiting_for_navigation, "waiting_for_navigation"},
      {ControllerState::tracking, "tracking"},
      {ControllerState::holding_stale_navigation, "holding_stale_navigation"},
      {ControllerState::holding_unreachable, "holding_unreachable"},
      {ControllerState::stopped, "stopped"}}}};
static_assert(kControllerStateNames.well_formed());
constexpr const auto& enum_names(ControllerState) noexcept { return kControllerStateNames; }

/// Bits of ControllerOutput::flags (and of the closed-loop log's `flags` column).
namespace controller_flag {
inline constexpr std::uint32_t nav_stale = 1u << 0;           ///< navigation stale -> hold
inline constexpr std::uint32_t target_unreachable = 1u << 1;  ///< refused -> hold
inline constexpr std::uint32_t encoder_jump = 1u << 2;        ///< implausible encoder change
inline constexpr std::uint32_t stopped = 1u << 3;             ///< drives disabled
inline constexpr std::uint32_t setpoint_clamped = 1u << 4;    ///< a set-point was clamped
inline constexpr std::uint32_t flag_unseen = 1u << 5;         ///< no new flag pose this step
inline constexpr std::uint32_t jaw_unseen = 1u << 6;          ///< no new jaw pose this step
inline constexpr std::uint32_t rate_limited = 1u << 7;        ///< (servos) set-point ramp limited
inline constexpr std::uint32_t saturated = 1u << 8;           ///< (servos) command saturated
}  // namespace controller_flag

/// Prediction of the navigation and joint-velocity feed-forward (docs/closed_loop.md, "Prediction,
/// feed-forward, no hunting"). When enabled, each marker's poses go through a PosePredictor
/// (orientation and angular velocity from the pose stream and its capture times); the target is the
/// planned axis where it will be at the step time plus `lead`, and the set-point comes with the
/// joint velocities that keep the drill on it (drill-axis Jacobian; docs/closed_loop.md,
/// "Feed-forward").
struct PredictionOptions {
  bool enabled = false;         ///< false: the newest poses as measured, no velocity
  PosePredictorOptions filter;  ///< one filter per marker
  /// s, >= 0: aim this far beyond the controller step (the servos' tracking delay).
  double lead = 0.0;
  /// Joint velocities are scaled down together so that none exceeds this fraction of its
  /// speed limit, (0, 1].
  double speed_fraction = 0.6;
  std::string check() const;
};

/// Joint velocities (rad/s) that move the drill axis at `axis_rate` (a tangent vector of the
/// unit sphere at drill_axis(g, q), flag frame, rad/s): theta4 held (paper_step) or the
/// least weighted joint speed (least_motion, largest_margin), by a damped pseudo-inverse of
/// drill_axis_jacobian (well-behaved near the theta6 = +-90 deg singularity).
Joints joint_velocity_for(const WristGeometry& geometry, const Joints& q,
                          const Eigen::Vector3d& axis_rate, const Theta4ChoiceOptions& choice);

struct OrientationControllerOptions {
  double rate_hz = 20.0;  ///< controller rate, Hz, > 0 (paper: 20 Hz)
  /// Planned implant axis in the jaw's image frame, unit vector.
  Eigen::Vector3d planned_axis = Eigen::Vector3d::UnitZ();
  /// Registration of the image frame in the jaw-marker frame (rotation).
  Eigen::Matrix3d image_to_jaw = Eigen::Matrix3d::Identity();
  Theta4ChoiceOptions theta4;  ///< how theta4 is chosen (paper: paper_step)
  /// Set-points stay this far inside the geometry's joint limits, rad, >= 0.
  double joint_margin = 0.017453292519943295;
  /// Joint speed limits, rad/s, > 0: an encoder change between two steps larger than
  /// encoder_jump_factor * speed * period + encoder_tolerance is a jump.
  std::array<double, 3> speed_limit = {1.0, 1.0, 1.5};
  double encoder_jump_factor = 3.0;  ///< > 1
  double encoder_tolerance = 1e-4;   ///< rad, >= 0 (a few encoder counts)
  /// Navigation is stale when a marker has not been seen for more than this many periods.
  int stale_periods = 2;
  PredictionOptions prediction;  ///< off by default
  /// Empty when valid, else the problem naming the field.
  std::string check() const;
};

struct ControllerOutput {
  ControllerState state = ControllerState::waiting_for_navigation;
  std::uint32_t flags = 0;  ///< controller_flag bits
  Joints setpoint;          ///< rad, within the limits shrunk by the margin
  /// rad/s: the set-point's rate of change (feed-forward; zero without prediction or holding).
  Joints setpoint_velocity;
  /// s: the time the set-point is for (the step time plus the prediction's lead).
  double aim_time = 0.0;
  /// Desired drill axis in the flag frame from the newest poses (NaN before any).
  Eigen::Vector3d target_axis = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  /// Holding unreachable: bit j set when relaxing joint j's limits alone would reach the axis.
  std::uint8_t blocking_joints = 0;
  int jump_joint = -1;     ///< stopped by an encoder jump of this joint (0..2)
  double jump_size = 0.0;  ///< rad, the implausible change
  int ik_evaluations = 0;  ///< IK branch evaluations of this step
};

class OrientationController {
 public:
  /// @throws std::invalid_argument when the options are invalid or a joint range is narrower
  /// than twice the margin.
  OrientationController(const WristGeometry& geometry, const OrientationControllerOptions& options);

  /// Starts holding the present encoder angles at time t (s); clears a stop.
  void reset(const Joints& encoders, double t);

  /// One controller period at time t (s). Never throws for finite inputs.
  ControllerOutput step(double t, const NavigationInput& navigation, const Joints& encoders);

  /// Stops from outside (a servo saw an encoder jump): latched until reset().
  void stop(int joint, double jump_size);

  const ControllerOutput& last() const noexcept { return out_; }
  const OrientationControllerOptions& options() const noexcept { return opt_; }
  double period() const noexcept { return period_; }
  /// The geometry whose limits are shrunk by the margin (what the set-points respect).
  const WristGeometry& safe_geometry() const noexcept { return safe_; }

 private:
  WristGeometry geometry_;
  WristGeometry safe_;
  std::array<WristGeometry, 3> relaxed_;  ///< safe_ with one joint's limits opened
  OrientationControllerOptions opt_;
  Eigen::Vector3d planned_jaw_;  ///< R_JI a_I
  double period_ = 0.05;
  std::optional<MarkerMeasurement> flag_, jaw_;
  double flag_seen_ = 0.0, jaw_seen_ = 0.0;  ///< step time of the newest arrival (or reset)
  std::optional<Joints> prev_encoders_;
  ControllerOutput out_;
  PosePredictor flag_filter_, jaw_filter_;
};

/// A sentence saying why a held output was refused (holding_unreachable) or stopped, for logs;
/// empty for other states.
std::string explain(const ControllerOutput& out, const WristGeometry& safe_geometry);

/// Model-based compensation of the axis' static drive nonlinearity (the identified play and
/// dead zone, or Coulomb friction and offset), applied to the velocity PI's output: the PI asks
/// for a force, the compensation commands the current that produces it through the model's
/// play operator and dead zone (an inverse with an internal play-state estimate). Fractions
/// below 1 under-compensate, which cannot cause the limit cycles over-compensation does.
struct NonlinearityCompensation {
  double gain = 1.0;       ///< electronic DC gain K (current per command unit), > 0
  double play_half = 0.0;  ///< compensated play half-width, current units, >= 0
  double dead_pos = 0.0;   ///< compensated upper dead-zone edge (or Coulomb + offset), >= 0
  double dead_neg = 0.0;   ///< compensated lower dead-zone edge magnitude, >= 0
  double offset = 0.0;     ///< force offset added to every command (coulomb: the model's)
  double smoothing = 5.0;  ///< current units: the dead-zone inverse is linear below this
  bool enabled() const noexcept {
    return play_half > 0 || dead_pos > 0 || dead_neg > 0 || offset != 0;
  }
  /// Empty when valid, else the problem naming the fields.
  std::string check() const;
};

/// One axis's position loop (see the file comment).
struct JointServoOptions {
  /// position_p_velocity_pi at the axis period Ts: kpos, kp, ki, u_max (the command limit),
  /// w_max (velocity-reference clamp), encoder sensor.
  axis::ControllerConfig loop;
  JointRange limits;                      ///< set-points are clamped into this range, rad
  double max_setpoint_speed = 0.8;        ///< rad/s, > 0: slope limit of the reference ramp
  double jump_threshold = 0.01;           ///< rad per axis sample, > 0: larger encoder changes stop
  bool velocity_feedforward = true;       ///< add the ramp slope to the velocity reference
  NonlinearityCompensation compensation;  ///< none by default
  /// Final command limit after compensation, command units, > 0 (>= loop.u_max).
  double command_limit = 1000.0;
  /// In-position hold against hunting (docs/closed_loop.md, "The hunting at steady hold, its cause
  /// and the fix"), rad, >= 0; 0 disables it. When the reference is at rest, the encoder has not
  /// changed for `hold_still_samples` samples and is within hold_window of the reference, the servo
  /// holds: the PI is reset and the command keeps the (estimated) play output inside the
  /// compensated dead zone, so no force and no current swing. It resumes when the encoder or a new
  /// set-point leaves the window.
  double hold_window = 0.0;
  int hold_still_samples = 20;  ///< >= 1
  std::string check() const;
};

class JointServo {
 public:
  /// @throws std::invalid_argument when the options are invalid.
  explicit JointServo(const JointServoOptions& options);
  /// Reference and encoder memory at q_m; clears a stop.
  void reset(double q_m);
  /// A new set-point: clamped into the limits, reached by a ramp over `period` s whose slope is
  /// limited to max_setpoint_speed (rate_limited() tells).
  void set_target(double q_target, double period);
  /// A set-point moving at `velocity` (rad/s, the controller's feed-forward): the ramp aims at
  /// q_target + velocity * period at the end of the period (same clamps).
  void set_target(double q_target, double velocity, double period);
  /// One axis sample with encoder reading q_m: the command to hold until the next sample
  /// (0 when stopped). Detects encoder jumps.
  double step(double q_m);
  /// Disables the drive: step() returns 0 until reset().
  void stop() noexcept { stopped_ = true; }
  bool stopped() const noexcept { return stopped_; }
  bool jump_detected() const noexcept { return jumped_; }
  double jump_size() const noexcept { return jump_size_; }
  double reference() const noexcept { return ref_; }
  double target() const noexcept { return target_; }
  bool rate_limited() const noexcept { return rate_limited_; }
  bool saturated() const noexcept { return ctl_.saturated(); }
  bool clamped() const noexcept { return clamped_; }
  /// In the in-position hold (JointServoOptions::hold_window).
  bool holding() const noexcept { return holding_; }
  const JointServoOptions& options() const noexcept { return opt_; }

 private:
  JointServoOptions opt_;
  axis::Controller ctl_;
  double ref_ = 0.0, target_ = 0.0, slope_ = 0.0, q_prev_ = 0.0;
  bool stopped_ = false, jumped_ = false, rate_limited_ = false, clamped_ = false;
  double jump_size_ = 0.0;
  double play_state_ = 0.0;   ///< estimate of the plant's play output p
  double current_cmd_ = 0.0;  ///< the compensated current command
  int direction_ = 0;         ///< +1 / -1: direction the play is engaged in, 0: not yet
  bool holding_ = false;      ///< in-position hold
  int still_ = 0;             ///< samples the encoder has not changed
  double compensate(double u);
  double neutral_command();
};

}  // namespace axisid::wrist

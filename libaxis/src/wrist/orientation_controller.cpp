#include "axisid/wrist/orientation_controller.hpp"

#include "axisid/wrist/kinematics.hpp"

#include <fmt/format.h>

#include <Eigen/Geometry>
#include <Eigen/SVD>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

namespace axisid::wrist {

namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180.0;
constexpr const char* kJointNames[3] = {"theta4", "theta5", "theta6"};

JointRange shrink(const JointRange& r, double margin, const char* name) {
  if (!(r.upper - r.lower > 2.0 * margin)) {
    throw std::invalid_argument(fmt::format(
        "orientation controller: the {} range [{:.3f}, {:.3f}] deg is not wider than twice the "
        "joint margin ({:.3f} deg)",
        name, r.lower / kDeg, r.upper / kDeg, margin / kDeg));
  }
  return {r.lower + margin, r.upper - margin};
}

WristGeometry with_limits(const WristGeometry& g, const JointLimits& limits) {
  WristDimensions d = g.dimensions();
  d.limits = limits;
  return WristGeometry(d);
}

JointRange& range_of(JointLimits& l, int j) {
  return j == 0 ? l.theta4 : j == 1 ? l.theta5 : l.theta6;
}
const JointRange& range_of(const JointLimits& l, int j) {
  return j == 0 ? l.theta4 : j == 1 ? l.theta5 : l.theta6;
}
double& joint_of(Joints& q, int j) { return j == 0 ? q.theta4 : j == 1 ? q.theta5 : q.theta6; }
double joint_of(const Joints& q, int j) { return j == 0 ? q.theta4 : j == 1 ? q.theta5 : q.theta6; }

bool finite(const Joints& q) {
  return std::isfinite(q.theta4) && std::isfinite(q.theta5) && std::isfinite(q.theta6);
}

}  // namespace

std::string PredictionOptions::check() const {
  if (auto m = filter.check(); !m.empty()) return m;
  if (!(lead >= 0) || !std::isfinite(lead)) return "prediction lead must be >= 0";
  if (!(speed_fraction > 0 && speed_fraction <= 1)) {
    return "prediction speed_fraction must lie in (0, 1]";
  }
  return {};
}

Joints joint_velocity_for(const WristGeometry& g, const Joints& q, const Eigen::Vector3d& rate,
                          const Theta4ChoiceOptions& choice) {
  const Eigen::Matrix3d j = drill_axis_jacobian(g, q);
  // Weighted least speed: minimise sum w_j qdot_j^2 subject to J qdot = rate, i.e. qdot =
  // W^-1/2 (J W^-1/2)^+ rate; paper_step holds theta4 (its weight infinite). The pseudo-inverse
  // is damped (sigma / (sigma^2 + lambda^2)) so a near-singular pose cannot ask for huge speeds.
  Eigen::Vector3d s;
  if (choice.strategy == Theta4Strategy::paper_step) {
    s << 0.0, 1.0, 1.0;
  } else {
    const JointWeights& w = choice.weights;
    s << 1.0 / std::sqrt(std::max(w.theta4, 1e-6)), 1.0 / std::sqrt(std::max(w.theta5, 1e-6)),
        1.0 / std::sqrt(std::max(w.theta6, 1e-6));
  }
  const Eigen::Matrix3d js = j * s.asDiagonal();
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(js, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d sv = svd.singularValues();
  constexpr double lambda = 0.02;  // rad/rad: about 1 deg of axis per deg of joint at worst
  Eigen::Vector3d inv;
  for (int k = 0; k < 3; ++k) inv(k) = sv(k) / (sv(k) * sv(k) + lambda * lambda);
  const Eigen::Vector3d x =
      s.asDiagonal() * (svd.matrixV() * (inv.asDiagonal() * (svd.matrixU().transpose() * rate)));
  return Joints{x(0), x(1), x(2)};
}

std::string OrientationControllerOptions::check() const {
  if (!(rate_hz > 0) || !std::isfinite(rate_hz)) return "rate_hz must be > 0";
  if (!planned_axis.allFinite() || !(std::abs(planned_axis.norm() - 1.0) < 1e-9)) {
    return "planned_axis must be a unit vector";
  }
  if (!image_to_jaw.allFinite() ||
      !((image_to_jaw.transpose() * image_to_jaw - Eigen::Matrix3d::Identity()).norm() < 1e-9) ||
      !(image_to_jaw.determinant() > 0)) {
    return "image_to_jaw must be a rotation matrix";
  }
  if (auto m = theta4.check(); !m.empty()) return "theta4 choice: " + m;
  if (!(joint_margin >= 0) || !std::isfinite(joint_margin)) return "joint_margin must be >= 0";
  for (double s : speed_limit) {
    if (!(s > 0) || !std::isfinite(s)) return "speed_limit must be > 0";
  }
  if (!(encoder_jump_factor > 1)) return "encoder_jump_factor must be > 1";
  if (!(encoder_tolerance >= 0)) return "encoder_tolerance must be >= 0";
  if (stale_periods < 1) return "stale_periods must be >= 1";
  if (auto m = prediction.check(); !m.empty()) return m;
  return {};
}

OrientationController::OrientationController(const WristGeometry& geometry,
                                             const OrientationControllerOptions& options)
    : geometry_(geometry),
      opt_(options),
      flag_filter_([&] {
        if (auto msg = options.check(); !msg.empty()) {
          throw std::invalid_argument("orientation controller: " + msg);
        }
        return options.prediction.filter;
      }()),
      jaw_filter_(options.prediction.filter) {
  JointLimits safe;
  for (int j = 0; j < 3; ++j) {
    range_of(safe, j) = shrink(range_of(geometry.limits(), j), opt_.joint_margin, kJointNames[j]);
  }
  safe_ = with_limits(geometry, safe);
  for (int j = 0; j < 3; ++j) {
    JointLimits relaxed = safe;
    range_of(relaxed, j) = JointRange{-kPi, kPi};
    relaxed_[j] = with_limits(geometry, relaxed);
  }
  planned_jaw_ = opt_.image_to_jaw * opt_.planned_axis;
  period_ = 1.0 / opt_.rate_hz;
  reset({}, 0.0);
}

void OrientationController::reset(const Joints& encoders, double t) {
  flag_.reset();
  jaw_.reset();
  flag_filter_.reset();
  jaw_filter_.reset();
  flag_seen_ = t;
  jaw_seen_ = t;
  prev_encoders_ = encoders;
  out_ = ControllerOutput{};
  out_.state = ControllerState::waiting_for_navigation;
  out_.setpoint = encoders;
  // Start inside the safe limits (a start outside them is pulled in at the first set-point).
  const JointLimits& L = safe_.limits();
  for (int j = 0; j < 3; ++j) {
    double& q = joint_of(out_.setpoint, j);
    q = std::clamp(q, range_of(L, j).lower, range_of(L, j).upper);
  }
}

void OrientationController::stop(int joint, double jump_size) {
  out_.state = ControllerState::stopped;
  out_.flags |= controller_flag::stopped | controller_flag::encoder_jump;
  out_.jump_joint = joint;
  out_.jump_size = jump_size;
}

ControllerOutput OrientationController::step(double t, const NavigationInput& nav,
                                             const Joints& encoders) {
  using namespace controller_flag;
  ControllerOutput out = out_;  // holds the previous set-point by default
  out.flags = 0;
  out.blocking_joints = 0;
  out.ik_evaluations = 0;
  out.setpoint_velocity = Joints{};  // holding unless tracking below
  out.aim_time = t;

  // Latched stop.
  if (out_.state == ControllerState::stopped) {
    out.flags = stopped | encoder_jump;
    out_ = out;
    return out;
  }

  // Encoder plausibility: no joint can move faster than its speed limit times the factor.
  if (!finite(encoders)) {
    out.state = ControllerState::stopped;
    out.flags = stopped | encoder_jump;
    out.jump_joint = !std::isfinite(encoders.theta4) ? 0 : !std::isfinite(encoders.theta5) ? 1 : 2;
    out.jump_size = std::numeric_limits<double>::quiet_NaN();
    out_ = out;
    return out;
  }
  if (prev_encoders_) {
    for (int j = 0; j < 3; ++j) {
      const double change = std::abs(joint_of(encoders, j) - joint_of(*prev_encoders_, j));
      const double bound =
          opt_.encoder_jump_factor * opt_.speed_limit[j] * period_ + opt_.encoder_tolerance;
      if (change > bound) {
        out.state = ControllerState::stopped;
        out.flags = stopped | encoder_jump;
        out.jump_joint = j;
        out.jump_size = joint_of(encoders, j) - joint_of(*prev_encoders_, j);
        out_ = out;
        return out;
      }
    }
  }
  prev_encoders_ = encoders;

  // Navigation: newest pose of each marker; staleness counted in controller periods.
  if (nav.flag && (!flag_ || nav.flag->capture_time > flag_->capture_time)) {
    flag_ = nav.flag;
    flag_seen_ = t;
    if (opt_.prediction.enabled) flag_filter_.update(flag_->capture_time, flag_->rotation);
  } else {
    out.flags |= flag_unseen;
  }
  if (nav.jaw && (!jaw_ || nav.jaw->capture_time > jaw_->capture_time)) {
    jaw_ = nav.jaw;
    jaw_seen_ = t;
    if (opt_.prediction.enabled) jaw_filter_.update(jaw_->capture_time, jaw_->rotation);
  } else {
    out.flags |= jaw_unseen;
  }
  const double stale_after = opt_.stale_periods * period_ * (1.0 + 1e-9);
  const bool stale = (t - flag_seen_ > stale_after) || (t - jaw_seen_ > stale_after);
  if (stale) {
    out.state = ControllerState::holding_stale_navigation;
    out.flags |= nav_stale;
    out_ = out;
    return out;
  }
  if (!flag_ || !jaw_) {
    out.state = ControllerState::waiting_for_navigation;
    out_ = out;
    return out;
  }

  // Desired drill axis in the flag frame (paper: V_x0, V_y0, V_z0), from the newest poses or,
  // with prediction, from both markers' filtered poses extrapolated to the aim time.
  Eigen::Vector3d v, v_rate = Eigen::Vector3d::Zero();
  if (opt_.prediction.enabled) {
    out.aim_time = t + opt_.prediction.lead;
    const Eigen::Matrix3d rf = flag_filter_.rotation_at(out.aim_time);
    const Eigen::Matrix3d rj = jaw_filter_.rotation_at(out.aim_time);
    const Eigen::Vector3d a_cam = rj * planned_jaw_;
    v = rf.transpose() * a_cam;
    // d/dt (R_F^T R_J a) with R' = [w] R (spatial rates): R_F^T ((w_J - w_F) x R_J a).
    v_rate = rf.transpose() *
             (jaw_filter_.angular_velocity() - flag_filter_.angular_velocity()).cross(a_cam);
  } else {
    v = flag_->rotation.transpose() * (jaw_->rotation * planned_jaw_);
  }
  v.normalize();
  out.target_axis = v;

  const Theta4Choice c = choose_theta4(safe_, v, encoders, opt_.theta4);
  out.ik_evaluations = c.evaluations;
  if (!c.found) {
    out.state = ControllerState::holding_unreachable;
    out.flags |= target_unreachable;
    for (int j = 0; j < 3; ++j) {
      if (!feasible_theta4(relaxed_[j], v).empty()) out.blocking_joints |= std::uint8_t(1u << j);
    }
    out_ = out;
    return out;
  }
  Joints sp = c.joints;
  const JointLimits& L = safe_.limits();
  for (int j = 0; j < 3; ++j) {
    double& q = joint_of(sp, j);
    const double clamped = std::clamp(q, range_of(L, j).lower, range_of(L, j).upper);
    if (clamped != q) out.flags |= setpoint_clamped;
    q = clamped;
  }
  out.setpoint = sp;
  if (opt_.prediction.enabled) {
    Joints qd = joint_velocity_for(geometry_, sp, v_rate, opt_.theta4);
    double scale = 1.0;
    for (int j = 0; j < 3; ++j) {
      const double lim = opt_.prediction.speed_fraction * opt_.speed_limit[j];
      const double a = std::abs(joint_of(qd, j));
      if (a > lim) scale = std::min(scale, lim / a);
    }
    for (int j = 0; j < 3; ++j) {
      double& d = joint_of(qd, j);
      d *= scale;
      // A set-point held at a (shrunk) limit does not move further out.
      const double q = joint_of(sp, j);
      if ((q >= range_of(L, j).upper && d > 0) || (q <= range_of(L, j).lower && d < 0)) d = 0;
    }
    out.setpoint_velocity = qd;
  }
  out.state = ControllerState::tracking;
  out_ = out;
  return out;
}

std::string explain(const ControllerOutput& out, const WristGeometry& safe) {
  if (out.state == ControllerState::holding_unreachable) {
    const Eigen::Vector3d& v = out.target_axis;
    const double tilt = std::acos(std::clamp(v.z(), -1.0, 1.0)) / kDeg;
    std::string blockers;
    for (int j = 0; j < 3; ++j) {
      if (out.blocking_joints & (1u << j)) {
        const JointRange& r = range_of(safe.limits(), j);
        blockers += fmt::format("{}{} [{:.1f}, {:.1f}] deg", blockers.empty() ? "" : " or ",
                                kJointNames[j], r.lower / kDeg, r.upper / kDeg);
      }
    }
    std::string s = fmt::format(
        "refused: the planned axis ({:.4f}, {:.4f}, {:.4f}) in the flag frame ({:.1f} deg from "
        "the flag z axis) has no joint solution within the limits (less the margin); ",
        v.x(), v.y(), v.z(), tilt);
    s += blockers.empty()
             ? "no single joint's limits are the cause (at least two block it); holding"
             : "it is blocked by the limits of " + blockers + "; holding";
    return s;
  }
  if (out.state == ControllerState::stopped) {
    if (out.jump_joint < 0) return "stopped";
    return fmt::format(
        "stopped: the {} encoder changed by {:.4f} deg between two samples, more "
        "than the joint can move; drives disabled",
        kJointNames[out.jump_joint], out.jump_size / kDeg);
  }
  if (out.state == ControllerState::holding_stale_navigation) {
    return "navigation stale (a marker unseen for more than the allowed periods); holding";
  }
  return {};
}

// ---- JointServo --------------------------------------------------------------------------

std::string NonlinearityCompensation::check() const {
  if (!(gain > 0) || !(play_half >= 0) || !(dead_pos >= 0) || !(dead_neg >= 0) ||
      !std::isfinite(offset) || !(smoothing > 0)) {
    return "compensation needs gain > 0, play_half, dead_pos, dead_neg >= 0, smoothing > 0";
  }
  return {};
}

std::string JointServoOptions::check() const {
  if (loop.type != axis::ControllerType::position_p_velocity_pi) {
    return "the joint servo's loop must be position_p_velocity_pi";
  }
  if (auto m = loop.check(); !m.empty()) return m;
  if (!std::isfinite(loop.u_max)) return "the joint servo needs a finite command limit u_max";
  if (!(limits.lower < limits.upper)) return "joint servo limits must satisfy lower < upper";
  if (!(max_setpoint_speed > 0) || !std::isfinite(max_setpoint_speed)) {
    return "max_setpoint_speed must be > 0";
  }
  if (!(jump_threshold > 0)) return "jump_threshold must be > 0";
  if (auto m = compensation.check(); !m.empty()) return m;
  if (!(command_limit >= loop.u_max) || !std::isfinite(command_limit)) {
    return "command_limit must be finite and >= loop.u_max";
  }
  if (!(hold_window >= 0) || !std::isfinite(hold_window)) return "hold_window must be >= 0";
  if (hold_still_samples < 1) return "hold_still_samples must be >= 1";
  return {};
}

JointServo::JointServo(const JointServoOptions& options)
    : opt_(options), ctl_([&] {
        if (auto m = options.check(); !m.empty()) throw std::invalid_argument("joint servo: " + m);
        return options.loop;
      }()) {
  reset(0.0);
}

void JointServo::reset(double q_m) {
  ctl_.reset(q_m);
  q_prev_ = q_m;
  ref_ = std::clamp(q_m, opt_.limits.lower, opt_.limits.upper);
  target_ = ref_;
  slope_ = 0.0;
  stopped_ = jumped_ = rate_limited_ = clamped_ = false;
  jump_size_ = 0.0;
  play_state_ = 0.0;
  current_cmd_ = 0.0;
  direction_ = 0;
  holding_ = false;
  still_ = 0;
}

void JointServo::set_target(double q_target, double velocity, double period) {
  set_target(q_target + velocity * period, period);
}

void JointServo::set_target(double q_target, double period) {
  const double c = std::clamp(q_target, opt_.limits.lower, opt_.limits.upper);
  clamped_ = c != q_target;
  if (holding_) {
    if (std::abs(c - q_prev_) <= opt_.hold_window) {
      // Still in position: the new set-point is taken without moving (no ramp, no force).
      ref_ = target_ = c;
      slope_ = 0.0;
      rate_limited_ = false;
      return;
    }
    holding_ = false;
    still_ = 0;
    ctl_.reset(q_prev_);
  }
  target_ = c;
  const double want = (target_ - ref_) / period;
  slope_ = std::clamp(want, -opt_.max_setpoint_speed, opt_.max_setpoint_speed);
  rate_limited_ = slope_ != want;
}

double JointServo::step(double q_m) {
  if (!stopped_) {
    const double change = q_m - q_prev_;
    if (!(std::abs(change) <= opt_.jump_threshold)) {
      jumped_ = true;
      jump_size_ = change;
      stopped_ = true;
    }
  }
  still_ = q_m == q_prev_ ? still_ + 1 : 0;
  q_prev_ = q_m;
  if (stopped_) return 0.0;
  const double Ts = opt_.loop.Ts;
  if (opt_.hold_window > 0) {
    const bool at_rest = ref_ == target_ && slope_ == 0.0;
    if (holding_ && !(std::abs(target_ - q_m) <= opt_.hold_window)) {
      holding_ = false;  // drifted out: control again from a fresh PI
      ctl_.reset(q_m);
    } else if (!holding_ && at_rest && still_ >= opt_.hold_still_samples &&
               std::abs(target_ - q_m) <= opt_.hold_window) {
      holding_ = true;
    }
    if (holding_) {
      ctl_.reset(q_m);
      return std::clamp(neutral_command(), -opt_.command_limit, opt_.command_limit);
    }
  }
  // Reference ramp: reaches the target without overshooting it.
  double slope_now = slope_;
  const double remaining = target_ - ref_;
  if (std::abs(remaining) <= std::abs(slope_) * Ts) slope_now = remaining / Ts;
  const double ff = opt_.velocity_feedforward ? slope_now : 0.0;
  // position_p_velocity_pi: w_ref = clamp(kpos (q_ref - q_m), w_max); the feedforward enters as
  // an offset of the position reference, ff / kpos, so that w_ref = kpos (ref - q_m) + ff.
  const double u = ctl_.step(ref_ + ff / opt_.loop.kpos, q_m);
  ref_ += slope_now * Ts;
  if (slope_now != slope_) {
    slope_ = 0.0;
    ref_ = target_;  // exactly at rest (no round-off left from the ramp)
  }
  return std::clamp(compensate(u), -opt_.command_limit, opt_.command_limit);
}

double JointServo::neutral_command() {
  const NonlinearityCompensation& c = opt_.compensation;
  if (!c.enabled()) return 0.0;
  // Keep the play output where the model estimates it, pulled inside the compensated dead
  // zone (whose edges lie inside the true ones when the fraction is < 1): no force, and the
  // command stays constant while holding.
  const double p_n = std::clamp(play_state_, c.offset - c.dead_neg, c.offset + c.dead_pos);
  if (p_n < play_state_) {
    current_cmd_ = p_n - c.play_half;
    direction_ = -1;
  } else if (p_n > play_state_) {
    current_cmd_ = p_n + c.play_half;
    direction_ = 1;
  } else if (std::abs(current_cmd_ - play_state_) > c.play_half) {
    current_cmd_ = play_state_;
  }
  if (current_cmd_ - play_state_ > c.play_half) play_state_ = current_cmd_ - c.play_half;
  if (current_cmd_ - play_state_ < -c.play_half) play_state_ = current_cmd_ + c.play_half;
  return current_cmd_ / c.gain;
}

double JointServo::compensate(double u) {
  const NonlinearityCompensation& c = opt_.compensation;
  if (c.enabled()) {
    // Desired force -> play output p* through the inverse dead zone (linear within
    // +-smoothing), then the current that moves the play operator to p*.
    const double force = c.gain * u;
    const double s = std::clamp(force / c.smoothing, -1.0, 1.0);
    const double p_star = force + (s > 0 ? c.dead_pos * s : c.dead_neg * s) + c.offset;
    // Follow continuously in the engaged direction; reverse (a jump of 2 play_half) only
    // when p* falls back by more than the smoothing width, so noise does not chatter.
    if (direction_ >= 0) {
      if (p_star >= play_state_) {
        current_cmd_ = p_star + c.play_half;
        direction_ = 1;
      } else if (p_star < play_state_ - c.smoothing) {
        current_cmd_ = p_star - c.play_half;
        direction_ = -1;
      }
    } else {
      if (p_star <= play_state_) {
        current_cmd_ = p_star - c.play_half;
      } else if (p_star > play_state_ + c.smoothing) {
        current_cmd_ = p_star + c.play_half;
        direction_ = 1;
      }
    }
    if (current_cmd_ - play_state_ > c.play_half) play_state_ = current_cmd_ - c.play_half;
    if (current_cmd_ - play_state_ < -c.play_half) play_state_ = current_cmd_ + c.play_half;
    u = current_cmd_ / c.gain;
  }
  return u;
}

}  // namespace axisid::wrist

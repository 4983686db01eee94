#include "axisid/wrist/closed_loop_simulation.hpp"

#include "axisid/axis/file_io.hpp"

#include <fmt/format.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>
#include <stdexcept>

#include "axisid/axis/errors.hpp"
#include "axisid/wrist/kinematics.hpp"

namespace axisid::wrist {

namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180.0;
constexpr const char* kJointNames[3] = {"theta4", "theta5", "theta6"};

double joint_of(const Joints& q, int j) { return j == 0 ? q.theta4 : j == 1 ? q.theta5 : q.theta6; }
const JointRange& range_of(const JointLimits& l, int j) {
  return j == 0 ? l.theta4 : j == 1 ? l.theta5 : l.theta6;
}

/// Angle between two unit vectors, accurate near 0 and pi.
double angle_between(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

Eigen::Matrix3d noisy(const Eigen::Matrix3d& r, double sigma, std::mt19937_64& rng) {
  if (sigma <= 0) return r;
  std::normal_distribution<double> n(0.0, sigma);
  const Eigen::Vector3d v(n(rng), n(rng), n(rng));
  const double a = v.norm();
  if (a == 0) return r;
  return Eigen::AngleAxisd(a, v / a).toRotationMatrix() * r;
}

Eigen::Vector3d noisy(const Eigen::Vector3d& p, double sigma, std::mt19937_64& rng) {
  if (sigma <= 0) return p;
  std::normal_distribution<double> n(0.0, sigma);
  return p + Eigen::Vector3d(n(rng), n(rng), n(rng));
}

struct Disturbance {
  DisturbanceKind kind;
  int index;
  double start, end;
};

std::vector<Disturbance> disturbances_of(const Scenario& sc) {
  std::vector<Disturbance> d;
  for (std::size_t i = 0; i < sc.arm.segments.size(); ++i) {
    d.push_back(
        {DisturbanceKind::arm_motion, int(i), sc.arm.segments[i].start, sc.arm.segments[i].end()});
  }
  for (std::size_t i = 0; i < sc.jaw.segments.size(); ++i) {
    d.push_back(
        {DisturbanceKind::jaw_motion, int(i), sc.jaw.segments[i].start, sc.jaw.segments[i].end()});
  }
  for (std::size_t i = 0; i < sc.navigation.dropouts.size(); ++i) {
    const Dropout& x = sc.navigation.dropouts[i];
    d.push_back({DisturbanceKind::navigation_dropout, int(i), x.start, x.start + x.duration});
  }
  for (std::size_t i = 0; i < sc.faults.size(); ++i) {
    d.push_back({DisturbanceKind::encoder_fault, int(i), sc.faults[i].time, sc.faults[i].time});
  }
  std::stable_sort(d.begin(), d.end(),
                   [](const Disturbance& a, const Disturbance& b) { return a.start < b.start; });
  return d;
}

}  // namespace

std::vector<NavigationFrame> navigation_frames(const Scenario& sc) {
  const NavigationQuality& nav = sc.navigation;
  std::mt19937_64 rng(sc.seed);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  std::vector<NavigationFrame> frames;
  const long count = static_cast<long>(std::floor(sc.duration * nav.rate_hz + 1e-9)) + 1;
  frames.reserve(static_cast<std::size_t>(count));
  for (long k = 0; k < count; ++k) {
    const double c = static_cast<double>(k) / nav.rate_hz;
    NavigationFrame f;
    f.arrival = c + nav.latency;
    const bool lost = nav.frame_loss_probability > 0 && uni(rng) < nav.frame_loss_probability;
    bool flag_hidden = lost, jaw_hidden = lost;
    for (const Dropout& d : nav.dropouts) {
      if (c >= d.start && c < d.start + d.duration) {
        flag_hidden = flag_hidden || d.flag;
        jaw_hidden = jaw_hidden || d.jaw;
      }
    }
    // Noise is drawn for every frame (seen or not) so that a dropout does not shift the noise
    // sequence of the frames after it.
    f.flag.capture_time = f.jaw.capture_time = c;
    f.flag.rotation = noisy(sc.arm.rotation_at(c), nav.rotation_noise, rng);
    f.flag.position_mm = noisy(sc.arm.position_mm, nav.position_noise_mm, rng);
    f.jaw.rotation = noisy(sc.jaw.rotation_at(c), nav.rotation_noise, rng);
    f.jaw.position_mm = noisy(sc.jaw.position_mm, nav.position_noise_mm, rng);
    f.flag_seen = !flag_hidden;
    f.jaw_seen = !jaw_hidden;
    frames.push_back(f);
  }
  return frames;
}

double current_peak_gain(const axis::AxisModel& m) {
  const double K = m[axis::Param::K];
  if (m.structure().electronic == axis::Electronic::static_gain) return std::abs(K);
  const double w0 = m[axis::Param::w0], xi = m[axis::Param::xi], tz = m[axis::Param::tau_z];
  if (!(w0 > 0) || !(xi > 0)) throw std::invalid_argument("current_peak_gain: needs w0, xi > 0");
  // Impulse response of K (1 + tz s) w0^2 / (s^2 + 2 xi w0 s + w0^2) in controllable form:
  // x1' = x2, x2' = -w0^2 x1 - 2 xi w0 x2, x(0+) = (0, 1), g = K w0^2 (x1 + tz x2).
  // Integrated by RK4 until the slowest mode has decayed by e^-40; |g| by the trapezoid rule.
  const double slow = xi < 1 ? xi * w0 : w0 * (xi - std::sqrt(xi * xi - 1));
  const double t_end = 40.0 / slow;
  const double dt = std::min(1.0 / (w0 * 400.0), t_end / 2000.0);
  const long steps = std::min<long>(static_cast<long>(std::ceil(t_end / dt)), 20'000'000L);
  double x1 = 0, x2 = 1;
  auto g = [&](double a, double b) { return std::abs(w0 * w0 * (a + tz * b)); };
  auto f = [&](double a, double b, double& da, double& db) {
    da = b;
    db = -w0 * w0 * a - 2 * xi * w0 * b;
  };
  double integral = 0, g_prev = g(x1, x2);
  for (long k = 0; k < steps; ++k) {
    double k1a, k1b, k2a, k2b, k3a, k3b, k4a, k4b;
    f(x1, x2, k1a, k1b);
    f(x1 + 0.5 * dt * k1a, x2 + 0.5 * dt * k1b, k2a, k2b);
    f(x1 + 0.5 * dt * k2a, x2 + 0.5 * dt * k2b, k3a, k3b);
    f(x1 + dt * k3a, x2 + dt * k3b, k4a, k4b);
    x1 += dt / 6 * (k1a + 2 * k2a + 2 * k3a + k4a);
    x2 += dt / 6 * (k1b + 2 * k2b + 2 * k3b + k4b);
    const double gk = g(x1, x2);
    integral += 0.5 * dt * (g_prev + gk);
    g_prev = gk;
  }
  // A tz > 0 adds an impulse-free direct part only through x2, already in g; the trapezoid
  // error at the kinks of |g| is O(dt^2): a 1e-3 relative margin covers it.
  return std::abs(K) * integral * 1.001;
}

JointServoOptions design_joint_servo(const axis::ModelFile& file, const ServoTuning& tuning,
                                     const JointServoLimits& lim, double Ts) {
  const double speed_limit = lim.speed, speed_margin = lim.speed_margin;
  const double current_limit = lim.current, jump_factor = lim.encoder_jump_factor;
  if (!(speed_limit > 0) || !std::isfinite(speed_limit) || !(speed_margin > 0) ||
      !(speed_margin <= 1) || !(current_limit > 0) || !std::isfinite(current_limit) ||
      !(jump_factor > 1) || !std::isfinite(jump_factor) || !(Ts > 0)) {
    throw std::invalid_argument(fmt::format(
        "joint servo design: limits out of range (speed {} rad/s > 0, speed margin {} in (0, 1], "
        "current {} > 0, encoder jump factor {} > 1, Ts {} s > 0)",
        speed_limit, speed_margin, current_limit, jump_factor, Ts));
  }
  const axis::AxisModel& m = file.model;
  const double K = m[axis::Param::K];
  double M = 0, Fv = 0;
  if (m.structure().mechanics == axis::Mechanics::first_order) {
    const double k = m[axis::Param::k], T = m[axis::Param::T];
    if (!(k > 0)) {
      throw std::invalid_argument(fmt::format(
          "joint servo design: the axis gain k = {} must be > 0 (a reversed axis is not "
          "supported)",
          k));
    }
    M = T / k;
    Fv = 1.0 / k;
  } else {
    M = m[axis::Param::M];
    Fv = m.structure().nonlinearity == axis::Nonlinearity::coulomb_viscous_asymmetric
             ? 0.5 * (m[axis::Param::Fv_pos] + m[axis::Param::Fv_neg])
             : m[axis::Param::Fv];
  }
  if (!(K > 0)) {
    throw std::invalid_argument(
        fmt::format("joint servo design: the electronic gain K = {} must "
                    "be > 0",
                    K));
  }
  axis::ControllerConfig c;
  c.type = axis::ControllerType::position_p_velocity_pi;
  c.Ts = Ts;
  const double wv = tuning.velocity_bandwidth, z = tuning.damping;
  // Velocity loop K kp e + K ki int(e) on M w' = F - Fv w:
  // M s^2 + (Fv + K kp) s + K ki = M (s^2 + 2 z wv s + wv^2).
  c.kp = tuning.kp ? *tuning.kp : (2 * z * wv * M - Fv) / K;
  c.ki = tuning.ki ? *tuning.ki : wv * wv * M / K;
  if (!(c.kp > 0)) {
    throw std::invalid_argument(fmt::format(
        "joint servo design: velocity_bandwidth {} rad/s is below what the axis' own damping "
        "gives (kp would be {:.4g}); raise it or give servo.kp",
        wv, c.kp));
  }
  c.kpos = tuning.position_gain;
  c.w_max = speed_margin * speed_limit;
  if (file.controller) {
    c.sensor = file.controller->sensor;
  } else {
    c.sensor.resolution = 2 * kPi / 200000.0;
  }

  JointServoOptions so;
  // Compensation of the identified static nonlinearity (a fraction of it).
  NonlinearityCompensation& comp = so.compensation;
  comp.gain = K;
  comp.smoothing = tuning.compensation_smoothing;
  const double f = tuning.compensation;
  using axis::Nonlinearity;
  using axis::Param;
  switch (m.structure().nonlinearity) {
    case Nonlinearity::none: break;
    case Nonlinearity::deadzone_hysteresis:
      comp.play_half = f * 0.5 * m[Param::h];
      comp.dead_pos = comp.dead_neg = f * 0.5 * m[Param::d];
      break;
    case Nonlinearity::deadzone_hysteresis_asymmetric:
      comp.play_half = f * 0.5 * m[Param::h];
      comp.dead_pos = f * m[Param::d_pos];
      comp.dead_neg = f * m[Param::d_neg];
      break;
    case Nonlinearity::coulomb_viscous:
      comp.dead_pos = comp.dead_neg = f * m[Param::Fc];
      comp.offset = f * m[Param::offset];
      break;
    case Nonlinearity::coulomb_viscous_asymmetric:
      comp.dead_pos = f * m[Param::Fc_pos];
      comp.dead_neg = f * m[Param::Fc_neg];
      comp.offset = f * m[Param::offset];
      break;
  }
  // |i| <= current_limit for every command within command_limit (current_peak_gain); the PI
  // keeps what the compensation leaves.
  so.command_limit = current_limit / current_peak_gain(m);
  if (file.controller && std::isfinite(file.controller->u_max)) {
    so.command_limit = std::min(so.command_limit, file.controller->u_max);
  }
  const double reserve =
      (comp.play_half + std::max(comp.dead_pos, comp.dead_neg) + std::abs(comp.offset)) / K;
  c.u_max = so.command_limit - reserve;
  if (!(c.u_max > 0.05 * so.command_limit)) {
    throw std::invalid_argument(fmt::format(
        "joint servo design: the current limit {} leaves a command of {:.4g} after the {:.4g} "
        "the play and dead-zone compensation needs; raise the current limit",
        current_limit, so.command_limit, reserve));
  }
  if (auto msg = c.check(); !msg.empty()) throw std::invalid_argument("joint servo: " + msg);
  so.loop = c;
  so.limits = lim.range;
  so.max_setpoint_speed = speed_margin * speed_limit;
  so.jump_threshold = std::max(jump_factor * speed_limit * Ts, 4.0 * c.sensor.resolution);
  so.velocity_feedforward = tuning.velocity_feedforward;
  so.hold_window = tuning.hold_window;
  return so;
}

std::string ClosedLoopOptions::check() const {
  if (log_every < 0) return fmt::format("log_every must be >= 0 (got {})", log_every);
  return {};
}

JointServoLimits joint_servo_limits(const Scenario& sc, const WristGeometry& safe, int j) {
  if (j < 0 || j > 2) {
    throw std::invalid_argument(fmt::format("joint_servo_limits: joint {} is not 0, 1 or 2", j));
  }
  JointServoLimits lim;
  lim.speed = sc.controller.speed_limit[j];
  lim.speed_margin = sc.limits.speed_margin;
  lim.current = sc.limits.current[j];
  lim.encoder_jump_factor = sc.controller.encoder_jump_factor;
  lim.range = range_of(safe.limits(), j);
  return lim;
}

// ---- events ------------------------------------------------------------------------------

namespace {

SafetyEvent make_event(double t, SafetyEventKind kind, int joint) {
  SafetyEvent e;
  e.time = t;
  e.kind = kind;
  e.joint = joint;
  return e;
}

}  // namespace

void SafetyEventRecorder::controller_step(double t, const ControllerOutput& out) {
  const ControllerState prev = previous_;
  if (out.state != prev) {
    if (out.state == ControllerState::holding_stale_navigation) {
      SafetyEvent e = make_event(t, SafetyEventKind::navigation_stale, -1);
      e.flags = out.flags;
      events_.push_back(e);
    } else if (prev == ControllerState::holding_stale_navigation &&
               out.state != ControllerState::stopped) {
      SafetyEvent e = make_event(t, SafetyEventKind::navigation_restored, -1);
      e.state = out.state;
      events_.push_back(e);
    }
    if (out.state == ControllerState::holding_unreachable) {
      SafetyEvent e = make_event(t, SafetyEventKind::target_unreachable, -1);
      e.target_axis = out.target_axis;
      e.blocking_joints = out.blocking_joints;
      events_.push_back(e);
    } else if (prev == ControllerState::holding_unreachable &&
               out.state == ControllerState::tracking) {
      events_.push_back(make_event(t, SafetyEventKind::target_reachable, -1));
    }
  }
  if (out.state == ControllerState::stopped && !stop_recorded_) {
    stop_recorded_ = true;
    SafetyEvent jump = make_event(t, SafetyEventKind::encoder_jump, out.jump_joint);
    jump.value = out.jump_size;
    events_.push_back(jump);
    SafetyEvent stop = make_event(t, SafetyEventKind::stopped, out.jump_joint);
    stop.value = out.jump_size;
    events_.push_back(stop);
  }
  previous_ = out.state;
}

bool SafetyEventRecorder::servo_jump(double t, int joint, double size, double allowed) {
  if (stop_recorded_) return false;
  stop_recorded_ = true;
  SafetyEvent jump = make_event(t, SafetyEventKind::encoder_jump, joint);
  jump.seen_by_servo = true;
  jump.value = size;
  jump.bound = allowed;
  events_.push_back(jump);
  SafetyEvent stop = make_event(t, SafetyEventKind::stopped, joint);
  stop.value = size;
  events_.push_back(stop);
  previous_ = ControllerState::stopped;
  return true;
}

std::string describe(const SafetyEvent& e, const Scenario& sc, const WristGeometry& safe) {
  switch (e.kind) {
    case SafetyEventKind::navigation_stale: {
      const bool jaw = (e.flags & controller_flag::jaw_unseen) != 0;
      const bool flag = (e.flags & controller_flag::flag_unseen) != 0;
      const double period =
          static_cast<int>(std::lround(sc.axis_hz / sc.controller.rate_hz)) * (1.0 / sc.axis_hz);
      return fmt::format("{} unseen for more than {} periods ({:.0f} ms); holding the joints",
                         jaw && flag ? "both markers"
                         : jaw       ? "the jaw marker"
                                     : "the flag marker",
                         sc.controller.stale_periods, sc.controller.stale_periods * period * 1e3);
    }
    case SafetyEventKind::navigation_restored:
      return "navigation fresh again; " + std::string(to_string(e.state));
    case SafetyEventKind::target_unreachable: {
      ControllerOutput out;
      out.state = ControllerState::holding_unreachable;
      out.target_axis = e.target_axis;
      out.blocking_joints = e.blocking_joints;
      return explain(out, safe);
    }
    case SafetyEventKind::target_reachable: return "the planned axis is reachable again; tracking";
    case SafetyEventKind::encoder_jump:
      if (e.seen_by_servo) {
        return fmt::format(
            "servo: {} encoder changed by {:.4f} deg in one axis sample ({:.4f} "
            "deg allowed)",
            kJointNames[std::max(e.joint, 0)], e.value / kDeg, e.bound / kDeg);
      }
      return fmt::format("controller: {} encoder changed by {:.4f} deg in one period",
                         kJointNames[std::max(e.joint, 0)], e.value / kDeg);
    case SafetyEventKind::stopped: {
      ControllerOutput out;
      out.state = ControllerState::stopped;
      out.jump_joint = e.joint;
      out.jump_size = e.value;
      return explain(out, safe);
    }
    case SafetyEventKind::current_ripple:
      return fmt::format(
          "{} current swings {:.1f} peak to peak at steady hold (bound {:g}): the "
          "axis hunts",
          kJointNames[std::max(e.joint, 0)], e.value, e.bound);
  }
  return {};
}

// ---- setup and one sample ----------------------------------------------------------------

namespace {

const Scenario& checked(const Scenario& sc) {
  if (auto msg = sc.check(); !msg.empty()) throw std::invalid_argument("scenario: " + msg);
  return sc;
}

// The axis sample of each controller period at which the controller steps: with frame-arrival
// timing the navigation latency modulo the period, rounded to samples (30 ms at 20 Hz: sample
// 30 of 50); with clock timing 0.
int controller_phase(const Scenario& sc, int ratio) {
  if (sc.controller_timing == ControllerTiming::clock) return 0;
  const double period = 1.0 / sc.controller.rate_hz;
  const double offset = std::fmod(sc.navigation.latency, period);
  return static_cast<int>(std::lround(offset * sc.axis_hz)) % ratio;
}

}  // namespace

ClosedLoop::ClosedLoop(const Scenario& scenario, const WristGeometry& g,
                       const std::array<axis::ModelFile, 3>& axes, axis::IntegratorKind integrator)
    : scenario_(checked(scenario)),
      geometry_(g),
      Ts_(1.0 / scenario.axis_hz),
      ratio_(static_cast<int>(std::lround(scenario.axis_hz / scenario.controller.rate_hz))),
      phase_(controller_phase(scenario, ratio_)),
      samples_(static_cast<long>(std::floor(scenario.duration * scenario.axis_hz + 1e-9)) + 1),
      controller_(g, scenario.controller),
      planned_jaw_(scenario.controller.image_to_jaw * scenario.controller.planned_axis) {
  const Scenario& sc = scenario_;
  const WristGeometry& safe = controller_.safe_geometry();
  // Initial joints: the scenario's, else the robot starts aligned on the target at t = 0.
  if (sc.initial_joints) {
    initial_joints_ = *sc.initial_joints;
    if (!g.limits().contains(initial_joints_)) {
      throw InputError(sc.source.empty() ? sc.name : sc.source, "key 'initial_joints_deg'",
                       "outside the joint limits");
    }
  } else {
    const Eigen::Vector3d desired0 = sc.jaw.rotation_at(0) * planned_jaw_;
    const Eigen::Vector3d v0 = (sc.arm.rotation_at(0).transpose() * desired0).normalized();
    const Theta4Choice c = choose_theta4(safe, v0, Joints{}, sc.controller.theta4);
    initial_joints_ = c.found ? c.joints : Joints{};
  }
  // Servos and plant.
  axis::SimulationOptions simopt;
  simopt.integrator = integrator;
  servos_.reserve(3);
  axes_.reserve(3);
  for (int j = 0; j < 3; ++j) {
    try {
      servo_options_[j] =
          design_joint_servo(axes[j], sc.servo, joint_servo_limits(sc, safe, j), Ts_);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(fmt::format("{}: {}", kJointNames[j], e.what()));
    }
    axes_.emplace_back(axes[j].model, simopt,
                       axis::InitialState{joint_of(initial_joints_, j), 0.0});
    servos_.emplace_back(servo_options_[j]);
  }
  // Encoders at t = 0; the loop starts holding them.
  std::array<double, 3> qm{};
  for (int j = 0; j < 3; ++j) {
    qm[j] = encoder(j, 0.0);
    servos_[j].reset(qm[j]);
  }
  controller_.reset(Joints{qm[0], qm[1], qm[2]}, 0.0);
  frames_ = navigation_frames(sc);
}

double ClosedLoop::encoder(int j, double t) const {
  double q = servo_options_[j].loop.sensor.quantize(axes_[j].position());
  for (const EncoderFault& f : scenario_.faults) {
    if (f.joint == j && t >= f.time) q += f.offset;
  }
  return q;
}

long ClosedLoop::switching_events() const {
  long n = 0;
  for (const auto& a : axes_) n += a.events();
  return n;
}

const ClosedLoopSample& ClosedLoop::step() {
  if (done()) throw std::logic_error("ClosedLoop::step: the run is over");
  const long k = next_++;
  const double t = static_cast<double>(k) * Ts_;
  ClosedLoopSample& s = sample_;
  s.index = k;
  s.t = t;
  for (int j = 0; j < 3; ++j) s.q_m[j] = encoder(j, t);
  const auto& qm = s.q_m;

  // The controller, every ratio_ samples (at phase_ in each period), on the frames that have
  // arrived.
  s.controller_step = k % ratio_ == phase_;
  s.rate_limited = false;
  if (s.controller_step) {
    NavigationInput in;
    while (next_frame_ < frames_.size() && frames_[next_frame_].arrival <= t + 1e-12) {
      const NavigationFrame& f = frames_[next_frame_++];
      if (f.flag_seen) in.flag = f.flag;
      if (f.jaw_seen) in.jaw = f.jaw;
    }
    const ControllerOutput out = controller_.step(t, in, Joints{qm[0], qm[1], qm[2]});
    servo_flags_ = 0;
    if (out.state == ControllerState::stopped) {
      for (auto& sv : servos_) sv.stop();
    } else {
      for (int j = 0; j < 3; ++j) {
        servos_[j].set_target(joint_of(out.setpoint, j), joint_of(out.setpoint_velocity, j),
                              ratio_ * Ts_);
        if (servos_[j].rate_limited()) servo_flags_ |= controller_flag::rate_limited;
        if (servos_[j].clamped()) servo_flags_ |= controller_flag::setpoint_clamped;
      }
    }
    s.controller_state = out.state;
    s.rate_limited = (servo_flags_ & controller_flag::rate_limited) != 0;
    events_.controller_step(t, out);
  }

  // The servos; the first encoder jump a servo sees stops the controller and every servo.
  s.saturated = 0;
  for (int j = 0; j < 3; ++j) {
    s.u[j] = servos_[j].step(qm[j]);
    if (servos_[j].saturated() && !servos_[j].stopped()) ++s.saturated;
  }
  for (int j = 0; j < 3; ++j) {
    if (servos_[j].jump_detected() && !events_.stop_recorded()) {
      controller_.stop(j, servos_[j].jump_size());
      for (auto& sv : servos_) sv.stop();
      s.u = {0.0, 0.0, 0.0};
      events_.servo_jump(t, j, servos_[j].jump_size(), servos_[j].options().jump_threshold);
    }
  }
  for (int j = 0; j < 3; ++j) axes_[j].set_input(s.u[j]);

  // The true state at the sample, and the error.
  s.q = Joints{axes_[0].position(), axes_[1].position(), axes_[2].position()};
  const Eigen::Vector3d actual = scenario_.arm.rotation_at(t) * drill_axis(geometry_, s.q);
  s.error = angle_between(actual, scenario_.jaw.rotation_at(t) * planned_jaw_);
  const ControllerOutput& o = controller_.last();
  s.state = o.state;
  s.flags = o.flags | servo_flags_;
  for (int j = 0; j < 3; ++j) {
    if (servos_[j].saturated() && !servos_[j].stopped()) s.flags |= controller_flag::saturated;
    s.setpoint[j] = servos_[j].target();
    s.reference[j] = servos_[j].reference();
    s.w[j] = axes_[j].velocity();
    s.i[j] = axes_[j].current();
  }

  if (next_ < samples_) {
    for (auto& a : axes_) a.advance(Ts_);
  }
  return s;
}

// ---- metrics -----------------------------------------------------------------------------

ClosedLoopMetricsRecorder::ClosedLoopMetricsRecorder(const Scenario& sc, long samples,
                                                     const Joints& q0)
    : scenario_(sc), samples_(samples) {
  error_.reserve(static_cast<std::size_t>(samples));
  for (int j = 0; j < 3; ++j) m_.joint_min[j] = m_.joint_max[j] = joint_of(q0, j);
  // Quiet windows (steady hold): the run less [0, quiet_after) and less every disturbance from
  // its start to quiet_after past its end; as sample-index ranges [first, last].
  const long n = samples;
  std::vector<std::pair<double, double>> busy{{0.0, sc.quiet_after}};
  for (const Disturbance& d : disturbances_of(sc)) {
    busy.emplace_back(d.start, d.end + sc.quiet_after);
  }
  std::sort(busy.begin(), busy.end());
  double from = 0.0;
  const auto add_window = [&](double a, double b) {
    const long i0 = static_cast<long>(std::ceil(a * sc.axis_hz - 1e-9));
    const long i1 = std::min(n - 1, static_cast<long>(std::ceil(b * sc.axis_hz - 1e-9)) - 1);
    if (i1 > i0) quiet_.emplace_back(i0, i1);
  };
  for (const auto& [a, b] : busy) {
    if (a > from) add_window(from, a);
    from = std::max(from, b);
  }
  if (sc.duration > from) add_window(from, sc.duration + 1.0 / sc.axis_hz);
}

void ClosedLoopMetricsRecorder::add(const ClosedLoopSample& s) {
  ClosedLoopMetrics& M = m_;
  const long k = static_cast<long>(error_.size());
  if (s.controller_step) {
    ++M.controller_steps;
    if (s.rate_limited) ++M.rate_limited_steps;
    if (s.controller_state == ControllerState::holding_stale_navigation) ++M.stale_steps;
    if (s.controller_state == ControllerState::holding_unreachable) ++M.unreachable_steps;
  }
  M.saturated_samples += s.saturated;
  error_.push_back(s.error);
  while (quiet_index_ < quiet_.size() && k > quiet_[quiet_index_].second) {
    quiet_index_++;
    in_quiet_ = false;
  }
  if (quiet_index_ < quiet_.size() && k >= quiet_[quiet_index_].first) {
    for (int j = 0; j < 3; ++j) {
      const double i = s.i[j];
      if (!in_quiet_) {
        quiet_min_[j] = quiet_max_[j] = i;
      } else {
        quiet_min_[j] = std::min(quiet_min_[j], i);
        quiet_max_[j] = std::max(quiet_max_[j], i);
      }
      M.current_ripple[j] = std::max(M.current_ripple[j], quiet_max_[j] - quiet_min_[j]);
    }
    in_quiet_ = true;
    M.quiet_max_error = std::max(M.quiet_max_error, s.error);
    M.quiet_seconds += 1.0 / scenario_.axis_hz;
  }
  for (int j = 0; j < 3; ++j) {
    const double qj = joint_of(s.q, j);
    M.joint_min[j] = std::min(M.joint_min[j], qj);
    M.joint_max[j] = std::max(M.joint_max[j], qj);
    M.peak_speed[j] = std::max(M.peak_speed[j], std::abs(s.w[j]));
    M.peak_current[j] = std::max(M.peak_current[j], std::abs(s.i[j]));
    M.peak_command[j] = std::max(M.peak_command[j], std::abs(s.u[j]));
  }
}

namespace {

/// For each disturbance of the scenario: the largest error from its start until the next one
/// starts (or the run ends), and the time from its end until the error is within the settling
/// threshold and stays there. error[k]: the error at sample k.
std::vector<DisturbanceMetric> recovery_after_disturbances(const Scenario& sc,
                                                           const std::vector<double>& error) {
  const long n = static_cast<long>(error.size());
  const double Ts = 1.0 / sc.axis_hz;
  std::vector<DisturbanceMetric> out;
  const auto index_at = [&](double t) {
    return std::clamp<long>(static_cast<long>(std::ceil(t * sc.axis_hz - 1e-9)), 0, n - 1);
  };
  const std::vector<Disturbance> dist = disturbances_of(sc);
  for (const Disturbance& d : dist) {
    DisturbanceMetric m;
    m.kind = d.kind;
    m.index = d.index;
    m.start = d.start;
    m.end = d.end;
    double window_end = sc.duration;
    for (const Disturbance& o : dist) {
      if (o.start > d.end) window_end = std::min(window_end, o.start);
    }
    const long i0 = index_at(d.start), i_end = index_at(d.end), i1 = index_at(window_end);
    for (long i = i0; i <= i1; ++i) m.max_error = std::max(m.max_error, error[std::size_t(i)]);
    long last_above = -1;
    for (long i = i_end; i <= i1; ++i) {
      if (error[std::size_t(i)] > sc.settle_threshold) last_above = i;
    }
    if (last_above < 0) {
      m.time_to_within = 0.0;
    } else if (last_above < i1) {
      m.time_to_within = static_cast<double>(last_above + 1) * Ts - d.end;
    }
    out.push_back(m);
  }
  return out;
}

}  // namespace

ClosedLoopMetrics ClosedLoopMetricsRecorder::finish(const JointLimits& limits,
                                                    ControllerState final_state,
                                                    long switching_events,
                                                    std::vector<SafetyEvent> events) const {
  const Scenario& sc = scenario_;
  const long n = samples_;
  if (static_cast<long>(error_.size()) != n) {
    throw std::logic_error(
        fmt::format("ClosedLoopMetricsRecorder::finish: {} of {} samples added", error_.size(), n));
  }
  const double Ts = 1.0 / sc.axis_hz;
  ClosedLoopMetrics M = m_;
  double sum2 = 0;
  for (double e : error_) {
    sum2 += e * e;
    M.max_error = std::max(M.max_error, e);
  }
  M.rms_error = std::sqrt(sum2 / static_cast<double>(n));
  M.final_error = error_.back();
  M.final_state = final_state;
  M.switching_events = switching_events;
  for (int j = 0; j < 3; ++j) {
    const JointRange& r = range_of(limits, j);
    if (M.joint_min[j] < r.lower || M.joint_max[j] > r.upper) M.joint_limits_respected = false;
    if (M.peak_speed[j] > sc.controller.speed_limit[j]) M.speed_limits_respected = false;
    if (M.peak_current[j] > sc.limits.current[j]) M.current_limits_respected = false;
  }
  M.events = std::move(events);
  for (int j = 0; j < 3; ++j) {
    if (M.current_ripple[j] > sc.ripple_limit) {
      M.ripple_within_limit = false;
      // Dated at the first quiet window's start.
      const double t = quiet_.empty() ? 0.0 : static_cast<double>(quiet_.front().first) * Ts;
      SafetyEvent e = make_event(t, SafetyEventKind::current_ripple, j);
      e.value = M.current_ripple[j];
      e.bound = sc.ripple_limit;
      M.events.push_back(e);
    }
  }
  // In time order (the ripple flags are found after the run).
  std::stable_sort(M.events.begin(), M.events.end(),
                   [](const SafetyEvent& a, const SafetyEvent& b) { return a.time < b.time; });
  M.disturbances = recovery_after_disturbances(sc, error_);
  return M;
}

// ---- time log ----------------------------------------------------------------------------

void append_log(ClosedLoopLog& L, const ClosedLoopSample& s) {
  L.t.push_back(s.t);
  L.error.push_back(s.error);
  L.state.push_back(static_cast<std::uint8_t>(s.state));
  L.flags.push_back(s.flags);
  for (int j = 0; j < 3; ++j) {
    L.setpoint[j].push_back(s.setpoint[j]);
    L.reference[j].push_back(s.reference[j]);
    L.q[j].push_back(joint_of(s.q, j));
    L.q_m[j].push_back(s.q_m[j]);
    L.w[j].push_back(s.w[j]);
    L.i[j].push_back(s.i[j]);
    L.u[j].push_back(s.u[j]);
  }
}

namespace {

void reserve_log(ClosedLoopLog& L, long samples, int log_every) {
  const std::size_t rows = static_cast<std::size_t>(samples / log_every + 1);
  // 24 doubles, a byte and a word per row, and about 400 bytes of CSV text when written.
  axisid::check_allocation(static_cast<double>(rows), 24 * 8 + 5 + 400,
                           "the scenario's duration x axis_hz (a time log row per axis step)",
                           "the time log of --out/--report");
  L.t.reserve(rows);
  L.error.reserve(rows);
  L.state.reserve(rows);
  L.flags.reserve(rows);
  for (auto* col : {&L.setpoint, &L.reference, &L.q, &L.q_m, &L.w, &L.i, &L.u}) {
    for (auto& v : *col) v.reserve(rows);
  }
}

}  // namespace

// ---- the run -----------------------------------------------------------------------------

ClosedLoopResult run_closed_loop(const Scenario& sc, const WristGeometry& g,
                                 const std::array<axis::ModelFile, 3>& axes,
                                 const ClosedLoopOptions& opt) {
  if (auto msg = sc.check(); !msg.empty()) throw std::invalid_argument("scenario: " + msg);
  if (auto msg = opt.check(); !msg.empty()) throw std::invalid_argument(msg);
  ClosedLoop loop(sc, g, axes, opt.integrator);
  ClosedLoopResult res;
  res.initial_joints = loop.initial_joints();
  res.servos = loop.servo_options();
  if (opt.log_every > 0) reserve_log(res.log, loop.samples(), opt.log_every);
  ClosedLoopMetricsRecorder metrics(sc, loop.samples(), loop.initial_joints());
  while (!loop.done()) {
    const ClosedLoopSample& s = loop.step();
    metrics.add(s);
    if (opt.log_every > 0 && s.index % opt.log_every == 0) append_log(res.log, s);
  }
  res.metrics = metrics.finish(g.limits(), loop.controller().last().state, loop.switching_events(),
                               loop.event_recorder().events());
  for (SafetyEvent& e : res.metrics.events) e.detail = describe(e, sc, loop.safe_geometry());
  return res;
}

std::string format_log_csv(const ClosedLoopResult& r, const Scenario& sc) {
  const ClosedLoopLog& L = r.log;
  std::string s;
  s += fmt::format("# scenario: {}\n", sc.name);
  s += "# units: t s, error_deg deg, sp/ref/q/qm deg, w rad/s, i and u axis current units\n";
  s += fmt::format("# rates: controller {} Hz, axis {} Hz\n", sc.controller.rate_hz, sc.axis_hz);
  s += "# state: 0 waiting_for_navigation, 1 tracking, 2 holding_stale_navigation, "
       "3 holding_unreachable, 4 stopped\n";
  s += "# flags: 1 nav_stale, 2 target_unreachable, 4 encoder_jump, 8 stopped, "
       "16 setpoint_clamped, 32 flag_unseen, 64 jaw_unseen, 128 rate_limited, 256 saturated\n";
  s += "t,error_deg,state,flags,nav_stale,unreachable,stopped";
  for (const char* p : {"sp", "ref", "q", "qm", "w", "i", "u"}) {
    for (int j = 4; j <= 6; ++j) s += fmt::format(",{}{}", p, j);
  }
  s += "\n";
  s.reserve(s.size() + L.size() * 300);
  for (std::size_t k = 0; k < L.size(); ++k) {
    const std::uint32_t f = L.flags[k];
    s += fmt::format("{:.6f},{:.6f},{},{},{},{},{}", L.t[k], L.error[k] / kDeg, int(L.state[k]), f,
                     (f & controller_flag::nav_stale) ? 1 : 0,
                     (f & controller_flag::target_unreachable) ? 1 : 0,
                     (f & controller_flag::stopped) ? 1 : 0);
    for (const auto* col : {&L.setpoint, &L.reference, &L.q, &L.q_m}) {
      for (int j = 0; j < 3; ++j) s += fmt::format(",{:.6f}", (*col)[j][k] / kDeg);
    }
    for (const auto* col : {&L.w, &L.i, &L.u}) {
      for (int j = 0; j < 3; ++j) s += fmt::format(",{:.6g}", (*col)[j][k]);
    }
    s += "\n";
  }
  return s;
}

}  // namespace axisid::wrist

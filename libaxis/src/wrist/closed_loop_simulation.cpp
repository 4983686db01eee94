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

double joint_of(const Joints& q, int j) {
  return j == 0 ? q.theta4 : j == 1 ? q.theta5 : q.theta6;
}
const JointRange& range_of(const JointLimits& l, int j) {
  return j == 0 ? l.theta4 : j == 1 ? l.theta5 : l.theta6;
}

/// Angle between two unit vectors, accurate near 0 and pi.
double angle_between(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

/// One camera frame as the controller will receive it.
struct NavFrame {
  double arrival = 0.0;
  bool flag_seen = false, jaw_seen = false;
  MarkerMeasurement flag, jaw;
};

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

std::vector<NavFrame> navigation_frames(const Scenario& sc) {
  const NavigationQuality& nav = sc.navigation;
  std::mt19937_64 rng(sc.seed);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  std::vector<NavFrame> frames;
  const long count = static_cast<long>(std::floor(sc.duration * nav.rate_hz + 1e-9)) + 1;
  frames.reserve(static_cast<std::size_t>(count));
  for (long k = 0; k < count; ++k) {
    const double c = static_cast<double>(k) / nav.rate_hz;
    NavFrame f;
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

struct Disturbance {
  DisturbanceKind kind;
  int index;
  double start, end;
};

std::vector<Disturbance> disturbances_of(const Scenario& sc) {
  std::vector<Disturbance> d;
  for (std::size_t i = 0; i < sc.arm.segments.size(); ++i) {
    d.push_back({DisturbanceKind::arm_motion, int(i), sc.arm.segments[i].start, sc.arm.segments[i].end()});
  }
  for (std::size_t i = 0; i < sc.jaw.segments.size(); ++i) {
    d.push_back({DisturbanceKind::jaw_motion, int(i), sc.jaw.segments[i].start, sc.jaw.segments[i].end()});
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
          "supported)", k));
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
    throw std::invalid_argument(fmt::format("joint servo design: the electronic gain K = {} must "
                                            "be > 0", K));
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
        "gives (kp would be {:.4g}); raise it or give servo.kp", wv, c.kp));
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
        "the play and dead-zone compensation needs; raise the current limit", current_limit,
        so.command_limit, reserve));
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

ClosedLoopResult run_closed_loop(const Scenario& sc, const WristGeometry& g,
                                 const std::array<axis::ModelFile, 3>& axes,
                                 const ClosedLoopOptions& opt) {
  if (auto msg = sc.check(); !msg.empty()) throw std::invalid_argument("scenario: " + msg);
  if (auto msg = opt.check(); !msg.empty()) throw std::invalid_argument(msg);
  const double Ts = 1.0 / sc.axis_hz;
  const int ratio = static_cast<int>(std::lround(sc.axis_hz / sc.controller_hz));
  const double period = ratio * Ts;
  const long n = static_cast<long>(std::floor(sc.duration * sc.axis_hz + 1e-9)) + 1;

  OrientationControllerOptions copt;
  copt.rate_hz = sc.controller_hz;
  copt.planned_axis = sc.planned_axis;
  copt.image_to_jaw = sc.image_to_jaw;
  copt.theta4.strategy = sc.theta4_strategy;
  copt.joint_margin = sc.limits.joint_margin;
  copt.speed_limit = sc.limits.speed;
  copt.encoder_jump_factor = sc.limits.encoder_jump_factor;
  copt.stale_periods = sc.limits.stale_periods;
  copt.prediction.enabled = sc.prediction.enabled;
  copt.prediction.filter.measurement_noise =
      sc.prediction.measurement_noise ? *sc.prediction.measurement_noise
                                      : std::max(sc.navigation.rotation_noise, 0.002 * kDeg);
  copt.prediction.filter.acceleration_noise = sc.prediction.acceleration_noise;
  copt.prediction.lead = sc.prediction.lead;
  copt.prediction.speed_fraction = sc.limits.speed_margin;
  OrientationController ctl(g, copt);
  const WristGeometry& safe = ctl.safe_geometry();

  const Eigen::Vector3d planned_jaw = sc.image_to_jaw * sc.planned_axis;
  auto desired = [&](double t) -> Eigen::Vector3d { return sc.jaw.rotation_at(t) * planned_jaw; };

  ClosedLoopResult res;
  Joints q0;
  if (sc.initial_joints) {
    q0 = *sc.initial_joints;
    if (!g.limits().contains(q0)) {
      throw InputError(sc.source.empty() ? sc.name : sc.source, "key 'initial_joints_deg'",
                       "outside the joint limits");
    }
  } else {
    const Eigen::Vector3d v0 = (sc.arm.rotation_at(0).transpose() * desired(0)).normalized();
    const Theta4Choice c = choose_theta4(safe, v0, Joints{}, copt.theta4);
    q0 = c.found ? c.joints : Joints{};
  }
  res.initial_joints = q0;

  axis::SimulationOptions simopt;
  simopt.integrator = opt.integrator;
  std::vector<axis::AxisSimulator> sims;
  std::vector<JointServo> servos;
  sims.reserve(3);
  servos.reserve(3);
  for (int j = 0; j < 3; ++j) {
    JointServoLimits lim;
    lim.speed = sc.limits.speed[j];
    lim.speed_margin = sc.limits.speed_margin;
    lim.current = sc.limits.current[j];
    lim.encoder_jump_factor = sc.limits.encoder_jump_factor;
    lim.range = range_of(safe.limits(), j);
    res.servos[j] = design_joint_servo(axes[j], sc.servo, lim, Ts);
    sims.emplace_back(axes[j].model, simopt, axis::InitialState{joint_of(q0, j), 0.0});
    const JointServoOptions& so = res.servos[j];
    servos.emplace_back(so);
  }

  auto encoder = [&](int j, double t) {
    double q = res.servos[j].loop.sensor.quantize(sims[j].position());
    for (const EncoderFault& f : sc.faults) {
      if (f.joint == j && t >= f.time) q += f.offset;
    }
    return q;
  };
  std::array<double, 3> qm{};
  for (int j = 0; j < 3; ++j) {
    qm[j] = encoder(j, 0.0);
    servos[j].reset(qm[j]);
  }
  ctl.reset(Joints{qm[0], qm[1], qm[2]}, 0.0);

  const std::vector<NavFrame> frames = navigation_frames(sc);
  std::size_t next_frame = 0;

  ClosedLoopMetrics& M = res.metrics;
  ClosedLoopLog& L = res.log;
  if (opt.log_every > 0) {
    const std::size_t rows = static_cast<std::size_t>(n / opt.log_every + 1);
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
  std::vector<double> error(static_cast<std::size_t>(n));
  for (int j = 0; j < 3; ++j) M.joint_min[j] = M.joint_max[j] = joint_of(q0, j);

  // Quiet windows (steady hold): the run less [0, quiet_after) and less every disturbance from
  // its start to quiet_after past its end; as sample-index ranges [first, last].
  std::vector<std::pair<long, long>> quiet;
  {
    std::vector<std::pair<double, double>> busy{{0.0, sc.quiet_after}};
    for (const Disturbance& d : disturbances_of(sc)) {
      busy.emplace_back(d.start, d.end + sc.quiet_after);
    }
    std::sort(busy.begin(), busy.end());
    double from = 0.0;
    const auto add = [&](double a, double b) {
      const long i0 = static_cast<long>(std::ceil(a * sc.axis_hz - 1e-9));
      const long i1 = std::min(n - 1, static_cast<long>(std::ceil(b * sc.axis_hz - 1e-9)) - 1);
      if (i1 > i0) quiet.emplace_back(i0, i1);
    };
    for (const auto& [a, b] : busy) {
      if (a > from) add(from, a);
      from = std::max(from, b);
    }
    if (sc.duration > from) add(from, sc.duration + 1.0 / sc.axis_hz);
  }
  std::size_t quiet_index = 0;
  std::array<double, 3> qmin{}, qmax{};
  bool in_quiet = false;

  ControllerState prev_state = ControllerState::waiting_for_navigation;
  bool stop_reported = false;
  std::uint32_t servo_flags = 0;

  for (long k = 0; k < n; ++k) {
    const double t = static_cast<double>(k) * Ts;
    for (int j = 0; j < 3; ++j) qm[j] = encoder(j, t);

    if (k % ratio == 0) {
      NavigationInput in;
      while (next_frame < frames.size() && frames[next_frame].arrival <= t + 1e-12) {
        const NavFrame& f = frames[next_frame++];
        if (f.flag_seen) in.flag = f.flag;
        if (f.jaw_seen) in.jaw = f.jaw;
      }
      const ControllerOutput out = ctl.step(t, in, Joints{qm[0], qm[1], qm[2]});
      ++M.controller_steps;
      servo_flags = 0;
      if (out.state == ControllerState::stopped) {
        for (auto& s : servos) s.stop();
      } else {
        for (int j = 0; j < 3; ++j) {
          servos[j].set_target(joint_of(out.setpoint, j), joint_of(out.setpoint_velocity, j),
                               period);
          if (servos[j].rate_limited()) servo_flags |= controller_flag::rate_limited;
          if (servos[j].clamped()) servo_flags |= controller_flag::setpoint_clamped;
        }
      }
      if (servo_flags & controller_flag::rate_limited) ++M.rate_limited_steps;
      if (out.state == ControllerState::holding_stale_navigation) ++M.stale_steps;
      if (out.state == ControllerState::holding_unreachable) ++M.unreachable_steps;
      // Safety events on state transitions.
      if (out.state != prev_state) {
        if (out.state == ControllerState::holding_stale_navigation) {
          M.events.push_back({t, SafetyEventKind::navigation_stale, -1,
                              fmt::format("{} unseen for more than {} periods ({:.0f} ms); "
                                          "holding the joints",
                                          (out.flags & controller_flag::jaw_unseen) &&
                                                  (out.flags & controller_flag::flag_unseen)
                                              ? "both markers"
                                          : (out.flags & controller_flag::jaw_unseen)
                                              ? "the jaw marker"
                                              : "the flag marker",
                                          sc.limits.stale_periods,
                                          sc.limits.stale_periods * period * 1e3)});
        } else if (prev_state == ControllerState::holding_stale_navigation &&
                   out.state != ControllerState::stopped) {
          M.events.push_back({t, SafetyEventKind::navigation_restored, -1,
                              "navigation fresh again; " + std::string(to_string(out.state))});
        }
        if (out.state == ControllerState::holding_unreachable) {
          M.events.push_back({t, SafetyEventKind::target_unreachable, -1, explain(out, safe)});
        } else if (prev_state == ControllerState::holding_unreachable &&
                   out.state == ControllerState::tracking) {
          M.events.push_back({t, SafetyEventKind::target_reachable, -1,
                              "the planned axis is reachable again; tracking"});
        }
      }
      if (out.state == ControllerState::stopped && !stop_reported) {
        stop_reported = true;
        M.events.push_back({t, SafetyEventKind::encoder_jump, out.jump_joint,
                            fmt::format("controller: {} encoder changed by {:.4f} deg in one "
                                        "period", kJointNames[std::max(out.jump_joint, 0)],
                                        out.jump_size / kDeg)});
        M.events.push_back({t, SafetyEventKind::stopped, out.jump_joint, explain(out, safe)});
      }
      prev_state = out.state;
    }

    std::array<double, 3> u{};
    for (int j = 0; j < 3; ++j) {
      u[j] = servos[j].step(qm[j]);
      if (servos[j].saturated() && !servos[j].stopped()) ++M.saturated_samples;
    }
    for (int j = 0; j < 3; ++j) {
      if (servos[j].jump_detected() && !stop_reported) {
        stop_reported = true;
        ctl.stop(j, servos[j].jump_size());
        for (auto& s : servos) s.stop();
        u = {0.0, 0.0, 0.0};
        M.events.push_back({t, SafetyEventKind::encoder_jump, j,
                            fmt::format("servo: {} encoder changed by {:.4f} deg in one axis "
                                        "sample ({:.4f} deg allowed)", kJointNames[j],
                                        servos[j].jump_size() / kDeg,
                                        servos[j].options().jump_threshold / kDeg)});
        M.events.push_back({t, SafetyEventKind::stopped, j, explain(ctl.last(), safe)});
        prev_state = ControllerState::stopped;
      }
    }
    for (int j = 0; j < 3; ++j) sims[j].set_input(u[j]);

    const Joints q{sims[0].position(), sims[1].position(), sims[2].position()};
    const Eigen::Vector3d actual = sc.arm.rotation_at(t) * drill_axis(g, q);
    const double e = angle_between(actual, desired(t));
    error[static_cast<std::size_t>(k)] = e;
    while (quiet_index < quiet.size() && k > quiet[quiet_index].second) {
      quiet_index++;
      in_quiet = false;
    }
    if (quiet_index < quiet.size() && k >= quiet[quiet_index].first) {
      for (int j = 0; j < 3; ++j) {
        const double i = sims[j].current();
        if (!in_quiet) {
          qmin[j] = qmax[j] = i;
        } else {
          qmin[j] = std::min(qmin[j], i);
          qmax[j] = std::max(qmax[j], i);
        }
        M.current_ripple[j] = std::max(M.current_ripple[j], qmax[j] - qmin[j]);
      }
      in_quiet = true;
      M.quiet_max_error = std::max(M.quiet_max_error, e);
      M.quiet_seconds += Ts;
    }
    for (int j = 0; j < 3; ++j) {
      const double qj = joint_of(q, j);
      M.joint_min[j] = std::min(M.joint_min[j], qj);
      M.joint_max[j] = std::max(M.joint_max[j], qj);
      M.peak_speed[j] = std::max(M.peak_speed[j], std::abs(sims[j].velocity()));
      M.peak_current[j] = std::max(M.peak_current[j], std::abs(sims[j].current()));
      M.peak_command[j] = std::max(M.peak_command[j], std::abs(u[j]));
    }
    if (opt.log_every > 0 && k % opt.log_every == 0) {
      L.t.push_back(t);
      L.error.push_back(e);
      const ControllerOutput& o = ctl.last();
      L.state.push_back(static_cast<std::uint8_t>(o.state));
      std::uint32_t fl = o.flags | servo_flags;
      for (const auto& s : servos) {
        if (s.saturated() && !s.stopped()) fl |= controller_flag::saturated;
      }
      L.flags.push_back(fl);
      for (int j = 0; j < 3; ++j) {
        L.setpoint[j].push_back(servos[j].target());
        L.reference[j].push_back(servos[j].reference());
        L.q[j].push_back(joint_of(q, j));
        L.q_m[j].push_back(qm[j]);
        L.w[j].push_back(sims[j].velocity());
        L.i[j].push_back(sims[j].current());
        L.u[j].push_back(u[j]);
      }
    }
    if (k + 1 < n) {
      for (auto& s : sims) s.advance(Ts);
    }
  }

  // ---- metrics ----
  double sum2 = 0;
  for (double e : error) {
    sum2 += e * e;
    M.max_error = std::max(M.max_error, e);
  }
  M.rms_error = std::sqrt(sum2 / static_cast<double>(n));
  M.final_error = error.back();
  M.final_state = ctl.last().state;
  for (auto& s : sims) M.switching_events += s.events();
  for (int j = 0; j < 3; ++j) {
    const JointRange& r = range_of(g.limits(), j);
    if (M.joint_min[j] < r.lower || M.joint_max[j] > r.upper) M.joint_limits_respected = false;
    if (M.peak_speed[j] > sc.limits.speed[j]) M.speed_limits_respected = false;
    if (M.peak_current[j] > sc.limits.current[j]) M.current_limits_respected = false;
  }
  for (int j = 0; j < 3; ++j) {
    if (M.current_ripple[j] > sc.ripple_limit) {
      M.ripple_within_limit = false;
      M.events.push_back(
          {quiet.empty() ? 0.0 : static_cast<double>(quiet.front().first) * Ts,
           SafetyEventKind::current_ripple, j,
           fmt::format("{} current swings {:.1f} peak to peak at steady hold (bound {:g}): the "
                       "axis hunts", kJointNames[j], M.current_ripple[j], sc.ripple_limit)});
    }
  }
  // In time order (the ripple flags are found after the run).
  std::stable_sort(M.events.begin(), M.events.end(),
                   [](const SafetyEvent& a, const SafetyEvent& b) { return a.time < b.time; });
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
    M.disturbances.push_back(m);
  }
  return res;
}

std::string format_log_csv(const ClosedLoopResult& r, const Scenario& sc) {
  const ClosedLoopLog& L = r.log;
  std::string s;
  s += fmt::format("# scenario: {}\n", sc.name);
  s += "# units: t s, error_deg deg, sp/ref/q/qm deg, w rad/s, i and u axis current units\n";
  s += fmt::format("# rates: controller {} Hz, axis {} Hz\n", sc.controller_hz, sc.axis_hz);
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
    s += fmt::format("{:.6f},{:.6f},{},{},{},{},{}", L.t[k], L.error[k] / kDeg, int(L.state[k]),
                     f, (f & controller_flag::nav_stale) ? 1 : 0,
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

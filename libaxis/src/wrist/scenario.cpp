#include "axisid/wrist/scenario.hpp"

#include <nlohmann/json.hpp>

#include <fmt/format.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <initializer_list>
#include <limits>
#include <numbers>
#include <set>

#include "axisid/axis/errors.hpp"
#include "axisid/axis/file_io.hpp"
#include "json_input.hpp"

namespace axisid::wrist {

namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180.0;

using nlohmann::json;

/// Longest time accepted anywhere in a scenario (duration, starts, segment and dropout
/// durations, latency, fault times), s: keeps every sample index within range of the
/// simulator's integers and a run within reach (an hour at 100 kHz is 3.6e8 axis samples).
constexpr double kMaxSeconds = 3600.0;
constexpr double kMaxAxisHz = 100000.0;
constexpr double kMaxCameraHz = 1000.0;
constexpr double kMaxRatio = 100000.0;  // axis samples per controller period
constexpr int kMaxStalePeriods = 1000000;
/// The prediction's measurement noise when the file gives none: the navigation's rotation
/// noise, at least this (noise-free navigation must leave the filters well-posed), rad.
constexpr double kMinMeasurementNoise = 0.002 * kDeg;

/// Reads one JSON object of the scenario, remembering its key path for messages and refusing
/// keys nobody asked for.
class Reader {
 public:
  Reader(const json& j, std::string path, const std::string& source)
      : j_(j), path_(std::move(path)), source_(source) {
    if (!j_.is_object()) fail("", "must be a JSON object, got " + json_input::describe(j_));
  }

  [[noreturn]] void fail(const std::string& key, const std::string& problem) const {
    const std::string where = key.empty() ? path_ : join(key);
    throw InputError(source_, where.empty() ? "" : "key '" + where + "'", problem);
  }
  std::string join(const std::string& key) const { return path_.empty() ? key : path_ + "." + key; }

  bool has(const std::string& key) {
    allowed_.insert(key);
    return j_.contains(key);
  }
  const json& at(const std::string& key) {
    allowed_.insert(key);
    if (!j_.contains(key)) fail(key, "is required");
    return j_.at(key);
  }
  double number(const std::string& key, const json& v) const {
    if (!v.is_number()) fail(key, "must be a number, got " + json_input::describe(v));
    const double x = v.get<double>();
    if (!std::isfinite(x)) fail(key, "must be finite");
    return x;
  }
  double number(const std::string& key) { return number(key, at(key)); }
  double number_or(const std::string& key, double fallback) {
    return has(key) ? number(key) : fallback;
  }
  /// A number in (0, max], or `fallback` when absent.
  double positive_or(const std::string& key, double fallback,
                     double max = std::numeric_limits<double>::infinity(), const char* unit = "") {
    const double v = number_or(key, fallback);
    if (!(v > 0)) fail(key, fmt::format("must be > 0, got {}", v));
    if (!(v <= max)) fail(key, fmt::format("must be <= {}{}, got {}", max, unit, v));
    return v;
  }
  /// A number in [0, max], or `fallback` when absent.
  double nonnegative_or(const std::string& key, double fallback,
                        double max = std::numeric_limits<double>::infinity(),
                        const char* unit = "") {
    const double v = number_or(key, fallback);
    if (!(v >= 0)) fail(key, fmt::format("must be >= 0, got {}", v));
    if (!(v <= max)) fail(key, fmt::format("must be <= {}{}, got {}", max, unit, v));
    return v;
  }
  /// A time or duration in s: (0, kMaxSeconds] or [0, kMaxSeconds].
  double seconds_or(const std::string& key, double fallback, bool zero_allowed) {
    return zero_allowed ? nonnegative_or(key, fallback, kMaxSeconds, " s")
                        : positive_or(key, fallback, kMaxSeconds, " s");
  }
  std::string string_or(const std::string& key, const std::string& fallback) {
    if (!has(key)) return fallback;
    return string(key);
  }
  std::string string(const std::string& key) {
    const json& v = at(key);
    if (!v.is_string()) fail(key, "must be a string, got " + json_input::describe(v));
    return v.get<std::string>();
  }
  bool bool_or(const std::string& key, bool fallback) {
    if (!has(key)) return fallback;
    const json& v = j_.at(key);
    if (!v.is_boolean()) fail(key, "must be true or false, got " + json_input::describe(v));
    return v.get<bool>();
  }
  Eigen::Vector3d vector3(const std::string& key) {
    const json& v = at(key);
    if (!v.is_array() || v.size() != 3) {
      fail(key, "must be an array of 3 numbers, got " + json_input::describe(v) +
                    (v.is_array() ? fmt::format(" of {}", v.size()) : ""));
    }
    Eigen::Vector3d out;
    for (int k = 0; k < 3; ++k) {
      out(k) = number(fmt::format("{}[{}]", key, k), v[static_cast<std::size_t>(k)]);
    }
    return out;
  }
  /// A direction: any non-zero vector (longer than 1e-9), returned normalised. Scaled by its
  /// largest component first, so that huge or tiny components neither overflow nor underflow.
  Eigen::Vector3d unit_vector3(const std::string& key) {
    const Eigen::Vector3d v = vector3(key);
    const double m = v.cwiseAbs().maxCoeff();
    const Eigen::Vector3d u = m > 0 ? Eigen::Vector3d(v / m) : v;
    const double n = u.norm();
    if (!(m > 0) || !(m * n > 1e-9)) fail(key, "must be a non-zero vector (length > 1e-9)");
    return u / n;
  }
  /// A number or an array of three numbers (one per joint), each > 0.
  std::array<double, 3> per_joint_positive(const std::string& key, std::array<double, 3> fallback,
                                           double scale) {
    if (!has(key)) return fallback;
    const json& v = j_.at(key);
    std::array<double, 3> out{};
    if (v.is_number()) {
      out.fill(number(key, v) * scale);
    } else if (v.is_array() && v.size() == 3) {
      for (int k = 0; k < 3; ++k) {
        out[k] = number(fmt::format("{}[{}]", key, k), v[static_cast<std::size_t>(k)]) * scale;
      }
    } else {
      fail(key, "must be a number or an array of 3 numbers (theta4, theta5, theta6), got " +
                    json_input::describe(v) +
                    (v.is_array() ? fmt::format(" of {}", v.size()) : ""));
    }
    for (double x : out) {
      if (!(x > 0)) fail(key, "every value must be > 0");
    }
    return out;
  }
  Reader object(const std::string& key) { return Reader(at(key), join(key), source_); }
  const json& array(const std::string& key) {
    const json& v = at(key);
    if (!v.is_array()) fail(key, "must be an array, got " + json_input::describe(v));
    return v;
  }
  /// Call last: refuses keys not read.
  void finish() const {
    for (auto it = j_.begin(); it != j_.end(); ++it) {
      if (!allowed_.count(it.key())) {
        std::string valid;
        for (const auto& k : allowed_) valid += (valid.empty() ? "" : ", ") + k;
        fail(json_input::printable(it.key()), "unknown key (valid here: " + valid + ")");
      }
    }
  }
  const std::string& path() const { return path_; }
  const std::string& source() const { return source_; }

 private:
  const json& j_;
  std::string path_;
  const std::string& source_;
  std::set<std::string> allowed_;
};

MotionProfile parse_profile(Reader& r, const std::string& key) {
  const std::string s = r.string_or(key, "ramp");
  if (const auto p = find_enum<MotionProfile>(s)) return *p;
  r.fail(key, unknown_enum_message<MotionProfile>(json_input::printable(s)));
}

Eigen::Matrix3d read_rpy(Reader& r, const std::string& key) {
  if (!r.has(key)) return Eigen::Matrix3d::Identity();
  const Eigen::Vector3d v = r.vector3(key) * kDeg;
  return rpy_rotation(v.x(), v.y(), v.z());
}

MarkerMotion read_motion(Reader& parent, const std::string& key) {
  MarkerMotion m;
  if (!parent.has(key)) return m;
  Reader r = parent.object(key);
  m.initial_rotation = read_rpy(r, "rpy_deg");
  if (r.has("position_mm")) m.position_mm = r.vector3("position_mm");
  if (r.has("motions")) {
    const json& a = r.array("motions");
    for (std::size_t i = 0; i < a.size(); ++i) {
      Reader s(a[i], r.join(fmt::format("motions[{}]", i)), r.source());
      RotationSegment seg;
      seg.start = s.seconds_or("start", 0.0, true);
      seg.duration = s.seconds_or("duration", 1.0, false);
      seg.axis = s.unit_vector3("axis");
      seg.angle = s.number("angle_deg") * kDeg;
      seg.profile = parse_profile(s, "profile");
      seg.frequency_hz = s.positive_or("frequency_hz", 1.0);
      s.finish();
      m.segments.push_back(seg);
    }
  }
  r.finish();
  return m;
}

int parse_joint(Reader& r, const std::string& key) {
  if (!r.has(key)) r.fail(key, "is required (valid: theta4, theta5, theta6)");
  const std::string s = r.string(key);
  if (s == "theta4") return 0;
  if (s == "theta5") return 1;
  if (s == "theta6") return 2;
  r.fail(key, "unknown joint '" + json_input::printable(s) + "' (valid: theta4, theta5, theta6)");
}

Theta4Strategy parse_strategy(Reader& r, const std::string& key) {
  if (!r.has(key)) return Theta4Strategy::least_motion;
  const std::string s = r.string(key);
  if (const auto p = find_enum<Theta4Strategy>(s)) return *p;
  r.fail(key, unknown_enum_message<Theta4Strategy>(json_input::printable(s)));
}

/// The noise seed: a whole number in [0, 2^64).
std::uint64_t parse_seed(Reader& r, const std::string& key) {
  if (!r.has(key)) return 1;
  const json& v = r.at(key);
  if (v.is_number_unsigned()) return v.get<std::uint64_t>();
  if (v.is_number_integer() && v.get<std::int64_t>() >= 0) return v.get<std::uint64_t>();
  const double x = r.number(key, v);  // refuses non-numbers
  if (!(x >= 0 && x == std::floor(x) && x < 18446744073709551616.0)) {
    r.fail(key, fmt::format("must be a whole number >= 0 (below 2^64), got {}", x));
  }
  return static_cast<std::uint64_t>(x);
}

}  // namespace

Eigen::Matrix3d axis_angle_rotation(const Eigen::Vector3d& unit_axis, double angle) {
  return Eigen::AngleAxisd(angle, unit_axis).toRotationMatrix();
}

Eigen::Matrix3d rpy_rotation(double roll, double pitch, double yaw) {
  return (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

double RotationSegment::angle_at(double t) const noexcept {
  if (t <= start) return 0.0;
  const double s = std::min((t - start) / duration, 1.0);
  switch (profile) {
    case MotionProfile::ramp: return angle * s;
    case MotionProfile::smooth: return angle * 0.5 * (1.0 - std::cos(kPi * s));
    case MotionProfile::sine:
      return s >= 1.0 ? 0.0 : angle * std::sin(2.0 * kPi * frequency_hz * (t - start));
  }
  return 0.0;
}

Eigen::Matrix3d MarkerMotion::rotation_at(double t) const {
  Eigen::Matrix3d r = initial_rotation;
  for (const auto& s : segments) {
    const double a = s.angle_at(t);
    if (a != 0.0) r = axis_angle_rotation(s.axis, a) * r;
  }
  return r;
}

OrientationControllerOptions scenario_controller_defaults() {
  OrientationControllerOptions o;
  o.prediction.enabled = true;
  o.prediction.filter.measurement_noise = kMinMeasurementNoise;
  return o;
}

std::string Scenario::check() const {
  if (!(duration > 0) || !std::isfinite(duration)) return "duration must be > 0";
  if (!(duration <= kMaxSeconds)) return fmt::format("duration must be <= {} s", kMaxSeconds);
  const OrientationControllerOptions& c = controller;
  if (!(c.rate_hz > 0) || !(axis_hz > 0)) return "rates must be > 0";
  if (!(axis_hz <= kMaxAxisHz)) return fmt::format("rates.axis_hz must be <= {}", kMaxAxisHz);
  const double ratio = axis_hz / c.rate_hz;
  if (std::abs(ratio - std::round(ratio)) > 1e-9 || std::round(ratio) < 1 ||
      !(ratio <= kMaxRatio)) {
    return fmt::format(
        "rates.axis_hz ({}) must be an integer multiple of rates.controller_hz "
        "({})",
        axis_hz, c.rate_hz);
  }
  if (!(navigation.rate_hz > 0) || !(navigation.rate_hz <= kMaxCameraHz)) {
    return fmt::format("navigation.rate_hz must lie in (0, {}]", kMaxCameraHz);
  }
  if (!(navigation.latency >= 0)) return "navigation.latency must be >= 0";
  if (!(navigation.frame_loss_probability >= 0 && navigation.frame_loss_probability < 1)) {
    return "navigation.frame_loss_probability must lie in [0, 1)";
  }
  if (!(std::abs(c.planned_axis.norm() - 1.0) < 1e-9)) {
    return "planned_axis must be a unit vector";
  }
  if (!(limits.speed_margin > 0 && limits.speed_margin <= 1)) {
    return "limits.speed_margin must lie in (0, 1]";
  }
  if (c.prediction.speed_fraction != limits.speed_margin) {
    return fmt::format(
        "limits.speed_margin ({}) and controller.prediction.speed_fraction ({}) "
        "must be equal (the file's limits.speed_margin sets both)",
        limits.speed_margin, c.prediction.speed_fraction);
  }
  if (!(c.encoder_jump_factor > 1)) return "limits.encoder_jump_factor must be > 1";
  if (c.stale_periods < 1 || c.stale_periods > kMaxStalePeriods) {
    return fmt::format("limits.stale_periods must lie in [1, {}]", kMaxStalePeriods);
  }
  if (!(c.joint_margin >= 0)) return "limits.joint_margin_deg must be >= 0";
  for (int k = 0; k < 3; ++k) {
    if (!(c.speed_limit[k] > 0) || !(limits.current[k] > 0)) {
      return "limits.speed_deg_s and limits.current must be > 0";
    }
  }
  if (!(servo.velocity_bandwidth > 0) || !(servo.damping > 0) || !(servo.position_gain > 0)) {
    return "servo.velocity_bandwidth, servo.damping and servo.position_gain must be > 0";
  }
  if (servo.kp && !(*servo.kp > 0)) return "servo.kp must be > 0";
  if (servo.ki && !(*servo.ki >= 0)) return "servo.ki must be >= 0";
  if (!(servo.compensation >= 0 && servo.compensation <= 1)) {
    return "servo.compensation must lie in [0, 1]";
  }
  if (!(servo.hold_window >= 0)) return "servo.hold_window_deg must be >= 0";
  for (const auto& f : faults) {
    if (f.joint < 0 || f.joint > 2) return "faults: joint must be theta4, theta5 or theta6";
    if (!(f.offset != 0) || !std::isfinite(f.offset)) return "faults: offset_deg must be != 0";
  }
  if (!(settle_threshold > 0)) return "metrics.settle_threshold_deg must be > 0";
  if (!(ripple_limit > 0)) return "metrics.ripple_limit must be > 0";
  if (!(quiet_after >= 0) || !(quiet_after <= kMaxSeconds)) {
    return fmt::format("metrics.quiet_after must lie in [0, {}] s", kMaxSeconds);
  }
  if (!(c.prediction.filter.measurement_noise > 0)) {
    return "prediction.measurement_noise_deg must be > 0";
  }
  if (!(c.prediction.filter.acceleration_noise > 0)) {
    return "prediction.acceleration_noise_deg_s2 must be > 0";
  }
  if (!(c.prediction.lead >= 0) || !(c.prediction.lead <= 1.0)) {
    return "prediction.lead must lie in [0, 1] s";
  }
  // Times index samples (simulator integers): each within [0, kMaxSeconds].
  const auto time_ok = [](double t) { return t >= 0 && t <= kMaxSeconds; };
  for (const MarkerMotion* m : {&arm, &jaw}) {
    for (const auto& seg : m->segments) {
      if (!time_ok(seg.start) || !(seg.duration > 0) || !time_ok(seg.duration)) {
        return fmt::format("motions: start and duration must lie in [0, {}] s (duration > 0)",
                           kMaxSeconds);
      }
    }
  }
  for (const auto& d : navigation.dropouts) {
    if (!time_ok(d.start) || !(d.duration > 0) || !time_ok(d.duration)) {
      return fmt::format("navigation.dropouts: start and duration must lie in [0, {}] s",
                         kMaxSeconds);
    }
  }
  if (!time_ok(navigation.latency)) {
    return fmt::format("navigation.latency must lie in [0, {}] s", kMaxSeconds);
  }
  for (const auto& f : faults) {
    if (!time_ok(f.time)) return fmt::format("faults: time must lie in [0, {}] s", kMaxSeconds);
  }
  return {};
}

Scenario parse_scenario(std::string_view json_text, const std::string& source) {
  // Strict JSON: empty text, syntax errors (line, column), duplicate keys (with their key path),
  // nesting deeper than 64 levels and numbers beyond a double are refused (json_input.hpp).
  const json j = json_input::parse(json_text, source);
  Reader r(j, "", source);
  Scenario s;
  s.source = source;
  s.name = r.string_or("name", "");
  if (s.name.find_first_of("\r\n") != std::string::npos) {
    r.fail("name", "must not contain a line break (it heads the log's comment lines)");
  }
  s.description = r.string_or("description", "");
  s.duration = r.seconds_or("duration", 5.0, false);
  s.seed = parse_seed(r, "seed");
  if (r.has("rates")) {
    Reader q = r.object("rates");
    s.controller.rate_hz = q.positive_or("controller_hz", 20.0, kMaxAxisHz, " Hz");
    s.axis_hz = q.positive_or("axis_hz", 1000.0, kMaxAxisHz, " Hz");
    const double ratio = s.axis_hz / s.controller.rate_hz;
    if (std::abs(ratio - std::round(ratio)) > 1e-9 || ratio < 1 || ratio > kMaxRatio) {
      q.fail("axis_hz", fmt::format("must be an integer multiple of controller_hz, from 1 to {} "
                                    "times ({} / {} = {})",
                                    kMaxRatio, s.axis_hz, s.controller.rate_hz, ratio));
    }
    q.finish();
  }
  {
    Reader p = r.object("planned_axis");
    s.controller.planned_axis = p.unit_vector3("direction");
    s.controller.image_to_jaw = read_rpy(p, "image_to_jaw_rpy_deg");
    p.finish();
  }
  s.arm = read_motion(r, "arm");
  s.jaw = read_motion(r, "jaw");
  if (r.has("navigation")) {
    Reader n = r.object("navigation");
    auto& nav = s.navigation;
    nav.rate_hz = n.positive_or("rate_hz", 20.0, kMaxCameraHz, " Hz");
    nav.latency = n.seconds_or("latency", 0.03, true);
    nav.rotation_noise = n.nonnegative_or("rotation_noise_deg", 0.0, 180.0, " deg") * kDeg;
    nav.position_noise_mm = n.nonnegative_or("position_noise_mm", 0.0, 1000.0, " mm");
    nav.frame_loss_probability = n.nonnegative_or("frame_loss_probability", 0.0);
    if (!(nav.frame_loss_probability < 1)) {
      n.fail("frame_loss_probability", fmt::format("must be < 1 (a probability in [0, 1)), got {}",
                                                   nav.frame_loss_probability));
    }
    if (n.has("dropouts")) {
      const json& a = n.array("dropouts");
      for (std::size_t i = 0; i < a.size(); ++i) {
        Reader d(a[i], n.join(fmt::format("dropouts[{}]", i)), source);
        Dropout dr;
        dr.start = d.seconds_or("start", 0.0, true);
        dr.duration = d.seconds_or("duration", 1.0, false);
        const std::string m = d.string_or("marker", "both");
        if (m == "flag") {
          dr.jaw = false;
        } else if (m == "jaw") {
          dr.flag = false;
        } else if (m != "both") {
          d.fail("marker",
                 "unknown marker '" + json_input::printable(m) + "' (valid: flag, jaw, both)");
        }
        d.finish();
        nav.dropouts.push_back(dr);
      }
    }
    n.finish();
  }
  if (r.has("initial_joints_deg")) {
    const Eigen::Vector3d q = r.vector3("initial_joints_deg");
    for (int k = 0; k < 3; ++k) {
      if (!(std::abs(q(k)) <= 180.0)) {
        r.fail(fmt::format("initial_joints_deg[{}]", k),
               fmt::format("must lie in [-180, 180] deg, got {}", q(k)));
      }
    }
    s.initial_joints = Joints{q.x() * kDeg, q.y() * kDeg, q.z() * kDeg};
  }
  if (r.has("controller")) {
    Reader c = r.object("controller");
    s.controller.theta4.strategy = parse_strategy(c, "theta4_strategy");
    if (c.has("timing")) {
      const std::string t = c.string("timing");
      const auto timing = find_enum<ControllerTiming>(t);
      if (!timing)
        c.fail("timing", unknown_enum_message<ControllerTiming>(json_input::printable(t)));
      s.controller_timing = *timing;
    }
    c.finish();
  }
  if (r.has("limits")) {
    Reader l = r.object("limits");
    auto& lim = s.limits;
    auto& ctl = s.controller;
    ctl.speed_limit = l.per_joint_positive("speed_deg_s", ctl.speed_limit, kDeg);
    lim.current = l.per_joint_positive("current", lim.current, 1.0);
    // A joint range is at most 360 deg wide, so a margin of 180 deg or more leaves nothing.
    ctl.joint_margin = l.nonnegative_or("joint_margin_deg", 1.0) * kDeg;
    if (!(ctl.joint_margin < kPi)) l.fail("joint_margin_deg", "must be < 180 deg");
    lim.speed_margin = l.positive_or("speed_margin", 0.6, 1.0);
    ctl.prediction.speed_fraction = lim.speed_margin;
    ctl.encoder_jump_factor = l.positive_or("encoder_jump_factor", 3.0);
    if (!(ctl.encoder_jump_factor > 1)) {
      l.fail("encoder_jump_factor", fmt::format("must be > 1, got {}", ctl.encoder_jump_factor));
    }
    const double sp = l.positive_or("stale_periods", 2.0);
    if (sp != std::floor(sp) || sp > kMaxStalePeriods) {
      l.fail("stale_periods",
             fmt::format("must be a whole number from 1 to {}, got {}", kMaxStalePeriods, sp));
    }
    ctl.stale_periods = static_cast<int>(sp);
    l.finish();
  }
  if (r.has("servo")) {
    Reader v = r.object("servo");
    s.servo.velocity_bandwidth = v.positive_or("velocity_bandwidth", 100.0);
    s.servo.damping = v.positive_or("damping", 0.8);
    s.servo.position_gain = v.positive_or("position_gain", 15.0);
    if (v.has("kp")) s.servo.kp = v.positive_or("kp", 1.0);
    if (v.has("ki")) s.servo.ki = v.nonnegative_or("ki", 0.0);
    s.servo.velocity_feedforward = v.bool_or("velocity_feedforward", true);
    s.servo.compensation = v.nonnegative_or("compensation", 0.9, 1.0);
    s.servo.compensation_smoothing = v.positive_or("compensation_smoothing", 5.0);
    s.servo.hold_window = v.nonnegative_or("hold_window_deg", 0.01, 10.0, " deg") * kDeg;
    v.finish();
  }
  PredictionOptions& pred = s.controller.prediction;
  pred.filter.measurement_noise = std::max(s.navigation.rotation_noise, kMinMeasurementNoise);
  if (r.has("prediction")) {
    Reader v = r.object("prediction");
    pred.enabled = v.bool_or("enabled", true);
    if (v.has("measurement_noise_deg")) {
      pred.filter.measurement_noise =
          v.positive_or("measurement_noise_deg", 0.02, 180.0, " deg") * kDeg;
    }
    pred.filter.acceleration_noise =
        v.positive_or("acceleration_noise_deg_s2", 0.5, 1e6, " deg/s^2") * kDeg;
    pred.lead = v.nonnegative_or("lead", 0.0, 1.0, " s");
    v.finish();
  }
  if (r.has("faults")) {
    const json& a = r.array("faults");
    for (std::size_t i = 0; i < a.size(); ++i) {
      Reader f(a[i], fmt::format("faults[{}]", i), source);
      if (!f.has("type")) f.fail("type", "is required (valid: encoder_jump)");
      const std::string type = f.string("type");
      if (type != "encoder_jump") {
        f.fail("type",
               "unknown fault type '" + json_input::printable(type) + "' (valid: encoder_jump)");
      }
      EncoderFault ef;
      ef.joint = parse_joint(f, "joint");
      ef.time = f.seconds_or("time", 0.0, true);
      ef.offset = f.number("offset_deg") * kDeg;
      if (ef.offset == 0) f.fail("offset_deg", "must be != 0");
      f.finish();
      s.faults.push_back(ef);
    }
  }
  if (r.has("metrics")) {
    Reader m = r.object("metrics");
    s.settle_threshold = m.positive_or("settle_threshold_deg", 0.5, 180.0, " deg") * kDeg;
    s.ripple_limit = m.positive_or("ripple_limit", 10.0, 1e9);
    s.quiet_after = m.nonnegative_or("quiet_after", 0.5, kMaxSeconds, " s");
    m.finish();
  }
  r.finish();
  // A safety net: every rule of check() is enforced above with the key, so this never fires.
  if (auto msg = s.check(); !msg.empty()) throw InputError(source, "", msg);
  return s;
}

Scenario load_scenario(const std::filesystem::path& path) {
  const std::string text = read_input(path, limits::json_bytes);
  Scenario s = parse_scenario(text, path.string());
  if (s.name.empty()) s.name = path.stem().string();
  return s;
}

}  // namespace axisid::wrist

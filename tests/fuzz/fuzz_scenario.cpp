// libFuzzer harness: closed-loop scenario JSON (parse_scenario). There is no scenario writer, so
// instead of a round trip an accepted scenario must satisfy the invariants the simulator relies
// on (docs/closed_loop.md, "Scenario files"): Scenario::check() passes; every time and duration
// within [0, 3600] s (durations > 0); rates with an integer ratio in [1, 100000]; every value
// finite; unit directions; orthonormal rotations, also along every motion segment; probabilities
// in [0, 1). A refusal must be an InputError naming the file, with a problem, on one line of
// bounded length (keys and names from the file are escaped and cut).
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <string_view>

#include <Eigen/Dense>

#include "axisid/wrist/scenario.hpp"
#include "fuzz_common.hpp"

namespace {

using namespace axisid::wrist;
constexpr double kPi = 3.141592653589793;

void require(bool ok, const char* what) {
  if (!ok) axisid::fuzz::finding(what);
}

bool finite_in(double v, double lo, double hi) { return std::isfinite(v) && v >= lo && v <= hi; }

bool is_rotation(const Eigen::Matrix3d& r) {
  return r.allFinite() && (r * r.transpose() - Eigen::Matrix3d::Identity()).norm() < 1e-9 &&
         std::abs(r.determinant() - 1.0) < 1e-9;
}

bool is_unit(const Eigen::Vector3d& v) { return v.allFinite() && std::abs(v.norm() - 1.0) < 1e-12; }

void check_motion(const MarkerMotion& m) {
  require(is_rotation(m.initial_rotation), "initial rotation not a rotation");
  require(m.position_mm.allFinite(), "marker position not finite");
  for (const RotationSegment& s : m.segments) {
    require(finite_in(s.start, 0, 3600), "segment start outside [0, 3600] s");
    require(finite_in(s.duration, 0, 3600) && s.duration > 0, "segment duration not in (0, 3600]");
    require(is_unit(s.axis), "segment axis not a unit vector");
    require(std::isfinite(s.angle), "segment angle not finite");
    require(std::isfinite(s.frequency_hz) && s.frequency_hz > 0, "segment frequency not > 0");
    for (double t : {s.start, s.start + 0.37 * s.duration, s.end(), s.end() + 1.0}) {
      require(std::isfinite(s.angle_at(t)), "segment angle_at not finite");
      require(is_rotation(m.rotation_at(t)), "rotation_at is not a rotation");
    }
  }
}

void check_accepted(const Scenario& s) {
  require(s.check().empty(), "accepted scenario fails Scenario::check()");
  require(s.name.find_first_of("\r\n") == std::string::npos, "name with a line break");
  require(finite_in(s.duration, 0, 3600) && s.duration > 0, "duration not in (0, 3600] s");
  require(finite_in(s.controller.rate_hz, 0, 1e5) && s.controller.rate_hz > 0, "controller_hz");
  require(finite_in(s.axis_hz, 0, 1e5) && s.axis_hz > 0, "axis_hz");
  const double ratio = s.axis_hz / s.controller.rate_hz;
  require(ratio >= 1 && ratio <= 1e5 && std::abs(ratio - std::round(ratio)) <= 1e-9,
          "rate ratio not an integer in [1, 100000]");
  require(is_unit(s.controller.planned_axis), "planned axis not a unit vector");
  require(is_rotation(s.controller.image_to_jaw), "image_to_jaw not a rotation");
  check_motion(s.arm);
  check_motion(s.jaw);
  const NavigationQuality& n = s.navigation;
  require(finite_in(n.rate_hz, 0, 1000) && n.rate_hz > 0, "navigation rate");
  require(finite_in(n.latency, 0, 3600), "navigation latency");
  require(finite_in(n.rotation_noise, 0, kPi) && finite_in(n.position_noise_mm, 0, 1000),
          "navigation noise");
  require(finite_in(n.frame_loss_probability, 0, 1) && n.frame_loss_probability < 1,
          "frame loss probability not in [0, 1)");
  for (const Dropout& d : n.dropouts) {
    require(finite_in(d.start, 0, 3600) && finite_in(d.duration, 0, 3600) && d.duration > 0,
            "dropout times");
    require(d.flag || d.jaw, "dropout hides no marker");
  }
  if (s.initial_joints) {
    const Joints& q = *s.initial_joints;
    require(finite_in(q.theta4, -kPi, kPi) && finite_in(q.theta5, -kPi, kPi) &&
                finite_in(q.theta6, -kPi, kPi),
            "initial joints outside [-180, 180] deg");
  }
  const SafetyLimits& l = s.limits;
  const OrientationControllerOptions& c = s.controller;
  for (int k = 0; k < 3; ++k) {
    require(std::isfinite(c.speed_limit[k]) && c.speed_limit[k] > 0, "speed limit not > 0");
    require(std::isfinite(l.current[k]) && l.current[k] > 0, "current limit not > 0");
  }
  require(finite_in(c.joint_margin, 0, kPi) && c.joint_margin < kPi, "joint margin");
  require(finite_in(l.speed_margin, 0, 1) && l.speed_margin > 0, "speed margin");
  require(c.prediction.speed_fraction == l.speed_margin, "speed margin not the feed-forward's");
  require(std::isfinite(c.encoder_jump_factor) && c.encoder_jump_factor > 1, "jump factor");
  require(c.stale_periods >= 1 && c.stale_periods <= 1000000, "stale periods");
  require(std::isfinite(c.prediction.filter.measurement_noise) &&
              c.prediction.filter.measurement_noise > 0,
          "prediction measurement noise not > 0");
  require(c.check().empty(), "controller options refused by the controller");
  const ServoTuning& v = s.servo;
  require(std::isfinite(v.velocity_bandwidth) && v.velocity_bandwidth > 0 &&
              std::isfinite(v.damping) && v.damping > 0 && std::isfinite(v.position_gain) &&
              v.position_gain > 0 && std::isfinite(v.compensation_smoothing) &&
              v.compensation_smoothing > 0,
          "servo tuning not > 0");
  require(!v.kp || (std::isfinite(*v.kp) && *v.kp > 0), "servo kp");
  require(!v.ki || (std::isfinite(*v.ki) && *v.ki >= 0), "servo ki");
  require(finite_in(v.compensation, 0, 1), "servo compensation");
  for (const EncoderFault& f : s.faults) {
    require(f.joint >= 0 && f.joint <= 2, "fault joint");
    require(finite_in(f.time, 0, 3600), "fault time");
    require(std::isfinite(f.offset) && f.offset != 0, "fault offset");
  }
  require(std::isfinite(s.settle_threshold) && s.settle_threshold > 0, "settle threshold");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  Scenario s;
  try {
    s = parse_scenario(text, "fuzz.json");
  } catch (const axisid::InputError& e) {
    const char* what = e.what();
    require(e.source() == "fuzz.json", "refusal does not name the file");
    require(!e.problem().empty(), "refusal without a problem");
    require(std::strpbrk(what, "\r\n") == nullptr, "refusal message is not one line");
    require(std::strlen(what) < 1000, "refusal message longer than 1000 bytes");
    return 0;
  }
  check_accepted(s);
  return 0;
}

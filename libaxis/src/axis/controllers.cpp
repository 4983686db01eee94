#include "axisid/axis/controllers.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include <fmt/format.h>

namespace axisid::axis {

double SensorConfig::quantize(double q) const noexcept {
  if (resolution <= 0) return q;
  return std::floor(q / resolution) * resolution;
}

std::string SensorConfig::check() const {
  if (!(resolution >= 0) || !std::isfinite(resolution)) return "encoder resolution must be >= 0";
  if (!(velocity_filter_hz >= 0) || !std::isfinite(velocity_filter_hz)) {
    return "velocity_filter_hz must be >= 0";
  }
  return {};
}

std::string ControllerConfig::check() const {
  auto finite_nonneg = [](double v) { return std::isfinite(v) && v >= 0; };
  if (!(Ts > 0) || !std::isfinite(Ts)) return fmt::format("controller Ts must be > 0 (got {})", Ts);
  if (!(u_max > 0)) return fmt::format("controller u_max must be > 0 (got {})", u_max);
  if (!(w_max > 0)) return fmt::format("controller w_max must be > 0 (got {})", w_max);
  if (!std::isfinite(kp) || !std::isfinite(ki) || !std::isfinite(kpos) || !std::isfinite(kv)) {
    return "controller gains must be finite numbers";
  }
  switch (type) {
    case ControllerType::none: break;
    case ControllerType::velocity_pi:
      if (!(kp > 0) || !finite_nonneg(ki)) return "velocity_pi needs kp > 0 and ki >= 0";
      break;
    case ControllerType::position_p_velocity_pi:
      if (!(kp > 0) || !finite_nonneg(ki) || !(kpos > 0)) {
        return "position_p_velocity_pi needs kpos > 0, kp > 0 and ki >= 0";
      }
      break;
    case ControllerType::cascade_p_pd:
      if (!(kp > 0) || !(kv > 0)) return "cascade_p_pd needs kp > 0 and kv > 0";
      break;
  }
  return sensor.check();
}

Controller::Controller(const ControllerConfig& cfg) : cfg_(cfg) {
  if (auto msg = cfg.check(); !msg.empty()) throw std::invalid_argument(msg);
}

void Controller::reset(double q_m0) {
  q_prev_ = q_m0;
  qf_prev_ = q_m0;
  w_m_ = 0;
  w_filt_ = 0;
  integral_ = 0;
  saturated_ = false;
  branches_ = {};
}

double Controller::step(double reference, double q_m) {
  const double Ts = cfg_.Ts;
  double w_raw;
  if (cfg_.sensor.velocity == VelocityEstimate::averaged) {
    const double qf = 0.5 * (q_m + q_prev_);
    w_raw = (qf - qf_prev_) / Ts;
    qf_prev_ = qf;
  } else {
    w_raw = (q_m - q_prev_) / Ts;
  }
  q_prev_ = q_m;
  if (cfg_.sensor.velocity_filter_hz > 0) {
    const double a = 1.0 - std::exp(-2 * std::numbers::pi * cfg_.sensor.velocity_filter_hz * Ts);
    w_filt_ += a * (w_raw - w_filt_);
    w_m_ = w_filt_;
  } else {
    w_m_ = w_raw;
  }

  double u = 0.0;
  auto velocity_pi = [&](double w_ref) {
    const double e = w_ref - w_m_;
    const double unsat = cfg_.kp * e + integral_;
    const double sat = std::clamp(unsat, -cfg_.u_max, cfg_.u_max);
    // Anti-windup by conditional integration: integrate unless saturated and the error would
    // push further into saturation.
    branches_.integrated = sat == unsat || (unsat > sat && e < 0) || (unsat < sat && e > 0);
    if (branches_.integrated) integral_ += cfg_.ki * Ts * e;
    saturated_ = sat != unsat;
    return sat;
  };
  switch (cfg_.type) {
    case ControllerType::none: u = reference; break;
    case ControllerType::velocity_pi: u = velocity_pi(reference); break;
    case ControllerType::position_p_velocity_pi: {
      const double w_unclamped = cfg_.kpos * (reference - q_m);
      const double w_ref = std::clamp(w_unclamped, -cfg_.w_max, cfg_.w_max);
      branches_.reference_clamped = w_ref != w_unclamped;
      u = velocity_pi(w_ref);
      break;
    }
    case ControllerType::cascade_p_pd: {
      const double unsat = cfg_.kp * cfg_.kv * (reference - q_m) - cfg_.kv * w_m_;
      u = std::clamp(unsat, -cfg_.u_max, cfg_.u_max);
      saturated_ = u != unsat;
      break;
    }
  }
  branches_.saturated = saturated_;
  return u;
}

}  // namespace axisid::axis

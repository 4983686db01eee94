/// @file
/// Discrete controllers sampled at Ts with zero-order hold and command saturation, and the
/// sensors they read (encoder quantisation, velocity by encoder differences).
#pragma once

#include <limits>
#include <optional>
#include <string>
#include <string_view>

#include "axisid/axis/enum_names.hpp"

namespace axisid::axis {

using ::axisid::to_string;

enum class ControllerType {
  none,                    ///< open loop: the logged command u is replayed
  velocity_pi,             ///< u = kp e + ki sum(e) Ts, e = w_ref - w_m, anti-windup
  position_p_velocity_pi,  ///< w_ref = kpos (q_ref - q_m), clamped to w_max, then velocity_pi
  cascade_p_pd,            ///< EMPS: u = kp kv (q_ref - q_m) - kv w_m
};
inline constexpr EnumNames<ControllerType, 4> kControllerTypeNames{
    "controller type",
    {{{ControllerType::none, "none"},
      {ControllerType::velocity_pi, "velocity_pi"},
      {ControllerType::position_p_velocity_pi, "position_p_velocity_pi"},
      {ControllerType::cascade_p_pd, "cascade_p_pd"}}}};
static_assert(kControllerTypeNames.well_formed());
constexpr const auto& enum_names(ControllerType) noexcept { return kControllerTypeNames; }

/// How the measured velocity w_m is formed from the encoder position q_m.
enum class VelocityEstimate {
  difference,  ///< w_m(k) = (q_m(k) - q_m(k-1)) / Ts
  averaged,    ///< EMPS: qf(k) = (q_m(k) + q_m(k-1))/2, w_m(k) = (qf(k) - qf(k-1)) / Ts
};
inline constexpr EnumNames<VelocityEstimate, 2> kVelocityEstimateNames{
    "velocity estimate",
    {{{VelocityEstimate::difference, "difference"}, {VelocityEstimate::averaged, "averaged"}}}};
static_assert(kVelocityEstimateNames.well_formed());
constexpr const auto& enum_names(VelocityEstimate) noexcept { return kVelocityEstimateNames; }

/// Position sensor and velocity estimate.
struct SensorConfig {
  /// Encoder resolution in position units (rad or m); 0 = no quantisation.
  /// The paper's encoder: 2 pi / 200000 rad.
  double resolution = 0.0;
  VelocityEstimate velocity = VelocityEstimate::difference;
  /// Optional first-order low-pass on w_m, cut-off in Hz; 0 = none.
  double velocity_filter_hz = 0.0;
  /// Encoder quantisation of a position (floor to the count below, as an incremental encoder).
  double quantize(double q) const noexcept;
  /// Empty when valid (resolution and velocity_filter_hz finite and >= 0), otherwise the
  /// problem naming the field.
  std::string check() const;
};

/// Controller parameters. Fields not used by a type are ignored.
struct ControllerConfig {
  ControllerType type = ControllerType::none;
  double Ts = 1e-3;   ///< sample time [s], > 0
  double kp = 0.0;    ///< velocity_pi: proportional gain [u/w]; cascade_p_pd: position gain [1/s]
  double ki = 0.0;    ///< velocity_pi: integral gain [u/(w s)]
  double kpos = 0.0;  ///< position_p_velocity_pi: position gain [1/s]
  double kv = 0.0;    ///< cascade_p_pd: velocity gain [u/w]
  double u_max = std::numeric_limits<double>::infinity();  ///< |u| <= u_max, > 0
  double w_max = std::numeric_limits<double>::infinity();  ///< position loop: |w_ref| <= w_max
  SensorConfig sensor{};
  /// Empty when valid, otherwise the problem naming the field.
  std::string check() const;
};

/// The stateful discrete controller. One call per sample.
class Controller {
 public:
  explicit Controller(const ControllerConfig& cfg);
  void reset(double q_m0);
  /// One sample: reads the reference (w_ref for velocity_pi, q_ref otherwise) and the encoder
  /// position q_m; returns the saturated command. measured_velocity() is w_m of this sample.
  double step(double reference, double q_m);
  double measured_velocity() const noexcept { return w_m_; }
  bool saturated() const noexcept { return saturated_; }
  /// The branches the last step() took: what its derivative with respect to the measured
  /// positions depends on (the forward sensitivities, axisid/axis/sensitivity.hpp).
  struct Branches {
    bool saturated = false;          ///< the command was clamped to +-u_max
    bool integrated = false;         ///< velocity_pi's integral was updated (anti-windup)
    bool reference_clamped = false;  ///< position loop: w_ref was clamped to +-w_max
  };
  const Branches& branches() const noexcept { return branches_; }
  const ControllerConfig& config() const noexcept { return cfg_; }

 private:
  ControllerConfig cfg_;
  double q_prev_ = 0, qf_prev_ = 0, w_m_ = 0, w_filt_ = 0, integral_ = 0;
  bool saturated_ = false;
  Branches branches_{};
};

}  // namespace axisid::axis

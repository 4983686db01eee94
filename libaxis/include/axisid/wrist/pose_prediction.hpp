/// @file
/// Prediction of a navigation marker's orientation (docs/closed_loop.md, "Prediction of the
/// navigation"): an error-state Kalman filter on SO(3) with a constant-angular-velocity model, fed
/// with the marker's measured rotations and their capture times, and asked for the rotation at any
/// later time (the time the joints will get there).
///
/// State: the estimated rotation R (camera <- marker) at the capture time of the newest
/// measurement and the spatial angular velocity w (camera frame, rad/s), so that
/// R(t) = exp([w] (t - t_est)) R. The filter runs on the error state (d theta, d w), a rotation
/// vector on the left and the velocity error. The three components are independent and share
/// one 2x2 covariance (the measurement noise is isotropic): per component the classic
/// white-noise-acceleration model, F = [1 dt; 0 1], Q = q [dt^3/3 dt^2/2; dt^2/2 dt],
/// H = [1 0], R = sigma^2, with dt the time between capture times (so a dropped frame only
/// lengthens one step), and q raised for a step whose innovation is implausibly large
/// (manoeuvre detection). A constant-rate rotation about a fixed camera axis is predicted exactly
/// once the filter has converged (the model is exact for it). Conventions: docs/closed_loop.md,
/// "Prediction".
#pragma once

#include <Eigen/Core>

#include <string>

namespace axisid::wrist {

struct PosePredictorOptions {
  /// Measurement noise, rad, standard deviation per rotation-vector component, > 0
  /// (the navigation's rotation noise; a floor keeps the filter well-posed when it is 0).
  double measurement_noise = 0.02 * 3.14159265358979323846 / 180.0;
  /// Angular-acceleration noise, rad/s^2 per sqrt(Hz) (square root of the spectral density q of
  /// the white angular acceleration), > 0: how fast the filter believes the rate can change
  /// while nothing manoeuvres. Default 0.5 deg/s^2/sqrt(Hz): noise gain below 1 at 0.02 deg.
  double acceleration_noise = 0.5 * 3.14159265358979323846 / 180.0;
  /// Manoeuvre detection: when the normalised innovation squared |z|^2 / S (chi-square with 3
  /// degrees of freedom for a consistent filter) exceeds `maneuver_threshold` (default 14.2,
  /// its 99.7 % quantile), the step is redone with q times `maneuver_factor` (>= 1; 1 disables
  /// it), so a motion that starts or stops is followed within a frame or two while noise at
  /// rest stays smoothed.
  double maneuver_threshold = 14.2;
  double maneuver_factor = 400.0;
  /// Angular-velocity standard deviation after the first frame, rad/s, > 0 (the rate is then
  /// unknown; the second frame sets it by a two-point difference).
  double initial_rate_std = 1.0;
  /// Predictions further than this beyond the newest capture are held at this horizon, s, > 0
  /// (no long extrapolation through a dropout).
  double max_horizon = 0.25;
  /// Empty when valid, else the problem naming the field.
  std::string check() const;
};

class PosePredictor {
 public:
  /// @throws std::invalid_argument when the options are invalid.
  explicit PosePredictor(const PosePredictorOptions& options = {});
  /// Forgets every measurement.
  void reset();
  /// Feeds one measured rotation captured at `capture_time` (s). A measurement not newer than
  /// the newest one fed is ignored (returns false).
  bool update(double capture_time, const Eigen::Matrix3d& rotation);
  bool initialized() const noexcept { return count_ > 0; }
  /// Measurements fused so far.
  long count() const noexcept { return count_; }
  /// Capture time of the newest measurement fused, s.
  double time() const noexcept { return t_; }
  /// Estimated rotation at the newest capture time.
  const Eigen::Matrix3d& rotation() const noexcept { return r_; }
  /// Estimated spatial angular velocity (camera frame), rad/s.
  const Eigen::Vector3d& angular_velocity() const noexcept { return w_; }
  /// Predicted rotation at time t (s): exp([w] h) R with h = t - time() limited to
  /// [0, max_horizon]. The identity before any measurement.
  Eigen::Matrix3d rotation_at(double t) const;
  /// Steps where the manoeuvre detection raised q.
  long maneuvers() const noexcept { return maneuvers_; }
  /// Per-component covariance of (angle, rate) at the newest capture time (rad^2, rad^2/s,
  /// rad^2/s^2).
  const Eigen::Matrix2d& covariance() const noexcept { return p_; }
  const PosePredictorOptions& options() const noexcept { return opt_; }

 private:
  PosePredictorOptions opt_;
  long count_ = 0;
  long maneuvers_ = 0;
  double t_ = 0.0;
  Eigen::Matrix3d r_ = Eigen::Matrix3d::Identity();
  Eigen::Vector3d w_ = Eigen::Vector3d::Zero();
  Eigen::Matrix2d p_ = Eigen::Matrix2d::Zero();
};

/// exp([v]) for a rotation vector v (Rodrigues; exact near 0).
Eigen::Matrix3d rotation_exp(const Eigen::Vector3d& v);
/// The rotation vector of R (inverse of rotation_exp for angles below pi).
Eigen::Vector3d rotation_log(const Eigen::Matrix3d& r);

}  // namespace axisid::wrist

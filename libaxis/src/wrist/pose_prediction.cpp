#include "axisid/wrist/pose_prediction.hpp"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace axisid::wrist {

Eigen::Matrix3d rotation_exp(const Eigen::Vector3d& v) {
  const double a = v.norm();
  if (a == 0) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(a, v / a).toRotationMatrix();
}

Eigen::Vector3d rotation_log(const Eigen::Matrix3d& r) {
  // Through the unit quaternion: accurate for small angles (no acos of a trace near 1).
  Eigen::Quaterniond q(r);
  q.normalize();
  if (q.w() < 0) q.coeffs() = -q.coeffs();
  const double n = q.vec().norm();
  if (n == 0) return Eigen::Vector3d::Zero();
  const double angle = 2.0 * std::atan2(n, q.w());
  return q.vec() * (angle / n);
}

std::string PosePredictorOptions::check() const {
  if (!(measurement_noise > 0) || !std::isfinite(measurement_noise)) {
    return "prediction measurement_noise must be > 0";
  }
  if (!(acceleration_noise > 0) || !std::isfinite(acceleration_noise)) {
    return "prediction acceleration_noise must be > 0";
  }
  if (!(initial_rate_std > 0) || !std::isfinite(initial_rate_std)) {
    return "prediction initial_rate_std must be > 0";
  }
  if (!(max_horizon > 0) || !std::isfinite(max_horizon))
    return "prediction max_horizon must be > 0";
  if (!(maneuver_threshold > 0) || !std::isfinite(maneuver_threshold)) {
    return "prediction maneuver_threshold must be > 0";
  }
  if (!(maneuver_factor >= 1) || !std::isfinite(maneuver_factor)) {
    return "prediction maneuver_factor must be >= 1";
  }
  return {};
}

PosePredictor::PosePredictor(const PosePredictorOptions& options) : opt_(options) {
  if (auto m = options.check(); !m.empty()) throw std::invalid_argument("pose predictor: " + m);
}

void PosePredictor::reset() {
  count_ = 0;
  maneuvers_ = 0;
  t_ = 0.0;
  r_.setIdentity();
  w_.setZero();
  p_.setZero();
}

bool PosePredictor::update(double capture_time, const Eigen::Matrix3d& rotation) {
  if (!std::isfinite(capture_time) || !rotation.allFinite()) return false;
  const double s2 = opt_.measurement_noise * opt_.measurement_noise;
  if (count_ == 0) {
    r_ = rotation;
    w_.setZero();
    p_ << s2, 0.0, 0.0, opt_.initial_rate_std * opt_.initial_rate_std;
    t_ = capture_time;
    count_ = 1;
    return true;
  }
  const double dt = capture_time - t_;
  if (!(dt > 0)) return false;
  if (count_ == 1) {
    // Two-point start: the rate from the first two frames and their covariance (no prior on
    // the rate to bias it), so a constant-rate motion is exact from the second frame on.
    w_ = rotation_log(rotation * r_.transpose()) / dt;
    r_ = rotation;
    p_ << s2, s2 / dt, s2 / dt, 2.0 * s2 / (dt * dt);
    t_ = capture_time;
    count_ = 2;
    return true;
  }
  // Predict to the capture time.
  const Eigen::Matrix3d r_pred = rotation_exp(w_ * dt) * r_;
  const Eigen::Vector3d z = rotation_log(rotation * r_pred.transpose());  // the innovation
  Eigen::Matrix2d f;
  f << 1.0, dt, 0.0, 1.0;
  const auto predicted = [&](double q) {
    Eigen::Matrix2d qm;
    qm << q * dt * dt * dt / 3.0, q * dt * dt / 2.0, q * dt * dt / 2.0, q * dt;
    return Eigen::Matrix2d(f * p_ * f.transpose() + qm);
  };
  const double q = opt_.acceleration_noise * opt_.acceleration_noise;
  Eigen::Matrix2d p = predicted(q);
  if (z.squaredNorm() / (p(0, 0) + s2) > opt_.maneuver_threshold && opt_.maneuver_factor > 1) {
    p = predicted(q * opt_.maneuver_factor);
    ++maneuvers_;
  }
  const double s = p(0, 0) + s2;
  const double k0 = p(0, 0) / s, k1 = p(1, 0) / s;
  r_ = rotation_exp(k0 * z) * r_pred;
  w_ += k1 * z;
  // Joseph-free form is fine for a 2x2 with scalar measurement: P = (I - K H) P, symmetrised.
  Eigen::Matrix2d pn;
  pn(0, 0) = (1.0 - k0) * p(0, 0);
  pn(0, 1) = (1.0 - k0) * p(0, 1);
  pn(1, 0) = pn(0, 1);
  pn(1, 1) = p(1, 1) - k1 * p(0, 1);
  p_ = pn;
  t_ = capture_time;
  ++count_;
  return true;
}

Eigen::Matrix3d PosePredictor::rotation_at(double t) const {
  if (count_ == 0) return Eigen::Matrix3d::Identity();
  const double h = std::clamp(t - t_, 0.0, opt_.max_horizon);
  return rotation_exp(w_ * h) * r_;
}

}  // namespace axisid::wrist

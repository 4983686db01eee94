#include "axisid/wrist/calibration.hpp"

#include <Eigen/Geometry>
#include <Eigen/QR>

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>

namespace axisid::wrist {

namespace {

using Eigen::Vector3d;

Joints draw_joints(const JointLimits& L, std::mt19937_64& rng) {
  auto d = [&](const JointRange& r) {
    return std::uniform_real_distribution<double>(r.lower, r.upper)(rng);
  };
  return {d(L.theta4), d(L.theta5), d(L.theta6)};
}

/// Rows (6 per configuration) of the weighted, tolerance-scaled Jacobian at zero error.
Eigen::Matrix<double, 6, kErrorCount> scaled_rows(const WristGeometry& g, const Joints& q,
                                                  const ErrorVector& h,
                                                  const MeasurementNoise& n) {
  Eigen::Matrix<double, 6, kErrorCount> J;
  J.topRows<3>() = tip_error_jacobian(g, q) / n.tip_mm;
  J.bottomRows<3>() = axis_error_jacobian(g, q) / n.axis_rad;
  return J * h.asDiagonal();
}

}  // namespace

std::vector<Measurement> simulate_measurements(const WristGeometry& g, const ErrorVector& errors,
                                               const std::vector<Joints>& configurations,
                                               const MeasurementNoise& noise, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n(0.0, 1.0);
  std::vector<Measurement> out;
  out.reserve(configurations.size());
  for (const Joints& q : configurations) {
    const WristPose p = actual_pose(g, errors, q);
    Measurement m;
    m.joints = q;
    m.tip = p.tip + noise.tip_mm * Vector3d(n(rng), n(rng), n(rng));
    // Small rotation about a random axis perpendicular to the true axis.
    const Vector3d r = noise.axis_rad * Vector3d(n(rng), n(rng), n(rng));
    const Vector3d w = r - r.dot(p.axis) * p.axis;
    m.axis = w.norm() > 0 ? Eigen::AngleAxisd(w.norm(), w.normalized()) * p.axis : p.axis;
    out.push_back(m);
  }
  return out;
}

ErrorVector random_errors(const ToleranceBox& box, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  ErrorVector h = box.half_widths(), d;
  for (int k = 0; k < kErrorCount; ++k) d[k] = h[k] * u(rng);
  return d;
}

std::vector<Joints> random_configurations(const WristGeometry& g, int count, std::uint64_t seed) {
  if (count < 1) throw std::invalid_argument("configurations: count must be >= 1");
  std::mt19937_64 rng(seed);
  std::vector<Joints> out;
  for (int i = 0; i < count; ++i) out.push_back(draw_joints(g.limits(), rng));
  return out;
}

std::vector<Joints> informative_configurations(const WristGeometry& g, int count,
                                               std::uint64_t seed, int candidates) {
  if (count < 1) throw std::invalid_argument("configurations: count must be >= 1");
  if (candidates < count) candidates = count;
  const std::vector<Joints> pool = random_configurations(g, candidates, seed);
  const ErrorVector h = ToleranceBox{}.half_widths();
  const MeasurementNoise noise;
  std::vector<Eigen::Matrix<double, 6, kErrorCount>> rows;
  rows.reserve(pool.size());
  for (const Joints& q : pool) rows.push_back(scaled_rows(g, q, h, noise));
  // Greedy D-optimal: add the candidate that most increases log det(M + ridge I).
  Eigen::Matrix<double, kErrorCount, kErrorCount> M =
      1e-6 * Eigen::Matrix<double, kErrorCount, kErrorCount>::Identity();
  std::vector<bool> used(pool.size(), false);
  std::vector<Joints> out;
  for (int c = 0; c < count; ++c) {
    const Eigen::LLT<Eigen::Matrix<double, kErrorCount, kErrorCount>> llt(M);
    double best = -1.0;
    std::size_t bi = 0;
    for (std::size_t i = 0; i < pool.size(); ++i) {
      if (used[i]) continue;
      // det(M + A^T A) / det(M) = det(I + A M^-1 A^T)
      const Eigen::Matrix<double, kErrorCount, 6> X = llt.solve(rows[i].transpose());
      const Eigen::Matrix<double, 6, 6> S =
          Eigen::Matrix<double, 6, 6>::Identity() + rows[i] * X;
      const double gain = S.determinant();
      if (gain > best) {
        best = gain;
        bi = i;
      }
    }
    used[bi] = true;
    M += rows[bi].transpose() * rows[bi];
    out.push_back(pool[bi]);
  }
  return out;
}

CalibrationResult calibrate(const WristGeometry& g, const std::vector<Measurement>& ms,
                            const CalibrationOptions& o) {
  if (ms.size() < 3) throw std::invalid_argument("calibration: needs at least 3 measurements");
  if (!(o.noise.tip_mm > 0) || !(o.noise.axis_rad > 0)) {
    throw std::invalid_argument("calibration: noise levels must be > 0 (they weight residuals)");
  }
  if (!(o.rank_tolerance > 0 && o.rank_tolerance < 1) || o.max_iterations < 1) {
    throw std::invalid_argument("calibration: rank_tolerance in (0, 1), max_iterations >= 1");
  }
  const ErrorVector h = o.scale.half_widths();
  const Eigen::Index rows = 6 * static_cast<Eigen::Index>(ms.size());
  auto residual = [&](const ErrorVector& d) {
    Eigen::VectorXd r(rows);
    for (std::size_t i = 0; i < ms.size(); ++i) {
      const WristPose p = actual_pose(g, d, ms[i].joints);
      r.segment<3>(6 * i) = (ms[i].tip - p.tip) / o.noise.tip_mm;
      r.segment<3>(6 * i + 3) = (ms[i].axis - p.axis) / o.noise.axis_rad;
    }
    return r;
  };
  auto jacobian = [&](const ErrorVector& d) {  // d(model)/d(scaled parameter), central differences
    Eigen::MatrixXd J(rows, kErrorCount);
    for (int k = 0; k < kErrorCount; ++k) {
      ErrorVector dp = d, dm = d;
      const double step = 1e-3 * h[k];
      dp[k] += step;
      dm[k] -= step;
      J.col(k) = (residual(dm) - residual(dp)) / (2 * step) * h[k];
    }
    return J;
  };
  CalibrationResult res;
  // Identifiability from the Jacobian at zero error: column-pivoted QR of the scaled problem.
  const Eigen::MatrixXd J0 = jacobian(ErrorVector::Zero());
  const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(J0);
  const Eigen::MatrixXd R = qr.matrixR().topLeftCorner(kErrorCount, kErrorCount)
                                .template triangularView<Eigen::Upper>();
  res.pivots.resize(kErrorCount);
  const double r00 = std::abs(R(0, 0));
  for (int i = 0; i < kErrorCount; ++i) res.pivots[i] = r00 > 0 ? std::abs(R(i, i)) / r00 : 0.0;
  const auto perm = qr.colsPermutation().indices();
  for (int i = 0; i < kErrorCount; ++i) {
    (res.pivots[i] > o.rank_tolerance ? res.identified : res.not_identifiable).push_back(perm[i]);
  }
  std::sort(res.identified.begin(), res.identified.end());
  std::sort(res.not_identifiable.begin(), res.not_identifiable.end());
  res.rank = static_cast<int>(res.identified.size());
  // Gauss-Newton over the identified parameters (scaled by the tolerances).
  ErrorVector d = ErrorVector::Zero();
  Eigen::VectorXd r = residual(d);
  double cost = r.squaredNorm();
  Eigen::MatrixXd Js;
  for (int it = 0; it < o.max_iterations; ++it) {
    const Eigen::MatrixXd J = jacobian(d);
    Js.resize(rows, res.rank);
    for (int c = 0; c < res.rank; ++c) Js.col(c) = J.col(res.identified[c]);
    const Eigen::VectorXd step = Js.colPivHouseholderQr().solve(r);
    double lambda = 1.0;
    bool improved = false;
    for (int h2 = 0; h2 < 8 && !improved; ++h2, lambda *= 0.5) {
      ErrorVector dn = d;
      for (int c = 0; c < res.rank; ++c) dn[res.identified[c]] += lambda * step[c] * h[res.identified[c]];
      const Eigen::VectorXd rn = residual(dn);
      if (rn.squaredNorm() <= cost) {
        improved = true;
        d = dn;
        r = rn;
        cost = rn.squaredNorm();
      }
    }
    res.iterations = it + 1;
    if (!improved || step.norm() < 1e-9) {
      res.converged = true;
      break;
    }
  }
  res.estimate = d;
  // Standard errors from (Js^T Js)^-1 in scaled units, scaled back.
  const Eigen::MatrixXd J = jacobian(d);
  Js.resize(rows, res.rank);
  for (int c = 0; c < res.rank; ++c) Js.col(c) = J.col(res.identified[c]);
  const Eigen::MatrixXd cov =
      (Js.transpose() * Js).ldlt().solve(Eigen::MatrixXd::Identity(res.rank, res.rank));
  for (int c = 0; c < res.rank; ++c) {
    res.standard_error[res.identified[c]] = std::sqrt(std::max(0.0, cov(c, c))) * h[res.identified[c]];
  }
  double st = 0, sa = 0;
  for (std::size_t i = 0; i < ms.size(); ++i) {
    st += (r.segment<3>(6 * i) * o.noise.tip_mm).squaredNorm();
    sa += (r.segment<3>(6 * i + 3) * o.noise.axis_rad).squaredNorm();
  }
  res.rms_tip_mm = std::sqrt(st / (3.0 * ms.size()));
  res.rms_axis_rad = std::sqrt(sa / (3.0 * ms.size()));
  return res;
}

double max_tip_discrepancy(const WristGeometry& g, const ErrorVector& actual,
                           const ErrorVector& model, const std::vector<Joints>& qs) {
  double m = 0.0;
  for (const Joints& q : qs) {
    m = std::max(m, (actual_pose(g, actual, q).tip - actual_pose(g, model, q).tip).norm());
  }
  return m;
}

}  // namespace axisid::wrist

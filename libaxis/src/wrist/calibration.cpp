#include "axisid/wrist/calibration.hpp"

#include <Eigen/Geometry>
#include <Eigen/QR>

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>
#include <string>

#include "axisid/axis/errors.hpp"
#include "axisid/axis/file_io.hpp"
#include "axisid/axis/number.hpp"

#include <fmt/format.h>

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
                                                  const ErrorVector& h, const MeasurementNoise& n) {
  Eigen::Matrix<double, 6, kErrorCount> J;
  J.topRows<3>() = tip_error_jacobian(g, q) / n.tip_mm;
  J.bottomRows<3>() = axis_error_jacobian(g, q) / n.axis_rad;
  return J * h.asDiagonal();
}

}  // namespace

std::string MeasurementNoise::check() const {
  if (!(tip_mm >= 0) || !std::isfinite(tip_mm)) {
    return fmt::format("tip_mm must be finite and >= 0 (got {})", tip_mm);
  }
  if (!(axis_rad >= 0) || !std::isfinite(axis_rad)) {
    return fmt::format("axis_rad must be finite and >= 0 (got {})", axis_rad);
  }
  return {};
}

std::string CalibrationOptions::check() const {
  // The noise levels weight the residuals and the tolerances scale the parameters: both divide.
  if (!(noise.tip_mm > 0) || !std::isfinite(noise.tip_mm)) {
    return fmt::format("noise.tip_mm must be finite and > 0, it weights the residuals (got {})",
                       noise.tip_mm);
  }
  if (!(noise.axis_rad > 0) || !std::isfinite(noise.axis_rad)) {
    return fmt::format("noise.axis_rad must be finite and > 0, it weights the residuals (got {})",
                       noise.axis_rad);
  }
  if (!(scale.length_mm > 0) || !std::isfinite(scale.length_mm)) {
    return fmt::format("scale.length_mm must be finite and > 0 (got {})", scale.length_mm);
  }
  if (!(scale.angle_rad > 0) || !std::isfinite(scale.angle_rad)) {
    return fmt::format("scale.angle_rad must be finite and > 0 (got {})", scale.angle_rad);
  }
  if (!(rank_tolerance > 0 && rank_tolerance < 1)) {
    return fmt::format("rank_tolerance must lie in (0, 1) (got {})", rank_tolerance);
  }
  if (max_iterations < 1)
    return fmt::format("max_iterations must be >= 1 (got {})", max_iterations);
  return {};
}

std::vector<Measurement> simulate_measurements(const WristGeometry& g, const ErrorVector& errors,
                                               const std::vector<Joints>& configurations,
                                               const MeasurementNoise& noise, std::uint64_t seed) {
  if (auto m = noise.check(); !m.empty()) throw std::invalid_argument("measurement noise: " + m);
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
  if (auto m = box.check(); !m.empty()) throw std::invalid_argument("random errors: " + m);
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
      const Eigen::Matrix<double, 6, 6> S = Eigen::Matrix<double, 6, 6>::Identity() + rows[i] * X;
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

namespace {

constexpr double kDegree = 3.14159265358979323846 / 180.0;
const char* const kMeasurementColumns[] = {"t4_deg", "t5_deg", "t6_deg", "tip_x", "tip_y",
                                           "tip_z",  "axis_x", "axis_y", "axis_z"};

std::string_view trim_blanks(std::string_view s) {
  const auto b = s.find_first_not_of(" \t\r");
  if (b == std::string_view::npos) return {};
  return s.substr(b, s.find_last_not_of(" \t\r") - b + 1);
}

std::string shown(std::string_view s) {
  std::string out;
  for (const char c : s.substr(0, 40)) out += static_cast<unsigned char>(c) < 0x20 ? '?' : c;
  return s.size() > 40 ? out + "..." : out;
}

}  // namespace

std::vector<Measurement> parse_measurements(std::string_view text, const std::string& source) {
  std::vector<int> col;  // field index of each kMeasurementColumns entry
  std::vector<Measurement> out;
  std::vector<std::string_view> f;
  std::size_t pos = 0;
  int lineno = 0;
  while (pos < text.size()) {
    auto nl = text.find('\n', pos);
    if (nl == std::string_view::npos) nl = text.size();
    const std::string_view line = text.substr(pos, nl - pos);
    pos = nl + 1;
    ++lineno;
    if (trim_blanks(line).empty() || line[0] == '#') continue;
    f.clear();
    for (std::size_t s = 0;;) {
      const auto comma = line.find(',', s);
      f.push_back(trim_blanks(line.substr(s, comma == std::string_view::npos ? comma : comma - s)));
      if (comma == std::string_view::npos) break;
      s = comma + 1;
    }
    if (col.empty()) {
      for (const char* name : kMeasurementColumns) {
        const auto it = std::find(f.begin(), f.end(), std::string_view(name));
        if (it == f.end()) {
          throw InputError(source, fmt::format("line {}", lineno),
                           fmt::format("header lacks column '{}' (needs t4_deg,t5_deg,t6_deg,"
                                       "tip_x,tip_y,tip_z,axis_x,axis_y,axis_z)",
                                       name));
        }
        col.push_back(static_cast<int>(it - f.begin()));
      }
      continue;
    }
    double v[9];
    for (int k = 0; k < 9; ++k) {
      const std::string where = fmt::format("line {}, column '{}'", lineno, kMeasurementColumns[k]);
      if (col[k] >= static_cast<int>(f.size())) throw InputError(source, where, "missing value");
      std::string_view field = f[col[k]];
      if (!field.empty() && field.front() == '+') field.remove_prefix(1);
      if (parse_number(field, v[k]) != NumberStatus::ok || !std::isfinite(v[k])) {
        throw InputError(source, where, "'" + shown(f[col[k]]) + "' is not a finite number");
      }
      // Joints in degrees, the tip in mm (the geometry's lengths are within 10 m), unit axes.
      const double bound = k < 3 ? 360.0 : k < 6 ? 10000.0 : 2.0;
      if (std::abs(v[k]) > bound) {
        throw InputError(
            source, where,
            fmt::format("value {} is outside [-{}, {}]", shown(f[col[k]]), bound, bound));
      }
    }
    Measurement m;
    m.joints = {v[0] * kDegree, v[1] * kDegree, v[2] * kDegree};
    m.tip = {v[3], v[4], v[5]};
    m.axis = {v[6], v[7], v[8]};
    if (std::abs(m.axis.norm() - 1.0) > 1e-3) {
      throw InputError(source, fmt::format("line {}", lineno), "axis is not a unit vector");
    }
    m.axis.normalize();
    out.push_back(m);
  }
  if (col.empty()) throw InputError(source, "", "no header row");
  if (out.size() < 3) throw InputError(source, "", "needs at least 3 measurements");
  return out;
}

std::vector<Measurement> load_measurements(const std::filesystem::path& path) {
  return parse_measurements(read_input(path, limits::table_bytes), path.string());
}

CalibrationResult calibrate(const WristGeometry& g, const std::vector<Measurement>& ms,
                            const CalibrationOptions& o) {
  if (auto m = o.check(); !m.empty()) throw std::invalid_argument("calibration: " + m);
  if (ms.size() < 3) throw std::invalid_argument("calibration: needs at least 3 measurements");
  for (std::size_t i = 0; i < ms.size(); ++i) {
    if (!ms[i].tip.allFinite() || !ms[i].axis.allFinite() ||
        !std::isfinite(ms[i].joints.theta4 + ms[i].joints.theta5 + ms[i].joints.theta6)) {
      throw NumericalError("calibration: measurement " + std::to_string(i + 1) + " is not finite");
    }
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
  // Eigen's pivoting QR reads out of bounds on a non-finite matrix (a SIGSEGV with 1e308 mm
  // measurements): every matrix handed to it is checked first.
  auto require_finite = [](const Eigen::MatrixXd& m, const char* what) {
    if (!m.allFinite()) {
      throw NumericalError(std::string("calibration: the ") + what +
                           " is not finite (measurements or noise levels too large for a "
                           "double)");
    }
  };
  require_finite(J0, "Jacobian at zero error");
  require_finite(residual(ErrorVector::Zero()), "residual at zero error");
  const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(J0);
  const Eigen::MatrixXd R =
      qr.matrixR().topLeftCorner(kErrorCount, kErrorCount).template triangularView<Eigen::Upper>();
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
    require_finite(Js, "Jacobian");
    const Eigen::VectorXd step = Js.colPivHouseholderQr().solve(r);
    double lambda = 1.0;
    bool improved = false;
    for (int h2 = 0; h2 < 8 && !improved; ++h2, lambda *= 0.5) {
      ErrorVector dn = d;
      for (int c = 0; c < res.rank; ++c)
        dn[res.identified[c]] += lambda * step[c] * h[res.identified[c]];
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
    res.standard_error[res.identified[c]] =
        std::sqrt(std::max(0.0, cov(c, c))) * h[res.identified[c]];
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

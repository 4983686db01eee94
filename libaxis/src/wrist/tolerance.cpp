#include "axisid/wrist/tolerance.hpp"

#include <Eigen/Geometry>

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>
#include <stdexcept>
#include <utility>
#include <vector>

namespace axisid::wrist {

namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;

Matrix3d rx(double a) {
  const double c = std::cos(a), s = std::sin(a);
  Matrix3d m;
  m << 1, 0, 0, 0, c, -s, 0, s, c;
  return m;
}
Matrix3d ry(double a) {
  const double c = std::cos(a), s = std::sin(a);
  Matrix3d m;
  m << c, 0, s, 0, 1, 0, -s, 0, c;
  return m;
}
Matrix3d rz(double a) {
  const double c = std::cos(a), s = std::sin(a);
  Matrix3d m;
  m << c, -s, 0, s, c, 0, 0, 0, 1;
  return m;
}

/// Nominal frames of the chain at zero error.
struct Frames {
  Vector3d p0, p1, p2, tip, axis;
  Matrix3d R4, R45, R;
};

Frames nominal_frames(const WristGeometry& g, const Joints& q) {
  Frames f;
  f.p0 = {g.Lx0(), g.Ly0(), g.Lz0()};
  f.R4 = ry(q.theta4);
  f.p1 = f.p0 + f.R4.col(0) * g.Lx5();
  f.R45 = f.R4 * rx(q.theta5);
  f.p2 = f.p1 + f.R45.col(2) * g.Lz6();
  f.R = f.R45 * rz(q.theta6) * rx(g.alpha());
  f.axis = f.R.col(2);
  f.tip = f.p2 + f.R * Vector3d(0.0, g.Lyca(), g.Lzca() + g.Lztool());
  return f;
}

/// Rotation axes (base frame) and rotation points of the 8 angle errors at zero error.
void angle_axes(const Frames& f, std::array<Vector3d, 8>& w, std::array<Vector3d, 8>& o) {
  w = {Vector3d::UnitX(), f.R4.col(2),  f.R45.col(1), f.R45.col(2),
       f.R45.col(0),      f.R45.col(1), f.R.col(1),   f.R.col(2)};
  o = {f.p0, f.p0, f.p1, f.p1, f.p1, f.p1, f.p2, f.p2};
}

/// Largest |J d| over the zonotope sum_k [-1,1] g_k, with the maximising signs.
/// Exact: see docs/wrist.md ("Worst case over the tolerance box").
double zonotope_max_norm(const std::array<Vector3d, kErrorCount>& g,
                         std::array<double, kErrorCount>& best_sign) {
  // Merge parallel generators (same line): their sum is one segment.
  std::array<Vector3d, kErrorCount> m;
  std::array<int, kErrorCount> idx;
  std::array<double, kErrorCount> rel;
  int n = 0;
  double scale = 0.0;
  for (const auto& v : g) scale = std::max(scale, v.norm());
  for (int k = 0; k < kErrorCount; ++k) {
    const double nk = g[k].norm();
    idx[k] = -1;
    rel[k] = 1.0;
    if (nk <= 1e-14 * scale || nk == 0.0) continue;
    for (int i = 0; i < n; ++i) {
      const double nm = m[i].norm();
      if (g[k].cross(m[i]).norm() <= 1e-12 * nk * nm) {
        rel[k] = g[k].dot(m[i]) >= 0.0 ? 1.0 : -1.0;
        m[i] += rel[k] * g[k];
        idx[k] = i;
        break;
      }
    }
    if (idx[k] < 0) {
      m[n] = g[k];
      idx[k] = n++;
    }
  }
  std::array<double, kErrorCount> s;
  s.fill(1.0);
  double best = 0.0;
  std::array<double, kErrorCount> best_merged;
  best_merged.fill(1.0);
  if (n == 1) {
    best = m[0].squaredNorm();
  } else if (n >= 2) {
    std::array<double, kErrorCount> norms;
    for (int i = 0; i < n; ++i) norms[i] = m[i].norm();
    std::array<int, kErrorCount> amb;
    for (int i = 0; i < n; ++i) {
      for (int j = i + 1; j < n; ++j) {
        const Vector3d c = m[i].cross(m[j]);
        const double cn = c.norm();
        if (cn == 0.0) continue;
        Vector3d base = Vector3d::Zero();
        int na = 0;
        for (int k = 0; k < n; ++k) {
          if (k == i || k == j) continue;
          const double d = c.dot(m[k]);
          if (std::abs(d) <= 1e-11 * cn * norms[k]) {
            amb[na++] = k;
          } else {
            s[k] = d > 0.0 ? 1.0 : -1.0;
            base += s[k] * m[k];
          }
        }
        if (na == 0) {
          // Generic vertex of the arrangement: the four cells around it.
          for (int si = -1; si <= 1; si += 2) {
            for (int sj = -1; sj <= 1; sj += 2) {
              const double v = (base + si * m[i] + sj * m[j]).squaredNorm();
              if (v > best) {
                best = v;
                s[i] = si;
                s[j] = sj;
                best_merged = s;
              }
            }
          }
          continue;
        }
        // Degenerate vertex: generators i, j and amb[] all lie in the plane normal to c.
        // The cells around c are the sectors of that plane cut by the lines u . m_k = 0.
        amb[na++] = i;
        amb[na++] = j;
        const Vector3d e1 = m[i] / norms[i];
        const Vector3d e2 = (c / cn).cross(e1);
        std::array<double, 2 * kErrorCount> bound;
        int nb = 0;
        for (int a = 0; a < na; ++a) {
          const Vector3d& v = m[amb[a]];
          const double phi = std::atan2(v.dot(e2), v.dot(e1));
          bound[nb++] = wrap_angle(phi + std::numbers::pi / 2);
          bound[nb++] = wrap_angle(phi - std::numbers::pi / 2);
        }
        std::sort(bound.begin(), bound.begin() + nb);
        for (int b = 0; b < nb; ++b) {
          const double lo = bound[b];
          const double hi = b + 1 < nb ? bound[b + 1] : bound[0] + 2 * std::numbers::pi;
          if (hi - lo <= 1e-15) continue;
          const double mid = 0.5 * (lo + hi);
          const Vector3d u = std::cos(mid) * e1 + std::sin(mid) * e2;
          Vector3d x = base;
          for (int a = 0; a < na; ++a) {
            const int k = amb[a];
            s[k] = u.dot(m[k]) >= 0.0 ? 1.0 : -1.0;
            x += s[k] * m[k];
          }
          const double v = x.squaredNorm();
          if (v > best) {
            best = v;
            best_merged = s;
          }
        }
      }
    }
  }
  for (int k = 0; k < kErrorCount; ++k) {
    best_sign[k] = idx[k] < 0 ? 1.0 : best_merged[idx[k]] * rel[k];
  }
  return std::sqrt(best);
}

/// Bound of the second-order remainder |E(d) - J d| over the box (docs/wrist.md).
double remainder_bound(const WristGeometry& g, const ToleranceBox& box) {
  const double tl = box.length_mm;
  const double lever = (std::abs(g.Lx5()) + tl) + (std::abs(g.Lz6()) + tl) +
                       std::hypot(std::abs(g.Lyca()) + tl, std::abs(g.Lzca()) + tl + g.Lztool());
  const double sum_angles = 8.0 * box.angle_rad;
  const double sum_lengths = 7.0 * box.length_mm;
  return 0.5 * (lever * sum_angles * sum_angles + 2.0 * sum_angles * sum_lengths);
}

}  // namespace

const std::array<std::string_view, kErrorCount>& error_names() noexcept {
  static constexpr std::array<std::string_view, kErrorCount> names = {
      "lx0", "ly0", "lz0", "lx5", "lz6", "lyca", "lzca", "e1",
      "e2",  "e3",  "e4",  "e5",  "e6",  "e7",   "e8"};
  return names;
}

int error_index(std::string_view name) noexcept {
  const auto& n = error_names();
  for (int k = 0; k < kErrorCount; ++k) {
    if (n[k] == name) return k;
  }
  return -1;
}

ErrorVector ToleranceBox::half_widths() const noexcept {
  ErrorVector h;
  for (int k = 0; k < kErrorCount; ++k) h[k] = is_length_error(k) ? length_mm : angle_rad;
  return h;
}

std::string ToleranceBox::check() const {
  if (!(length_mm >= 0) || !std::isfinite(length_mm)) {
    return fmt::format("tolerance length_mm must be finite and >= 0 (got {})", length_mm);
  }
  if (!(angle_rad >= 0) || !std::isfinite(angle_rad)) {
    return fmt::format("tolerance angle_rad must be finite and >= 0 (got {})", angle_rad);
  }
  return {};
}

std::string MonteCarloOptions::check() const {
  if (samples < 1) return fmt::format("samples must be >= 1 (got {})", samples);
  return {};
}

std::string ErrorMapOptions::check() const {
  if (!(step > 0.0) || !std::isfinite(step)) {
    return fmt::format("step must be finite and > 0 rad (got {})", step);
  }
  if (!(upper > lower) || !std::isfinite(lower) || !std::isfinite(upper)) {
    return fmt::format("range must satisfy lower < upper, both finite (got lower {}, upper {})",
                       lower, upper);
  }
  // NaN: the second joint sweeps the first's range.
  const double lo2 = std::isnan(second_lower) ? lower : second_lower;
  const double hi2 = std::isnan(second_upper) ? upper : second_upper;
  if (!(hi2 > lo2) || !std::isfinite(lo2) || !std::isfinite(hi2)) {
    return fmt::format(
        "range must satisfy second_lower < second_upper, both finite (got "
        "second_lower {}, second_upper {})",
        lo2, hi2);
  }
  const auto grid = [&](double lo, double hi) { return std::floor((hi - lo) / step + 1e-9) + 1.0; };
  // The step and the ranges together: named as the grid (what `wrist errormap` has printed).
  if (grid(lower, upper) * grid(lo2, hi2) > 1e7) return "grid above 10^7 points";
  return {};
}

WristPose actual_pose(const WristGeometry& g, const ErrorVector& d, const Joints& q) noexcept {
  Vector3d p(g.Lx0() + d[0], g.Ly0() + d[1], g.Lz0() + d[2]);
  Matrix3d R = rx(d[7]) * ry(q.theta4) * rz(d[8]);
  p += R.col(0) * (g.Lx5() + d[3]);
  R = R * rx(q.theta5) * ry(d[9]) * rz(d[10]) * rx(d[11]) * ry(d[12]);
  p += R.col(2) * (g.Lz6() + d[4]);
  R = R * rz(q.theta6) * rx(g.alpha()) * ry(d[13]) * rz(d[14]);
  p += R * Vector3d(0.0, g.Lyca() + d[5], g.Lzca() + d[6]);
  WristPose pose;
  pose.axis = R.col(2);
  pose.effector = p;
  pose.tip = p + g.Lztool() * pose.axis;
  return pose;
}

Eigen::Matrix<double, 3, kErrorCount> tip_error_jacobian(const WristGeometry& g,
                                                         const Joints& q) noexcept {
  const Frames f = nominal_frames(g, q);
  Eigen::Matrix<double, 3, kErrorCount> J;
  J.col(0) = Vector3d::UnitX();
  J.col(1) = Vector3d::UnitY();
  J.col(2) = Vector3d::UnitZ();
  J.col(3) = f.R4.col(0);
  J.col(4) = f.R45.col(2);
  J.col(5) = f.R.col(1);
  J.col(6) = f.R.col(2);
  std::array<Vector3d, 8> w, o;
  angle_axes(f, w, o);
  for (int k = 0; k < 8; ++k) J.col(7 + k) = w[k].cross(f.tip - o[k]);
  return J;
}

Eigen::Matrix<double, 3, kErrorCount> axis_error_jacobian(const WristGeometry& g,
                                                          const Joints& q) noexcept {
  const Frames f = nominal_frames(g, q);
  Eigen::Matrix<double, 3, kErrorCount> J = Eigen::Matrix<double, 3, kErrorCount>::Zero();
  std::array<Vector3d, 8> w, o;
  angle_axes(f, w, o);
  for (int k = 0; k < 8; ++k) J.col(7 + k) = w[k].cross(f.axis);
  return J;
}

WorstCaseTipError worst_case_tip_error(const WristGeometry& g, const ToleranceBox& box,
                                       const Joints& q) noexcept {
  const auto J = tip_error_jacobian(g, q);
  const ErrorVector h = box.half_widths();
  std::array<Vector3d, kErrorCount> gens;
  for (int k = 0; k < kErrorCount; ++k) gens[k] = J.col(k) * h[k];
  std::array<double, kErrorCount> sign;
  WorstCaseTipError r;
  r.linearised_mm = zonotope_max_norm(gens, sign);
  for (int k = 0; k < kErrorCount; ++k) r.worst_errors[k] = sign[k] * h[k];
  const Vector3d ideal = forward_kinematics(g, q).tip;
  r.attained_mm = (actual_pose(g, r.worst_errors, q).tip - ideal).norm();
  r.upper_bound_mm = r.linearised_mm + remainder_bound(g, box);
  return r;
}

double vertex_max_tip_error(const WristGeometry& g, const ToleranceBox& box,
                            const Joints& q) noexcept {
  const ErrorVector h = box.half_widths();
  const Vector3d ideal = forward_kinematics(g, q).tip;
  double best = 0.0;
  for (std::uint32_t mask = 0; mask < (1u << kErrorCount); ++mask) {
    ErrorVector d;
    for (int k = 0; k < kErrorCount; ++k) d[k] = (mask >> k) & 1u ? h[k] : -h[k];
    best = std::max(best, (actual_pose(g, d, q).tip - ideal).squaredNorm());
  }
  return std::sqrt(best);
}

TipErrorDistribution monte_carlo_tip_error(const WristGeometry& g, const ToleranceBox& box,
                                           const Joints& q, const MonteCarloOptions& options) {
  for (const std::string& m : {options.check(), box.check()}) {
    if (!m.empty()) throw std::invalid_argument("monte carlo: " + m);
  }
  std::mt19937_64 rng(options.seed);
  const ErrorVector h = box.half_widths();
  const Vector3d ideal = forward_kinematics(g, q).tip;
  std::vector<double> e(static_cast<std::size_t>(options.samples));
  std::uniform_real_distribution<double> uni(-1.0, 1.0);
  std::normal_distribution<double> nor(0.0, 1.0 / 3.0);
  double sum = 0.0;
  for (auto& v : e) {
    ErrorVector d;
    for (int k = 0; k < kErrorCount; ++k) {
      d[k] = h[k] * (options.distribution == ToleranceDistribution::uniform ? uni(rng) : nor(rng));
    }
    v = (actual_pose(g, d, q).tip - ideal).norm();
    sum += v;
  }
  TipErrorDistribution r;
  r.samples = options.samples;
  r.mean_mm = sum / options.samples;
  r.max_mm = *std::max_element(e.begin(), e.end());
  const auto k = static_cast<std::size_t>(std::ceil(0.99 * options.samples)) - 1;
  std::nth_element(e.begin(), e.begin() + static_cast<std::ptrdiff_t>(k), e.end());
  r.p99_mm = e[k];
  return r;
}

ErrorMap worst_case_error_map(const WristGeometry& g, const ToleranceBox& box,
                              const ErrorMapOptions& o) {
  for (const std::string& m : {o.check(), box.check()}) {
    if (!m.empty()) throw std::invalid_argument("error map: " + m);
  }
  const double lo2 = std::isnan(o.second_lower) ? o.lower : o.second_lower;
  const double hi2 = std::isnan(o.second_upper) ? o.upper : o.second_upper;
  const auto grid = [&](double lo, double hi) {
    return std::floor((hi - lo) / o.step + 1e-9) + 1.0;
  };
  const double n1 = grid(o.lower, o.upper), n2 = grid(lo2, hi2);
  const int n = static_cast<int>(n1), m2 = static_cast<int>(n2);
  ErrorMap map;
  // lower + i * step; the last value exactly at the end when the step divides the range.
  const auto fill = [&](Eigen::VectorXd& v, int count, double lo, double hi) {
    v.resize(count);
    for (int i = 0; i < count; ++i) v[i] = lo + i * o.step;
    if (count > 1 && std::abs(v[count - 1] - hi) <= 1e-9 * o.step) v[count - 1] = hi;
  };
  fill(map.first, n, o.lower, o.upper);
  fill(map.second, m2, lo2, hi2);
  map.worst_mm.resize(n, m2);
  map.upper_bound_mm.resize(n, m2);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < m2; ++j) {
      Joints q;
      const double a = map.first[i], b = map.second[j];
      switch (o.pair) {
        case JointPair::t4t5: q = {a, b, 0.0}; break;
        case JointPair::t4t6: q = {a, 0.0, b}; break;
        case JointPair::t5t6: q = {0.0, a, b}; break;
      }
      const WorstCaseTipError w = worst_case_tip_error(g, box, q);
      map.worst_mm(i, j) = w.attained_mm;
      map.upper_bound_mm(i, j) = w.upper_bound_mm;
    }
  }
  map.min_mm = map.worst_mm.minCoeff();
  map.max_mm = map.worst_mm.maxCoeff();
  map.max_gap_mm = (map.upper_bound_mm - map.worst_mm).maxCoeff();
  return map;
}

}  // namespace axisid::wrist

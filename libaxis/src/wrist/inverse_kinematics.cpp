#include "axisid/wrist/inverse_kinematics.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <utility>

namespace axisid::wrist {

namespace {

constexpr double kPi = std::numbers::pi;

void check_axis(const Eigen::Vector3d& v) {
  if (!v.allFinite()) throw std::invalid_argument("drill axis: components must be finite");
  const double n = v.norm();
  if (std::abs(n - 1.0) > 1e-9) {
    throw std::invalid_argument("drill axis must be a unit vector (|axis| = " + std::to_string(n) +
                                ")");
  }
}

/// The axis expressed after undoing RotY(theta4): w = RotY(-theta4) v.
struct Rotated {
  double wx, wy, wz;
};

inline Rotated unrotate(const Eigen::Vector3d& v, double t4) {
  const double s4 = std::sin(t4), c4 = std::cos(t4);
  return {c4 * v.x() - s4 * v.z(), v.y(), s4 * v.x() + c4 * v.z()};
}

/// One branch of the fixed-theta4 solution, with d(theta5)/d(theta4), d(theta6)/d(theta4).
struct BranchValue {
  bool exists = false;
  double t5 = 0.0, t6 = 0.0, dt5 = 0.0, dt6 = 0.0;
};

inline BranchValue eval_branch(double sa, double ca, const Rotated& w, int branch,
                               bool derivatives) {
  BranchValue b;
  double r = w.wx / sa;
  if (std::abs(r) > 1.0) {
    if (std::abs(r) > 1.0 + 1e-12) return b;
    r = r > 0 ? 1.0 : -1.0;
  }
  b.exists = true;
  const double s6 = r;
  const double c6 = (branch == 0 ? 1.0 : -1.0) * std::sqrt(std::max(0.0, 1.0 - r * r));
  const double a = std::asin(r);
  b.t6 = branch == 0 ? a : (r >= 0.0 ? kPi - a : -kPi - a);
  // Rz(t6) Rx(alpha) e_z = (s6 sa, -c6 sa, ca) = u; Rx(t5) turns (uy, uz) onto (wy, wz).
  const double uy = -c6 * sa, uz = ca;
  b.t5 = std::atan2(uy * w.wz - uz * w.wy, uy * w.wy + uz * w.wz);
  if (derivatives) {
    const double rho2 = 1.0 - w.wx * w.wx;
    b.dt6 = std::abs(c6) > 1e-300 ? -w.wz / (sa * c6) : 0.0;
    b.dt5 = (w.wy * w.wx + ca * sa * s6 * b.dt6) / rho2;
  }
  return b;
}

/// Both branches at once (shares the square root and the arcsine): feasibility of each.
inline void feasible_branches(double sa, double ca, const Rotated& w, const JointLimits& L,
                              bool full5, bool full6, bool ok[2]) {
  ok[0] = ok[1] = false;
  double r = w.wx / sa;
  if (std::abs(r) > 1.0) {
    if (std::abs(r) > 1.0 + 1e-12) return;
    r = r > 0 ? 1.0 : -1.0;
  }
  const double c6 = std::sqrt(std::max(0.0, 1.0 - r * r));
  double t6[2] = {0.0, 0.0};
  if (!full6) {
    const double a = std::asin(r);
    t6[0] = a;
    t6[1] = r >= 0.0 ? kPi - a : -kPi - a;
  }
  for (int b = 0; b < 2; ++b) {
    if (!full6 && !L.theta6.contains(t6[b])) continue;
    if (!full5) {
      const double uy = (b == 0 ? -c6 : c6) * sa, uz = ca;
      const double t5 = std::atan2(uy * w.wz - uz * w.wy, uy * w.wy + uz * w.wz);
      if (!L.theta5.contains(t5)) continue;
    }
    ok[b] = true;
  }
}

inline bool full_circle(const JointRange& r) { return r.lower <= -kPi && r.upper >= kPi; }

inline bool branch_feasible(const JointLimits& L, const BranchValue& b) {
  return b.exists && L.theta5.contains(b.t5) && L.theta6.contains(b.t6);
}

struct Candidate {
  double cost = std::numeric_limits<double>::infinity();
  Joints q;
};

/// The solution on `branch` at t4, if it exists and is within the limits.
bool feasible_at(const WristGeometry& g, const Eigen::Vector3d& v, double t4, int branch,
                 Joints& q) {
  if (!g.limits().theta4.contains(t4)) return false;
  const BranchValue b = eval_branch(g.sin_alpha(), g.cos_alpha(), unrotate(v, t4), branch, false);
  if (!branch_feasible(g.limits(), b)) return false;
  q = {t4, b.t5, b.t6};
  return true;
}

double margin_of(const JointLimits& L, const Joints& q) {
  auto m = [](const JointRange& r, double x) {
    if (r.upper - r.lower >= 2 * kPi - 1e-12) return std::numeric_limits<double>::infinity();
    return std::min(x - r.lower, r.upper - x);
  };
  return std::min({m(L.theta4, q.theta4), m(L.theta5, q.theta5), m(L.theta6, q.theta6)});
}

}  // namespace

double joint_distance2(const Joints& a, const Joints& b, const JointWeights& w) noexcept {
  const double d4 = wrap_angle(a.theta4 - b.theta4);
  const double d5 = wrap_angle(a.theta5 - b.theta5);
  const double d6 = wrap_angle(a.theta6 - b.theta6);
  return w.theta4 * d4 * d4 + w.theta5 * d5 * d5 + w.theta6 * d6 * d6;
}

std::optional<Joints> nearest_within_limits(const IkResult& result, const Joints& current,
                                            const JointWeights& w) {
  std::optional<Joints> chosen;
  for (int k = 0; k < result.count; ++k) {
    const IkSolution& s = result.solutions[k];
    if (s.within_limits &&
        (!chosen || joint_distance2(s.joints, current, w) < joint_distance2(*chosen, current, w))) {
      chosen = s.joints;
    }
  }
  return chosen;
}

IkResult inverse_kinematics(const WristGeometry& g, const Eigen::Vector3d& axis, double theta4) {
  check_axis(axis);
  IkResult res;
  const Rotated w = unrotate(axis, theta4);
  const double sa = g.sin_alpha(), ca = g.cos_alpha();
  double r = w.wx / sa;
  if (std::abs(r) > 1.0) {
    if (std::abs(r) > 1.0 + 1e-12) return res;  // unreachable
    r = r > 0 ? 1.0 : -1.0;
  }
  const double c6 = std::sqrt(std::max(0.0, 1.0 - r * r));
  const double a = std::asin(r);
  const double t6[2] = {a, r >= 0.0 ? kPi - a : -kPi - a};
  res.count = std::abs(r) >= 1.0 ? 1 : 2;
  for (int b = 0; b < res.count; ++b) {
    const double uy = (b == 0 ? -c6 : c6) * sa, uz = ca;
    IkSolution& s = res.solutions[b];
    s.joints = {theta4, std::atan2(uy * w.wz - uz * w.wy, uy * w.wy + uz * w.wz), t6[b]};
    s.within_limits = g.limits().contains(s.joints);
  }
  res.status = res.count == 2 ? IkStatus::two_solutions : IkStatus::singular;
  return res;
}

double FeasibleTheta4::measure() const noexcept {
  // Union over branches: sort the intervals by lower end and sweep.
  std::array<Theta4Interval, 32> s = intervals;
  std::sort(s.begin(), s.begin() + count,
            [](const Theta4Interval& a, const Theta4Interval& b) { return a.lower < b.lower; });
  double total = 0.0, lo = 0.0, hi = -std::numeric_limits<double>::infinity();
  for (int i = 0; i < count; ++i) {
    if (s[i].lower > hi) {
      if (std::isfinite(hi)) total += hi - lo;
      lo = s[i].lower;
      hi = s[i].upper;
    } else {
      hi = std::max(hi, s[i].upper);
    }
  }
  if (std::isfinite(hi)) total += hi - lo;
  return total;
}

FeasibleTheta4 feasible_theta4(const WristGeometry& g, const Eigen::Vector3d& v) {
  check_axis(v);
  const JointLimits& L = g.limits();
  const double sa = g.sin_alpha(), ca = g.cos_alpha();
  // Critical values of theta4 (closed form), where feasibility can change.
  std::array<double, 40> c;
  int n = 0;
  auto add = [&](double t) {
    t = wrap_angle(t);
    if (t > L.theta4.lower && t < L.theta4.upper) c[n++] = t;
  };
  const double r = std::hypot(v.x(), v.z());
  const double phi = std::atan2(v.z(), v.x());
  // w_x(theta4) = r cos(theta4 + phi). Branch edges: w_x = +-sin(alpha).
  // theta6 limits: w_x = sin(alpha) sin(L6).
  auto add_wx = [&](double target) {
    if (r <= 0.0 || std::abs(target) > r) return;
    const double psi = std::acos(std::clamp(target / r, -1.0, 1.0));
    add(psi - phi);
    add(-psi - phi);
  };
  add_wx(sa);
  add_wx(-sa);
  const bool full5 = full_circle(L.theta5), full6 = full_circle(L.theta6);
  if (!full6) {
    add_wx(sa * std::sin(L.theta6.lower));
    add_wx(sa * std::sin(L.theta6.upper));
  }
  // theta5 limits: with theta5 = L5, v_y = -cos(L5) c6 sa - sin(L5) ca fixes c6; then theta4
  // turns (w_z, w_x) onto (v_z, v_x).
  for (const double L5 : {L.theta5.lower, L.theta5.upper}) {
    if (full5) break;
    const double s5 = std::sin(L5), c5 = std::cos(L5);
    if (std::abs(c5) < 1e-12) continue;
    // |c6| = 1 is a tangency (theta5 touches its limit at one theta4 only); rounding can put it
    // a hair above 1, and without this candidate the midpoint test of the segment around it
    // lands on the tangency and declares the whole segment feasible.
    const double c6_raw = -(v.y() + s5 * ca) / (c5 * sa);
    if (std::abs(c6_raw) > 1.0 + 1e-9) continue;
    const double c6 = std::clamp(c6_raw, -1.0, 1.0);
    const double s6abs = std::sqrt(std::max(0.0, 1.0 - c6 * c6));
    for (const double s6 : {s6abs, -s6abs}) {
      const double wx = s6 * sa, uy = -c6 * sa;
      const double wz = s5 * uy + c5 * ca;
      add(std::atan2(v.x(), v.z()) - std::atan2(wx, wz));
    }
  }
  c[n++] = L.theta4.lower;
  c[n++] = L.theta4.upper;
  std::sort(c.begin(), c.begin() + n);
  FeasibleTheta4 out;
  int open[2] = {-1, -1};  // index of the interval each branch is extending, or -1
  for (int i = 0; i + 1 < n; ++i) {
    const double a = c[i], b = c[i + 1];
    if (b - a <= 1e-13) continue;
    bool ok[2];
    feasible_branches(sa, ca, unrotate(v, 0.5 * (a + b)), L, full5, full6, ok);
    for (int branch = 0; branch < 2; ++branch) {
      if (!ok[branch]) {
        open[branch] = -1;
      } else if (open[branch] >= 0) {
        out.intervals[open[branch]].upper = b;
      } else if (out.count < static_cast<int>(out.intervals.size())) {
        open[branch] = out.count;
        out.intervals[out.count++] = {a, b, branch};
      }
    }
  }
  return out;
}

std::string JointWeights::check() const {
  for (const auto& [name, w] :
       {std::pair{"theta4", theta4}, std::pair{"theta5", theta5}, std::pair{"theta6", theta6}}) {
    if (!(w >= 0) || !std::isfinite(w)) {
      return fmt::format("weights.{} must be finite and >= 0 (got {})", name, w);
    }
  }
  return {};
}

std::string Theta4ChoiceOptions::check() const {
  if (auto m = weights.check(); !m.empty()) return m;
  switch (strategy) {
    case Theta4Strategy::paper_step:
      if (!(paper_step > 0.0) || !std::isfinite(paper_step)) {
        return fmt::format("paper_step must be finite and > 0 rad (got {})", paper_step);
      }
      break;
    case Theta4Strategy::least_motion:
      if (max_iterations < 1) {
        return fmt::format("max_iterations must be >= 1 (got {})", max_iterations);
      }
      break;
    case Theta4Strategy::largest_margin:
      if (margin_samples < 2) {
        return fmt::format("margin_samples must be >= 2 (got {})", margin_samples);
      }
      break;
  }
  return {};
}

Theta4Choice choose_theta4(const WristGeometry& g, const Eigen::Vector3d& v, const Joints& cur,
                           const Theta4ChoiceOptions& o) {
  check_axis(v);
  if (auto m = o.check(); !m.empty()) throw std::invalid_argument("theta4 choice: " + m);
  const JointLimits& L = g.limits();
  const double sa = g.sin_alpha(), ca = g.cos_alpha();
  Theta4Choice out;
  const JointWeights& wt = o.weights;
  if (o.strategy == Theta4Strategy::paper_step) {
    const double span = L.theta4.upper - L.theta4.lower;
    const int steps = static_cast<int>(std::ceil(span / o.paper_step)) + 1;
    double t = std::clamp(cur.theta4, L.theta4.lower, L.theta4.upper);
    for (int k = 0; k <= steps; ++k) {
      Candidate best;
      for (int branch = 0; branch < 2; ++branch) {
        ++out.evaluations;
        Joints q;
        if (feasible_at(g, v, t, branch, q)) {
          const double cost = joint_distance2(q, cur, wt);
          if (cost < best.cost) best = {cost, q};
        }
      }
      if (std::isfinite(best.cost)) {
        out.found = true;
        out.joints = best.q;
        return out;
      }
      t += o.paper_step;
      if (t > L.theta4.upper) t -= span;
    }
    return out;
  }
  const FeasibleTheta4 set = feasible_theta4(g, v);
  Candidate best;
  // Visit the intervals nearest to the current theta4 (and theta6 branch) first, so that the
  // lower bound below prunes the others.
  std::array<std::pair<double, int>, 32> order;
  for (int i = 0; i < set.count; ++i) {
    const Theta4Interval& iv = set.intervals[i];
    const double d4 = std::clamp(cur.theta4, iv.lower, iv.upper) - cur.theta4;
    const double c6 = std::abs(wrap_angle(cur.theta6));
    const double d6 = iv.branch == 0 ? std::max(0.0, c6 - kPi / 2) : std::max(0.0, kPi / 2 - c6);
    order[i] = {wt.theta4 * d4 * d4 + wt.theta6 * d6 * d6, i};
  }
  std::sort(order.begin(), order.begin() + set.count);
  for (int oi = 0; oi < set.count; ++oi) {
    const Theta4Interval& iv = set.intervals[order[oi].second];
    const double eps = std::min(1e-9, 0.25 * (iv.upper - iv.lower));
    const double lo = iv.lower + eps, hi = iv.upper - eps;
    auto value = [&](double t, BranchValue& b) {
      ++out.evaluations;
      b = eval_branch(sa, ca, unrotate(v, t), iv.branch, true);
      return b.exists;
    };
    if (o.strategy == Theta4Strategy::least_motion) {
      double t = std::clamp(cur.theta4, lo, hi);
      // Lower bound of the cost on this interval: theta4 moves at least to the interval, and
      // theta6 stays in [-90, 90] deg (branch 0) or outside (branch 1).
      if (order[oi].first >= best.cost) break;
      BranchValue b;
      if (!value(t, b)) continue;
      auto cost_of = [&](double tt, const BranchValue& bb) {
        return joint_distance2({tt, bb.t5, bb.t6}, cur, wt);
      };
      double f = cost_of(t, b);
      for (int it = 0; it < o.max_iterations; ++it) {
        const double r4 = wrap_angle(t - cur.theta4), r5 = wrap_angle(b.t5 - cur.theta5),
                     r6 = wrap_angle(b.t6 - cur.theta6);
        const double grad = wt.theta4 * r4 + wt.theta5 * r5 * b.dt5 + wt.theta6 * r6 * b.dt6;
        const double hess = wt.theta4 + wt.theta5 * b.dt5 * b.dt5 + wt.theta6 * b.dt6 * b.dt6;
        if (!(hess > 0.0)) break;
        double step = -grad / hess;
        bool improved = false;
        for (int h = 0; h < 4 && !improved; ++h, step *= 0.5) {
          const double tn = std::clamp(t + step, lo, hi);
          if (tn == t) break;
          BranchValue bn;
          if (!value(tn, bn)) continue;
          const double fn = cost_of(tn, bn);
          if (fn < f) {
            improved = true;
            t = tn;
            b = bn;
            f = fn;
          }
        }
        if (!improved || std::abs(step) < 1e-12) break;
      }
      Joints q{t, b.t5, b.t6};
      if (f < best.cost && L.contains(q)) best = {f, q};
    } else {
      auto margin_at = [&](double t) {
        BranchValue b;
        if (!value(t, b)) return -std::numeric_limits<double>::infinity();
        return margin_of(L, {t, b.t5, b.t6});
      };
      const int m = o.margin_samples;
      double bt = lo, bm = -std::numeric_limits<double>::infinity();
      for (int k = 0; k < m; ++k) {
        const double t = lo + (hi - lo) * k / (m - 1);
        const double mk = margin_at(t);
        if (mk > bm) {
          bm = mk;
          bt = t;
        }
      }
      // Golden-section refinement around the best sample.
      const double h = (hi - lo) / (m - 1);
      double a = std::max(lo, bt - h), c = std::min(hi, bt + h);
      const double gr = 0.5 * (std::sqrt(5.0) - 1.0);
      double x1 = c - gr * (c - a), x2 = a + gr * (c - a);
      double f1 = margin_at(x1), f2 = margin_at(x2);
      for (int it = 0; it < 40 && c - a > 1e-10; ++it) {
        if (f1 < f2) {
          a = x1;
          x1 = x2;
          f1 = f2;
          x2 = a + gr * (c - a);
          f2 = margin_at(x2);
        } else {
          c = x2;
          x2 = x1;
          f2 = f1;
          x1 = c - gr * (c - a);
          f1 = margin_at(x1);
        }
      }
      if (std::max(f1, f2) > bm) bt = f1 > f2 ? x1 : x2;
      BranchValue b;
      value(bt, b);
      const Joints q{bt, b.t5, b.t6};
      const double score = -margin_of(L, q);
      if (b.exists && score < best.cost && L.contains(q)) best = {score, q};
    }
  }
  if (std::isfinite(best.cost)) {
    out.found = true;
    out.joints = best.q;
  }
  return out;
}

}  // namespace axisid::wrist

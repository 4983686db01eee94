#include "hybrid_plant.hpp"

#include <unsupported/Eigen/MatrixFunctions>

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "axisid/axis/errors.hpp"

namespace axisid::axis::detail {
namespace {

Row unit_row(int index, double value = 1.0) {
  Row r = Row::Zero();
  r(index) = value;
  return r;
}
Row const_row(double c) { return unit_row(ONE, c); }

}  // namespace

HybridPlant::HybridPlant(const AxisModel& model) : model_(model) {
  model_.validate();
  const auto& s = model_.structure();
  second_order_ = s.electronic == Electronic::second_order;
  K_ = model_[Param::K];
  w0_ = second_order_ ? model_[Param::w0] : 0.0;
  xi_ = second_order_ ? model_[Param::xi] : 0.0;
  tauz_ = second_order_ ? model_[Param::tau_z] : 0.0;
  imax_ = model_[Param::i_max];
  has_sat_ = std::isfinite(imax_);
  deadzone_ = s.nonlinearity == Nonlinearity::deadzone_hysteresis ||
              s.nonlinearity == Nonlinearity::deadzone_hysteresis_asymmetric;
  coulomb_ = s.nonlinearity == Nonlinearity::coulomb_viscous ||
             s.nonlinearity == Nonlinearity::coulomb_viscous_asymmetric;
  h_ = deadzone_ ? model_[Param::h] : 0.0;
  if (s.nonlinearity == Nonlinearity::deadzone_hysteresis) {
    dpos_ = dneg_ = model_[Param::d] / 2;
  } else if (s.nonlinearity == Nonlinearity::deadzone_hysteresis_asymmetric) {
    dpos_ = model_[Param::d_pos];
    dneg_ = model_[Param::d_neg];
  } else {
    dpos_ = dneg_ = 0.0;
  }
  if (s.nonlinearity == Nonlinearity::coulomb_viscous) {
    fcpos_ = fcneg_ = model_[Param::Fc];
  } else if (s.nonlinearity == Nonlinearity::coulomb_viscous_asymmetric) {
    fcpos_ = model_[Param::Fc_pos];
    fcneg_ = model_[Param::Fc_neg];
  } else {
    fcpos_ = fcneg_ = 0.0;
  }
  off_ = coulomb_ ? model_[Param::offset] : 0.0;
  has_play_ = deadzone_ && h_ > 0;
  has_zone_ = deadzone_ && (dpos_ + dneg_) > 0;

  // Guard tolerances: far above round-off of a guard evaluation, far below any physical scale.
  double i_scale = std::max({1.0, h_, dpos_ + dneg_, fcpos_, fcneg_, std::abs(off_)});
  if (has_sat_) i_scale = std::max(i_scale, imax_);
  tol_i_ = 1e-12 * i_scale;
  tol_di_ = tol_i_ * (second_order_ ? w0_ : 1e3);
  double gain;
  if (s.mechanics == Mechanics::first_order) {
    gain = std::abs(model_[Param::k]);
  } else {
    const double fv = s.nonlinearity == Nonlinearity::coulomb_viscous_asymmetric
                          ? std::max(model_[Param::Fv_pos], model_[Param::Fv_neg])
                          : model_[Param::Fv];
    gain = fv > 0 ? 1.0 / fv : 1.0 / model_[Param::M];
  }
  tol_w_ = 1e-12 * i_scale * gain;
}

const ModeData& HybridPlant::build_slot(const Mode& m) const {
  auto& slot = cache_[m.key()];
  slot = std::make_unique<ModeData>(build(m));
  return *slot;
}

ModeData HybridPlant::build(const Mode& m) const {
  const auto& s = model_.structure();
  ModeData d;
  d.M.setZero();
  // Electronic device (scaled canonical form): x1' = w0 x2, x2' = w0 (u - x1) - 2 xi w0 x2,
  // i_raw = K (x1 + tau_z w0 x2).
  Row row_iraw = Row::Zero();
  if (second_order_) {
    d.M(X1, X2) = w0_;
    d.M(X2, X1) = -w0_;
    d.M(X2, X2) = -2 * xi_ * w0_;
    d.M(X2, U) = w0_;
    row_iraw(X1) = K_;
    row_iraw(X2) = K_ * tauz_ * w0_;
  } else {
    row_iraw(U) = K_;
  }
  d.M(U, S) = 1.0;  // the held input rises at the slope S
  switch (m.sat) {
    case Sat::none: d.row_i = row_iraw; break;
    case Sat::hi: d.row_i = const_row(imax_); break;
    case Sat::lo: d.row_i = const_row(-imax_); break;
  }
  const Row row_di = d.row_i * d.M;  // d i / dt
  // Play state follows the current in the follow modes, holds otherwise.
  if (m.play != Play::hold) d.M.row(P) = row_di;

  // Force into the mechanics.
  if (deadzone_) {
    const Row row_p = unit_row(P);
    switch (m.zone) {
      case Zone::off: d.row_force = row_p; break;
      case Zone::above: d.row_force = row_p - const_row(dpos_); break;
      case Zone::inside: d.row_force = Row::Zero(); break;
      case Zone::below: d.row_force = row_p + const_row(dneg_); break;
    }
  } else if (coulomb_) {
    switch (m.fric) {
      case Fric::pos: d.row_force = d.row_i - const_row(off_ + fcpos_); break;
      case Fric::neg: d.row_force = d.row_i - const_row(off_ - fcneg_); break;
      default: d.row_force = d.row_i - const_row(off_); break;
    }
  } else {
    d.row_force = d.row_i;
  }
  // Mechanics.
  if (m.fric != Fric::stick) {
    if (s.mechanics == Mechanics::first_order) {
      const double T = model_[Param::T], k = model_[Param::k];
      d.M.row(W) = (k / T) * d.row_force;
      d.M(W, W) -= 1.0 / T;
    } else {
      const double M = model_[Param::M];
      double fv = model_[Param::Fv];
      if (s.nonlinearity == Nonlinearity::coulomb_viscous_asymmetric) {
        fv = m.fric == Fric::neg ? model_[Param::Fv_neg] : model_[Param::Fv_pos];
      }
      d.M.row(W) = d.row_force / M;
      d.M(W, W) -= fv / M;
    }
  }
  d.M(Q, W) = 1.0;

  auto add = [&](const Row& g, double tol, std::uint8_t tr, SwitchKind kind,
                 bool flow_invariant = false) {
    d.guards.push_back(
        Guard{g + const_row(tol), Row::Zero(), Row::Zero(), tr, kind, flow_invariant});
  };
  if (has_sat_) {
    switch (m.sat) {
      case Sat::none:
        add(const_row(imax_) - row_iraw, tol_i_, kSatToHi, SwitchKind::saturation);
        add(row_iraw + const_row(imax_), tol_i_, kSatToLo, SwitchKind::saturation);
        break;
      case Sat::hi:
        add(row_iraw - const_row(imax_), tol_i_, kSatToNone, SwitchKind::saturation);
        break;
      case Sat::lo:
        add(-row_iraw - const_row(imax_), tol_i_, kSatToNone, SwitchKind::saturation);
        break;
    }
  }
  if (has_play_) {
    const Row r = d.row_i - unit_row(P);  // i - p
    switch (m.play) {
      case Play::hold:
        add(const_row(h_ / 2) - r, tol_i_, kPlayToUp, SwitchKind::play_engage);
        add(const_row(h_ / 2) + r, tol_i_, kPlayToDown, SwitchKind::play_engage);
        break;
      case Play::up:
        add(row_di, tol_di_, kPlayToHold, SwitchKind::play_release);
        add(r - const_row(h_ / 2), tol_i_, kPlayToHold, SwitchKind::play_release, true);
        break;
      case Play::down:
        add(-row_di, tol_di_, kPlayToHold, SwitchKind::play_release);
        add(-r - const_row(h_ / 2), tol_i_, kPlayToHold, SwitchKind::play_release, true);
        break;
      case Play::direct: break;
    }
  }
  if (has_zone_ && m.play != Play::hold) {
    const Row p = unit_row(P);
    switch (m.zone) {
      case Zone::above:
        add(p - const_row(dpos_), tol_i_, kZoneToInside, SwitchKind::deadzone_edge);
        break;
      case Zone::inside:
        add(const_row(dpos_) - p, tol_i_, kZoneToAbove, SwitchKind::deadzone_edge);
        add(p + const_row(dneg_), tol_i_, kZoneToBelow, SwitchKind::deadzone_edge);
        break;
      case Zone::below:
        add(-p - const_row(dneg_), tol_i_, kZoneToInside, SwitchKind::deadzone_edge);
        break;
      case Zone::off: break;
    }
  }
  if (coulomb_) {
    const Row f = d.row_i - const_row(off_);
    switch (m.fric) {
      case Fric::pos: add(unit_row(W), tol_w_, kFricFromPos, SwitchKind::stick); break;
      case Fric::neg: add(-unit_row(W), tol_w_, kFricFromNeg, SwitchKind::stick); break;
      case Fric::stick:
        add(const_row(fcpos_) - f, tol_i_, kFricToPos, SwitchKind::slip);
        add(const_row(fcneg_) + f, tol_i_, kFricToNeg, SwitchKind::slip);
        break;
      case Fric::none: break;
    }
  }
  for (Guard& g : d.guards) {
    g.row_d = g.row * d.M;
    g.row_dd = g.row_d * d.M;
  }
  d.norm = d.M.cwiseAbs().rowwise().sum().maxCoeff();
  Mat held = d.M;
  held.col(S).setZero();
  d.norm_held = held.cwiseAbs().rowwise().sum().maxCoeff();
  d.m_nz = nonzero_entries(d.M);
  return d;
}

Mode HybridPlant::initial_mode(const Vec& z) const {
  Mode m;
  Row row_iraw = Row::Zero();
  if (second_order_) {
    row_iraw(X1) = K_;
    row_iraw(X2) = K_ * tauz_ * w0_;
  } else {
    row_iraw(U) = K_;
  }
  const double iraw = row_iraw.dot(z);
  if (has_sat_) m.sat = iraw > imax_ ? Sat::hi : (iraw < -imax_ ? Sat::lo : Sat::none);
  if (deadzone_) {
    m.play = has_play_ ? Play::hold : Play::direct;
    if (has_zone_) {
      const double p = z(P);
      m.zone = p > dpos_ ? Zone::above : (p < -dneg_ ? Zone::below : Zone::inside);
    }
  }
  if (coulomb_) m.fric = z(W) > 0 ? Fric::pos : (z(W) < 0 ? Fric::neg : Fric::stick);
  return m;
}

void HybridPlant::project(Vec& z, const Mode& m) const {
  if (!deadzone_) return;
  switch (m.play) {
    case Play::direct: z(P) = current(z, m); break;
    case Play::up: z(P) = current(z, m) - h_ / 2; break;
    case Play::down: z(P) = current(z, m) + h_ / 2; break;
    case Play::hold: break;
  }
}

Mode HybridPlant::apply_transition(Vec& z, const Mode& m, std::uint8_t tr) const {
  Mode n = m;
  switch (tr) {
    case kSatToHi: n.sat = Sat::hi; break;
    case kSatToLo: n.sat = Sat::lo; break;
    case kSatToNone: n.sat = Sat::none; break;
    case kPlayToUp:
      n.play = Play::up;
      z(P) = current(z, m) - h_ / 2;
      break;
    case kPlayToDown:
      n.play = Play::down;
      z(P) = current(z, m) + h_ / 2;
      break;
    case kPlayToHold: n.play = Play::hold; break;
    case kZoneToAbove: n.zone = Zone::above; break;
    case kZoneToInside: n.zone = Zone::inside; break;
    case kZoneToBelow: n.zone = Zone::below; break;
    case kFricFromPos:
    case kFricFromNeg: {
      const double f = current(z, m) - off_;
      z(W) = 0.0;
      if (f > fcpos_) n.fric = Fric::pos;
      else if (f < -fcneg_) n.fric = Fric::neg;
      else n.fric = Fric::stick;
      if (n.fric == m.fric) n.fric = Fric::stick;  // cannot keep slipping the same way through 0
      break;
    }
    case kFricToPos: n.fric = Fric::pos; break;
    case kFricToNeg: n.fric = Fric::neg; break;
    default: break;
  }
  if (n.play != m.play && (n.play == Play::up || n.play == Play::down) && has_zone_) {
    // The play output jumped onto the follow line: re-derive the dead-zone region.
    const double p = z(P);
    n.zone = p > dpos_ ? Zone::above : (p < -dneg_ ? Zone::below : Zone::inside);
  }
  return n;
}

void HybridPlant::make_consistent(Vec& z, Mode& m, double t, std::vector<SwitchEvent>* events,
                                  TrajectoryObserver* observer) const {
  for (int iter = 0; iter < 32; ++iter) {
    const ModeData& d = data(m);
    bool fired = false;
    for (const Guard& g : d.guards) {
      if (g.row.dot(z) < 0) {
        if (observer) observer->transition(m, z, g.transition);
        m = apply_transition(z, m, g.transition);
        if (events) events->push_back({t, g.kind});
        fired = true;
        break;
      }
    }
    if (!fired) return;
  }
  throw NumericalError(fmt::format(
      "switching modes chatter at t = {} s (more than 32 transitions without time advancing)", t));
}

const Mat& HybridPlant::phi(const Mode& m, double dt) const {
  const ModeData& d = data(m);
  auto& dm = const_cast<ModeData&>(d);
  if (!same_step(dm.phi_dt, dt)) {
    dm.phi = (d.M * dt).exp();
    dm.phi_dt = dt;
  }
  return dm.phi;
}

Vec propagate_taylor(const Mat& M, const Vec& z, double t) {
  if (t <= 0) return z;
  const double norm = M.cwiseAbs().rowwise().sum().maxCoeff() * t;
  const int n = std::max(1, static_cast<int>(std::ceil(norm / 0.5)));
  const double h = t / n;
  Vec x = z;
  for (int s = 0; s < n; ++s) {
    Vec term = x, sum = x;
    for (int k = 1; k <= 20; ++k) {
      term = (M.lazyProduct(term) * (h / k)).eval();  // lazyProduct does not see aliasing
      sum += term;
      if (term.cwiseAbs().maxCoeff() <= 1e-18 * sum.cwiseAbs().maxCoeff()) break;
    }
    x = sum;
  }
  return x;
}

}  // namespace axisid::axis::detail

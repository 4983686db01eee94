#include "axisid/ident/fit.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include <fmt/format.h>

#include "axisid/axis/errors.hpp"
#include "initial_guess.hpp"
#include "nlopt_backend.hpp"

namespace axisid::ident {

using axis::Param;

std::string_view to_string(FitInitialStatePolicy p) noexcept {
  switch (p) {
    case FitInitialStatePolicy::zero: return "zero";
    case FitInitialStatePolicy::model: return "model";
    case FitInitialStatePolicy::log: return "log";
    case FitInitialStatePolicy::estimate: return "estimate";
  }
  return "?";
}
FitInitialStatePolicy parse_fit_initial_state_policy(std::string_view s) {
  if (s == "zero") return FitInitialStatePolicy::zero;
  if (s == "model") return FitInitialStatePolicy::model;
  if (s == "log") return FitInitialStatePolicy::log;
  if (s == "estimate") return FitInitialStatePolicy::estimate;
  throw std::invalid_argument(
      fmt::format("unknown initial-state policy '{}' (valid: zero, model, log, estimate)", s));
}
std::string_view to_string(GlobalAlgorithm a) noexcept {
  switch (a) {
    case GlobalAlgorithm::none: return "none";
    case GlobalAlgorithm::crs2: return "crs2";
    case GlobalAlgorithm::isres: return "isres";
    case GlobalAlgorithm::direct_l: return "direct_l";
  }
  return "?";
}
std::string_view to_string(LocalAlgorithm a) noexcept {
  switch (a) {
    case LocalAlgorithm::bobyqa: return "bobyqa";
    case LocalAlgorithm::sbplx: return "sbplx";
    case LocalAlgorithm::neldermead: return "neldermead";
  }
  return "?";
}
GlobalAlgorithm parse_global_algorithm(std::string_view s) {
  for (auto a : {GlobalAlgorithm::none, GlobalAlgorithm::crs2, GlobalAlgorithm::isres,
                 GlobalAlgorithm::direct_l})
    if (to_string(a) == s) return a;
  throw std::invalid_argument(
      fmt::format("unknown global algorithm '{}' (valid: none, crs2, isres, direct_l)", s));
}
LocalAlgorithm parse_local_algorithm(std::string_view s) {
  for (auto a : {LocalAlgorithm::bobyqa, LocalAlgorithm::sbplx, LocalAlgorithm::neldermead})
    if (to_string(a) == s) return a;
  throw std::invalid_argument(
      fmt::format("unknown local algorithm '{}' (valid: bobyqa, sbplx, neldermead)", s));
}

std::string FitOptions::check() const {
  if (global_max_evaluations < 0) return "global_max_evaluations must be >= 0";
  if (local_max_evaluations < 1) return "local_max_evaluations must be >= 1";
  if (multistart < 1) return "multistart must be >= 1";
  if (dispersion_starts < 0) return "dispersion_starts must be >= 0";
  if (!(xtol_rel > 0) || !(ftol_rel > 0)) return "xtol_rel and ftol_rel must be > 0";
  if (!(box_factor > 1)) return "box_factor must be > 1";
  for (double w : {weight_u, weight_i, weight_w, weight_q})
    if (!(w >= 0) || !std::isfinite(w)) return "weights must be finite and >= 0";
  return {};
}

std::string FitSummary::brief_report() const {
  return fmt::format("{}: cost {:.6g} -> {:.6g}, {} evaluations, {:.2f} s ({})",
                     converged ? "converged" : "NOT converged", initial_cost, final_cost,
                     evaluations, seconds, termination);
}

std::string FitSummary::full_report() const {
  std::string s = brief_report() + "\n";
  for (const auto& st : stages) {
    s += fmt::format("  stage {:<18} [{}]: cost {:.6g} -> {:.6g}, {} evaluations, {:.2f} s, {}\n",
                     st.name, fmt::join(st.parameters, ", "), st.initial_cost, st.final_cost,
                     st.evaluations, st.seconds, st.termination);
  }
  for (const auto& n : notes) s += "  initial guess: " + n + "\n";
  for (const auto& w : warnings) s += "  warning: " + w + "\n";
  return s;
}

namespace {

enum class Kind { current_loop, closed_loop, open_loop };
enum class Stage { electronic, electromechanical, joint };

struct Residual {
  std::size_t experiment = 0;
  std::string name;
  Eigen::VectorXd y;
  double scale = 1.0;
  double weight = 1.0;
};

struct Setup {
  const Experiment* e = nullptr;
  Kind kind = Kind::open_loop;
  Eigen::VectorXd ref, dist;
  std::optional<Eigen::VectorXd> u, i, w, q;
  axis::InitialState x0;
};

double spread(const Eigen::VectorXd& y) {
  const double m = y.mean();
  const double sd = std::sqrt((y.array() - m).square().mean());
  const double rms = std::sqrt(y.array().square().mean());
  const double s = sd > 1e-12 * std::max(1.0, rms) ? sd : rms;
  return s > 0 ? s : 1.0;
}

// A free unknown: a model parameter or one experiment's initial q0 / w0.
struct Unknown {
  std::optional<Param> param;
  int experiment = -1;
  bool is_q0 = false;
  std::string name;
  double lo = 0, hi = 1;
  bool log_scale = false;
};

class Problem {
 public:
  Problem(const axis::ModelFile& base, std::vector<Setup>& setups, const FitOptions& opt)
      : base_(base), setups_(setups), opt_(opt) {}

  void configure(Stage stage, std::vector<Unknown> unknowns) {
    stage_ = stage;
    unknowns_ = std::move(unknowns);
  }
  const std::vector<Unknown>& unknowns() const { return unknowns_; }
  axis::ModelFile& base() { return base_; }

  Eigen::VectorXd to_unit(const Eigen::VectorXd& p) const {
    Eigen::VectorXd u(p.size());
    for (Eigen::Index k = 0; k < p.size(); ++k) {
      const auto& x = unknowns_[k];
      const double v = std::clamp(p(k), x.lo, x.hi);
      u(k) = x.hi == x.lo ? 0.5
             : x.log_scale ? std::log(v / x.lo) / std::log(x.hi / x.lo)
                           : (v - x.lo) / (x.hi - x.lo);
    }
    return u;
  }
  Eigen::VectorXd to_phys(const Eigen::VectorXd& u) const {
    Eigen::VectorXd p(u.size());
    for (Eigen::Index k = 0; k < u.size(); ++k) {
      const auto& x = unknowns_[k];
      const double s = std::clamp(u(k), 0.0, 1.0);
      p(k) = x.log_scale ? x.lo * std::pow(x.hi / x.lo, s) : x.lo + s * (x.hi - x.lo);
    }
    return p;
  }
  Eigen::VectorXd current() const {
    Eigen::VectorXd p(unknowns_.size());
    for (std::size_t k = 0; k < unknowns_.size(); ++k) {
      const auto& x = unknowns_[k];
      p(k) = x.param ? base_.model[*x.param]
             : x.is_q0 ? setups_[x.experiment].x0.q : setups_[x.experiment].x0.w;
    }
    return p;
  }
  void apply(const Eigen::VectorXd& p) {
    for (std::size_t k = 0; k < unknowns_.size(); ++k) {
      const auto& x = unknowns_[k];
      if (x.param) base_.model.set(*x.param, p(k));
      else if (x.is_q0) setups_[x.experiment].x0.q = p(k);
      else setups_[x.experiment].x0.w = p(k);
    }
  }

  // Residual vector (weighted, normalised by the channel's spread) at physical values p.
  // `sigma` (per residual block) replaces the spread when given (uncertainty analysis).
  Eigen::VectorXd residuals(const Eigen::VectorXd& p, std::vector<Residual>* blocks = nullptr,
                            const std::vector<double>* sigma = nullptr) const {
    axis::ModelFile mf = base_;
    std::vector<axis::InitialState> x0(setups_.size());
    for (std::size_t e = 0; e < setups_.size(); ++e) x0[e] = setups_[e].x0;
    for (std::size_t k = 0; k < unknowns_.size(); ++k) {
      const auto& x = unknowns_[k];
      if (x.param) mf.model.set(*x.param, p(k));
      else if (x.is_q0) x0[x.experiment].q = p(k);
      else x0[x.experiment].w = p(k);
    }
    std::vector<Residual> out;
    axis::SimulationOptions so;
    so.integrator = opt_.integrator;
    so.blowup = 1e9;
    const axis::SensorConfig sensor = mf.controller ? mf.controller->sensor : axis::SensorConfig{};
    for (std::size_t e = 0; e < setups_.size(); ++e) {
      const Setup& s = setups_[e];
      const auto& t = s.e->t();
      auto add = [&](const char* name, const Eigen::VectorXd& y, const Eigen::VectorXd& ys,
                     double weight) {
        if (weight <= 0) return;
        Residual r{e, name, y - ys, spread(y), weight};
        out.push_back(std::move(r));
      };
      if (stage_ == Stage::electronic) {
        if (s.kind != Kind::current_loop) continue;
        const auto r = axis::simulate_open_loop(mf.model, t, *s.u, so, x0[e], sensor);
        add("i", *s.i, r.i, opt_.weight_i);
      } else if (stage_ == Stage::electromechanical) {
        if (!s.i || !s.w || s.kind == Kind::current_loop) continue;
        axis::AxisStructure st = mf.model.structure();
        st.electronic = axis::Electronic::static_gain;
        axis::AxisModel em(st);
        for (int k = 0; k < axis::kParamCount; ++k) em.set(Param(k), mf.model[Param(k)]);
        em.set(Param::K, 1.0);
        em.set(Param::i_max, std::numeric_limits<double>::infinity());
        const auto r = axis::simulate_open_loop(em, t, *s.i, so, x0[e], sensor);
        add("w", *s.w, sensor.resolution > 0 ? r.w_m : r.w, opt_.weight_w);
        if (s.q) add("q", *s.q, r.q_m, opt_.weight_q);
      } else {
        if (s.kind == Kind::current_loop) {
          const auto r = axis::simulate_open_loop(mf.model, t, *s.u, so, x0[e], sensor);
          add("i", *s.i, r.i, opt_.weight_i);
          continue;
        }
        axis::SimulationResult r;
        if (s.kind == Kind::closed_loop) {
          r = axis::simulate_closed_loop(mf.model, *mf.controller, t, s.ref, s.dist, so, x0[e]);
          if (s.u) add("u", *s.u, r.u, opt_.weight_u);
        } else {
          r = axis::simulate_open_loop(mf.model, t, *s.u, so, x0[e], sensor);
        }
        if (s.i) add("i", *s.i, r.i, opt_.weight_i);
        if (s.w) add("w", *s.w, sensor.resolution > 0 || s.kind == Kind::closed_loop ? r.w_m : r.w,
                     opt_.weight_w);
        if (s.q) add("q", *s.q, r.q_m, opt_.weight_q);
      }
    }
    Eigen::Index n = 0;
    for (const auto& r : out) n += r.y.size();
    Eigen::VectorXd v(n);
    Eigen::Index at = 0;
    for (std::size_t b = 0; b < out.size(); ++b) {
      const auto& r = out[b];
      const double scale = sigma ? (*sigma)[b] : r.scale;
      const double f = std::sqrt(r.weight / static_cast<double>(r.y.size())) / scale;
      v.segment(at, r.y.size()) = r.y * (sigma ? 1.0 / scale : f);
      at += r.y.size();
    }
    if (blocks) *blocks = std::move(out);
    return v;
  }

  double cost(const Eigen::VectorXd& unit) {
    ++evaluations_;
    try {
      const Eigen::VectorXd r = residuals(to_phys(unit));
      const double c = r.squaredNorm();
      return std::isfinite(c) ? c : 1e30;
    } catch (const NumericalError&) {
      ++failures_;
      return 1e30;  // a diverging trial model: worst possible, never the optimum
    }
  }
  int evaluations() const { return evaluations_; }
  int failures() const { return failures_; }

 private:
  axis::ModelFile base_;
  std::vector<Setup>& setups_;
  const FitOptions& opt_;
  Stage stage_ = Stage::joint;
  std::vector<Unknown> unknowns_;
  int evaluations_ = 0, failures_ = 0;
};

bool positive_param(Param p) {
  switch (p) {
    case Param::w0: case Param::xi: case Param::T: case Param::M: return true;
    default: return false;
  }
}

void report(const FitOptions& o, const std::string& msg) {
  if (o.progress) o.progress(msg);
}

// Global then local (multi-start) minimisation of the configured problem; applies the best.
// Ends of the local runs of a stage, in physical units, with their costs.
using Ends = std::vector<std::pair<double, Eigen::VectorXd>>;

StageSummary run_stage(Problem& prob, const std::string& name, const FitOptions& o,
                       bool global, Ends* ends = nullptr, int extra_starts = 0) {
  const auto t0 = std::chrono::steady_clock::now();
  StageSummary st;
  st.name = name;
  for (const auto& u : prob.unknowns()) st.parameters.push_back(u.name);
  const int ev0 = prob.evaluations();
  const Eigen::VectorXd start = prob.to_unit(prob.current());
  st.initial_cost = prob.cost(start);
  std::vector<std::pair<double, Eigen::VectorXd>> visited;
  visited.emplace_back(st.initial_cost, start);
  if (global && o.global != GlobalAlgorithm::none && o.global_max_evaluations > 0) {
    report(o, fmt::format("{}: global search ({}, {} evaluations) over {} parameters", name,
                          to_string(o.global), o.global_max_evaluations, start.size()));
    detail::minimize_global([&](const Eigen::VectorXd& x) { return prob.cost(x); }, start,
                            o.global, o.global_max_evaluations, o.seed,
                            [&](const Eigen::VectorXd& x, double f) { visited.emplace_back(f, x); });
  }
  std::sort(visited.begin(), visited.end(),
            [](const auto& a, const auto& b) { return a.first < b.first; });
  std::vector<Eigen::VectorXd> starts;
  for (const auto& [f, x] : visited) {
    if (static_cast<int>(starts.size()) >= (global ? o.multistart : 1)) break;
    bool distinct = true;
    for (const auto& s : starts) distinct = distinct && (s - x).cwiseAbs().maxCoeff() > 0.05;
    if (distinct) starts.push_back(x);
  }
  // Extra starts around the first one (deterministic offsets of 5 %, 10 %, ... of the box): the spread
  // of their ends measures how precisely the optimiser can settle on this cost surface.
  for (int k = 0; k < extra_starts; ++k) {
    Eigen::VectorXd x = starts.front();
    for (Eigen::Index j = 0; j < x.size(); ++j) {
      const double sign = ((j + k) % 2 == 0) ? 1.0 : -1.0;
      x(j) = std::clamp(x(j) + sign * 0.05 * (k + 1), 0.0, 1.0);
    }
    starts.push_back(x);
  }
  detail::MinimizeResult best;
  best.f = std::numeric_limits<double>::infinity();
  for (std::size_t k = 0; k < starts.size(); ++k) {
    auto r = detail::minimize_local([&](const Eigen::VectorXd& x) { return prob.cost(x); },
                                    starts[k], o.local, o.local_max_evaluations, o.xtol_rel,
                                    o.ftol_rel);
    report(o, fmt::format("{}: local start {}/{} ({}): cost {:.6g}, {} evaluations, {}", name,
                          k + 1, starts.size(), to_string(o.local), r.f, r.evaluations,
                          r.termination));
    if (ends) ends->emplace_back(r.f, prob.to_phys(r.x));
    if (r.f < best.f) best = r;
  }
  prob.apply(prob.to_phys(best.x));
  st.final_cost = best.f;
  st.termination = best.termination;
  st.evaluations = prob.evaluations() - ev0;
  st.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return st;
}

}  // namespace

FitResult fit(const axis::ModelFile& tmpl, const DataSet& data, const FitOptions& o) {
  const auto t_start = std::chrono::steady_clock::now();
  if (auto msg = o.check(); !msg.empty()) throw std::invalid_argument(msg);
  if (data.experiments.empty()) throw std::invalid_argument("fit needs at least one log");
  tmpl.model.validate();
  const auto& st = tmpl.model.structure();
  const bool has_ctl = tmpl.controller && tmpl.controller->type != axis::ControllerType::none;
  const char* ref_name =
      has_ctl ? (tmpl.controller->type == axis::ControllerType::velocity_pi ? "w_ref" : "q_ref")
              : "";

  // --- classify the experiments ---------------------------------------------------------------
  std::vector<Setup> setups;
  for (const auto& e : data.experiments) {
    Setup s;
    s.e = &e;
    auto opt_ch = [&](const char* n) -> std::optional<Eigen::VectorXd> {
      if (e.has(n)) return e.channel(n);
      return std::nullopt;
    };
    s.u = opt_ch("u");
    s.i = opt_ch("i");
    s.w = opt_ch("w");
    s.q = opt_ch("q");
    if (s.u && s.i && e.Ts() <= 2e-4 && !e.has("w_ref") && !e.has("q_ref")) {
      s.kind = Kind::current_loop;
    } else if (has_ctl && e.has(ref_name)) {
      s.kind = Kind::closed_loop;
      s.ref = e.channel(ref_name);
      if (e.has("d")) s.dist = e.channel("d");
      if (std::abs(e.Ts() - tmpl.controller->Ts) > 1e-3 * tmpl.controller->Ts) {
        throw InputError(e.source(), "",
                         fmt::format("closed-loop log sampled at {} s but the controller runs at "
                                     "Ts = {} s", e.Ts(), tmpl.controller->Ts));
      }
    } else {
      if (!s.u) {
        throw InputError(e.source(), "channel 'u'",
                         has_ctl ? fmt::format("missing: an open-loop log needs the command u "
                                               "(or give the reference '{}' for closed loop)",
                                               ref_name)
                                 : "missing: an open-loop log needs the command u");
      }
      s.kind = Kind::open_loop;
    }
    if (!s.i && !s.w && !s.q && !(s.kind == Kind::closed_loop && s.u)) {
      throw InputError(e.source(), "", "no output channel to compare (i, w or q)");
    }
    if (o.initial_state == FitInitialStatePolicy::log) {
      if (s.q) s.x0.q = (*s.q)(0);
      if (s.w) s.x0.w = (*s.w)(0);
    } else if (tmpl.initial_state && o.initial_state == FitInitialStatePolicy::model) {
      s.x0 = *tmpl.initial_state;
    }
    setups.push_back(std::move(s));
  }

  // --- initial guess from the data --------------------------------------------------------------
  axis::ModelFile start = tmpl;
  auto& m = start.model;
  auto given = [&](Param p) { return tmpl.record(p).given || tmpl.record(p).fixed; };
  std::vector<std::string> notes;
  std::vector<Eigen::VectorXd> cu, ci;
  std::vector<double> cts;
  for (const auto& s : setups)
    if (s.kind == Kind::current_loop) {
      cu.push_back(*s.u);
      ci.push_back(*s.i);
      cts.push_back(s.e->Ts());
    }
  if (st.electronic == axis::Electronic::second_order) {
    const auto g = cu.empty() ? std::nullopt : detail::guess_electronic(cu, ci, cts);
    if (g) {
      if (!given(Param::K)) m.set(Param::K, g->K);
      if (!given(Param::w0)) m.set(Param::w0, g->w0);
      if (!given(Param::xi)) m.set(Param::xi, g->xi);
      notes.push_back(fmt::format("electronic guess (ARX 2,2): K {:.4g}, w0 {:.4g}, xi {:.4g}",
                                  g->K, g->w0, g->xi));
    } else {
      const double Ts = data.experiments.front().Ts();
      if (!given(Param::w0)) m.set(Param::w0, 0.5 / Ts);
      notes.push_back("no current-loop log: electronic guess from the sample time");
    }
  } else if (!given(Param::K) && cu.size()) {
    m.set(Param::K, ci.front().dot(cu.front()) / std::max(1e-300, cu.front().squaredNorm()));
  }
  // Current (or K u) and velocity for the drive and mechanics guesses.
  std::vector<Eigen::VectorXd> fi, fw, fq;
  std::vector<double> fts;
  for (const auto& s : setups) {
    if (s.kind == Kind::current_loop) continue;
    Eigen::VectorXd force = s.i ? *s.i : (s.u ? Eigen::VectorXd(m[Param::K] * *s.u) : Eigen::VectorXd());
    if (force.size() == 0) continue;
    if (s.w) {
      fi.push_back(force);
      fw.push_back(*s.w);
      fts.push_back(s.e->Ts());
    }
    if (s.q) fq.push_back(*s.q);
  }
  const bool deadzone = st.nonlinearity == axis::Nonlinearity::deadzone_hysteresis ||
                        st.nonlinearity == axis::Nonlinearity::deadzone_hysteresis_asymmetric;
  const bool coulomb = st.nonlinearity == axis::Nonlinearity::coulomb_viscous ||
                       st.nonlinearity == axis::Nonlinearity::coulomb_viscous_asymmetric;
  if (deadzone || st.nonlinearity == axis::Nonlinearity::none) {
    if (!fi.empty()) {
      if (auto g = detail::guess_deadzone(fi, fw, fts)) {
        if (deadzone && !given(Param::h)) m.set(Param::h, g->h);
        if (!given(Param::d)) m.set(Param::d, g->d);
        if (!given(Param::d_pos)) m.set(Param::d_pos, g->d / 2);
        if (!given(Param::d_neg)) m.set(Param::d_neg, g->d / 2);
        if (st.mechanics == axis::Mechanics::first_order) {
          if (!given(Param::k)) m.set(Param::k, g->k);
          if (!given(Param::T)) m.set(Param::T, g->T);
        } else {
          if (!given(Param::Fv)) m.set(Param::Fv, 1.0 / g->k);
          if (!given(Param::M)) m.set(Param::M, g->T / g->k);
        }
        notes.push_back(fmt::format("drive guess (grid + ARX 1,1): h {:.4g}, d {:.4g}, k {:.4g}, "
                                    "T {:.4g}", g->h, g->d, g->k, g->T));
      }
    }
  } else if (coulomb) {
    std::vector<Eigen::VectorXd> ff, qq;
    std::vector<double> ts;
    for (const auto& s : setups) {
      if (s.kind == Kind::current_loop || !s.q) continue;
      if (s.i) ff.push_back(*s.i);
      else if (s.u) ff.push_back(m[Param::K] * *s.u);
      else continue;
      qq.push_back(*s.q);
      ts.push_back(s.e->Ts());
    }
    const bool asym = st.nonlinearity == axis::Nonlinearity::coulomb_viscous_asymmetric;
    if (auto g = qq.empty() ? std::nullopt : detail::guess_friction(ff, qq, ts, asym)) {
      if (!given(Param::Fc)) m.set(Param::Fc, 0.5 * (g->Fc_pos + g->Fc_neg));
      if (!given(Param::Fc_pos)) m.set(Param::Fc_pos, g->Fc_pos);
      if (!given(Param::Fc_neg)) m.set(Param::Fc_neg, g->Fc_neg);
      if (!given(Param::offset)) m.set(Param::offset, g->offset);
      const double fv = std::max(0.5 * (g->Fv_pos + g->Fv_neg), 1e-9);
      if (st.mechanics == axis::Mechanics::inertia) {
        if (!given(Param::M)) m.set(Param::M, g->M);
        if (!given(Param::Fv)) m.set(Param::Fv, fv);
        if (!given(Param::Fv_pos)) m.set(Param::Fv_pos, std::max(g->Fv_pos, 1e-9));
        if (!given(Param::Fv_neg)) m.set(Param::Fv_neg, std::max(g->Fv_neg, 1e-9));
      } else {
        if (!given(Param::k)) m.set(Param::k, 1.0 / fv);
        if (!given(Param::T)) m.set(Param::T, g->M / fv);
      }
      notes.push_back(fmt::format("friction guess (IDIM-LS): M {:.5g}, Fv {:.5g}/{:.5g}, Fc "
                                  "{:.5g}/{:.5g}, offset {:.5g}", g->M, g->Fv_pos, g->Fv_neg,
                                  g->Fc_pos, g->Fc_neg, g->offset));
    }
  }
  if (auto msg = m.check(); !msg.empty()) {
    // A guess outside the valid range (e.g. a negative LS estimate): back to neutral values.
    notes.push_back("initial guess partly invalid (" + msg + "): neutral values used");
    for (Param p : axis::structure_parameters(st))
      if (!given(p)) m.set(p, axis::AxisModel(st)[p]);
    if (!given(Param::T)) m.set(Param::T, 0.5);
  }
  for (const auto& n : notes) report(o, n);

  // --- unknowns with bounds -------------------------------------------------------------------
  auto bounds_for = [&](Param p) {
    const double g = m[p];
    const auto& rec = tmpl.record(p);
    Unknown u;
    u.param = p;
    u.name = std::string(axis::parameter_name(p));
    if (rec.bounds) {
      u.lo = (*rec.bounds)[0];
      u.hi = (*rec.bounds)[1];
    } else if (positive_param(p) || ((p == Param::K || p == Param::k) && g > 0)) {
      u.lo = g / o.box_factor;
      u.hi = g * o.box_factor;
    } else if (p == Param::K || p == Param::k) {
      u.lo = g * o.box_factor;
      u.hi = g / o.box_factor;
    } else if (p == Param::tau_z) {
      u.lo = 0;
      u.hi = std::max(3 * g, 3.0 / m[Param::w0]);
    } else if (p == Param::offset) {
      const double span = std::max({std::abs(g), m[Param::Fc], m[Param::Fc_pos], 1e-6});
      u.lo = g - span;
      u.hi = g + span;
    } else {  // h, d, d_pos, d_neg, Fc, Fc_pos, Fc_neg, Fv, Fv_pos, Fv_neg: >= 0
      double scale = g;
      if (p == Param::h || p == Param::d || p == Param::d_pos || p == Param::d_neg) {
        scale = std::max(g, 0.1 * std::max(m[Param::h], m[Param::d]) + 1e-6);
      }
      u.lo = 0;
      u.hi = std::max(o.box_factor * scale, 1e-6);
    }
    u.log_scale = u.lo > 0 && u.hi / u.lo > 4;
    m.set(p, std::clamp(g, u.lo, u.hi));
    return u;
  };
  std::vector<Unknown> all;
  for (Param p : axis::structure_parameters(st))
    if (!tmpl.record(p).fixed) all.push_back(bounds_for(p));
  if (o.initial_state == FitInitialStatePolicy::estimate) {
    for (std::size_t e = 0; e < setups.size(); ++e) {
      if (setups[e].kind == Kind::current_loop || !setups[e].q) continue;
      const double q0 = (*setups[e].q)(0);
      const double span = std::max(1e-3, spread(*setups[e].q) * 0.1);
      Unknown uq{std::nullopt, static_cast<int>(e), true,
                 fmt::format("q0[{}]", setups[e].e->name()), q0 - span, q0 + span, false};
      setups[e].x0.q = q0;
      all.push_back(uq);
    }
  }
  if (all.empty()) throw std::invalid_argument("every parameter is fixed: nothing to fit");

  Problem prob(start, setups, o);
  FitResult res;
  auto subset = [&](const std::vector<Param>& ps) {
    std::vector<Unknown> out;
    for (const auto& u : all)
      if (u.param && std::find(ps.begin(), ps.end(), *u.param) != ps.end()) out.push_back(u);
    return out;
  };
  bool electronic_done = false, mech_done = false;
  if (o.staged) {
    if (st.electronic == axis::Electronic::second_order && !cu.empty()) {
      auto u = subset({Param::K, Param::w0, Param::xi, Param::tau_z});
      if (!u.empty()) {
        prob.configure(Stage::electronic, u);
        res.summary.stages.push_back(run_stage(prob, "electronic", o, true));
        electronic_done = true;
      }
    }
    bool have_iw = false;
    for (const auto& s : setups) have_iw = have_iw || (s.kind != Kind::current_loop && s.i && s.w);
    if (have_iw) {
      std::vector<Param> ps;
      for (Param p : axis::structure_parameters(st))
        if (p != Param::K && p != Param::w0 && p != Param::xi && p != Param::tau_z) ps.push_back(p);
      auto u = subset(ps);
      if (!u.empty()) {
        prob.configure(Stage::electromechanical, u);
        res.summary.stages.push_back(run_stage(prob, "electromechanical", o, true));
        mech_done = true;
      }
    }
  }
  // Joint stage: every unknown, every channel; global only when the stages did not prepare it.
  // The search box is re-centred on the staged estimate.
  const bool prepared = electronic_done && mech_done;
  if (prepared) {
    for (auto& u : all) {
      if (!u.param || tmpl.record(*u.param).bounds) continue;
      const double v = prob.base().model[*u.param];
      if (u.log_scale) {
        u.lo = std::max(u.lo, v / 1.5);
        u.hi = std::min(u.hi, v * 1.5);
      }
    }
  }
  prob.configure(Stage::joint, all);
  Ends ends;
  res.summary.stages.push_back(
      run_stage(prob, "joint", o, !prepared, &ends, o.dispersion_starts));
  const auto& last = res.summary.stages.back();
  res.summary.termination = last.termination;
  res.summary.iterations = last.evaluations;
  res.summary.initial_cost = res.summary.stages.front().initial_cost;
  res.summary.final_cost = last.final_cost;
  res.summary.converged = last.termination == "xtol reached" || last.termination == "ftol reached" ||
                          last.termination == "success" || last.termination == "roundoff limited";
  if (prob.failures() > 0) {
    res.summary.warnings.push_back(fmt::format(
        "{} trial models diverged during the search (scored as worst cost)", prob.failures()));
  }

  // --- uncertainty from the Jacobian at the optimum --------------------------------------------
  report(o, "uncertainty: Jacobian at the optimum");
  const Eigen::VectorXd p_opt = prob.current();
  std::vector<Residual> blocks;
  prob.residuals(p_opt, &blocks);
  // Sandwich covariance of the weighted least-squares estimate: with J the Jacobian of the
  // weighted residuals (the optimised cost is |r_w|^2, r_w = W^1/2 r), A = J'J and
  // B = J' diag(W_b sigma_b^2 c_b) J, cov = A^-1 B A^-1, where sigma_b is the residual RMS of
  // block b at the optimum and c_b = 1 + 2 sum (1 - l/(L+1)) rho_l (Bartlett) corrects for the
  // residual's autocorrelation. It reduces to the classical s^2 (J'J)^-1 for one white block.
  // The difference step is large against the cost's small-scale roughness (an encoder edge
  // moving by one count), so J holds the sensitivities of the smooth part of the response.
  constexpr double kJacobianStep = 1e-3;
  const Eigen::VectorXd r0 = prob.residuals(p_opt);
  const auto np = p_opt.size();
  Eigen::MatrixXd J(r0.size(), np);
  for (Eigen::Index k = 0; k < np; ++k) {
    const auto& u = prob.unknowns()[k];
    const double h = kJacobianStep * std::max(std::abs(p_opt(k)), 1e-2 * (u.hi - u.lo));
    // Central differences, one-sided at a bound (the model is invalid beyond some bounds).
    Eigen::VectorXd pp = p_opt, pm = p_opt;
    pp(k) = std::min(p_opt(k) + h, std::max(u.hi, p_opt(k)));
    pm(k) = std::max(p_opt(k) - h, std::min(u.lo, p_opt(k)));
    if (pp(k) == pm(k)) {
      J.col(k).setZero();
      continue;
    }
    J.col(k) = (prob.residuals(pp) - prob.residuals(pm)) / (pp(k) - pm(k));
  }
  Eigen::MatrixXd B = Eigen::MatrixXd::Zero(np, np);
  {
    Eigen::Index at = 0;
    for (const auto& b : blocks) {
      const auto n = b.y.size();
      const double var = b.y.squaredNorm() / static_cast<double>(n);
      const double w = b.weight / (static_cast<double>(n) * b.scale * b.scale);
      const Eigen::VectorXd e = b.y.array() - b.y.mean();
      const double c0 = e.squaredNorm();
      const Eigen::Index L = std::min<Eigen::Index>(200, n / 10);
      double c = 1.0;
      for (Eigen::Index l = 1; c0 > 0 && l <= L; ++l) {
        const double rho = e.head(n - l).dot(e.tail(n - l)) / c0;
        c += 2.0 * (1.0 - static_cast<double>(l) / (L + 1)) * rho;
      }
      c = std::max(c, 1.0);
      const auto Jb = J.middleRows(at, n);
      B += (w * var * c) * (Jb.transpose() * Jb);
      at += n;
    }
  }
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(J, Eigen::ComputeThinV);
  const Eigen::VectorXd sv = svd.singularValues();
  Eigen::VectorXd inv = Eigen::VectorXd::Zero(np);
  for (Eigen::Index k = 0; k < np; ++k) {
    if (sv(k) > 1e-10 * sv(0)) {
      inv(k) = 1.0 / (sv(k) * sv(k));
    } else {
      const Eigen::VectorXd dir = svd.matrixV().col(k);
      Eigen::Index worst;
      dir.cwiseAbs().maxCoeff(&worst);
      res.summary.warnings.push_back(fmt::format(
          "rank deficient: the data cannot identify '{}' (singular value {:.3g} of {:.3g}); its "
          "standard error is not meaningful", prob.unknowns()[worst].name, sv(k), sv(0)));
    }
  }
  const Eigen::MatrixXd Ainv = svd.matrixV() * inv.asDiagonal() * svd.matrixV().transpose();
  const Eigen::MatrixXd cov = Ainv * B * Ainv;
  Eigen::VectorXd sd_stat = cov.diagonal().cwiseMax(0).cwiseSqrt();
  // Numerical part: spread of the local ends whose cost is within 1 % of the best.
  Eigen::VectorXd sd_num = Eigen::VectorXd::Zero(np);
  {
    double fbest = std::numeric_limits<double>::infinity();
    for (const auto& [f, x] : ends) fbest = std::min(fbest, f);
    std::vector<Eigen::VectorXd> good;
    for (const auto& [f, x] : ends)
      if (f <= fbest * (1 + 1e-2) + 1e-300) good.push_back(x);
    if (good.size() >= 2) {
      Eigen::VectorXd mean = Eigen::VectorXd::Zero(np);
      for (const auto& x : good) mean += x;
      mean /= static_cast<double>(good.size());
      for (const auto& x : good) sd_num += (x - mean).cwiseAbs2();
      sd_num = (sd_num / static_cast<double>(good.size() - 1)).cwiseSqrt();
    }
  }
  const Eigen::VectorXd sd = (sd_stat.cwiseAbs2() + sd_num.cwiseAbs2()).cwiseSqrt();
  res.correlation = Eigen::MatrixXd::Identity(np, np);
  for (Eigen::Index a = 0; a < np; ++a)
    for (Eigen::Index b = 0; b < np; ++b)
      if (a != b && sd(a) > 0 && sd(b) > 0) res.correlation(a, b) = cov(a, b) / (sd(a) * sd(b));
  for (Eigen::Index a = 0; a < np; ++a)
    for (Eigen::Index b = a + 1; b < np; ++b)
      if (std::abs(res.correlation(a, b)) > 0.99) {
        res.summary.warnings.push_back(fmt::format(
            "'{}' and '{}' are strongly correlated ({:.4f}): poorly separable from these data",
            prob.unknowns()[a].name, prob.unknowns()[b].name, res.correlation(a, b)));
      }

  // --- result -----------------------------------------------------------------------------------
  res.model = tmpl;
  res.model.model = prob.base().model;
  for (Eigen::Index k = 0; k < np; ++k) res.free_names.push_back(prob.unknowns()[k].name);
  const auto& un = tmpl.units;
  for (Param p : axis::structure_parameters(st)) {
    ParameterEstimate pe;
    pe.id = p;
    pe.name = std::string(axis::parameter_name(p));
    pe.unit = axis::parameter_unit(p, un.u, un.i, un.w);
    pe.value = res.model.model[p];
    pe.fixed = tmpl.record(p).fixed;
    pe.lower = pe.upper = pe.value;
    auto& rec = res.model.record(p);
    rec.given = true;
    for (Eigen::Index k = 0; k < np; ++k) {
      const auto& u = prob.unknowns()[k];
      if (u.param && *u.param == p) {
        pe.lower = u.lo;
        pe.upper = u.hi;
        pe.std_error = sd(k);
        pe.std_statistical = sd_stat(k);
        pe.std_numerical = sd_num(k);
        const double span = 1e-6 * (u.hi - u.lo);
        pe.at_bound = pe.value <= u.lo + span || pe.value >= u.hi - span;
        if (pe.at_bound && !(p == Param::tau_z && u.lo == 0 && pe.value <= span)) {
          res.summary.warnings.push_back(fmt::format(
              "'{}' = {:.6g} lies on its search bound [{:.6g}, {:.6g}]", pe.name, pe.value, u.lo, u.hi));
        }
      }
    }
    pe.ci_low = pe.value - 1.96 * pe.std_error;
    pe.ci_high = pe.value + 1.96 * pe.std_error;
    if (!pe.fixed) {
      rec.std = pe.std_error;
      rec.ci95 = std::array<double, 2>{pe.ci_low, pe.ci_high};
    }
    rec.bounds.reset();
    res.parameters.push_back(pe);
  }
  for (std::size_t e = 0; e < setups.size(); ++e) {
    res.initial_states.push_back(setups[e].x0);
    std::vector<std::string> ch;
    for (const auto& b : blocks)
      if (b.experiment == e) ch.push_back(b.name);
    res.residual_channels.push_back(ch);
  }
  res.summary.evaluations = prob.evaluations();
  res.summary.seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  res.summary.notes = notes;
  return res;
}

}  // namespace axisid::ident

#include "axisid/ident/fit.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <numbers>
#include <semaphore>
#include <stdexcept>
#include <system_error>
#include <thread>

#include <fmt/format.h>

#include "axisid/axis/errors.hpp"
#include "axisid/axis/sensitivity.hpp"
#include "initial_guess.hpp"
#include "initial_state.hpp"
#include "lm_backend.hpp"
#include "nlopt_backend.hpp"

namespace axisid::ident {

using axis::Param;

std::string FitOptions::check() const {
  if (global_max_evaluations < 0) return "global_max_evaluations must be >= 0";
  if (local_max_evaluations < 1) return "local_max_evaluations must be >= 1";
  if (max_iterations < 1) return "max_iterations must be >= 1";
  if (multistart < 1) return "multistart must be >= 1";
  if (threads < 1) return "threads must be >= 1";
  if (!(good_fit_cost > 0) || !std::isfinite(good_fit_cost)) return "good_fit_cost must be > 0";
  if (dispersion_starts < 0) return "dispersion_starts must be >= 0";
  if (!(xtol_rel > 0) || !(ftol_rel > 0)) return "xtol_rel and ftol_rel must be > 0";
  if (!(step_tolerance_se >= 0 && step_tolerance_se <= 1))
    return "step_tolerance_se must be in [0, 1]";
  if (!(box_factor > 1)) return "box_factor must be > 1";
  for (double w : {weight_u, weight_i, weight_w, weight_q})
    if (!(w >= 0) || !std::isfinite(w)) return "weights must be finite and >= 0";
  return {};
}

std::string FitSummary::brief_report() const {
  return fmt::format("{}: cost {:.6g} -> {:.6g}, {} evaluations, {:.2f} s ({})",
                     converged ? "converged" : "NOT converged", initial_cost, final_cost,
                     evaluations, seconds, to_string(termination));
}

std::string FitSummary::full_report() const {
  std::string s = brief_report() + "\n";
  for (const auto& st : stages) {
    s += fmt::format(
        "  stage {:<18} [{}]: cost {:.6g} -> {:.6g}, {} evaluations ({} Jacobians), "
        "{} iterations, {:.3f} s, {}\n",
        to_string(st.stage), fmt::join(st.parameters, ", "), st.initial_cost, st.final_cost,
        st.evaluations, st.jacobian_evaluations, st.iterations, st.seconds,
        to_string(st.termination));
    if (!st.solver_message.empty()) s += "    solver: " + st.solver_message + "\n";
    if (!st.decision.empty()) s += "    global search: " + st.decision + "\n";
  }
  for (const auto& l : logs) s += "  " + l + "\n";
  for (const auto& n : notes) s += "  initial guess: " + n + "\n";
  for (const auto& w : warnings) s += "  warning: " + w + "\n";
  return s;
}

namespace {

namespace ch = channel_names;

enum class Kind { current_loop, closed_loop, open_loop };
using Stage = FitStage;

// One residual channel of one experiment: y - y_sim, its spread (the normalisation) and weight.
struct Residual {
  std::size_t experiment = 0;
  std::string name;
  Eigen::VectorXd y;
  double scale = 1.0;
  double weight = 1.0;
};

// One experiment as the fit sees it: its kind, the channels it compares, its initial state.
struct Setup {
  const Experiment* e = nullptr;
  Kind kind = Kind::open_loop;
  std::string why;  ///< the classification and its reason, for the summary
  Eigen::VectorXd ref, dist;
  std::optional<Eigen::VectorXd> u, i, w, q;
  // spread() of u, i, w and q, which normalises their residuals (set by Problem: the data do not
  // change during a fit, and each spread is three passes over its channel).
  struct Scales {
    double u = 1, i = 1, w = 1, q = 1;
  } scale;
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

void report(const FitOptions& o, const std::string& msg) {
  if (o.progress) o.progress(msg);
}

bool positive_param(Param p) {
  switch (p) {
    case Param::w0:
    case Param::xi:
    case Param::T:
    case Param::M: return true;
    default: return false;
  }
}

// Asymmetric Coulomb friction: the force is i - offset - Fc_pos moving forward and
// i - offset + Fc_neg moving back, and the Karnopp stick band is offset - Fc_neg <= i <=
// offset + Fc_pos: the data see offset + Fc_pos and Fc_neg - offset only, never the three
// apart (a one-parameter family of identical models). When all three are free, the offset is
// held (at the template's value, else 0: the EMPS authors' asymmetric IDIM-LS convention, which
// has no offset) and the two Coulomb levels absorb it.
axis::ModelFile hold_redundant_offset(const axis::ModelFile& tmpl, std::string* note) {
  if (tmpl.model.structure().nonlinearity != axis::Nonlinearity::coulomb_viscous_asymmetric)
    return tmpl;
  for (Param p : {Param::offset, Param::Fc_pos, Param::Fc_neg})
    if (tmpl.record(p).fixed) return tmpl;
  axis::ModelFile out = tmpl;
  auto& rec = out.record(Param::offset);
  if (!rec.given) out.model.set(Param::offset, 0.0);
  rec.fixed = rec.given = true;
  *note = fmt::format(
      "offset held at {:g}: with asymmetric Coulomb friction only offset + Fc_pos and Fc_neg - "
      "offset are identifiable (moving and stuck alike); Fc_pos and Fc_neg absorb the offset, as "
      "in the asymmetric IDIM-LS (fix one of the three to choose another split)",
      out.model[Param::offset]);
  return out;
}

// --- step 1: classify the logs --------------------------------------------------------------

std::vector<Setup> classify_logs(const axis::ModelFile& tmpl, const DataSet& data,
                                 const FitOptions& o) {
  const bool has_ctl = tmpl.controller && tmpl.controller->type != axis::ControllerType::none;
  const char* ref_name = has_ctl ? (tmpl.controller->type == axis::ControllerType::velocity_pi
                                        ? ch::velocity_ref.data()
                                        : ch::position_ref.data())
                                 : "";
  std::vector<Setup> setups;
  for (const auto& e : data.experiments) {
    Setup s;
    s.e = &e;
    auto opt_ch = [&](std::string_view n) -> std::optional<Eigen::VectorXd> {
      if (e.has(n)) return e.channel(n);
      return std::nullopt;
    };
    s.u = opt_ch(ch::command);
    s.i = opt_ch(ch::current);
    s.w = opt_ch(ch::velocity);
    s.q = opt_ch(ch::position);
    // Current loop: u and i, sampled at 0.2 ms or faster, no reference. Closed loop: the
    // controller's reference. Otherwise open loop on u. The reason goes into the summary.
    const bool has_ref = e.has(ch::velocity_ref) || e.has(ch::position_ref);
    const std::string head = fmt::format("log '{}' (Ts = {:g} s): ", e.name(), e.Ts());
    if (s.u && s.i && e.Ts() <= 2e-4 && !has_ref) {
      s.kind = Kind::current_loop;
      s.why = head +
              "current loop (it has u and i, Ts <= 0.0002 s and no reference): fits the "
              "electronic stage";
    } else if (has_ctl && e.has(ref_name)) {
      s.kind = Kind::closed_loop;
      s.why = head + fmt::format(
                         "closed loop on {}{} (the template's {} controller and the "
                         "log's {})",
                         ref_name, e.has(ch::disturbance) ? " + d" : "",
                         axis::to_string(tmpl.controller->type), ref_name);
      s.ref = e.channel(ref_name);
      if (e.has(ch::disturbance)) s.dist = e.channel(ch::disturbance);
      if (std::abs(e.Ts() - tmpl.controller->Ts) > 1e-3 * tmpl.controller->Ts) {
        throw InputError(e.source(), "",
                         fmt::format("closed-loop log sampled at {} s but the controller runs at "
                                     "Ts = {} s",
                                     e.Ts(), tmpl.controller->Ts));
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
      std::vector<std::string> why;
      if (s.u && s.i && !has_ref) {
        why.push_back(
            fmt::format("it has u and i, but Ts = {:g} s is above the current-loop "
                        "rule Ts <= 0.0002 s",
                        e.Ts()));
      }
      if (!has_ctl) {
        why.push_back("the template has no controller");
      } else if (!e.has(ref_name)) {
        why.push_back(fmt::format("the log has no {} for the template's controller", ref_name));
      }
      s.why = head + "open loop on the logged u" +
              (why.empty() ? std::string() : fmt::format(" ({})", fmt::join(why, "; ")));
    }
    report(o, s.why);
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
  return setups;
}

// --- step 2: the initial guess from the data -------------------------------------------------

struct Guess {
  axis::ModelFile start;
  std::vector<std::string> notes;
  bool current_loop_logs = false;
};

Guess initial_guess(const axis::ModelFile& tmpl, const DataSet& data,
                    const std::vector<Setup>& setups, const FitOptions& o) {
  Guess out{tmpl, {}, false};
  const auto& st = tmpl.model.structure();
  auto& m = out.start.model;
  auto given = [&](Param p) { return tmpl.record(p).given || tmpl.record(p).fixed; };
  std::vector<std::string>& notes = out.notes;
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
    Eigen::VectorXd force =
        s.i ? *s.i : (s.u ? Eigen::VectorXd(m[Param::K] * *s.u) : Eigen::VectorXd());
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
        notes.push_back(
            fmt::format("drive guess (grid + ARX 1,1): h {:.4g}, d {:.4g}, k {:.4g}, "
                        "T {:.4g}",
                        g->h, g->d, g->k, g->T));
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
      notes.push_back(
          fmt::format("friction guess (IDIM-LS): M {:.5g}, Fv {:.5g}/{:.5g}, Fc "
                      "{:.5g}/{:.5g}, offset {:.5g}",
                      g->M, g->Fv_pos, g->Fv_neg, g->Fc_pos, g->Fc_neg, g->offset));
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
  out.current_loop_logs = !cu.empty();
  return out;
}

// --- step 3: the search box ------------------------------------------------------------------

std::vector<Unknown> search_box(const axis::ModelFile& tmpl, axis::AxisModel& m,
                                std::vector<Setup>& setups, const FitOptions& o) {
  const auto& st = tmpl.model.structure();
  auto given = [&](Param p) { return tmpl.record(p).given || tmpl.record(p).fixed; };
  (void)given;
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
    u.hi = std::min(u.hi, axis::parameter_upper_limit(p));  // bounds the integrators' work
    u.lo = std::min(u.lo, u.hi);
    u.log_scale = u.lo > 0 && u.hi / u.lo > 4;
    // A play or dead zone of width exactly 0 is absent from the simulated trajectory, and so is
    // the derivative with respect to its width: the box keeps the widths a hair above 0.
    if (!rec.bounds && u.lo == 0 &&
        (p == Param::h || p == Param::d || p == Param::d_pos || p == Param::d_neg)) {
      u.lo = 1e-9 * u.hi;
    }
    m.set(p, std::clamp(g, u.lo, u.hi));
    return u;
  };
  std::vector<Unknown> all;
  for (Param p : axis::structure_parameters(st))
    if (!tmpl.record(p).fixed) all.push_back(bounds_for(p));
  if (o.initial_state == FitInitialStatePolicy::estimate) {
    // q0 and w0 of every log but the current-loop ones (initial_state.hpp: starts and boxes).
    for (std::size_t e = 0; e < setups.size(); ++e) {
      Setup& s = setups[e];
      if (s.kind == Kind::current_loop) continue;
      const auto g =
          detail::guess_initial_state(s.q ? &*s.q : nullptr, s.w ? &*s.w : nullptr, s.e->Ts());
      const int ex = static_cast<int>(e);
      if (g.has_q) {
        s.x0.q = g.q0;
        all.push_back({std::nullopt, ex, true, fmt::format("q0[{}]", s.e->name()), g.q0 - g.q_span,
                       g.q0 + g.q_span, false});
      }
      if (g.has_w) {
        s.x0.w = g.w0;
        all.push_back({std::nullopt, ex, false, fmt::format("w0[{}]", s.e->name()), g.w0 - g.w_span,
                       g.w0 + g.w_span, false});
      }
    }
  }
  return all;
}

// Space-filling points of the unit box (Halton sequence, bases 2, 3, 5, ...), skipping 0.
std::vector<Eigen::VectorXd> halton_points(int n, int count) {
  static constexpr int kPrimes[] = {2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53};
  std::vector<Eigen::VectorXd> pts;
  for (int i = 1; i <= count; ++i) {
    Eigen::VectorXd x(n);
    for (int d = 0; d < n; ++d) {
      const int b = kPrimes[d % 16];
      double f = 1.0, r = 0.0;
      for (int k = i + (d / 16) * 7; k > 0; k /= b) {
        f /= b;
        r += f * (k % b);
      }
      x(d) = r;
    }
    pts.push_back(x);
  }
  return pts;
}

// --- the least-squares problem ----------------------------------------------------------------

// Channels a simulation result offers, as the residuals use them.
struct Outputs {
  const Eigen::VectorXd *u, *i, *w, *q;
  const Eigen::MatrixXd *du, *di, *dw, *dq;
};

// Threads of a fit's local starts, started with the fit and kept until its end. A thread created
// when a stall round begins waited about 2 ms before it first ran on this project's VM (it is
// queued behind its parent on the parent's core until the idle core takes it), and the race
// waits for its slowest start: the open-loop EMPS fit's round began 2.1 ms later on its second
// start than on its first (median of 15 runs). A thread that has been asleep on the idle core
// since the fit began is woken there at once: 0.17 ms after the first (the whole process, within
// the machine's drift: docs/benchmarks.md, fourth session of 2026-12-24). try_run hands a task to
// an idle thread only (never a queue: a start of a race waits at its checkpoint for the others,
// so each needs a thread of its own); Beside below gives what it refuses a thread of its own.
class Workers {
 public:
  explicit Workers(int count) {
    try {
      for (int k = 0; k < count; ++k) threads_.emplace_back([this] { loop(); });
    } catch (const std::system_error&) {
      // fewer threads (resource limits): try_run refuses more often
    }
  }
  ~Workers() {
    {
      std::lock_guard lock(mutex_);
      stop_ = true;
    }
    wake_.notify_all();
    for (auto& t : threads_) t.join();
  }
  Workers(const Workers&) = delete;
  Workers& operator=(const Workers&) = delete;
  // Runs `task` on an idle thread and returns true; false (and nothing run) when none is idle.
  bool try_run(std::function<void()> task) {
    {
      std::lock_guard lock(mutex_);
      if (idle_ - static_cast<int>(tasks_.size()) <= 0) return false;
      tasks_.push_back(std::move(task));
    }
    wake_.notify_one();
    return true;
  }

 private:
  void loop() {
    std::unique_lock lock(mutex_);
    for (;;) {
      ++idle_;
      wake_.wait(lock, [&] { return stop_ || !tasks_.empty(); });
      --idle_;
      if (tasks_.empty()) return;  // stopping
      std::function<void()> task = std::move(tasks_.front());
      tasks_.erase(tasks_.begin());
      lock.unlock();
      task();  // tasks catch their own exceptions
      lock.lock();
    }
  }
  std::mutex mutex_;
  std::condition_variable wake_;
  std::vector<std::function<void()>> tasks_;
  int idle_ = 0;
  bool stop_ = false;
  std::vector<std::thread> threads_;
};

// Tasks run beside the calling thread: on an idle thread of the fit (Workers), else on a thread
// of their own. wait() returns once every task has finished; the destructor waits too, since
// the tasks hold references to the caller's locals (declare it after them).
class Beside {
 public:
  explicit Beside(Workers* workers) : workers_(workers) {}
  ~Beside() { wait(); }
  Beside(const Beside&) = delete;
  Beside& operator=(const Beside&) = delete;
  // Throws std::system_error when no thread can be had.
  void run(std::function<void()> task) {
    if (workers_ != nullptr) {
      auto counted = [this, task] {
        task();
        std::lock_guard lock(mutex_);
        ++done_;
        finished_.notify_all();
      };
      if (workers_->try_run(counted)) {
        ++handed_;
        return;
      }
    }
    own_.emplace_back(std::move(task));
  }
  void wait() {
    for (auto& t : own_)
      if (t.joinable()) t.join();
    std::unique_lock lock(mutex_);
    finished_.wait(lock, [&] { return done_ == handed_; });
  }

 private:
  Workers* workers_;
  std::vector<std::thread> own_;
  std::mutex mutex_;
  std::condition_variable finished_;
  int handed_ = 0, done_ = 0;
};

// The Bartlett factor of a residual block y: c = 1 + 2 sum_{l=1..L} (1 - l/(L+1)) rho_l, rho_l
// the autocorrelation of y (demeaned) at lag l, L = min(200, n/10); at least 1. The variance of
// an estimate from autocorrelated residuals is c times that from white ones (the sandwich
// covariance, uncertainty()), so c is also the unit of the solver's settled stop (lm_backend.hpp,
// NoiseUnit). At most 1 + kBartlettLags.
constexpr Eigen::Index kBartlettLags = 200;
double bartlett_factor(Eigen::Ref<const Eigen::VectorXd> y) {
  const auto n = y.size();
  if (n == 0) return 1.0;
  const Eigen::VectorXd e = y.array() - y.mean();
  const double c0 = e.squaredNorm();
  const Eigen::Index L = std::min<Eigen::Index>(kBartlettLags, n / 10);
  double c = 1.0;
  if (c0 > 0 && L > 0) {
    // The lag sums sum_i e_i e_(i+l), l = 1..L, as one matrix-vector product over the first
    // n - L samples (the columns of the n - L by L matrix are e from e_l on: they overlap,
    // stride 1) and the short tails of each lag: one pass over e for all lags instead of L dot
    // products (about 0.3 ms less on DATA_EMPS).
    const Eigen::Index len = n - L;
    const Eigen::Map<const Eigen::MatrixXd, 0, Eigen::OuterStride<>> shifted(
        e.data() + 1, len, L, Eigen::OuterStride<>(1));
    const Eigen::VectorXd head = shifted.transpose() * e.head(len);
    for (Eigen::Index l = 1; l <= L; ++l) {
      const double tail = e.segment(len, n - l - len).dot(e.segment(len + l, n - l - len));
      c += 2.0 * (1.0 - static_cast<double>(l) / (L + 1)) * ((head(l - 1) + tail) / c0);
    }
  }
  return std::max(c, 1.0);
}

class Problem {
 public:
  Problem(axis::ModelFile base, std::vector<Setup> setups, const FitOptions& opt)
      : base_(std::move(base)), setups_(std::move(setups)), opt_(opt) {
    for (Setup& s : setups_) {
      if (s.u) s.scale.u = spread(*s.u);
      if (s.i) s.scale.i = spread(*s.i);
      if (s.w) s.scale.w = spread(*s.w);
      if (s.q) s.scale.q = spread(*s.q);
    }
  }

  void configure(Stage stage, std::vector<Unknown> unknowns) {
    ++generation_;  // the workspaces' trajectory records are of another problem
    stage_ = stage;
    unknowns_ = std::move(unknowns);
    residual_count_ = -1;
    std::lock_guard lock(last_jacobian_mutex_);
    for (auto& slot : last_jacobians_) slot.p.resize(0);
    lowest_jacobian_.p.resize(0);
    lowest_jacobian_.cost = std::numeric_limits<double>::infinity();
  }
  const std::vector<Unknown>& unknowns() const { return unknowns_; }
  // The fit's threads for local starts (null: each start gets a thread of its own).
  Workers* workers() const { return workers_; }
  void set_workers(Workers* w) { workers_ = w; }
  const std::vector<Setup>& setups() const { return setups_; }
  const axis::ModelFile& base() const { return base_; }
  int size() const { return static_cast<int>(unknowns_.size()); }

  Eigen::VectorXd lower() const {
    Eigen::VectorXd v(size());
    for (int k = 0; k < size(); ++k) v(k) = unknowns_[k].lo;
    return v;
  }
  Eigen::VectorXd upper() const {
    Eigen::VectorXd v(size());
    for (int k = 0; k < size(); ++k) v(k) = unknowns_[k].hi;
    return v;
  }
  // The unit box of the derivative-free searches: log-scaled where the box spans a decade.
  Eigen::VectorXd to_unit(const Eigen::VectorXd& p) const {
    Eigen::VectorXd u(p.size());
    for (Eigen::Index k = 0; k < p.size(); ++k) {
      const auto& x = unknowns_[k];
      const double v = std::clamp(p(k), x.lo, x.hi);
      u(k) = x.hi == x.lo  ? 0.5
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
      p(k) = x.param   ? base_.model[*x.param]
             : x.is_q0 ? setups_[x.experiment].x0.q
                       : setups_[x.experiment].x0.w;
    }
    return p;
  }
  void apply(const Eigen::VectorXd& p) {
    ++generation_;
    for (std::size_t k = 0; k < unknowns_.size(); ++k) {
      const auto& x = unknowns_[k];
      if (x.param) base_.model.set(*x.param, p(k));
      else if (x.is_q0) setups_[x.experiment].x0.q = p(k);
      else setups_[x.experiment].x0.w = p(k);
    }
  }
  // Tightens the box of every unbounded log-scaled parameter to [v / f, v * f] around its
  // present value (the joint stage after the paper's stages prepared it).
  void recentre(const axis::ModelFile& tmpl, double f) {
    ++generation_;
    for (auto& u : unknowns_) {
      if (!u.param || tmpl.record(*u.param).bounds || !u.log_scale) continue;
      const double v = base_.model[*u.param];
      u.lo = std::max(u.lo, v / f);
      u.hi = std::min(u.hi, v * f);
    }
  }

  // Residual vector (weighted, normalised by the channel's spread) at physical values p, and
  // its Jacobian when J is non-null. Thread-safe (no shared mutable state but the counters).
  // J must have residual_count() rows and size() columns.
  Eigen::VectorXd residuals(const Eigen::VectorXd& p, std::vector<Residual>* blocks = nullptr,
                            detail::JacobianMap* J = nullptr) const {
    ++evaluations_;
    if (J) ++jacobians_;
    if (J && opt_.integrator != axis::IntegratorKind::exact) {
      const Eigen::VectorXd r = evaluate(p, blocks, nullptr);
      difference_jacobian(p, *J);
      return r;
    }
    if (!J) return evaluate(p, blocks, nullptr);
    // The last Jacobian of each thread is kept (the threads of a multi-start): a local
    // solver's final one is at its end point, where the uncertainty needs it again (a
    // sensitivity run saved; the copy costs a few percent of one).
    std::vector<Residual> local;
    std::vector<Residual>* b = blocks ? blocks : &local;
    Eigen::VectorXd r = evaluate(p, b, J);
    std::lock_guard lock(last_jacobian_mutex_);
    // Each thread's slot (a multi-start's other thread must not overwrite its end), the least
    // recently written one when a new thread comes. Of the Jacobians overwritten, the one of
    // lowest cost is kept too: the fit's optimum is the lowest point of all, so its Jacobian is
    // found again whatever thread computed it and whatever ran after it on that thread (on one
    // thread a multi-start's later starts overwrote the best start's end, and the uncertainty
    // simulated it again: the fit's total count was one more than on two threads, and could
    // differ from run to run where a start's thread depended on timing).
    const auto me = std::this_thread::get_id();
    KeptJacobian* mine = nullptr;
    for (auto& slot : last_jacobians_) mine = slot.thread == me ? &slot : mine;
    if (!mine) {
      mine = &last_jacobians_[0];
      for (auto& slot : last_jacobians_) mine = slot.written < mine->written ? &slot : mine;
    }
    if (mine->p.size() != 0 && mine->cost < lowest_jacobian_.cost) {
      std::swap(*mine, lowest_jacobian_);  // buffers swapped, not copied
    }
    auto& slot = *mine;
    slot.thread = me;
    slot.written = ++last_jacobian_next_;
    slot.cost = r.squaredNorm();
    slot.p = p;
    slot.J = *J;
    slot.blocks = *b;
    return r;
  }
  // The Jacobian and residual blocks of a kept Jacobian evaluation at exactly p.
  bool recall_jacobian(const Eigen::VectorXd& p, detail::JacobianMap& J,
                       std::vector<Residual>& blocks) const {
    std::lock_guard lock(last_jacobian_mutex_);
    for (const auto* slot : kept()) {
      if (slot->p.size() != p.size() || slot->p != p || slot->J.rows() != J.rows() ||
          slot->J.cols() != J.cols())
        continue;
      J = slot->J;
      blocks = slot->blocks;
      return true;
    }
    return false;
  }
  // The scalar cost of the derivative-free searches, on the unit box.
  double cost(const Eigen::VectorXd& unit) const {
    try {
      const double c = residuals(to_phys(unit)).squaredNorm();
      return std::isfinite(c) ? c : 1e30;
    } catch (const NumericalError&) {
      ++failures_;
      return 1e30;  // a diverging trial model: worst possible, never the optimum
    }
  }
  // The cost at p, recording the number of residuals and their weights on the way (the stage's
  // first evaluation).
  double start_cost(const Eigen::VectorXd& p) const {
    std::vector<Residual> blocks;
    try {
      const Eigen::VectorXd r = residuals(p, &blocks);
      note_layout(r.size(), blocks);
      const double c = r.squaredNorm();
      return std::isfinite(c) ? c : 1e30;
    } catch (const NumericalError&) {
      ++failures_;
      return 1e30;
    }
  }
  // Number of residuals of the configured stage, and the sum of their channels' weights. Neither
  // depends on the parameters: they come from the logs and the stage, without a simulation.
  int residual_count() const {
    if (residual_count_ < 0) {
      std::vector<Residual> blocks;
      const auto n = evaluate(current(), &blocks, nullptr, /*count_only=*/true).size();
      note_layout(n, blocks);
    }
    return residual_count_;
  }
  // The stage's layout from one evaluation's blocks: the residual count, the weights' sum and
  // each block's rows.
  void note_layout(Eigen::Index n, const std::vector<Residual>& blocks) const {
    residual_count_ = static_cast<int>(n);
    weight_sum_ = 0;
    block_rows_.clear();
    for (const auto& b : blocks) {
      weight_sum_ += b.weight;
      block_rows_.push_back(b.y.size());
    }
  }
  // The noise unit of the residual vector r (as residuals() returns it) for the solver's settled
  // stop (lm_backend.hpp, NoiseUnit): the smallest over the blocks of c_b |r_b|^2 / n_b, the
  // variance per residual of block b inflated by its Bartlett factor c_b, as the sandwich
  // covariance counts it (uncertainty(): each block's J_b'J_b weighted by that variance, so the
  // covariance is at least the smallest times (J'J)^-1). `upper`: a cheap bound, (1 +
  // kBartlettLags) times the largest variance. 0 when r is not of this stage's layout.
  double noise_unit(const Eigen::VectorXd& r, bool upper) const {
    residual_count();
    double m = upper ? 0.0 : std::numeric_limits<double>::infinity();
    Eigen::Index at = 0;
    for (const Eigen::Index len : block_rows_) {
      if (len == 0) continue;
      if (at + len > r.size()) return 0.0;
      const auto b = r.segment(at, len);
      const double var = b.squaredNorm() / static_cast<double>(len);
      if (upper) {
        m = std::max(m, (1.0 + static_cast<double>(kBartlettLags)) * var);
      } else {
        m = std::min(m, bartlett_factor(b) * var);
      }
      at += len;
    }
    return at == r.size() && std::isfinite(m) ? m : 0.0;
  }
  double weight_sum() const {
    residual_count();
    return weight_sum_;
  }
  int evaluations() const { return evaluations_; }
  int jacobians() const { return jacobians_; }
  int failures() const { return failures_; }
  void count_failure() const { ++failures_; }

 private:
  // Central differences of whole simulations (cvode and odeint, which have no sensitivities).
  // The step is large against the integrators' tolerance noise.
  void difference_jacobian(const Eigen::VectorXd& p, detail::JacobianMap& J) const {
    for (Eigen::Index k = 0; k < p.size(); ++k) {
      const auto& u = unknowns_[k];
      const double h = 1e-4 * std::max(std::abs(p(k)), 1e-2 * (u.hi - u.lo));
      Eigen::VectorXd pp = p, pm = p;
      pp(k) = std::min(p(k) + h, std::max(u.hi, p(k)));
      pm(k) = std::max(p(k) - h, std::min(u.lo, p(k)));
      if (pp(k) == pm(k)) {
        J.col(k).setZero();
        continue;
      }
      evaluations_ += 2;
      J.col(k) =
          (evaluate(pp, nullptr, nullptr) - evaluate(pm, nullptr, nullptr)) / (pp(k) - pm(k));
    }
  }

  // Simulation buffers, reused from evaluation to evaluation (the fit evaluates the same sizes
  // again and again, and fresh memory costs page faults each time); one per evaluation running.
  // One evaluation's buffers, and the trajectory records of its last plain evaluation (at `at`,
  // in the problem's generation `generation`): Levenberg-Marquardt asks for the Jacobian at an
  // accepted trial point right after simulating it, and the sensitivity runs then replay the
  // kept trajectories (axis::TrajectoryRecord; about a third of a run less on DATA_EMPS).
  struct Workspace {
    std::vector<axis::SensitivityResult> sims;
    std::vector<axis::TrajectoryRecord> records;
    Eigen::VectorXd at;
    std::uint64_t generation = 0;
  };
  // A free workspace, the one whose records are of the point p when there is one.
  std::unique_ptr<Workspace> acquire(const Eigen::VectorXd& p) const {
    std::lock_guard lock(pool_mutex_);
    if (pool_.empty()) return std::make_unique<Workspace>();
    auto pick = pool_.end() - 1;
    const std::uint64_t gen = generation_.load();
    for (auto it = pool_.begin(); it != pool_.end(); ++it) {
      const Workspace& w = **it;
      if (w.generation == gen && w.at.size() == p.size() && w.at == p) pick = it;
    }
    auto w = std::move(*pick);
    pool_.erase(pick);
    return w;
  }
  void release(std::unique_ptr<Workspace> w) const {
    std::lock_guard lock(pool_mutex_);
    pool_.push_back(std::move(w));
  }

  // The sensitivities of one experiment: which unknowns, which column of the simulation's.
  struct Part {
    axis::SensitivityRequest request;
    std::vector<int> column;  // per unknown, -1 when this experiment does not depend on it
  };

  // count_only: the blocks' sizes and weights without simulating (they do not depend on the
  // parameters); their values are then the measurements, not residuals.
  Eigen::VectorXd evaluate(const Eigen::VectorXd& p, std::vector<Residual>* blocks_out,
                           detail::JacobianMap* J, bool count_only = false) const {
    if (count_only) J = nullptr;
    axis::ModelFile mf = base_;
    std::vector<axis::InitialState> x0(setups_.size());
    for (std::size_t e = 0; e < setups_.size(); ++e) x0[e] = setups_[e].x0;
    for (std::size_t k = 0; k < unknowns_.size(); ++k) {
      const auto& x = unknowns_[k];
      if (x.param) mf.model.set(*x.param, p(k));
      else if (x.is_q0) x0[x.experiment].q = p(k);
      else x0[x.experiment].w = p(k);
    }
    // One simulation per experiment, with all the Jacobian's columns. (They were once split
    // between two simulations on two threads when a thread was free; since each sample's own
    // step came to cost more than its columns, both halves cost about what the whole did, and
    // the split cost the open-loop EMPS fit 27 % more CPU and 11 % more time.)
    const int nu = static_cast<int>(unknowns_.size());
    std::unique_ptr<Workspace> ws = acquire(p);
    struct Release {
      const Problem* p;
      std::unique_ptr<Workspace>* ws;
      ~Release() { p->release(std::move(*ws)); }
    } release_guard{this, &ws};
    if (ws->sims.size() < setups_.size()) ws->sims.resize(setups_.size());
    if (ws->records.size() < setups_.size()) ws->records.resize(setups_.size());
    const std::uint64_t generation = generation_.load();
    // The Jacobian at the point of this workspace's last plain evaluation replays its records
    // (each record also names its run, and a sensitivity run ignores one of another).
    const bool replay =
        J && ws->generation == generation && ws->at.size() == p.size() && ws->at == p;
    if (!J) ws->generation = 0;  // until this evaluation completes

    std::vector<Residual> blocks;
    // Per block: the simulated channel's sensitivities and the unknowns' columns in them.
    struct Derivative {
      const Eigen::MatrixXd* d = nullptr;
      const std::vector<int>* column = nullptr;
    };
    std::vector<Derivative> dblocks;
    std::vector<Part> parts(setups_.size());
    axis::SimulationOptions so;
    so.integrator = opt_.integrator;
    so.blowup = 1e9;
    const axis::SensorConfig sensor = mf.controller ? mf.controller->sensor : axis::SensorConfig{};
    for (std::size_t e = 0; e < setups_.size(); ++e) {
      const Setup& s = setups_[e];
      const auto& t = s.e->t();
      // The model simulated: the electromechanical stage drives the mechanics by the logged
      // current (static unit gain, no saturation).
      const bool em_stage = stage_ == Stage::electromechanical;
      if (stage_ == Stage::electronic && s.kind != Kind::current_loop) continue;
      if (em_stage && (!s.i || !s.w || s.kind == Kind::current_loop)) continue;
      axis::AxisModel model = mf.model;
      if (em_stage) {
        axis::AxisStructure st = mf.model.structure();
        st.electronic = axis::Electronic::static_gain;
        model = axis::AxisModel(st);
        for (int k = 0; k < axis::kParamCount; ++k) model.set(Param(k), mf.model[Param(k)]);
        model.set(Param::K, 1.0);
        model.set(Param::i_max, std::numeric_limits<double>::infinity());
      }
      const bool closed = !em_stage && s.kind == Kind::closed_loop;
      const Eigen::VectorXd& input = em_stage ? *s.i : (closed ? s.ref : *s.u);
      const bool measured_w = sensor.resolution > 0 || closed;
      // Columns of the sensitivities: the free parameters, then this experiment's q0 and w0.
      std::vector<int> mine;  // unknowns this experiment depends on, in order
      for (int k = 0; k < nu; ++k) {
        const auto& x = unknowns_[k];
        if (x.param || x.experiment == static_cast<int>(e)) mine.push_back(k);
      }
      Part& part = parts[e];
      part.column.assign(nu, -1);
      for (const int k : mine)
        if (unknowns_[k].param) part.request.parameters.push_back(*unknowns_[k].param);
      int col = static_cast<int>(part.request.parameters.size()), pc = 0;
      for (const int k : mine)
        if (unknowns_[k].param) part.column[k] = pc++;
      for (const int k : mine) {
        if (!unknowns_[k].param && unknowns_[k].is_q0) {
          part.request.initial_q = true;
          part.column[k] = col++;
        }
      }
      for (const int k : mine) {
        if (!unknowns_[k].param && !unknowns_[k].is_q0) {
          part.request.initial_w = true;
          part.column[k] = col++;
        }
      }
      // only the derivatives of the channels compared
      const bool only_i = stage_ == Stage::electronic || s.kind == Kind::current_loop;
      auto& want = part.request.outputs;
      want.u = !only_i && closed && s.u && opt_.weight_u > 0;
      want.i = only_i || (s.i && !em_stage && opt_.weight_i > 0);
      want.w = !only_i && s.w && !measured_w && opt_.weight_w > 0;
      want.w_m = !only_i && s.w && measured_w && opt_.weight_w > 0;
      want.q = !only_i && s.q && opt_.weight_q > 0;
      axis::SensitivityResult& sr = ws->sims[e];
      if (count_only) {
        // no simulation
      } else if (J) {
        const axis::TrajectoryRecord* kept = replay ? &ws->records[e] : nullptr;
        if (closed) {
          axis::simulate_closed_loop_sensitivities(sr, model, *mf.controller, t, s.ref, s.dist,
                                                   part.request, so, x0[e], kept);
        } else {
          axis::simulate_open_loop_sensitivities(sr, model, t, input, part.request, so, x0[e],
                                                 sensor, kept);
        }
      } else if (closed) {
        axis::simulate_closed_loop(sr.sim, model, *mf.controller, t, s.ref, s.dist, so, x0[e],
                                   &ws->records[e]);
      } else {
        axis::simulate_open_loop(sr.sim, model, t, input, so, x0[e], sensor, &ws->records[e]);
      }
      const auto& r = sr.sim;
      auto add = [&](std::string_view name, const Eigen::VectorXd& y, double scale,
                     const Eigen::VectorXd& ys, Eigen::MatrixXd axis::SensitivityResult::*dys,
                     double weight) {
        if (weight <= 0) return;
        blocks.push_back(Residual{e, std::string(name),
                                  count_only ? Eigen::VectorXd(y) : Eigen::VectorXd(y - ys), scale,
                                  weight});
        dblocks.push_back(Derivative{&(sr.*dys), &parts[e].column});
      };
      using SR = axis::SensitivityResult;
      if (stage_ == Stage::electronic || s.kind == Kind::current_loop) {
        add(ch::current, *s.i, s.scale.i, r.i, &SR::di, opt_.weight_i);
        continue;
      }
      if (closed && s.u) add(ch::command, *s.u, s.scale.u, r.u, &SR::du, opt_.weight_u);
      if (s.i && !em_stage) add(ch::current, *s.i, s.scale.i, r.i, &SR::di, opt_.weight_i);
      if (s.w) {
        add(ch::velocity, *s.w, s.scale.w, measured_w ? r.w_m : r.w,
            measured_w ? &SR::dw_m : &SR::dw, opt_.weight_w);
      }
      if (s.q) add(ch::position, *s.q, s.scale.q, r.q_m, &SR::dq, opt_.weight_q);
    }
    Eigen::Index n = 0;
    for (const auto& b : blocks) n += b.y.size();
    Eigen::VectorXd v(n);
    if (J && (J->rows() != n || J->cols() != nu)) {
      throw std::logic_error("fit: Jacobian buffer of the wrong size");
    }
    Eigen::Index at = 0;
    for (std::size_t b = 0; b < blocks.size(); ++b) {
      const auto& r = blocks[b];
      const auto len = r.y.size();
      const double f = std::sqrt(r.weight / static_cast<double>(len)) / r.scale;
      v.segment(at, len) = r.y * f;
      if (J) {
        const Derivative& d = dblocks[b];
        for (int k = 0; k < nu; ++k) {
          const int c = (*d.column)[k];
          if (c >= 0) J->col(k).segment(at, len) = d.d->col(c) * (-f);
          else J->col(k).segment(at, len).setZero();
        }
      }
      at += len;
    }
    if (blocks_out) *blocks_out = std::move(blocks);
    if (!J && !count_only) {
      ws->at = p;
      ws->generation = generation;
    }
    return v;
  }

  axis::ModelFile base_;
  std::vector<Setup> setups_;
  const FitOptions& opt_;
  Stage stage_ = Stage::joint;
  std::vector<Unknown> unknowns_;
  mutable std::atomic<int> evaluations_{0}, jacobians_{0}, failures_{0};
  std::atomic<std::uint64_t> generation_{1};  // bumped when the problem changes (Workspace)
  Workers* workers_ = nullptr;
  mutable std::mutex pool_mutex_;
  mutable std::vector<std::unique_ptr<Workspace>> pool_;
  mutable int residual_count_ = -1;
  mutable std::vector<Eigen::Index> block_rows_;  // rows of each block (residual_count())
  struct KeptJacobian {
    std::thread::id thread;
    std::size_t written = 0;
    double cost = std::numeric_limits<double>::infinity();
    Eigen::VectorXd p;
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> J;
    std::vector<Residual> blocks;
  };
  mutable std::mutex last_jacobian_mutex_;
  mutable std::array<KeptJacobian, 4> last_jacobians_;
  mutable KeptJacobian lowest_jacobian_;  // of those overwritten (residuals())
  std::array<const KeptJacobian*, 5> kept() const {
    return {&last_jacobians_[0], &last_jacobians_[1], &last_jacobians_[2], &last_jacobians_[3],
            &lowest_jacobian_};
  }
  mutable std::size_t last_jacobian_next_ = 0;
  mutable double weight_sum_ = 0;
};

// --- step 4: local solvers and the stages ------------------------------------------------------

struct LocalEnd {
  Eigen::VectorXd p;  // physical values
  double cost = std::numeric_limits<double>::infinity();
  int iterations = 0;
  Termination termination = Termination::failure;
  std::string message;
  bool stalled = false;    // stalled, or most steps rejected: a cost with kinks (lm_backend.hpp)
  bool raced_out = false;  // stopped by the race of a stall round (race_local_starts)
  double start_cost = std::numeric_limits<double>::quiet_NaN();  // at p0 (Levenberg-Marquardt)
};

// Levenberg-Marquardt (Ceres) from p0, on parameters scaled by their box.
LocalEnd local_lm(const Problem& prob, const Eigen::VectorXd& p0, const FitOptions& o,
                  const detail::LeastSquaresCheckpoint* checkpoint = nullptr) {
  const Eigen::VectorXd lo = prob.lower(), hi = prob.upper();
  Eigen::VectorXd scale = (hi - lo).cwiseAbs();
  for (Eigen::Index k = 0; k < scale.size(); ++k)
    if (!(scale(k) > 0) || !std::isfinite(scale(k))) scale(k) = std::max(std::abs(p0(k)), 1.0);
  // A diverging trial model is a failed evaluation (Ceres shrinks its step); any other exception
  // stops the solve (every later evaluation fails) and is re-thrown once Ceres has returned.
  std::exception_ptr error;
  const detail::ResidualFunction f = [&](const Eigen::VectorXd& x, Eigen::Map<Eigen::VectorXd>& r,
                                         detail::JacobianMap* J) {
    if (error) return false;
    try {
      const Eigen::VectorXd p = x.cwiseProduct(scale);
      r = prob.residuals(p, nullptr, J);
      if (J) J->array().rowwise() *= scale.transpose().array();
      return true;  // non-finite residuals or derivatives: the backend refuses the point
    } catch (const NumericalError&) {
      prob.count_failure();
      return false;
    } catch (...) {
      error = std::current_exception();
      return false;
    }
  };
  // The settled stop, in the units of the reported standard errors (lm_backend.hpp).
  const detail::NoiseUnit noise{
      [&prob](const Eigen::VectorXd& r) { return prob.noise_unit(r, false); },
      [&prob](const Eigen::VectorXd& r) { return prob.noise_unit(r, true); }};
  const auto res = detail::minimize_least_squares(
      f, prob.residual_count(), p0.cwiseQuotient(scale), lo.cwiseQuotient(scale),
      hi.cwiseQuotient(scale), o.max_iterations, o.xtol_rel,
      std::max(o.ftol_rel, o.step_tolerance_se * o.step_tolerance_se / prob.residual_count()),
      checkpoint, /*skip_like_rejected=*/true, &noise);
  if (error) std::rethrow_exception(error);
  std::string message = res.message;
  if (res.rough && !res.stalled) {
    message +=
        fmt::format(" ({} of {} steps rejected: a cost with kinks)", res.rejected, res.iterations);
  }
  return {res.x.cwiseProduct(scale), res.cost,        res.iterations,
          res.termination,           message,         res.rough,
          res.stopped_at_checkpoint, res.initial_cost};
}

// An NLopt derivative-free local run (bobyqa, sbplx, neldermead) on the unit box.
LocalEnd local_nlopt(const Problem& prob, const Eigen::VectorXd& p0, const FitOptions& o) {
  const auto r = detail::minimize_local([&](const Eigen::VectorXd& x) { return prob.cost(x); },
                                        prob.to_unit(p0), o.local, o.local_max_evaluations,
                                        o.xtol_rel, o.ftol_rel);
  const bool ok = r.success;
  const Termination t = r.termination == "max evaluations reached" ? Termination::max_iterations
                        : ok                                       ? Termination::converged
                                                                   : Termination::failure;
  return {prob.to_phys(r.x), r.f, r.evaluations, t, r.termination, false};
}

LocalEnd local_solve(const Problem& prob, const Eigen::VectorXd& p0, const FitOptions& o) {
  return o.local == LocalAlgorithm::levenberg_marquardt ? local_lm(prob, p0, o)
                                                        : local_nlopt(prob, p0, o);
}

// Local runs from several starts on o.threads threads (each run has its own solver; the problem
// is read-only).
std::vector<LocalEnd> local_solve_all(const Problem& prob,
                                      const std::vector<Eigen::VectorXd>& starts,
                                      const FitOptions& o) {
  std::vector<LocalEnd> ends(starts.size());
  std::atomic<std::size_t> next{0};
  std::exception_ptr error;
  std::mutex error_mutex;
  auto worker = [&] {
    for (std::size_t k = next++; k < starts.size(); k = next++) {
      try {
        ends[k] = local_solve(prob, starts[k], o);
      } catch (...) {
        std::lock_guard lock(error_mutex);
        if (!error) error = std::current_exception();
      }
    }
  };
  const int nt = std::min<int>(o.threads, static_cast<int>(starts.size()));
  Beside beside(prob.workers());
  for (int k = 1; k < nt; ++k) {
    try {
      beside.run(worker);
    } catch (const std::system_error&) {
      break;  // no more threads: this one's loop below takes the remaining starts
    }
  }
  worker();
  beside.wait();
  if (error) std::rethrow_exception(error);
  return ends;
}

// The starts of a stall round, raced (Levenberg-Marquardt only): every start pauses after
// kRaceIterations iterations until all have got there (or ended before); those whose cost is
// then within kRaceMargin of the best of all go on, the others stop there (a start that far
// behind after that many iterations has been measured to end behind: on the open-loop EMPS fit
// the start that stopped was 6 % behind at iteration 10 and ended 4 % behind, 28 iterations
// later). A run that goes on is the same Ceres solve, its trust region and stall window intact.
// Each start has a thread of its own, at most o.threads of them computing at once (a slot is
// given up while a start waits at the checkpoint); the decision goes by iteration counts, not
// by time, so the fit is the same on any number of threads. *stopped counts the starts stopped.
constexpr int kRaceIterations = 10;
constexpr double kRaceMargin = 0.05;
std::vector<LocalEnd> race_local_starts(const Problem& prob,
                                        const std::vector<Eigen::VectorXd>& starts,
                                        const FitOptions& o, int* stopped) {
  *stopped = 0;
  if (o.local != LocalAlgorithm::levenberg_marquardt || o.max_iterations <= kRaceIterations ||
      starts.size() < 2)
    return local_solve_all(prob, starts, o);
  const std::size_t n = starts.size();
  std::vector<LocalEnd> ends(n);
  std::mutex mutex;
  std::condition_variable all_there;
  std::vector<double> costs(n, std::numeric_limits<double>::infinity());
  std::size_t arrived = 0;
  std::counting_semaphore<> slots(std::clamp<std::ptrdiff_t>(o.threads, 1, 64));
  std::exception_ptr error;
  constexpr double kNoCost = std::numeric_limits<double>::infinity();
  // At the checkpoint (wait: the start goes on or stops by the others' costs), or at the end
  // of a start that ended before it (no wait).
  auto arrive = [&](std::size_t k, double cost, bool wait) {
    std::unique_lock lock(mutex);
    costs[k] = cost;
    ++arrived;
    all_there.notify_all();
    if (!wait) return false;
    all_there.wait(lock, [&] { return arrived == n; });
    const double lead = *std::min_element(costs.begin(), costs.end());
    return cost <= (1.0 + kRaceMargin) * lead;
  };
  auto run = [&](std::size_t k) {
    slots.acquire();
    bool holding = true, at_checkpoint = false;
    detail::LeastSquaresCheckpoint cp;
    cp.iteration = kRaceIterations;
    cp.decide = [&](double cost) {
      at_checkpoint = true;
      slots.release();
      holding = false;
      const bool go_on = arrive(k, cost, true);
      if (go_on) {
        slots.acquire();
        holding = true;
      }
      return go_on;
    };
    try {
      ends[k] = local_lm(prob, starts[k], o, &cp);
    } catch (...) {
      std::lock_guard lock(mutex);
      if (!error) error = std::current_exception();
    }
    if (!at_checkpoint) arrive(k, ends[k].cost, false);
    if (holding) slots.release();
  };
  // Starts 1.. beside this thread (the fit's idle threads, else threads of their own); start 0
  // here.
  Beside beside(prob.workers());
  std::size_t started = 1;
  try {
    for (; started < n; ++started) {
      const std::size_t k = started;
      beside.run([&run, k] { run(k); });
    }
  } catch (...) {  // no thread for the rest (std::system_error): they arrive as failed starts
    std::lock_guard lock(mutex);
    if (!error) error = std::current_exception();
  }
  for (std::size_t k = started; k < n; ++k) arrive(k, kNoCost, false);
  run(0);
  beside.wait();
  if (error) std::rethrow_exception(error);
  for (const auto& e : ends) *stopped += e.raced_out ? 1 : 0;
  return ends;
}

// Ends of the local runs of a stage, in physical units, with their costs.
using Ends = std::vector<std::pair<double, Eigen::VectorXd>>;

// One stage: the local solver from the present values; then, as the policy and the data ask,
// a cheap multi-start of the local solver and NLopt's global search. Applies the best.
StageSummary run_stage(Problem& prob, FitStage stage, const FitOptions& o, bool may_search,
                       Ends* ends = nullptr, int extra_starts = 0) {
  const auto t0 = std::chrono::steady_clock::now();
  StageSummary st;
  st.stage = stage;
  const std::string_view name = to_string(stage);
  for (const auto& u : prob.unknowns()) st.parameters.push_back(u.name);
  const int ev0 = prob.evaluations(), jac0 = prob.jacobians();
  const Eigen::VectorXd p_start = prob.current();
  // A search switched off by the options is never run, whatever the policy: with policy 'always'
  // and algorithm 'none' (or 0 evaluations) the local solver runs from the data-derived start.
  const bool search_possible = o.global != GlobalAlgorithm::none && o.global_max_evaluations > 0;
  const bool search_first =
      may_search && search_possible && o.global_policy == GlobalPolicy::always;
  // Levenberg-Marquardt from the start: the start's cost is that run's first evaluation (the
  // same simulation, with its Jacobian; a plain one before it was the same cost again, 0.8 ms
  // on DATA_EMPS). Else, and when that evaluation failed, it is simulated on its own.
  const bool lm_first = !search_first && o.local == LocalAlgorithm::levenberg_marquardt;
  if (!lm_first) st.initial_cost = prob.start_cost(p_start);
  const double good = o.good_fit_cost * prob.weight_sum();

  LocalEnd best;
  auto consider = [&](const LocalEnd& e) {
    if (ends) ends->emplace_back(e.cost, e.p);
    if (e.cost < best.cost) best = e;
  };
  bool need_global = search_first;
  if (!search_first) {
    consider(local_solve(prob, p_start, o));
    if (lm_first) {
      st.initial_cost = std::isfinite(best.start_cost) ? best.start_cost : prob.start_cost(p_start);
    }
    report(o, fmt::format("{}: {} from the data-derived start: cost {:.6g} -> {:.6g}, {} "
                          "iterations, {}",
                          name, to_string(o.local), st.initial_cost, best.cost, best.iterations,
                          to_string(best.termination)));
    if (!may_search) {
      st.search = GlobalSearchState::not_needed;
      st.decision = "not needed: start prepared by the stages";
    } else if (o.global_policy == GlobalPolicy::never || !search_possible) {
      st.search = GlobalSearchState::not_run;
      st.decision = fmt::format(
          "not run (disabled: {})",
          o.global_policy == GlobalPolicy::never ? std::string("global-search policy 'never'")
          : o.global == GlobalAlgorithm::none    ? std::string("global algorithm 'none'")
                                                 : std::string("0 global evaluations"));
    } else if (best.cost <= good &&
               (best.cost <= 1e-2 * good ||
                (!best.stalled && best.termination == Termination::converged))) {
      // Converged below the good-fit cost; or, on a cost with kinks, below a hundredth of it
      // (every channel within 1 % of its spread: the shallow minima around such an end cannot
      // differ by more than that).
      st.search = GlobalSearchState::not_needed;
      st.decision = fmt::format(
          "not needed: the local optimum from the data-derived start has "
          "cost {:.4g} <= {:.4g} (good_fit_cost x weights{})",
          best.cost, good, best.stalled ? "; a cost with kinks, but a hundredth of that" : "");
    } else {
      // Cheap multi-start of the local solver: above the good-fit cost, `multistart` starts over
      // the whole box; after a stall (shallow minima near the end), kStallStarts starts around
      // the end point (within a tenth of the box). Neither count depends on the threads: the
      // same command gives the same fit on any machine (with --threads 1 the stall round once
      // had one start, and the open-loop EMPS fit ended in another shallow minimum).
      constexpr int kStallStarts = 2;
      std::vector<Eigen::VectorXd> starts;
      const Eigen::VectorXd centre = prob.to_unit(best.p);
      const int count = best.cost > good ? o.multistart : std::min(o.multistart, kStallStarts);
      for (const auto& u : halton_points(prob.size(), count)) {
        starts.push_back(prob.to_phys(
            best.cost > good
                ? u
                : Eigen::VectorXd(
                      (centre + 0.2 * (u.array() - 0.5).matrix()).cwiseMax(0.0).cwiseMin(1.0))));
      }
      const double before = best.cost;
      int stopped = 0;
      if (best.cost > good) {
        for (const auto& e : local_solve_all(prob, starts, o)) consider(e);
      } else {
        for (const auto& e : race_local_starts(prob, starts, o, &stopped)) consider(e);
      }
      const std::string why =
          best.cost > good ? fmt::format("cost {:.6g} above {:.4g}", before, good)
          : best.stalled
              ? std::string(
                    "the local solver stalled or had most steps rejected (a cost with kinks, shallow minima)")
              : fmt::format("the local solver ended by {}", to_string(best.termination));
      const std::string raced =
          stopped > 0 ? fmt::format(" ({} stopped after {} iterations, more than {:g} % behind)",
                                    stopped, kRaceIterations, 100 * kRaceMargin)
                      : std::string();
      report(o, fmt::format("{}: {}: {} more local starts over the box{}: best {:.6g}", name, why,
                            starts.size(), raced, best.cost));
      if (best.cost <= good) {
        st.search = GlobalSearchState::not_needed;
        st.decision = fmt::format(
            "not needed: {}, so {} more local starts over the box ran{}; "
            "best cost {:.4g} (the data-derived start ended at {:.4g})",
            why, starts.size(), raced, best.cost, before);
      } else {
        need_global = true;
      }
    }
  }
  if (need_global) {
    report(o, fmt::format("{}: global search ({}, {} evaluations) over {} parameters", name,
                          to_string(o.global), o.global_max_evaluations, prob.size()));
    Ends visited;
    visited.emplace_back(st.initial_cost, prob.to_unit(p_start));
    detail::minimize_global(
        [&](const Eigen::VectorXd& x) { return prob.cost(x); }, prob.to_unit(p_start), o.global,
        o.global_max_evaluations, o.seed,
        [&](const Eigen::VectorXd& x, double f) { visited.emplace_back(f, x); });
    std::sort(visited.begin(), visited.end(),
              [](const auto& a, const auto& b) { return a.first < b.first; });
    std::vector<Eigen::VectorXd> starts;
    for (const auto& [f, x] : visited) {
      if (static_cast<int>(starts.size()) >= o.multistart) break;
      bool distinct = true;
      for (const auto& s : starts)
        distinct = distinct && (prob.to_unit(s) - x).cwiseAbs().maxCoeff() > 0.05;
      if (distinct) starts.push_back(prob.to_phys(x));
    }
    const double before = best.cost;
    for (const auto& e : local_solve_all(prob, starts, o)) consider(e);
    st.global_search = true;
    st.search = GlobalSearchState::ran;
    st.decision = search_first ? "run (policy 'always')"
                               : fmt::format(
                                     "run: the local solver from the data-derived start and over "
                                     "the box ended at cost {:.4g} > {:.4g}; after the search "
                                     "{:.4g}",
                                     before, good, best.cost);
    report(o, fmt::format("{}: global search then {} local starts: cost {:.6g}", name,
                          starts.size(), best.cost));
  }
  // Extra starts around the end (offsets of 5 %, 10 %, ... of the box): the spread of their ends
  // measures how precisely the solver settles on this cost surface.
  if (extra_starts > 0 && best.p.size() > 0) {
    std::vector<Eigen::VectorXd> starts;
    for (int k = 0; k < extra_starts; ++k) {
      Eigen::VectorXd x = prob.to_unit(best.p);
      for (Eigen::Index j = 0; j < x.size(); ++j) {
        const double sign = ((j + k) % 2 == 0) ? 1.0 : -1.0;
        x(j) = std::clamp(x(j) + sign * 0.05 * (k + 1), 0.0, 1.0);
      }
      starts.push_back(prob.to_phys(x));
    }
    const LocalEnd keep = best;
    for (const auto& e : local_solve_all(prob, starts, o)) consider(e);
    if (best.cost >= keep.cost * (1 - 1e-9)) best = keep;
  }
  if (best.p.size() == 0) best.p = p_start;  // every run failed: keep the start
  prob.apply(best.p);
  st.final_cost = best.cost;
  st.termination = best.termination;
  st.solver_message = best.message;
  st.iterations = best.iterations;
  st.evaluations = prob.evaluations() - ev0;
  st.jacobian_evaluations = prob.jacobians() - jac0;
  st.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return st;
}

// --- step 5: uncertainty from the Jacobian at the optimum ---------------------------------------

struct Uncertainty {
  Eigen::VectorXd sd_stat, sd_num, sd;
  Eigen::MatrixXd correlation;
  std::vector<Residual> blocks;
};

Uncertainty uncertainty(const Problem& prob, const Ends& ends, std::vector<std::string>& warnings) {
  // Sandwich covariance of the weighted least-squares estimate: with J the Jacobian of the
  // weighted residuals (the optimised cost is |r_w|^2, r_w = W^1/2 r), A = J'J and
  // B = J' diag(W_b sigma_b^2 c_b) J, cov = A^-1 B A^-1, where sigma_b is the residual RMS of
  // block b at the optimum and c_b = 1 + 2 sum (1 - l/(L+1)) rho_l (Bartlett) corrects for the
  // residual's autocorrelation. It reduces to the classical s^2 (J'J)^-1 for one white block.
  // J comes from the forward sensitivities (exact integrator; encoder quantisation as the
  // identity) or from central differences (cvode, odeint).
  Uncertainty u;
  const Eigen::VectorXd p_opt = prob.current();
  const auto np = p_opt.size();
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> Jbuf(prob.residual_count(),
                                                                              np);
  detail::JacobianMap J(Jbuf.data(), Jbuf.rows(), Jbuf.cols());
  if (!prob.recall_jacobian(p_opt, J, u.blocks)) prob.residuals(p_opt, &u.blocks, &J);
  Eigen::MatrixXd B = Eigen::MatrixXd::Zero(np, np);
  {
    Eigen::Index at = 0;
    for (const auto& b : u.blocks) {
      const auto n = b.y.size();
      const double var = b.y.squaredNorm() / static_cast<double>(n);
      const double w = b.weight / (static_cast<double>(n) * b.scale * b.scale);
      const double c = bartlett_factor(b.y);
      const auto Jb = J.middleRows(at, n);
      B += (w * var * c) * (Jb.transpose() * Jb);
      at += n;
    }
  }
  // The singular values of J are those of R in J = QR (QR in place: J is megabytes).
  Eigen::HouseholderQR<
      Eigen::Ref<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>>
      qr(Jbuf);
  const Eigen::MatrixXd R = qr.matrixQR().topRows(np).triangularView<Eigen::Upper>();
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(R, Eigen::ComputeThinV);
  const Eigen::VectorXd sv = svd.singularValues();
  Eigen::VectorXd inv = Eigen::VectorXd::Zero(np);
  for (Eigen::Index k = 0; k < np; ++k) {
    if (sv(k) > 1e-10 * sv(0)) {
      inv(k) = 1.0 / (sv(k) * sv(k));
    } else {
      const Eigen::VectorXd dir = svd.matrixV().col(k);
      Eigen::Index worst;
      dir.cwiseAbs().maxCoeff(&worst);
      warnings.push_back(fmt::format(
          "rank deficient: the data cannot identify '{}' (singular value {:.3g} of {:.3g}); its "
          "standard error is not meaningful",
          prob.unknowns()[worst].name, sv(k), sv(0)));
    }
  }
  const Eigen::MatrixXd Ainv = svd.matrixV() * inv.asDiagonal() * svd.matrixV().transpose();
  const Eigen::MatrixXd cov = Ainv * B * Ainv;
  u.sd_stat = cov.diagonal().cwiseMax(0).cwiseSqrt();
  // Numerical part: spread of the local ends whose cost is within 1 % of the best.
  u.sd_num = Eigen::VectorXd::Zero(np);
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
      for (const auto& x : good) u.sd_num += (x - mean).cwiseAbs2();
      u.sd_num = (u.sd_num / static_cast<double>(good.size() - 1)).cwiseSqrt();
    }
  }
  u.sd = (u.sd_stat.cwiseAbs2() + u.sd_num.cwiseAbs2()).cwiseSqrt();
  u.correlation = Eigen::MatrixXd::Identity(np, np);
  for (Eigen::Index a = 0; a < np; ++a)
    for (Eigen::Index b = 0; b < np; ++b)
      if (a != b && u.sd_stat(a) > 0 && u.sd_stat(b) > 0)
        u.correlation(a, b) = cov(a, b) / (u.sd_stat(a) * u.sd_stat(b));
  for (Eigen::Index a = 0; a < np; ++a)
    for (Eigen::Index b = a + 1; b < np; ++b)
      if (std::abs(u.correlation(a, b)) > 0.99) {
        warnings.push_back(fmt::format(
            "'{}' and '{}' are strongly correlated ({:.4f}): poorly separable from these data",
            prob.unknowns()[a].name, prob.unknowns()[b].name, u.correlation(a, b)));
      }
  return u;
}

}  // namespace

FitResult fit(const axis::ModelFile& tmpl_in, const DataSet& data, const FitOptions& o) {
  const auto t_start = std::chrono::steady_clock::now();
  if (auto msg = o.check(); !msg.empty()) throw std::invalid_argument(msg);
  if (data.experiments.empty()) throw std::invalid_argument("fit needs at least one log");
  // The local starts' threads, started now so that they are asleep on the other cores when a
  // multi-start or a stall round needs them (Workers): at most as many as the starts a round
  // runs at once (check() does not cap --threads, and an idle thread still costs its stack), and
  // one even on --threads 1, for a race's second start (its semaphore lets one compute at once).
  const int most_starts = std::max({o.multistart, o.dispersion_starts, 2});
  Workers workers(std::max(std::min(o.threads, most_starts) - 1, 1));
  tmpl_in.model.validate();
  const auto& st = tmpl_in.model.structure();
  std::string redundancy_note;
  const axis::ModelFile tmpl = hold_redundant_offset(tmpl_in, &redundancy_note);

  std::vector<Setup> setups = classify_logs(tmpl, data, o);
  // Data that cannot identify anything are refused, not "fitted": a log whose drive (the
  // reference and disturbance in closed loop, u otherwise) and every measured channel are
  // constant carries no information on the dynamics; when no log carries any, the solver would
  // stop at once on a flat cost and call that converged.
  {
    auto constant = [](const std::optional<Eigen::VectorXd>& y) {
      return !y || y->size() == 0 || y->maxCoeff() == y->minCoeff();
    };
    bool excited = false;
    for (const auto& su : setups) {
      const bool drive_constant =
          su.kind == Kind::closed_loop
              ? su.ref.maxCoeff() == su.ref.minCoeff() &&
                    (su.dist.size() == 0 || su.dist.maxCoeff() == su.dist.minCoeff())
              : constant(su.u);
      const bool outputs_constant = constant(su.i) && constant(su.w) && constant(su.q) &&
                                    (su.kind != Kind::closed_loop || constant(su.u));
      excited = excited || !(drive_constant && outputs_constant);
    }
    if (!excited) {
      throw InputError(data.experiments.size() == 1 ? data.experiments[0].source() : "fit", "",
                       "no excitation: in every log the input and every measured channel are "
                       "constant, so no parameter can be identified");
    }
  }
  std::vector<std::string> classification;  // for the summary (setups are moved on)
  for (const auto& su : setups) classification.push_back(su.why);
  Guess guess = initial_guess(tmpl, data, setups, o);
  if (!redundancy_note.empty()) {
    guess.notes.insert(guess.notes.begin(), redundancy_note);
    report(o, redundancy_note);
  }
  std::vector<Unknown> all = search_box(tmpl, guess.start.model, setups, o);
  if (all.empty()) throw std::invalid_argument("every parameter is fixed: nothing to fit");

  Problem prob(guess.start, std::move(setups), o);
  prob.set_workers(&workers);
  // Fewer residuals than unknowns: an underdetermined problem (every point of a manifold fits,
  // and the noise variance cost / (N - P) is undefined).
  prob.configure(Stage::joint, all);
  if (prob.residual_count() > 0 && prob.residual_count() <= static_cast<int>(all.size())) {
    std::size_t samples = 0;
    for (const auto& e : data.experiments) samples += static_cast<std::size_t>(e.size());
    throw InputError(data.experiments.size() == 1 ? data.experiments[0].source() : "fit", "",
                     fmt::format("too few samples: {} sample(s) give {} residuals for {} unknowns; "
                                 "a fit needs more residuals than unknowns",
                                 samples, prob.residual_count(), all.size()));
  }
  FitResult res;
  auto subset = [&](const std::vector<Param>& ps) {
    std::vector<Unknown> out;
    for (const auto& u : all)
      if (u.param && std::find(ps.begin(), ps.end(), *u.param) != ps.end()) out.push_back(u);
    return out;
  };
  bool electronic_done = false, mech_done = false;
  if (o.staged) {
    if (st.electronic == axis::Electronic::second_order && guess.current_loop_logs) {
      auto u = subset({Param::K, Param::w0, Param::xi, Param::tau_z});
      if (!u.empty()) {
        prob.configure(Stage::electronic, u);
        if (prob.residual_count() > 0) {  // a zero weight can leave a stage nothing to compare
          res.summary.stages.push_back(run_stage(prob, FitStage::electronic, o, true));
          electronic_done = true;
        }
      }
    }
    bool have_iw = false;
    for (const auto& s : prob.setups())
      have_iw = have_iw || (s.kind != Kind::current_loop && s.i && s.w);
    if (have_iw) {
      std::vector<Param> ps;
      for (Param p : axis::structure_parameters(st))
        if (p != Param::K && p != Param::w0 && p != Param::xi && p != Param::tau_z) ps.push_back(p);
      auto u = subset(ps);
      if (!u.empty()) {
        prob.configure(Stage::electromechanical, u);
        if (prob.residual_count() > 0) {
          res.summary.stages.push_back(run_stage(prob, FitStage::electromechanical, o, true));
          mech_done = true;
        }
      }
    }
  }
  // Joint stage: every unknown, every channel; a search only when the stages did not prepare
  // it, and then the box is re-centred on the staged estimate.
  const bool prepared = electronic_done && mech_done;
  prob.configure(Stage::joint, all);
  if (prepared) prob.recentre(tmpl, 1.5);
  if (prob.residual_count() == 0) {
    throw std::invalid_argument("no residual to fit: every compared channel has weight 0");
  }
  Ends ends;
  res.summary.stages.push_back(
      run_stage(prob, FitStage::joint, o, !prepared, &ends, o.dispersion_starts));
  const auto& last = res.summary.stages.back();
  res.summary.termination = last.termination;
  res.summary.iterations = last.iterations;
  res.summary.initial_cost = res.summary.stages.front().initial_cost;
  res.summary.final_cost = last.final_cost;
  res.summary.converged = last.termination == Termination::converged;
  if (prob.failures() > 0) {
    res.summary.warnings.push_back(fmt::format(
        "{} trial models diverged during the search (scored as worst cost)", prob.failures()));
  }

  report(o, "uncertainty: Jacobian at the optimum");
  const auto unc = uncertainty(prob, ends, res.summary.warnings);
  const auto& sd = unc.sd;
  const auto& sd_stat = unc.sd_stat;
  const auto& sd_num = unc.sd_num;
  const auto& blocks = unc.blocks;
  const auto np = static_cast<Eigen::Index>(all.size());
  res.correlation = unc.correlation;
  const auto& setups_used = prob.setups();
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
          res.summary.warnings.push_back(
              fmt::format("'{}' = {:.6g} lies on its search bound [{:.6g}, {:.6g}]", pe.name,
                          pe.value, u.lo, u.hi));
        }
      }
    }
    // Clipped to the search bounds and to the parameter's valid range (a zero tau_z cannot
    // have a negative interval).
    const auto [valid_lo, valid_hi] = axis::parameter_valid_range(p);
    pe.ci_low = std::max({pe.value - 1.96 * pe.std_error, std::min(pe.lower, pe.value),
                          std::min(valid_lo, pe.value)});
    pe.ci_high = std::min({pe.value + 1.96 * pe.std_error, std::max(pe.upper, pe.value),
                           std::max(valid_hi, pe.value)});
    if (!pe.fixed) {
      rec.std = pe.std_error;
      rec.ci95 = std::array<double, 2>{pe.ci_low, pe.ci_high};
    }
    rec.bounds.reset();
    res.parameters.push_back(pe);
  }
  for (std::size_t e = 0; e < setups_used.size(); ++e) {
    res.initial_states.push_back(setups_used[e].x0);
    std::vector<std::string> ch;
    for (const auto& b : blocks)
      if (b.experiment == e) ch.push_back(b.name);
    res.residual_channels.push_back(ch);
  }
  res.summary.evaluations = prob.evaluations();
  res.summary.seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  res.summary.notes = guess.notes;
  res.summary.logs = classification;
  return res;
}

}  // namespace axisid::ident

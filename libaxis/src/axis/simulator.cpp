#include "axisid/axis/simulator.hpp"

#include <atomic>
#include <cmath>
#include <stdexcept>

#include <fmt/format.h>

#include "axisid/axis/errors.hpp"
#include "hybrid_plant.hpp"
#include "integrator.hpp"
#include "trajectory_record.hpp"

namespace axisid::axis {

std::string SimulationOptions::check() const {
  if (!(rtol > 0 && rtol <= 1e-2)) return fmt::format("rtol must be in (0, 1e-2] (got {})", rtol);
  if (!(atol > 0)) return fmt::format("atol must be > 0 (got {})", atol);
  if (!(blowup > 0)) return fmt::format("blowup must be > 0 (got {})", blowup);
  return {};
}

std::uint64_t detail::next_run_number() noexcept {
  static std::atomic<std::uint64_t> next{1};
  return next.fetch_add(1, std::memory_order_relaxed);
}

TrajectoryRecord::TrajectoryRecord() : d_(std::make_unique<Data>()) {}
TrajectoryRecord::~TrajectoryRecord() = default;
TrajectoryRecord::TrajectoryRecord(TrajectoryRecord&&) noexcept = default;
TrajectoryRecord& TrajectoryRecord::operator=(TrajectoryRecord&&) noexcept = default;
bool TrajectoryRecord::valid() const noexcept { return d_ && d_->valid; }
void TrajectoryRecord::clear() noexcept {
  if (d_) d_->valid = false;
}
TrajectoryRecord::Data& TrajectoryRecord::data() {
  if (!d_) d_ = std::make_unique<Data>();
  return *d_;
}
const TrajectoryRecord::Data& TrajectoryRecord::data() const {
  static const Data empty;
  return d_ ? *d_ : empty;
}

struct AxisSimulator::Impl {
  detail::HybridPlant plant;
  SimulationOptions opt;
  std::unique_ptr<detail::Integrator> integrator;
  detail::Vec z;
  detail::Mode mode;
  double t = 0.0;
  long n_events = 0;
  std::vector<SwitchEvent> log;

  Impl(const AxisModel& model, const SimulationOptions& o, const InitialState& x0)
      : plant(model), opt(o) {
    if (auto msg = o.check(); !msg.empty()) throw std::invalid_argument(msg);
    switch (o.integrator) {
      case IntegratorKind::cvode: integrator = detail::make_cvode_integrator(plant, opt); break;
      case IntegratorKind::odeint: integrator = detail::make_odeint_integrator(plant, opt); break;
      case IntegratorKind::exact: integrator = detail::make_exact_integrator(plant, opt); break;
    }
    z = detail::start_state(x0);
    mode = plant.initial_mode(z);
    plant.make_consistent(z, mode, t, opt.record_events ? &log : nullptr);
  }
};

AxisSimulator::AxisSimulator(const AxisModel& model, const SimulationOptions& opt,
                             const InitialState& x0)
    : impl_(std::make_unique<Impl>(model, opt, x0)) {}
AxisSimulator::~AxisSimulator() = default;
AxisSimulator::AxisSimulator(AxisSimulator&&) noexcept = default;
AxisSimulator& AxisSimulator::operator=(AxisSimulator&&) noexcept = default;

void AxisSimulator::set_input(double u, double slope) {
  auto& s = *impl_;
  if (!std::isfinite(u) || !std::isfinite(slope)) {
    throw NumericalError(fmt::format("input is not finite at t = {} s (u = {})", s.t, u));
  }
  s.z(detail::U) = u;
  s.z(detail::S) = slope;
  s.plant.restart_fixup(s.z, s.mode);
  auto* log = s.opt.record_events ? &s.log : nullptr;
  const auto before = s.log.size();
  s.plant.make_consistent(s.z, s.mode, s.t, log);
  s.n_events += static_cast<long>(s.log.size() - before);
}

void AxisSimulator::advance(double dt) {
  auto& s = *impl_;
  if (!(dt > 0)) throw std::invalid_argument(fmt::format("time step must be > 0 (got {})", dt));
  s.integrator->integrate(s.z, s.mode, s.t, dt, &s.n_events,
                          s.opt.record_events ? &s.log : nullptr);
  s.t += dt;
  if (!(std::abs(s.z(detail::W)) < s.opt.blowup) ||
      !(std::abs(s.plant.current(s.z, s.mode)) < s.opt.blowup) || !std::isfinite(s.z(detail::Q))) {
    throw NumericalError(
        fmt::format("simulation diverged at t = {} s (|w| = {}, |i| = {}; limit {}); integrator {}",
                    s.t, std::abs(s.z(detail::W)), std::abs(s.plant.current(s.z, s.mode)),
                    s.opt.blowup, to_string(s.opt.integrator)));
  }
}

double AxisSimulator::time() const noexcept { return impl_->t; }
double AxisSimulator::position() const noexcept { return impl_->z(detail::Q); }
double AxisSimulator::velocity() const noexcept { return impl_->z(detail::W); }
double AxisSimulator::current() const noexcept {
  return impl_->plant.current(impl_->z, impl_->mode);
}
double AxisSimulator::force() const noexcept { return impl_->plant.force(impl_->z, impl_->mode); }
long AxisSimulator::events() const noexcept { return impl_->n_events; }
long AxisSimulator::integrator_steps() const noexcept { return impl_->integrator->steps(); }
const std::vector<SwitchEvent>& AxisSimulator::event_log() const noexcept { return impl_->log; }

void detail::check_sample_times(const Eigen::VectorXd& t) {
  if (t.size() < 2) throw std::invalid_argument("simulation needs at least 2 sample times");
  // Every run checks its clock: first in one vectorised pass (t_k > t_k-1 exactly when
  // t_k - t_k-1 > 0, a NaN or an infinity minus itself failing both), then, only when it
  // fails, in the loop below that names the first offender (which alone took 25 us a run on
  // the EMPS log).
  const auto n = t.size();
  if ((t.tail(n - 1) - t.head(n - 1)).minCoeff<Eigen::PropagateNaN>() > 0) return;
  for (Eigen::Index k = 1; k < n; ++k) {
    if (!(t(k) > t(k - 1))) {
      throw std::invalid_argument(
          fmt::format("sample times must increase (t[{}] = {} after {})", k, t(k), t(k - 1)));
    }
  }
}

namespace {

void resize(SimulationResult& r, Eigen::Index n) {
  for (auto* v : {&r.t, &r.u, &r.i, &r.w, &r.q, &r.q_m, &r.w_m}) v->resize(n);
}

// The exact path, fused: per sample the command, the input update, the consistency check and
// the step share the guard values of the fast stepper; any sample that needs more (a negative
// guard after the input jump, a possible event within the step) takes the same general route
// as AxisSimulator::set_input / advance. Same results as stepping an AxisSimulator, without its
// per-sample bookkeeping. `command(k, q_m)` returns the held input of sample k and its slope;
// `measured_w(k, q_m)` the velocity the sensors report; `step(k)` the length of sample k;
// nominal_dt the step whose propagator serves every sample near it (ExactFastStep): the
// controller's period in closed loop (t only labels the samples there), the mean step of t in
// open loop, as the sensitivity runs take them, so that both follow the same trajectory.
// A non-null `rec` (begun by the caller) keeps what a sensitivity run needs to replay the run
// (trajectory_record.hpp); it is marked valid only when the run completes.
template <typename Command, typename MeasuredW, typename Step>
void fused_exact(SimulationResult& r, const AxisModel& model, const Eigen::VectorXd& t,
                 const SensorConfig& sensor, const SimulationOptions& opt, const InitialState& x0,
                 double nominal_dt, Command&& command, MeasuredW&& measured_w, Step&& step,
                 TrajectoryRecord::Data* rec = nullptr) {
  using namespace detail;
  if (auto msg = opt.check(); !msg.empty()) throw std::invalid_argument(msg);
  const HybridPlant plant(model);
  auto general = make_exact_integrator(plant, opt, nominal_dt);
  ExactFastStep fast(plant, nominal_dt);
  std::vector<SwitchEvent> log;
  std::vector<SwitchEvent>* ev = opt.record_events ? &log : nullptr;
  long n_events = 0;
  Vec z = start_state(x0);
  Mode mode = plant.initial_mode(z);
  plant.make_consistent(z, mode, 0.0, ev);

  const Eigen::Index n = t.size();
  resize(r, n);
  r.run = 0;  // until the run completes (a record of the arrays' last run no longer matches)
  // The record's X1, X2 and P: per sample when they can move, else checked to stay constant.
  bool inner_ok = true;
  if (rec) rec->inner0 = {z(X1), z(X2), z(P)};
  const auto same_inner = [&](const Vec& v) {
    return v(X1) == rec->inner0[0] && v(X2) == rec->inner0[1] && v(P) == rec->inner0[2];
  };
  double time = 0.0;
  for (Eigen::Index k = 0; k < n; ++k) {
    if (rec) {
      rec->step[static_cast<std::size_t>(k)] = static_cast<std::uint16_t>(mode.key());
      if (rec->inner_moves) rec->inner[static_cast<std::size_t>(k)] = {z(X1), z(X2), z(P)};
    }
    const double p_before = z(P);  // before the input update's fix-up of the play
    const double qm = sensor.quantize(z(Q));
    const auto [u, slope] = command(k, qm);
    if (!std::isfinite(u) || !std::isfinite(slope)) {
      throw NumericalError(fmt::format("input is not finite at t = {} s (u = {})", time, u));
    }
    z(U) = u;
    z(S) = slope;
    plant.restart_fixup(z, mode);
    const bool last = k + 1 == n;
    const double dt = last ? 0.0 : step(k);
    double i0 = 0;
    double w0 = z(W), q0 = z(Q);  // the sample's state (a fast sample advances z at once)
    const long rebuilds = fast.rebuilds();
    int state = (last || slope != 0.0) ? 1 : fast.sample(z, mode, dt, &i0);
    if (rec && fast.rebuilds() != rebuilds) {
      rec->step[static_cast<std::size_t>(k)] |= TrajectoryRecord::Data::kRebuilt;
    }
    if (rec && state != 0) {
      rec->step[static_cast<std::size_t>(k)] |= TrajectoryRecord::Data::kGeneral;
      Vec kept = z;  // after the fix-up, before the step: the play as it was before the fix-up
      kept(P) = p_before;
      if (!rec->inner_moves) inner_ok = inner_ok && same_inner(kept);
      rec->general.push_back(kept);
    }
    if (state == 1) {
      const auto before = log.size();
      plant.make_consistent(z, mode, time, ev);
      n_events += static_cast<long>(log.size() - before);
      i0 = plant.current(z, mode);
      w0 = z(W);
      q0 = z(Q);
      state = last ? 0 : 2;
    }
    r.t(k) = t(k);
    r.u(k) = u;
    r.i(k) = i0;
    r.w(k) = w0;
    r.q(k) = q0;
    r.q_m(k) = qm;
    r.w_m(k) = measured_w(k, qm);
    if (last) break;
    if (state == 2) general->integrate(z, mode, time, dt, &n_events, ev);
    time += dt;
    if (!(std::abs(z(W)) < opt.blowup) || !(std::abs(plant.current(z, mode)) < opt.blowup) ||
        !std::isfinite(z(Q))) {
      throw NumericalError(fmt::format(
          "simulation diverged at t = {} s (|w| = {}, |i| = {}; limit {}); integrator {}", time,
          std::abs(z(W)), std::abs(plant.current(z, mode)), opt.blowup, to_string(opt.integrator)));
    }
  }
  r.n_events = n_events;
  r.integrator_steps = 0;
  r.events = std::move(log);
  r.run = next_run_number();
  if (rec) {
    rec->valid = inner_ok && (rec->inner_moves || same_inner(z));
    rec->run = r.run;
  }
}

// Whether the electronics' or the play's states can move (recorded per sample): a ramping input
// (first-order hold) moves the play state too.
bool inner_moves(const AxisModel& model, const SimulationOptions& opt) {
  const auto& st = model.structure();
  return opt.hold == InputHold::foh || st.electronic != Electronic::static_gain ||
         st.nonlinearity == Nonlinearity::deadzone_hysteresis ||
         st.nonlinearity == Nonlinearity::deadzone_hysteresis_asymmetric;
}

void closed_loop_exact(SimulationResult& r, const AxisModel& model, const ControllerConfig& cfg,
                       const Eigen::VectorXd& t, const Eigen::VectorXd& reference,
                       const Eigen::VectorXd& disturbance, const SimulationOptions& opt,
                       const InitialState& x0, TrajectoryRecord* record) {
  TrajectoryRecord::Data* rec = record ? &record->data() : nullptr;
  if (rec) {
    rec->begin(true, model, r, t, reference, &disturbance, x0, opt, cfg.sensor, &cfg,
               inner_moves(model, opt));
  }
  Controller ctl(cfg);
  ctl.reset(cfg.sensor.quantize(x0.q));
  const bool has_d = disturbance.size() != 0;
  fused_exact(
      r, model, t, cfg.sensor, opt, x0, cfg.Ts,
      [&](Eigen::Index k, double qm) {
        double u = ctl.step(reference(k), qm);
        if (has_d) u += disturbance(k);
        return std::pair<double, double>(u, 0.0);
      },
      [&](Eigen::Index, double) { return ctl.measured_velocity(); },
      [&](Eigen::Index) { return cfg.Ts; }, rec);
}

void open_loop_exact(SimulationResult& r, const AxisModel& model, const Eigen::VectorXd& t,
                     const Eigen::VectorXd& u, const SimulationOptions& opt, const InitialState& x0,
                     const SensorConfig& sensor, TrajectoryRecord* record) {
  TrajectoryRecord::Data* rec = record ? &record->data() : nullptr;
  if (rec)
    rec->begin(false, model, r, t, u, nullptr, x0, opt, sensor, nullptr, inner_moves(model, opt));
  const Eigen::Index n = t.size();
  const bool foh = opt.hold == InputHold::foh;
  double qm_prev = sensor.quantize(x0.q);
  fused_exact(
      r, model, t, sensor, opt, x0, detail::mean_step(t),
      [&](Eigen::Index k, double) {
        const double slope = (foh && k + 1 < n) ? (u(k + 1) - u(k)) / (t(k + 1) - t(k)) : 0.0;
        return std::pair<double, double>(u(k), slope);
      },
      [&](Eigen::Index k, double qm) {
        const double w = k == 0 ? 0.0 : (qm - qm_prev) / (t(k) - t(k - 1));
        qm_prev = qm;
        return w;
      },
      [&](Eigen::Index k) { return t(k + 1) - t(k); }, rec);
}

}  // namespace

namespace {

// The reusing overloads read t(k) and t(k - 1) after the sample's outputs are written: t may be
// out.t (rewritten with its own values) but no other channel of out.
void check_time_not_an_output(const SimulationResult& r, const Eigen::VectorXd& t) {
  for (const Eigen::VectorXd* v : {&r.u, &r.i, &r.w, &r.q, &r.q_m, &r.w_m}) {
    if (v->size() != 0 && v->data() == t.data()) {
      throw std::invalid_argument(
          "the time vector is one of the result's output channels (only out.t may be passed as t)");
    }
  }
}

}  // namespace

void simulate_open_loop(SimulationResult& r, const AxisModel& model, const Eigen::VectorXd& t,
                        const Eigen::VectorXd& u, const SimulationOptions& opt,
                        const InitialState& x0, const SensorConfig& sensor,
                        TrajectoryRecord* record) {
  if (record) record->clear();
  detail::check_sample_times(t);
  check_time_not_an_output(r, t);
  if (u.size() != t.size()) {
    throw std::invalid_argument(fmt::format("u has {} samples but t has {}", u.size(), t.size()));
  }
  if (opt.integrator == IntegratorKind::exact) {
    open_loop_exact(r, model, t, u, opt, x0, sensor, record);
    return;
  }
  AxisSimulator sim(model, opt, x0);
  const Eigen::Index n = t.size();
  resize(r, n);
  r.run = 0;  // until the run completes (a record of the arrays' last run no longer matches)
  sim.set_input(u(0));
  double qm_prev = sensor.quantize(sim.position());
  for (Eigen::Index k = 0; k < n; ++k) {
    const double slope =
        (opt.hold == InputHold::foh && k + 1 < n) ? (u(k + 1) - u(k)) / (t(k + 1) - t(k)) : 0.0;
    sim.set_input(u(k), slope);
    const double qm = sensor.quantize(sim.position());
    r.t(k) = t(k);
    r.u(k) = u(k);
    r.i(k) = sim.current();
    r.w(k) = sim.velocity();
    r.q(k) = sim.position();
    r.q_m(k) = qm;
    r.w_m(k) = k == 0 ? 0.0 : (qm - qm_prev) / (t(k) - t(k - 1));
    qm_prev = qm;
    if (k + 1 < n) sim.advance(t(k + 1) - t(k));
  }
  r.n_events = sim.events();
  r.integrator_steps = sim.integrator_steps();
  r.events = sim.event_log();
  r.run = detail::next_run_number();
}

SimulationResult simulate_open_loop(const AxisModel& model, const Eigen::VectorXd& t,
                                    const Eigen::VectorXd& u, const SimulationOptions& opt,
                                    const InitialState& x0, const SensorConfig& sensor) {
  SimulationResult r;
  simulate_open_loop(r, model, t, u, opt, x0, sensor);
  return r;
}

void simulate_closed_loop(SimulationResult& r, const AxisModel& model, const ControllerConfig& cfg,
                          const Eigen::VectorXd& t, const Eigen::VectorXd& reference,
                          const Eigen::VectorXd& disturbance, const SimulationOptions& opt,
                          const InitialState& x0, TrajectoryRecord* record) {
  if (record) record->clear();
  detail::check_sample_times(t);
  check_time_not_an_output(r, t);
  if (auto msg = cfg.check(); !msg.empty()) throw std::invalid_argument(msg);
  if (cfg.type == ControllerType::none) {
    throw std::invalid_argument("closed-loop simulation needs a controller (type is 'none')");
  }
  if (reference.size() != t.size()) {
    throw std::invalid_argument(
        fmt::format("reference has {} samples but t has {}", reference.size(), t.size()));
  }
  if (disturbance.size() != 0 && disturbance.size() != t.size()) {
    throw std::invalid_argument(
        fmt::format("disturbance has {} samples but t has {}", disturbance.size(), t.size()));
  }
  if (opt.integrator == IntegratorKind::exact) {
    closed_loop_exact(r, model, cfg, t, reference, disturbance, opt, x0, record);
    return;
  }
  AxisSimulator sim(model, opt, x0);
  Controller ctl(cfg);
  ctl.reset(cfg.sensor.quantize(sim.position()));
  const Eigen::Index n = t.size();
  resize(r, n);
  r.run = 0;  // until the run completes (a record of the arrays' last run no longer matches)
  for (Eigen::Index k = 0; k < n; ++k) {
    // The controller runs on its own clean clock t0 + k Ts; the log's times label the samples.
    const double qm = cfg.sensor.quantize(sim.position());
    double u = ctl.step(reference(k), qm);
    if (disturbance.size() != 0) u += disturbance(k);
    sim.set_input(u);
    r.t(k) = t(k);
    r.u(k) = u;
    r.i(k) = sim.current();
    r.w(k) = sim.velocity();
    r.q(k) = sim.position();
    r.q_m(k) = qm;
    r.w_m(k) = ctl.measured_velocity();
    if (k + 1 < n) sim.advance(cfg.Ts);
  }
  r.n_events = sim.events();
  r.integrator_steps = sim.integrator_steps();
  r.events = sim.event_log();
  r.run = detail::next_run_number();
}

SimulationResult simulate_closed_loop(const AxisModel& model, const ControllerConfig& cfg,
                                      const Eigen::VectorXd& t, const Eigen::VectorXd& reference,
                                      const Eigen::VectorXd& disturbance,
                                      const SimulationOptions& opt, const InitialState& x0) {
  SimulationResult r;
  simulate_closed_loop(r, model, cfg, t, reference, disturbance, opt, x0);
  return r;
}

}  // namespace axisid::axis

// Simulation benchmarks: a 20 s closed-loop run at 1 kHz of the paper's axis (velocity PI,
// encoder 200 000 counts/rev), per integrator. The counter x_realtime is simulated seconds per
// wall-clock second.
#include <benchmark/benchmark.h>

#include <cmath>
#include <numbers>

#include "axisid/axis/simulator.hpp"

namespace {

using namespace axisid::axis;

struct Run {
  Eigen::VectorXd t, w_ref;
  ControllerConfig cfg;
};

Run paper_run(double seconds) {
  Run r;
  const auto n = static_cast<Eigen::Index>(seconds * 1000) + 1;
  r.t = Eigen::VectorXd::LinSpaced(n, 0.0, (n - 1) * 1e-3);
  r.w_ref.resize(n);
  for (Eigen::Index k = 0; k < n; ++k) {
    const double s = std::fmod(r.t(k), 2.0);
    r.w_ref(k) = (s < 0.5   ? 100.0
                  : s < 1.0 ? 0.0
                  : s < 1.5 ? -100.0
                            : 0.0) +
                 10.0 * std::sin(2 * std::numbers::pi * 3.0 * r.t(k));
  }
  r.cfg.type = ControllerType::velocity_pi;
  r.cfg.Ts = 1e-3;
  r.cfg.kp = 2.0;
  r.cfg.ki = 20.0;
  r.cfg.u_max = 1500.0;
  r.cfg.sensor.resolution = 2 * std::numbers::pi / 200000;
  return r;
}

// One run per iteration. `reuse` writes every run into the same SimulationResult (the
// simulate_closed_loop overload with an output argument), as a fit's loop can; without it each
// run allocates and first-touches its seven 20 001-sample arrays.
void closed_loop(benchmark::State& state, IntegratorKind kind, double rtol = 1e-8,
                 double atol = 1e-10, bool reuse = false) {
  const Run run = paper_run(20.0);
  const AxisModel model = AxisModel::paper();
  SimulationOptions opt;
  opt.integrator = kind;
  opt.rtol = rtol;
  opt.atol = atol;
  long events = 0, steps = 0;
  SimulationResult kept;
  for (auto _ : state) {
    if (reuse) {
      simulate_closed_loop(kept, model, run.cfg, run.t, run.w_ref, Eigen::VectorXd(), opt);
      events = kept.n_events;
      steps = kept.integrator_steps;
      benchmark::DoNotOptimize(kept.q.data());
    } else {
      auto r = simulate_closed_loop(model, run.cfg, run.t, run.w_ref, Eigen::VectorXd(), opt);
      events = r.n_events;
      steps = r.integrator_steps;
      benchmark::DoNotOptimize(r.q.data());
    }
  }
  state.counters["x_realtime"] =
      benchmark::Counter(20.0, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["events"] = static_cast<double>(events);
  state.counters["samples"] = static_cast<double>(run.t.size());
  if (steps > 0)
    state.counters["steps_per_sample"] =
        static_cast<double>(steps) / static_cast<double>(run.t.size() - 1);
}

void BM_exact(benchmark::State& s) { closed_loop(s, IntegratorKind::exact); }
void BM_exact_reused(benchmark::State& s) {
  closed_loop(s, IntegratorKind::exact, 1e-8, 1e-10, true);
}
void BM_cvode(benchmark::State& s) { closed_loop(s, IntegratorKind::cvode); }
void BM_odeint(benchmark::State& s) { closed_loop(s, IntegratorKind::odeint); }
// rtol = atol = 2e-6: the tolerances of the test CvodeAtTheBenchmarkTolerancesAgreesWithExact
// (the 5 s run within 1e-5 of the exact path, measured 3.6e-6 on i).
void BM_cvode2(benchmark::State& s) { closed_loop(s, IntegratorKind::cvode, 2e-6, 2e-6); }
void BM_cvode6(benchmark::State& s) { closed_loop(s, IntegratorKind::cvode, 1e-6, 1e-8); }
void BM_cvode4(benchmark::State& s) { closed_loop(s, IntegratorKind::cvode, 1e-4, 1e-6); }
void BM_cvode3(benchmark::State& s) { closed_loop(s, IntegratorKind::cvode, 1e-3, 1e-5); }

}  // namespace

BENCHMARK(BM_exact)
    ->Name("Simulate/PaperAxisVelocityLoop/20s_1kHz/exact")
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_exact_reused)
    ->Name("Simulate/PaperAxisVelocityLoop/20s_1kHz/exact_reused_result")
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_cvode)
    ->Name("Simulate/PaperAxisVelocityLoop/20s_1kHz/cvode")
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_cvode2)
    ->Name("Simulate/PaperAxisVelocityLoop/20s_1kHz/cvode_tol2e-6")
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_odeint)
    ->Name("Simulate/PaperAxisVelocityLoop/20s_1kHz/odeint")
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_cvode6)
    ->Name("Simulate/PaperAxisVelocityLoop/20s_1kHz/cvode_rtol1e-6")
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_cvode4)
    ->Name("Simulate/PaperAxisVelocityLoop/20s_1kHz/cvode_rtol1e-4")
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_cvode3)
    ->Name("Simulate/PaperAxisVelocityLoop/20s_1kHz/cvode_rtol1e-3")
    ->Unit(benchmark::kMillisecond);

namespace {

// Open loop: the logged command of the closed-loop run replayed (what a fit's electromechanical
// stage and open-loop logs cost per evaluation).
void BM_open_loop(benchmark::State& state) {
  const Run run = paper_run(20.0);
  const AxisModel model = AxisModel::paper();
  SimulationOptions opt;
  const auto cl = simulate_closed_loop(model, run.cfg, run.t, run.w_ref, Eigen::VectorXd(), opt);
  long events = 0;
  for (auto _ : state) {
    auto r = simulate_open_loop(model, run.t, cl.u, opt, {}, run.cfg.sensor);
    events = r.n_events;
    benchmark::DoNotOptimize(r.q.data());
  }
  state.counters["events"] = static_cast<double>(events);
  state.counters["x_realtime"] =
      benchmark::Counter(20.0, benchmark::Counter::kIsIterationInvariantRate);
}

}  // namespace

BENCHMARK(BM_open_loop)
    ->Name("Simulate/PaperAxisOpenLoop/20s_1kHz/exact")
    ->Unit(benchmark::kMillisecond);

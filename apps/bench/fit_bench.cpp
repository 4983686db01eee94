// Fit benchmarks: the full staged fit of the paper's axis on its bundled estimation set
// (3 001 current-loop samples at 10 kHz + 10 001 closed-loop samples at 1 kHz), the EMPS fits on
// DATA_EMPS (24 841 samples, closed loop and the open-loop nonlinear_benchmarks protocol;
// skipped when ../shared is absent), and one simulation with forward sensitivities of the EMPS
// closed loop against the plain simulation. The whole-process comparison with the scipy peer is
// `make bench-fit` (apps/bench/fit_vs_scipy.py).
#include <benchmark/benchmark.h>

#include <filesystem>
#include <optional>

#include "axisid/axis/model_file.hpp"
#include "axisid/axis/sensitivity.hpp"
#include "axisid/ident/fit.hpp"
#include "axisid/ident/log_io.hpp"

namespace {

namespace fs = std::filesystem;
using namespace axisid;

void BM_FitPaperAxis(benchmark::State& state) {
  const fs::path src = AXISID_SOURCE_DIR;
  const auto tmpl = axis::load_model_file(src / "datasets/templates/theta4.json", true);
  const auto data = ident::read_logs({src / "datasets/theta4/estimation_current.csv",
                                      src / "datasets/theta4/estimation_velocity.csv"});
  int evals = 0;
  for (auto _ : state) {
    const auto r = ident::fit(tmpl, data, ident::FitOptions{});
    evals = r.summary.evaluations;
    benchmark::DoNotOptimize(r.summary.final_cost);
  }
  state.counters["evaluations"] = evals;
}

// `open_loop`: the nonlinear_benchmarks protocol (u = vir, y = qm, --initial-state log).
void fit_emps(benchmark::State& state, bool open_loop) {
  const fs::path src = AXISID_SOURCE_DIR;
  const fs::path mat = fs::path(AXISID_SHARED_DIR) / "datasets/emps/DATA_EMPS.mat";
  if (!fs::exists(mat)) {
    state.SkipWithError("../shared/datasets/emps/DATA_EMPS.mat not present");
    return;
  }
  auto tmpl = axis::load_model_file(src / "datasets/emps/fit_template.json", true);
  ident::LogReadOptions ro;
  ro.column_map = ident::parse_column_map({open_loop ? "u=vir,q=qm" : "u=vir,q=qm,q_ref=qg"});
  const auto data = ident::read_logs({mat}, ro);
  ident::FitOptions o;
  if (open_loop) o.initial_state = ident::FitInitialStatePolicy::log;
  int evals = 0;
  for (auto _ : state) {
    const auto r = ident::fit(tmpl, data, o);
    evals = r.summary.evaluations;
    benchmark::DoNotOptimize(r.summary.final_cost);
  }
  state.counters["evaluations"] = evals;
}
void BM_FitEmps(benchmark::State& state) { fit_emps(state, false); }
void BM_FitEmpsOpenLoop(benchmark::State& state) { fit_emps(state, true); }

// DATA_EMPS with the column map, or nothing (and the benchmark skipped) without ../shared.
std::optional<ident::Experiment> emps_log(benchmark::State& state, const char* map) {
  const fs::path mat = fs::path(AXISID_SHARED_DIR) / "datasets/emps/DATA_EMPS.mat";
  if (!fs::exists(mat)) {
    state.SkipWithError("../shared/datasets/emps/DATA_EMPS.mat not present");
    return std::nullopt;
  }
  ident::LogReadOptions ro;
  ro.column_map = ident::parse_column_map({map});
  return ident::read_log(mat, ro);
}

// Reading DATA_EMPS.mat (0.8 MB, its vectors compressed) with the column map of the open-loop
// fit: the file read, the layout check inflating every compressed variable, libmatio's read of
// the inflated copy and the log's checks.
void BM_ReadEmpsMat(benchmark::State& state) {
  for (auto _ : state) {
    const auto e = emps_log(state, "u=vir,q=qm");
    if (!e) return;
    benchmark::DoNotOptimize(e->t().size());
  }
}

// What one iteration runs: the plain simulation, the plain one keeping a TrajectoryRecord, the
// sensitivities, or the sensitivities replaying the record of the plain run of the same point
// (a fit's Jacobian at an accepted trial point).
enum class Run { plain, plain_recorded, sensitivities, replayed };

// One closed-loop simulation of DATA_EMPS with the IDIM-LS parameters, with and without the
// sensitivities to M, Fv, Fc and offset (buffers reused, as in a fit).
void emps_simulation(benchmark::State& state, Run run) {
  const auto found = emps_log(state, "u=vir,q=qm,q_ref=qg");
  if (!found) return;
  const auto& log = *found;
  const auto mf =
      axis::load_model_file(fs::path(AXISID_SOURCE_DIR) / "datasets/emps/idim_ls_reference.json");
  axis::SensitivityRequest req;
  req.parameters = {axis::Param::M, axis::Param::Fv, axis::Param::Fc, axis::Param::offset};
  req.outputs = {true, false, false, true, false};  // u and q, as the fit compares
  axis::SensitivityResult r;
  axis::TrajectoryRecord rec;
  const Eigen::VectorXd none;
  const auto& ref = log.channel("q_ref");
  if (run == Run::replayed) {
    axis::simulate_closed_loop(r.sim, mf.model, *mf.controller, log.t(), ref, none, {}, {}, &rec);
  }
  for (auto _ : state) {
    if (run == Run::sensitivities || run == Run::replayed) {
      axis::simulate_closed_loop_sensitivities(r, mf.model, *mf.controller, log.t(), ref, none, req,
                                               {}, {}, run == Run::replayed ? &rec : nullptr);
    } else {
      axis::simulate_closed_loop(r.sim, mf.model, *mf.controller, log.t(), ref, none, {}, {},
                                 run == Run::plain_recorded ? &rec : nullptr);
    }
    benchmark::DoNotOptimize(r.sim.q.data());
  }
  if (run == Run::replayed && !r.replayed) state.SkipWithError("the record was not replayed");
}
void BM_EmpsSimulation(benchmark::State& state) { emps_simulation(state, Run::plain); }
void BM_EmpsSimulationRecorded(benchmark::State& state) {
  emps_simulation(state, Run::plain_recorded);
}
void BM_EmpsSensitivities(benchmark::State& state) { emps_simulation(state, Run::sensitivities); }
void BM_EmpsSensitivitiesReplayed(benchmark::State& state) {
  emps_simulation(state, Run::replayed);
}

// The open-loop simulation of the nonlinear_benchmarks protocol (u = vir, from q0 = qm(0),
// w0 = 0), with and without the sensitivities to M, Fv, Fc and offset, output q only.
void emps_open_loop_simulation(benchmark::State& state, Run run) {
  const auto found = emps_log(state, "u=vir,q=qm");
  if (!found) return;
  const auto& log = *found;
  const auto mf =
      axis::load_model_file(fs::path(AXISID_SOURCE_DIR) / "datasets/emps/idim_ls_reference.json");
  axis::SensitivityRequest req;
  req.parameters = {axis::Param::M, axis::Param::Fv, axis::Param::Fc, axis::Param::offset};
  req.outputs = {false, false, false, true, false};  // q, as the open-loop fit compares
  axis::InitialState x0;
  x0.q = log.channel("q")(0);
  axis::SensitivityResult r;
  axis::TrajectoryRecord rec;
  const auto& u = log.channel("u");
  if (run == Run::replayed) axis::simulate_open_loop(r.sim, mf.model, log.t(), u, {}, x0, {}, &rec);
  for (auto _ : state) {
    if (run == Run::sensitivities || run == Run::replayed) {
      axis::simulate_open_loop_sensitivities(r, mf.model, log.t(), u, req, {}, x0, {},
                                             run == Run::replayed ? &rec : nullptr);
    } else {
      axis::simulate_open_loop(r.sim, mf.model, log.t(), u, {}, x0, {},
                               run == Run::plain_recorded ? &rec : nullptr);
    }
    benchmark::DoNotOptimize(r.sim.q.data());
  }
  if (run == Run::replayed && !r.replayed) state.SkipWithError("the record was not replayed");
}
void BM_EmpsOpenLoopSimulation(benchmark::State& state) {
  emps_open_loop_simulation(state, Run::plain);
}
void BM_EmpsOpenLoopSimulationRecorded(benchmark::State& state) {
  emps_open_loop_simulation(state, Run::plain_recorded);
}
void BM_EmpsOpenLoopSensitivities(benchmark::State& state) {
  emps_open_loop_simulation(state, Run::sensitivities);
}
void BM_EmpsOpenLoopSensitivitiesReplayed(benchmark::State& state) {
  emps_open_loop_simulation(state, Run::replayed);
}

}  // namespace

BENCHMARK(BM_FitPaperAxis)
    ->Name("Fit/PaperAxis/3k_10kHz+10k_1kHz")
    ->Unit(benchmark::kMillisecond)
    ->Iterations(5);
BENCHMARK(BM_FitEmps)->Name("Fit/EMPS/24841_1kHz")->Unit(benchmark::kMillisecond)->Iterations(5);
BENCHMARK(BM_FitEmpsOpenLoop)
    ->Name("Fit/EMPSOpenLoop/24841_1kHz")
    ->Unit(benchmark::kMillisecond)
    ->Iterations(3);
BENCHMARK(BM_ReadEmpsMat)->Name("Read/EMPS_mat/24841")->Unit(benchmark::kMillisecond);
BENCHMARK(BM_EmpsSimulation)
    ->Name("Simulate/EMPSClosedLoop/24841_1kHz/exact")
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_EmpsSimulationRecorded)
    ->Name("Simulate/EMPSClosedLoop/24841_1kHz/exact_recorded")
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_EmpsSensitivities)
    ->Name("Simulate/EMPSClosedLoop/24841_1kHz/exact_sensitivities_4")
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_EmpsSensitivitiesReplayed)
    ->Name("Simulate/EMPSClosedLoop/24841_1kHz/exact_sensitivities_4_replayed")
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_EmpsOpenLoopSimulation)
    ->Name("Simulate/EMPSOpenLoop/24841_1kHz/exact")
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_EmpsOpenLoopSimulationRecorded)
    ->Name("Simulate/EMPSOpenLoop/24841_1kHz/exact_recorded")
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_EmpsOpenLoopSensitivities)
    ->Name("Simulate/EMPSOpenLoop/24841_1kHz/exact_sensitivities_4")
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_EmpsOpenLoopSensitivitiesReplayed)
    ->Name("Simulate/EMPSOpenLoop/24841_1kHz/exact_sensitivities_4_replayed")
    ->Unit(benchmark::kMillisecond);

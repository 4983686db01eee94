// The closed-loop simulation of DATA_EMPS as a caller makes it, the C++ side of the Python
// overhead comparison (apps/bench/python_vs_cpp.py, `make bench-python`): the plain call that
// returns a new result (what `axisid simulate`, and Python's simulate() without out=, do), beside
// Simulate/EMPSClosedLoop/24841_1kHz/exact in fit_bench.cpp, which reuses one result's buffers
// (Python's simulate(..., out=r)). Skipped when ../shared is absent.
#include <benchmark/benchmark.h>

#include <filesystem>

#include "axisid/axis/model_file.hpp"
#include "axisid/axis/simulator.hpp"
#include "axisid/ident/log_io.hpp"

namespace {

namespace fs = std::filesystem;
using namespace axisid;

void BM_EmpsSimulationNewResult(benchmark::State& state) {
  const fs::path src = AXISID_SOURCE_DIR;
  const fs::path mat = fs::path(AXISID_SHARED_DIR) / "datasets/emps/DATA_EMPS.mat";
  if (!fs::exists(mat)) {
    state.SkipWithError("../shared/datasets/emps/DATA_EMPS.mat not present");
    return;
  }
  const auto mf = axis::load_model_file(src / "datasets/emps/idim_ls_reference.json");
  ident::LogReadOptions ro;
  ro.column_map = ident::parse_column_map({"u=vir,q=qm,q_ref=qg"});
  const auto log = ident::read_log(mat, ro);
  for (auto _ : state) {
    const axis::SimulationResult r = axis::simulate_closed_loop(
        mf.model, *mf.controller, log.t(), log.channel("q_ref"), Eigen::VectorXd());
    benchmark::DoNotOptimize(r.q.data());
  }
}

}  // namespace

BENCHMARK(BM_EmpsSimulationNewResult)
    ->Name("Simulate/EMPSClosedLoop/24841_1kHz/exact_new_result")
    ->Unit(benchmark::kMillisecond);

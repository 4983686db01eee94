// Fit benchmarks: the full staged fit of the paper's axis on its bundled estimation set
// (3 001 current-loop samples at 10 kHz + 10 001 closed-loop samples at 1 kHz), and the EMPS fit
// on DATA_EMPS (24 841 samples; skipped when ../shared is absent).
#include <benchmark/benchmark.h>

#include <filesystem>

#include "axisid/axis/model_file.hpp"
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

void BM_FitEmps(benchmark::State& state) {
  const fs::path src = AXISID_SOURCE_DIR;
  const fs::path mat = fs::path(AXISID_SHARED_DIR) / "datasets/emps/DATA_EMPS.mat";
  if (!fs::exists(mat)) {
    state.SkipWithError("../shared/datasets/emps/DATA_EMPS.mat not present");
    return;
  }
  auto tmpl = axis::load_model_file(src / "datasets/emps/fit_template.json", true);
  ident::LogReadOptions ro;
  ro.column_map = ident::parse_column_map({"u=vir,q=qm,q_ref=qg"});
  const auto data = ident::read_logs({mat}, ro);
  int evals = 0;
  for (auto _ : state) {
    const auto r = ident::fit(tmpl, data, ident::FitOptions{});
    evals = r.summary.evaluations;
    benchmark::DoNotOptimize(r.summary.final_cost);
  }
  state.counters["evaluations"] = evals;
}

}  // namespace

BENCHMARK(BM_FitPaperAxis)->Name("Fit/PaperAxis/3k_10kHz+10k_1kHz")->Unit(benchmark::kSecond)->Iterations(1);
BENCHMARK(BM_FitEmps)->Name("Fit/EMPS/24841_1kHz")->Unit(benchmark::kSecond)->Iterations(1);

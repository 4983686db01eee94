// Wrist benchmarks (docs/benchmarks.md, "The run quoted here"; docs/wrist.md, "7. Benchmarks"):
// FK < 100 ns, IK for a given theta4 < 200 ns, IK with the theta4 choice < 2 us, one 181 x 181
// worst-case map < 1 s. Inputs cycle through 1024 random samples.
#include <benchmark/benchmark.h>

#include <random>
#include <vector>

#include "axisid/wrist/inverse_kinematics.hpp"
#include "axisid/wrist/kinematics.hpp"
#include "axisid/wrist/tolerance.hpp"

namespace {

using namespace axisid::wrist;

struct Samples {
  std::vector<Joints> joints;
  std::vector<Joints> current;
  std::vector<Eigen::Vector3d> axes;
  explicit Samples(const WristGeometry& g) {
    std::mt19937_64 rng(42);
    auto draw = [&](const JointRange& r) {
      return std::uniform_real_distribution<double>(r.lower, r.upper)(rng);
    };
    const JointLimits& L = g.limits();
    for (int i = 0; i < 1024; ++i) {
      joints.push_back({draw(L.theta4), draw(L.theta5), draw(L.theta6)});
      axes.push_back(drill_axis(g, joints.back()));
      // Tracking-like: the current pose is a few degrees away from one reaching the target.
      Joints c = joints.back();
      c.theta4 += 0.05;
      c.theta5 -= 0.03;
      current.push_back(c);
    }
  }
};

const WristGeometry& geometry() {
  static const WristGeometry g;
  return g;
}
const Samples& samples() {
  static const Samples s(geometry());
  return s;
}

void WristFK_ClosedForm(benchmark::State& state) {
  const auto& s = samples();
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(forward_kinematics(geometry(), s.joints[i++ & 1023]));
  }
}
BENCHMARK(WristFK_ClosedForm)->Name("WristFK/closed_form/1pose");

void WristFK_MatrixProduct(benchmark::State& state) {
  const auto& s = samples();
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(chain_transform(geometry(), s.joints[i++ & 1023]));
  }
}
BENCHMARK(WristFK_MatrixProduct)->Name("WristFK/matrix_product_4x4/1pose");

void WristIK_FixedTheta4(benchmark::State& state) {
  const auto& s = samples();
  std::size_t i = 0;
  for (auto _ : state) {
    const std::size_t k = i++ & 1023;
    benchmark::DoNotOptimize(inverse_kinematics(geometry(), s.axes[k], s.joints[k].theta4));
  }
}
BENCHMARK(WristIK_FixedTheta4)->Name("WristIK/fixed_theta4/1axis");

void WristIK_FeasibleSet(benchmark::State& state) {
  const auto& s = samples();
  std::size_t i = 0;
  for (auto _ : state) benchmark::DoNotOptimize(feasible_theta4(geometry(), s.axes[i++ & 1023]));
}
BENCHMARK(WristIK_FeasibleSet)->Name("WristIK/feasible_theta4_set/1axis");

void WristIK_Choose(benchmark::State& state, Theta4Strategy strategy) {
  const auto& s = samples();
  Theta4ChoiceOptions o;
  o.strategy = strategy;
  std::size_t i = 0;
  for (auto _ : state) {
    const std::size_t k = i++ & 1023;
    benchmark::DoNotOptimize(choose_theta4(geometry(), s.axes[k], s.current[k], o));
  }
}
BENCHMARK_CAPTURE(WristIK_Choose, least_motion, Theta4Strategy::least_motion)
    ->Name("WristIK/choose_theta4_least_motion/1axis");
BENCHMARK_CAPTURE(WristIK_Choose, paper_step, Theta4Strategy::paper_step)
    ->Name("WristIK/choose_theta4_paper_step/1axis");
BENCHMARK_CAPTURE(WristIK_Choose, largest_margin, Theta4Strategy::largest_margin)
    ->Name("WristIK/choose_theta4_largest_margin/1axis");

void ErrorMap_Single(benchmark::State& state) {
  const auto& s = samples();
  const ToleranceBox box;
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(worst_case_tip_error(geometry(), box, s.joints[i++ & 1023]));
  }
}
BENCHMARK(ErrorMap_Single)->Name("ErrorMap/worst_case/1config");

void ErrorMap_Full(benchmark::State& state) {
  ErrorMapOptions o;
  o.pair = static_cast<JointPair>(state.range(0));
  for (auto _ : state) benchmark::DoNotOptimize(worst_case_error_map(geometry(), {}, o));
}
BENCHMARK(ErrorMap_Full)->Name("ErrorMap/181x181/t4t5")->Arg(0)->Unit(benchmark::kMillisecond);
BENCHMARK(ErrorMap_Full)->Name("ErrorMap/181x181/t4t6")->Arg(1)->Unit(benchmark::kMillisecond);
BENCHMARK(ErrorMap_Full)->Name("ErrorMap/181x181/t5t6")->Arg(2)->Unit(benchmark::kMillisecond);

}  // namespace

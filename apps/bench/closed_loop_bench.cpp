// Closed-loop benchmarks (docs/closed_loop.md, "Measured results"): one orientation-controller
// step < 20 us; a 60 s scenario with three axes at 1 kHz (exact integrator) at least 50x faster
// than real time.
// Navigation inputs cycle through 1024 noisy samples of a slowly moving jaw.
#include <benchmark/benchmark.h>

#include <numbers>
#include <random>
#include <vector>

#include "axisid/axis/model_file.hpp"
#include "axisid/wrist/closed_loop_simulation.hpp"
#include "axisid/wrist/orientation_controller.hpp"
#include "axisid/wrist/scenario.hpp"

namespace {

using namespace axisid::wrist;
constexpr double kDeg = std::numbers::pi / 180.0;

/// The steady-hold pose of datasets/scenarios/*.json, with a slowly rocking jaw.
Scenario base_scenario() {
  Scenario s;
  s.name = "bench";
  s.controller.planned_axis =
      Eigen::Vector3d(0.111921948293, -0.317426239616, 0.941654957983).normalized();
  s.arm.initial_rotation = rpy_rotation(10 * kDeg, -5 * kDeg, 30 * kDeg);
  s.jaw.initial_rotation = rpy_rotation(-20 * kDeg, 10 * kDeg, 0);
  s.navigation.latency = 0.03;
  s.navigation.rotation_noise = 0.02 * kDeg;
  // What the scenario reader resolves the prediction's measurement noise to.
  s.controller.prediction.filter.measurement_noise = s.navigation.rotation_noise;
  s.navigation.position_noise_mm = 0.05;
  s.controller.speed_limit = {60 * kDeg, 60 * kDeg, 90 * kDeg};
  return s;
}

void ControllerStep(benchmark::State& state, Theta4Strategy strategy) {
  Scenario s = base_scenario();
  s.jaw.segments.push_back(
      {0.0, 60.0, Eigen::Vector3d::UnitX(), 5 * kDeg, MotionProfile::sine, 0.2});
  OrientationControllerOptions o;
  o.planned_axis = s.controller.planned_axis;
  o.theta4.strategy = strategy;
  o.speed_limit = s.controller.speed_limit;
  // The bench feeds the set-point back as the encoders (the joints "arrive" within a period);
  // largest_margin may move theta4 far in one step, which the plausibility test would call a
  // jump, so it is switched off here (it costs the same either way).
  o.encoder_jump_factor = 1e12;
  OrientationController c(WristGeometry{}, o);
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n(0, 0.02 * kDeg);
  std::vector<NavigationInput> inputs(1024);
  for (std::size_t k = 0; k < inputs.size(); ++k) {
    const double t = 0.05 * static_cast<double>(k);
    const Eigen::Vector3d e(n(rng), n(rng), n(rng));
    inputs[k].flag = MarkerMeasurement{t, s.arm.rotation_at(t), Eigen::Vector3d::Zero()};
    inputs[k].jaw =
        MarkerMeasurement{t, axis_angle_rotation(e.normalized(), e.norm()) * s.jaw.rotation_at(t),
                          Eigen::Vector3d::Zero()};
  }
  c.reset({}, 0.0);
  Joints enc = c.step(0.0, inputs[0], {}).setpoint;
  c.reset(enc, 0.0);  // start at the solution, as the servos would have brought the joints
  enc = c.step(0.0, inputs[0], enc).setpoint;
  std::size_t k = 1;
  double t = 0.0;
  for (auto _ : state) {
    t += 0.05;
    NavigationInput in = inputs[k];
    in.flag->capture_time = in.jaw->capture_time = t;
    const ControllerOutput out = c.step(t, in, enc);
    benchmark::DoNotOptimize(out.setpoint);
    if (out.state != ControllerState::tracking) {
      state.SkipWithError("the controller left the tracking state");
      break;
    }
    enc = out.setpoint;  // the servos reach the set-point within a period
    if (++k == inputs.size()) k = 0;
  }
  state.SetLabel("one 20 Hz step: new poses of both markers, theta4 choice, closed-form IK");
}
BENCHMARK_CAPTURE(ControllerStep, least_motion, Theta4Strategy::least_motion);
BENCHMARK_CAPTURE(ControllerStep, paper_step, Theta4Strategy::paper_step);
// largest_margin is left out: its jumps of theta4 leave the tracking state in this feedback
// (set-point as encoders) set-up; its IK cost is measured by WristIK/choose_theta4_largest_margin.

std::array<axisid::axis::ModelFile, 3> paper_axes() {
  std::array<axisid::axis::ModelFile, 3> a;
  for (auto& f : a) f.model = axisid::axis::AxisModel::paper();
  // theta5 and theta6 like datasets/models/theta5.json and theta6.json: other gains, same form.
  a[1].model.set(axisid::axis::Param::k, 0.48);
  a[1].model.set(axisid::axis::Param::T, 0.41);
  a[2].model.set(axisid::axis::Param::d, 100.0);
  return a;
}

void ClosedLoop(benchmark::State& state, int log_every) {
  Scenario s = base_scenario();
  s.duration = 60.0;
  // A minute of surgery: repositioning, head turns and a rocking jaw.
  s.arm.segments.push_back({5.0, 1.0, Eigen::Vector3d::UnitX(), 10 * kDeg});
  s.arm.segments.push_back({25.0, 2.0, Eigen::Vector3d::UnitY(), -8 * kDeg});
  s.jaw.segments.push_back({12.0, 0.3, Eigen::Vector3d::UnitY(), 3 * kDeg, MotionProfile::smooth});
  s.jaw.segments.push_back(
      {35.0, 20.0, Eigen::Vector3d::UnitX(), 1 * kDeg, MotionProfile::sine, 0.5});
  const auto axes = paper_axes();
  ClosedLoopOptions o;
  o.log_every = log_every;
  for (auto _ : state) {
    const ClosedLoopResult r = run_closed_loop(s, WristGeometry{}, axes, o);
    benchmark::DoNotOptimize(r.metrics.rms_error);
  }
  state.counters["sim_seconds"] = s.duration;
  state.counters["realtime_x"] = benchmark::Counter(
      s.duration * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.SetLabel(log_every ? "60 s, 3 axes at 1 kHz, controller 20 Hz, exact, full log"
                           : "60 s, 3 axes at 1 kHz, controller 20 Hz, exact, metrics only");
}
BENCHMARK_CAPTURE(ClosedLoop, 60s_3axes_1kHz_metrics_only, 0)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(ClosedLoop, 60s_3axes_1kHz_full_log, 1)->Unit(benchmark::kMillisecond);

}  // namespace

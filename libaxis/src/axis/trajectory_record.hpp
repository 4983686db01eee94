// What a plain exact run keeps for a sensitivity run at the same point (TrajectoryRecord,
// simulator.hpp). Private to libaxis.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "axisid/axis/axis_model.hpp"
#include "axisid/axis/controllers.hpp"
#include "axisid/axis/simulator.hpp"
#include "hybrid_plant.hpp"

namespace axisid::axis {

struct TrajectoryRecord::Data {
  // The run it is of: the sensitivity run replays it only for the same model, inputs (the same
  // arrays), options, initial state and controller, into the result it wrote.
  bool valid = false;
  bool closed = false;
  AxisModel model;
  const SimulationResult* result = nullptr;
  std::uint64_t run = 0;  // result->run when the record was completed
  const double* t = nullptr;
  const double* input = nullptr;  // u in open loop, the reference in closed loop
  const double* disturbance = nullptr;
  Eigen::Index n = 0, n_disturbance = 0;
  InitialState x0;
  InputHold hold = InputHold::zoh;
  double blowup = 0;
  bool record_events = false;
  SensorConfig sensor;
  ControllerConfig controller;

  // Per sample: the mode key at its start (before the input update, below kModeKeys), with
  // kGeneral set when the sample took the general path and kRebuilt when its step (re)built the
  // fast step's caches.
  static constexpr std::uint16_t kGeneral = 0x8000, kRebuilt = 0x4000, kKey = 0x00ff;
  static_assert(detail::kModeKeys <= kKey + 1, "a mode key must fit below the flags");
  std::vector<std::uint16_t> step;
  // X1, X2 and P before the input update: per sample when the electronics or the play move,
  // else the run's constant values.
  bool inner_moves = false;
  std::vector<std::array<double, 3>> inner;
  std::array<double, 3> inner0{};
  // The whole state before the input update of each general sample, in order.
  std::vector<detail::Vec> general;

  void begin(bool closed_loop, const AxisModel& m, const SimulationResult& r,
             const Eigen::VectorXd& time, const Eigen::VectorXd& in, const Eigen::VectorXd* dist,
             const InitialState& start, const SimulationOptions& opt, const SensorConfig& sens,
             const ControllerConfig* cfg, bool moves) {
    valid = false;
    closed = closed_loop;
    model = m;
    result = &r;
    t = time.data();
    input = in.data();
    n = time.size();
    disturbance = dist != nullptr && dist->size() != 0 ? dist->data() : nullptr;
    n_disturbance = dist != nullptr ? dist->size() : 0;
    x0 = start;
    hold = opt.hold;
    blowup = opt.blowup;
    record_events = opt.record_events;
    sensor = sens;
    controller = cfg != nullptr ? *cfg : ControllerConfig{};
    inner_moves = moves;
    step.resize(static_cast<std::size_t>(n));
    inner.resize(moves ? static_cast<std::size_t>(n) : 0);
    general.clear();
  }

  bool same_sensor(const SensorConfig& a, const SensorConfig& b) const {
    return a.resolution == b.resolution && a.velocity == b.velocity &&
           a.velocity_filter_hz == b.velocity_filter_hz;
  }
  bool same_model(const AxisModel& m) const {
    if (!(m.structure() == model.structure())) return false;
    for (int k = 0; k < kParamCount; ++k)
      if (!(m[Param(k)] == model[Param(k)])) return false;
    return true;
  }
  // Whether this record is of the run about to be differentiated.
  bool matches(bool closed_loop, const AxisModel& m, const SimulationResult& r,
               const Eigen::VectorXd& time, const Eigen::VectorXd& in, const Eigen::VectorXd* dist,
               const InitialState& start, const SimulationOptions& opt, const SensorConfig& sens,
               const ControllerConfig* cfg) const {
    if (!valid || closed != closed_loop || result != &r || t != time.data() || n != time.size() ||
        input != in.data() || in.size() != n || x0.q != start.q || x0.w != start.w ||
        hold != opt.hold || blowup != opt.blowup || record_events != opt.record_events ||
        opt.integrator != IntegratorKind::exact || !same_sensor(sensor, sens) || !same_model(m))
      return false;
    if (r.run != run || r.q.size() != n || r.w.size() != n) return false;
    const double* d = dist != nullptr && dist->size() != 0 ? dist->data() : nullptr;
    if (d != disturbance || (dist != nullptr ? dist->size() : 0) != n_disturbance) return false;
    if (cfg != nullptr) {
      const ControllerConfig& c = controller;
      if (c.type != cfg->type || c.Ts != cfg->Ts || c.kp != cfg->kp || c.ki != cfg->ki ||
          c.kpos != cfg->kpos || c.kv != cfg->kv || c.u_max != cfg->u_max ||
          c.w_max != cfg->w_max || !same_sensor(c.sensor, cfg->sensor))
        return false;
    }
    return true;
  }
};

namespace detail {

// A new number for SimulationResult::run.
std::uint64_t next_run_number() noexcept;

inline Mode mode_from_key(int key) {
  Mode m;
  m.fric = static_cast<Fric>(key % 4);
  m.zone = static_cast<Zone>((key / 4) % 4);
  m.play = static_cast<Play>((key / 16) % 4);
  m.sat = static_cast<Sat>(key / 64);
  return m;
}

}  // namespace detail
}  // namespace axisid::axis

// Integrator back-ends of the hybrid plant: advance the state over one interval with a held
// input, locating every switching event. Private to libaxis.
#pragma once

#include <memory>
#include <vector>

#include "axisid/axis/simulator.hpp"
#include "axisid/axis/errors.hpp"
#include "hybrid_plant.hpp"

namespace axisid::axis::detail {

class Integrator {
 public:
  virtual ~Integrator() = default;
  // Integrates z (mode m) from t0 to t0 + dt. On return z, m hold the state at t0 + dt.
  // Each located event is counted in *n_events and, if `events` is non-null, logged.
  virtual void integrate(Vec& z, Mode& m, double t0, double dt, long* n_events,
                         std::vector<SwitchEvent>* events) = 0;
};

std::unique_ptr<Integrator> make_exact_integrator(const HybridPlant& plant,
                                                  const SimulationOptions& opt);
std::unique_ptr<Integrator> make_cvode_integrator(const HybridPlant& plant,
                                                  const SimulationOptions& opt);
std::unique_ptr<Integrator> make_odeint_integrator(const HybridPlant& plant,
                                                   const SimulationOptions& opt);

// Shared by the back-ends that localise roots themselves: after an event at time t with guard
// `g`, apply its transition and restore consistency.
void handle_event(const HybridPlant& plant, Vec& z, Mode& m, const Guard& g, double t,
                  long* n_events, std::vector<SwitchEvent>* events);

}  // namespace axisid::axis::detail

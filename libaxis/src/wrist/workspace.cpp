#include "axisid/wrist/workspace.hpp"

#include <fmt/format.h>

#include <cmath>
#include <numbers>
#include <stdexcept>

#include "axisid/wrist/inverse_kinematics.hpp"

namespace axisid::wrist {

std::string WorkspaceOptions::check() const {
  constexpr double kPi = std::numbers::pi;
  if (!(step >= 0.01 * kPi / 180.0) || step > kPi / 2) {
    return fmt::format("step must lie in [0.01, 90] deg (got {} deg)", step * 180.0 / kPi);
  }
  return {};
}

Workspace reachable_workspace(const WristGeometry& g, const WorkspaceOptions& o) {
  constexpr double kPi = std::numbers::pi;
  if (auto m = o.check(); !m.empty()) throw std::invalid_argument("workspace: " + m);
  Workspace w;
  w.tilt_count = static_cast<int>(std::floor(kPi / o.step + 1e-9)) + 1;
  w.azimuth_count = static_cast<int>(std::floor(2 * kPi / o.step + 1e-9));
  w.samples.reserve(static_cast<std::size_t>(w.tilt_count) * w.azimuth_count);
  double area = 0.0, reached = 0.0;
  for (int i = 0; i < w.tilt_count; ++i) {
    const double tilt = std::min(kPi, i * o.step);
    for (int j = 0; j < w.azimuth_count; ++j) {
      WorkspaceSample s;
      s.tilt = tilt;
      s.azimuth = -kPi + j * o.step;
      s.axis = {std::sin(tilt) * std::cos(s.azimuth), std::sin(tilt) * std::sin(s.azimuth),
                std::cos(tilt)};
      s.axis.normalize();
      const FeasibleTheta4 f = feasible_theta4(g, s.axis);
      s.theta4_measure = f.measure();
      s.reachable = !f.empty();
      const double weight = std::sin(tilt);
      area += weight;
      reached += s.reachable ? weight : 0.0;
      w.samples.push_back(s);
    }
  }
  w.reachable_fraction = area > 0 ? reached / area : 0.0;
  return w;
}

}  // namespace axisid::wrist

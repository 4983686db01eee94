// NLopt behind one door: bounded derivative-free minimisation on the unit box. Exceptions never
// cross NLopt's C frames: a callback's exception is caught, stored, the run stopped, and it is
// re-thrown after optimize() returns. Private to libident.
#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "axisid/ident/fit.hpp"

namespace axisid::ident::detail {

struct MinimizeResult {
  Eigen::VectorXd x;
  double f = 0.0;
  int evaluations = 0;
  std::string termination;
  bool success = false;
};

/// Cost on the unit box [0, 1]^n; `visit` sees every evaluated point (for multi-start).
using Cost = std::function<double(const Eigen::VectorXd&)>;
using Visit = std::function<void(const Eigen::VectorXd&, double)>;

MinimizeResult minimize_global(const Cost& f, const Eigen::VectorXd& x0, GlobalAlgorithm algo,
                               int max_evaluations, std::uint64_t seed, const Visit& visit);
MinimizeResult minimize_local(const Cost& f, const Eigen::VectorXd& x0, LocalAlgorithm algo,
                              int max_evaluations, double xtol_rel, double ftol_rel);

}  // namespace axisid::ident::detail

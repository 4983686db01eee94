// NLopt behind libident's door (libident/src/nlopt_backend.*): the global search is
// reproducible from its seed and leaves the calling thread's NLopt generator as it was.
#include <gtest/gtest.h>

#include <nlopt.hpp>

#include <vector>

#include "nlopt_backend.hpp"

namespace {

using axisid::ident::GlobalAlgorithm;
using axisid::ident::detail::minimize_global;

// A cost with several minima on the unit box.
double bumpy(const Eigen::VectorXd& x) {
  return (x.array() - 0.3).square().sum() + 0.05 * (25.0 * x.array()).sin().square().sum();
}

// A CRS2 run of the caller's own (a host program's use of NLopt), from the caller's generator.
std::vector<double> host_crs2() {
  nlopt::opt opt(nlopt::GN_CRS2_LM, 2);
  opt.set_lower_bounds(std::vector<double>{0.0, 0.0});
  opt.set_upper_bounds(std::vector<double>{1.0, 1.0});
  opt.set_maxeval(60);
  opt.set_min_objective([](const std::vector<double>& x, std::vector<double>&,
                           void*) { return bumpy(Eigen::Map<const Eigen::VectorXd>(x.data(), 2)); },
                        nullptr);
  std::vector<double> x{0.9, 0.9};
  double f = 0;
  opt.optimize(x, f);
  return x;
}

TEST(NloptBackend, TheGlobalSearchIsReproducibleFromItsSeed) {
  const Eigen::VectorXd x0 = Eigen::VectorXd::Constant(3, 0.8);
  auto search = [&](std::uint64_t seed) {
    return minimize_global(bumpy, x0, GlobalAlgorithm::crs2, 300, seed,
                           [](const Eigen::VectorXd&, double) {});
  };
  const auto a = search(11), b = search(11), c = search(12);
  EXPECT_EQ(a.x, b.x);
  EXPECT_EQ(a.f, b.f);
  EXPECT_NE(a.x, c.x) << "another seed should visit other points";
}

TEST(NloptBackend, TheGlobalSearchLeavesTheCallersGeneratorAsItWas) {
  nlopt::srand(7);
  const auto alone = host_crs2();
  nlopt::srand(7);
  minimize_global(bumpy, Eigen::VectorXd::Constant(2, 0.5), GlobalAlgorithm::crs2, 200, 99,
                  [](const Eigen::VectorXd&, double) {});
  const auto after_search = host_crs2();
  EXPECT_EQ(after_search, alone)
      << "axisid's global search reseeded or consumed the calling thread's NLopt generator";
}

}  // namespace

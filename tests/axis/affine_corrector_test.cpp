// The corrector's linear algebra (libaxis/src/axis/affine_corrector.hpp): the cascade path and
// the LU path solve (I - gamma A) x = -r, and every mode the plant builds has the cascade
// structure the fast path relies on.
#include <gtest/gtest.h>

#include <random>

#include "axis/affine_corrector.hpp"
#include "axis/hybrid_plant.hpp"
#include "axisid/axis/axis_model.hpp"

namespace {

using axisid::axis::detail::AffineCorrector;
constexpr int kN = AffineCorrector::kN;

// max_i |((I - gamma A) x + r)_i| / (max |r| + max |(gamma A) x|)
double relative_residual(const AffineCorrector::Matrix& A, double gamma, const double* x,
                         const double* r) {
  double worst = 0, scale = 0;
  for (int i = 0; i < kN; ++i) {
    double ax = 0;
    for (int j = 0; j < kN; ++j) ax += gamma * A[i * kN + j] * x[j];
    worst = std::max(worst, std::abs(x[i] - ax + r[i]));
    scale = std::max({scale, std::abs(r[i]), std::abs(ax), std::abs(x[i])});
  }
  return worst / scale;
}

// Random matrices with the entries of the axis models' size (w0 ~ 730 rad/s, 1/T ~ 2 /s,
// gains of order 1 to 1e3) and steps from 1 ns to 10 ms.
struct Case {
  AffineCorrector::Matrix A{};
  double gamma = 0;
  std::array<double, kN> r{};
};

Case random_case(std::mt19937& rng, bool cascade) {
  std::uniform_real_distribution<double> mant(-1.0, 1.0), expo(-1.0, 3.0), lg(-9.0, -2.0);
  Case c;
  for (int i = 0; i < kN; ++i)
    for (int j = 0; j < kN; ++j) {
      const bool allowed = !cascade || j < 2 ? (!cascade || i >= j || i < 2) : j <= i;
      if (allowed) c.A[i * kN + j] = mant(rng) * std::pow(10.0, expo(rng));
    }
  c.gamma = std::pow(10.0, lg(rng));
  for (auto& v : c.r) v = mant(rng) * std::pow(10.0, expo(rng));
  return c;
}

TEST(AffineCorrector, CascadePathAndLuPathSolveTheSameSystem) {
  std::mt19937 rng(20261215);
  int solved = 0;
  for (int n = 0; n < 2000; ++n) {
    const Case c = random_case(rng, true);
    ASSERT_TRUE(AffineCorrector::is_cascade(c.A)) << "case " << n;
    AffineCorrector cascade, lu;
    const bool ok_c = cascade.factor(c.A, c.gamma, true);
    const bool ok_lu = lu.factor(c.A, c.gamma, false);
    if (!ok_c || !ok_lu) continue;  // singular for this gamma (measure zero)
    std::array<double, kN> xc{}, xl{};
    cascade.solve_negated(c.r.data(), xc.data());
    lu.solve_negated(c.r.data(), xl.data());
    EXPECT_LT(relative_residual(c.A, c.gamma, xc.data(), c.r.data()), 1e-12) << "case " << n;
    EXPECT_LT(relative_residual(c.A, c.gamma, xl.data(), c.r.data()), 1e-12) << "case " << n;
    double diff = 0, size = 0;
    for (int i = 0; i < kN; ++i) {
      diff = std::max(diff, std::abs(xc[i] - xl[i]));
      size = std::max(size, std::abs(xl[i]));
    }
    EXPECT_LE(diff, 1e-10 * size) << "case " << n;
    ++solved;
  }
  EXPECT_GT(solved, 1990);
}

TEST(AffineCorrector, LuPathSolvesFullMatricesAndTheCascadeTestRefusesThem) {
  std::mt19937 rng(7);
  for (int n = 0; n < 500; ++n) {
    Case c = random_case(rng, false);
    c.A[0 * kN + 3] = 1.0;  // the electronics see the mechanics: not a cascade
    EXPECT_FALSE(AffineCorrector::is_cascade(c.A));
    AffineCorrector lu;
    if (!lu.factor(c.A, c.gamma, false)) continue;
    std::array<double, kN> x{};
    lu.solve_negated(c.r.data(), x.data());
    EXPECT_LT(relative_residual(c.A, c.gamma, x.data(), c.r.data()), 1e-11) << "case " << n;
  }
  AffineCorrector::Matrix upper{};
  upper[2 * kN + 4] = 1.0;  // p depends on q: upper triangle of the lower block
  EXPECT_FALSE(AffineCorrector::is_cascade(upper));
}

TEST(AffineCorrector, ASingularMatrixIsReportedByBothPaths) {
  AffineCorrector::Matrix A{};
  A[3 * kN + 3] = 100.0;  // 1 - gamma * 100 = 0 at gamma = 0.01
  AffineCorrector c;
  EXPECT_FALSE(c.factor(A, 0.01, true));
  EXPECT_FALSE(c.factor(A, 0.01, false));
  EXPECT_TRUE(c.factor(A, 0.005, true));
}

// The fast path is taken for every mode of both drive nonlinearities, both electronics and both
// mechanics, with the current saturation on.
TEST(AffineCorrector, EveryModeOfTheAxisModelsIsACascade) {
  using namespace axisid::axis;
  using namespace axisid::axis::detail;
  int modes = 0;
  for (auto nl : {Nonlinearity::deadzone_hysteresis, Nonlinearity::coulomb_viscous})
    for (auto el : {Electronic::static_gain, Electronic::second_order})
      for (auto me : {Mechanics::first_order, Mechanics::inertia}) {
        AxisModel model(AxisStructure{el, nl, me});
        const AxisModel paper = AxisModel::paper();
        for (int k = 0; k < kParamCount; ++k) model.set(Param(k), paper[Param(k)]);
        model.set(Param::i_max, 1000.0);
        model.set(Param::Fc, 20.0);
        model.set(Param::offset, -3.0);
        model.set(Param::M, 95.0);
        model.set(Param::Fv, 200.0);
        const bool dz = nl == Nonlinearity::deadzone_hysteresis;
        const HybridPlant plant(model);
        for (auto sat : {Sat::none, Sat::hi, Sat::lo})
          for (auto play : {Play::direct, Play::hold, Play::up, Play::down})
            for (auto zone : {Zone::off, Zone::below, Zone::inside, Zone::above})
              for (auto fric : {Fric::none, Fric::pos, Fric::neg, Fric::stick}) {
                // The modes each structure can be in (h, d > 0 for the dead zone).
                if (dz ? (fric != Fric::none || play == Play::direct || zone == Zone::off)
                       : (fric == Fric::none || play != Play::direct || zone != Zone::off))
                  continue;
                const Mode m{sat, play, zone, fric};
                const ModeData& d = plant.data(m);
                AffineCorrector::Matrix A{};
                for (int r = 0; r < kN; ++r)
                  for (int c = 0; c < kN; ++c) A[r * kN + c] = d.M(r, c);
                EXPECT_TRUE(AffineCorrector::is_cascade(A))
                    << to_string(el) << " " << to_string(nl) << " " << to_string(me)
                    << ", mode key " << m.key();
                ++modes;
              }
      }
  EXPECT_EQ(modes, 4 * (3 * 3 * 3) + 4 * (3 * 3));  // 108 dead-zone and 36 Coulomb modes
}

}  // namespace

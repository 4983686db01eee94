// Tests of libaxis/src/axis/axis_model.cpp: the parameters each structure uses, the checks of
// their values (the message naming the parameter), the paper's axis, and two laws of the model
// recomputed from what a simulation reports (docs/model.md): the current saturation i_max, and
// first-order mechanics as inertia with k = 1/Fv, T = M/Fv.
#include "axisid/axis/axis_model.hpp"

#include <gtest/gtest.h>

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "axisid/axis/simulator.hpp"

namespace {

using namespace axisid::axis;

AxisModel paper_axis() {
  AxisModel m = AxisModel::paper();
  m.set(Param::i_max, std::numeric_limits<double>::infinity());
  return m;
}

Eigen::VectorXd times(int n, double Ts) { return Eigen::VectorXd::LinSpaced(n, 0.0, (n - 1) * Ts); }

Eigen::VectorXd steps(const Eigen::VectorXd& t, double a, double period) {
  Eigen::VectorXd r(t.size());
  for (Eigen::Index k = 0; k < t.size(); ++k) {
    const int s = static_cast<int>(std::floor(t(k) / period + 1e-9)) % 4;
    r(k) = s == 0 ? a : s == 2 ? -a : 0.0;
  }
  return r;
}

bool uses(const AxisStructure& s, Param p) {
  const auto ps = structure_parameters(s);
  return std::find(ps.begin(), ps.end(), p) != ps.end();
}

// Each block of docs/model.md brings its own parameters, and only those.
TEST(AxisModelParameters, EachStructureUsesTheParametersOfItsBlocks) {
  const AxisStructure paper{Electronic::second_order, Nonlinearity::deadzone_hysteresis,
                            Mechanics::first_order};
  EXPECT_EQ(structure_parameters(paper),
            (std::vector<Param>{Param::K, Param::w0, Param::xi, Param::tau_z, Param::h, Param::d,
                                Param::k, Param::T}));
  const AxisStructure emps{Electronic::static_gain, Nonlinearity::coulomb_viscous,
                           Mechanics::inertia};
  EXPECT_EQ(structure_parameters(emps),
            (std::vector<Param>{Param::K, Param::Fc, Param::offset, Param::M, Param::Fv}));
  const AxisStructure asym{Electronic::static_gain, Nonlinearity::coulomb_viscous_asymmetric,
                           Mechanics::inertia};
  EXPECT_TRUE(uses(asym, Param::Fv_pos) && uses(asym, Param::Fv_neg));
  EXPECT_FALSE(uses(asym, Param::Fv) || uses(asym, Param::Fc));
  const AxisStructure dz{Electronic::static_gain, Nonlinearity::deadzone_hysteresis_asymmetric,
                         Mechanics::inertia};
  EXPECT_TRUE(uses(dz, Param::d_pos) && uses(dz, Param::d_neg) && uses(dz, Param::h));
  EXPECT_FALSE(uses(dz, Param::d) || uses(dz, Param::w0));
  // i_max is no structure's parameter (every structure has it, infinite by default).
  for (const AxisStructure& s : {paper, emps, asym, dz}) EXPECT_FALSE(uses(s, Param::i_max));
}

TEST(AxisModelParameters, ThePaperAxisAndTheDefaultsPassTheirCheck) {
  EXPECT_EQ(AxisModel::paper().check(), "");
  EXPECT_EQ(AxisModel().check(), "");
  EXPECT_EQ(AxisModel::paper()[Param::w0], 730.97);
  EXPECT_TRUE(std::isinf(AxisModel::paper()[Param::i_max]));
}

// A bad value is refused naming the parameter; a parameter the structure does not use is not
// checked.
TEST(AxisModelParameters, CheckNamesTheFirstBadParameter) {
  const auto message = [](Param p, double v) {
    AxisModel m = AxisModel::paper();
    m.set(p, v);
    return m.check();
  };
  EXPECT_NE(message(Param::w0, 0.0).find("parameter 'w0' must be > 0"), std::string::npos);
  EXPECT_NE(message(Param::K, 0.0).find("parameter 'K' must be nonzero"), std::string::npos);
  EXPECT_NE(message(Param::h, -1.0).find("parameter 'h' must be >= 0"), std::string::npos);
  EXPECT_NE(message(Param::T, std::nan("")).find("parameter 'T' must be a finite number"),
            std::string::npos);
  EXPECT_NE(message(Param::i_max, -2.0).find("parameter 'i_max' must be > 0"), std::string::npos);
  EXPECT_EQ(message(Param::M, -5.0), "") << "M is not a parameter of first-order mechanics";
  AxisModel wrong(AxisStructure{Electronic::static_gain, Nonlinearity::coulomb_viscous_asymmetric,
                                Mechanics::first_order});
  EXPECT_NE(wrong.check().find("needs mechanics 'inertia'"), std::string::npos);
  EXPECT_THROW(wrong.validate(), std::invalid_argument);
}

TEST(ModelLaws, CurrentSaturationHoldsTheCurrentAtImax) {
  AxisModel m = paper_axis();
  const Eigen::VectorXd t = times(201, 1e-4);
  const Eigen::VectorXd u = Eigen::VectorXd::Constant(t.size(), 1000.0);
  const auto free = simulate_open_loop(m, t, u);
  m.set(Param::i_max, 1100.0);
  for (IntegratorKind k : {IntegratorKind::exact, IntegratorKind::cvode, IntegratorKind::odeint}) {
    SimulationOptions o;
    o.integrator = k;
    const auto r = simulate_open_loop(m, t, u, o);
    int at_limit = 0;
    for (Eigen::Index j = 0; j < t.size(); ++j) {
      ASSERT_LE(std::abs(r.i(j)), 1100.0 * (1 + 1e-9)) << to_string(k) << " " << j;
      at_limit += std::abs(r.i(j) - 1100.0) < 1e-6;
      // below the limit the saturated and the free loop are the same until the first engagement
      if (free.i(j) < 1100.0 && t(j) < 3e-3) {
        ASSERT_NEAR(r.i(j), free.i(j), 1e-6 * 1100) << j;
      }
    }
    EXPECT_GT(at_limit, 3) << to_string(k);
  }
  EXPECT_GT(free.i.maxCoeff(), 1200.0);  // the paper's 27 % overshoot, without the limit
}

TEST(ModelLaws, FirstOrderMechanicsIsInertiaWithKOneOverFvAndTMOverFv) {
  AxisModel first = paper_axis();
  AxisModel inertia(AxisStructure{Electronic::second_order, Nonlinearity::deadzone_hysteresis,
                                  Mechanics::inertia});
  for (Param p : {Param::K, Param::w0, Param::xi, Param::tau_z, Param::i_max, Param::h, Param::d})
    inertia.set(p, first[p]);
  inertia.set(Param::Fv, 1.0 / first[Param::k]);
  inertia.set(Param::M, first[Param::T] / first[Param::k]);
  ControllerConfig c;
  c.type = ControllerType::velocity_pi;
  c.Ts = 1e-3;
  c.kp = 2.0;
  c.ki = 20.0;
  c.u_max = 1500.0;
  const Eigen::VectorXd t = times(3001, c.Ts), ref = steps(t, 80.0, 0.5);
  const auto a = simulate_closed_loop(first, c, t, ref, Eigen::VectorXd());
  const auto b = simulate_closed_loop(inertia, c, t, ref, Eigen::VectorXd());
  EXPECT_LT((a.w - b.w).cwiseAbs().maxCoeff(), 1e-8 * a.w.cwiseAbs().maxCoeff());
  EXPECT_LT((a.q - b.q).cwiseAbs().maxCoeff(), 1e-8 * a.q.cwiseAbs().maxCoeff());
  EXPECT_LT((a.u - b.u).cwiseAbs().maxCoeff(), 1e-8 * a.u.cwiseAbs().maxCoeff());
}

}  // namespace

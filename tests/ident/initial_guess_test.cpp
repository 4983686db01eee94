// Tests of libident/src/initial_guess.cpp, the fit's start values from the data by linear least
// squares: ARX(2,2) recovers the current loop's K, w0 and xi from a noise-free current-step log
// of the paper's axis, and IDIM-LS the mass, viscous and Coulomb friction and offset from a log
// whose force is the IDIM model, symmetric or not, within tolerances stated per parameter.
#include "initial_guess.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <vector>

#include <Eigen/Core>

#include "axisid/axis/model_file.hpp"
#include "axisid/ident/synthetic.hpp"

namespace {

using namespace axisid;
using axis::Param;

double rel(double got, double truth) { return std::abs(got / truth - 1.0); }

ident::Experiment current_steps(double noise_i) {
  axis::ModelFile mf;
  mf.model = axis::AxisModel::paper();  // K 0.9955, w0 730.97 rad/s, xi 0.4258
  ident::GenerateOptions g;
  g.kind = ident::Excitation::current_steps;
  g.duration = 0.2;
  g.noise_i = noise_i;
  g.seed = 3;
  return ident::generate_log(mf, g);
}

TEST(InitialGuess, ArxRecoversTheCurrentLoopOfACurrentStepLog) {
  const auto e = current_steps(0.0);
  const auto g = ident::detail::guess_electronic({e.channel("u")}, {e.channel("i")}, {e.Ts()});
  ASSERT_TRUE(g.has_value());
  EXPECT_LT(rel(g->K, 0.9955), 1e-3) << g->K;
  EXPECT_LT(rel(g->w0, 730.97), 1e-3) << g->w0;
  EXPECT_LT(rel(g->xi, 0.4258), 1e-3) << g->xi;
}

// A position log whose force is exactly the IDIM model, force = M a + Fv(w) w + Fc(w) sign(w)
// + offset, along q(t) = E(t) (0.05 sin(2 pi 0.7 t) + 0.02 sin(2 pi 1.9 t)), E = sin^2(pi t / T)
// (the motion starts and ends at rest, so the forward-backward filter has no edge transient),
// sampled at 1 kHz: what IDIM-LS must recover up to its filtered derivatives (Butterworth at
// 20 Hz, central differences) on a motion well below the cut-off.
struct IdimLog {
  Eigen::VectorXd q, force;
  double Ts = 1e-3;
};

IdimLog idim_log(double M, double fv_pos, double fv_neg, double fc_pos, double fc_neg,
                 double offset) {
  constexpr double kPi = 3.14159265358979323846;
  const int n = 8001;
  const double T = (n - 1) * 1e-3, c = kPi / T;
  IdimLog log;
  log.q.resize(n);
  log.force.resize(n);
  for (int k = 0; k < n; ++k) {
    const double t = k * log.Ts, w1 = 2 * kPi * 0.7, w2 = 2 * kPi * 1.9;
    const double s = 0.05 * std::sin(w1 * t) + 0.02 * std::sin(w2 * t);
    const double s1 = 0.05 * w1 * std::cos(w1 * t) + 0.02 * w2 * std::cos(w2 * t);
    const double s2 = -0.05 * w1 * w1 * std::sin(w1 * t) - 0.02 * w2 * w2 * std::sin(w2 * t);
    const double e = std::sin(c * t) * std::sin(c * t), e1 = c * std::sin(2 * c * t),
                 e2 = 2 * c * c * std::cos(2 * c * t);
    log.q[k] = e * s;
    const double w = e1 * s + e * s1;
    const double a = e2 * s + 2 * e1 * s1 + e * s2;
    const double friction = w > 0 ? fv_pos * w + fc_pos : w < 0 ? fv_neg * w - fc_neg : 0.0;
    log.force[k] = M * a + friction + offset;
  }
  return log;
}

TEST(InitialGuess, IdimLsRecoversMassFrictionAndOffset) {
  const IdimLog log = idim_log(95.0, 200.0, 200.0, 20.0, 20.0, -3.0);
  const auto g = ident::detail::guess_friction({log.force}, {log.q}, {log.Ts}, false);
  ASSERT_TRUE(g.has_value());
  EXPECT_LT(rel(g->M, 95.0), 0.01) << g->M;
  EXPECT_LT(rel(g->Fv_pos, 200.0), 0.01) << g->Fv_pos;
  EXPECT_EQ(g->Fv_pos, g->Fv_neg);
  EXPECT_LT(rel(g->Fc_pos, 20.0), 0.02) << g->Fc_pos;
  EXPECT_EQ(g->Fc_pos, g->Fc_neg);
  EXPECT_NEAR(g->offset, -3.0, 0.1);
}

TEST(InitialGuess, AsymmetricIdimLsSeparatesTheTwoDirections) {
  const IdimLog log = idim_log(95.0, 210.0, 190.0, 22.0, 18.0, 0.0);
  const auto g = ident::detail::guess_friction({log.force}, {log.q}, {log.Ts}, true);
  ASSERT_TRUE(g.has_value());
  EXPECT_LT(rel(g->M, 95.0), 0.01) << g->M;
  EXPECT_LT(rel(g->Fv_pos, 210.0), 0.01) << g->Fv_pos;
  EXPECT_LT(rel(g->Fv_neg, 190.0), 0.01) << g->Fv_neg;
  EXPECT_LT(rel(g->Fc_pos, 22.0), 0.02) << g->Fc_pos;
  EXPECT_LT(rel(g->Fc_neg, 18.0), 0.02) << g->Fc_neg;
  EXPECT_EQ(g->offset, 0.0);
}

}  // namespace

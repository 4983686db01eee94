#include "axisid/wrist/kinematics.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <cmath>
#include <numbers>
#include <random>

namespace axisid::wrist {
namespace {

using Eigen::AngleAxisd;
using Eigen::Translation3d;
using Eigen::Vector3d;

/// Independent formula: the chain of eq. (2) with Eigen's Affine3d, not the library's matrices.
Eigen::Affine3d reference_chain(const WristGeometry& g, const Joints& q) {
  return Translation3d(g.Lx0(), g.Ly0(), g.Lz0()) * AngleAxisd(q.theta4, Vector3d::UnitY()) *
         Translation3d(g.Lx5(), 0, 0) * AngleAxisd(q.theta5, Vector3d::UnitX()) *
         Translation3d(0, 0, g.Lz6()) * AngleAxisd(q.theta6, Vector3d::UnitZ()) *
         AngleAxisd(g.alpha(), Vector3d::UnitX()) * Translation3d(0, g.Lyca(), g.Lzca());
}

WristGeometry odd_geometry() {
  WristDimensions d;
  d.Lx0 = -13;
  d.Ly0 = 7;
  d.Lz0 = 101;
  d.Lx5 = 33;
  d.Lz6 = -41;
  d.Lyca = 17;
  d.Lzca = 66;
  d.Lztool = 23;
  d.alpha = 0.41;
  return WristGeometry(d);
}

TEST(WristFK, ClosedFormMatchesTheMatrixProductOfEq2AtRandomJoints) {
  const WristGeometry g = odd_geometry();
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> u(-4.0, 4.0);
  for (int i = 0; i < 20000; ++i) {
    const Joints q{u(rng), u(rng), u(rng)};
    const Eigen::Affine3d T = reference_chain(g, q);
    const WristPose p = forward_kinematics(g, q);
    EXPECT_LT((p.axis - T.linear().col(2)).norm(), 1e-14);
    EXPECT_LT((p.effector - T.translation()).norm(), 1e-12);
    EXPECT_LT((p.tip - T * Vector3d(0, 0, g.Lztool())).norm(), 1e-12);
    EXPECT_LT((drill_axis(g, q) - p.axis).norm(), 1e-15);
    const Eigen::Matrix4d M = chain_transform(g, q);
    EXPECT_LT((M - T.matrix()).norm(), 1e-12);
  }
}

TEST(WristFK, AtZeroJointsTheDrillLeansByTheContraAngleInTheYZPlane) {
  const WristGeometry g;
  const WristPose p = forward_kinematics(g, {});
  const double sa = std::sin(g.alpha()), ca = std::cos(g.alpha());
  EXPECT_LT((p.axis - Vector3d(0, -sa, ca)).norm(), 1e-15);
  const Vector3d eff(g.Lx0() + g.Lx5(), g.Ly0() + ca * g.Lyca() - sa * g.Lzca(),
                     g.Lz0() + g.Lz6() + sa * g.Lyca() + ca * g.Lzca());
  EXPECT_LT((p.effector - eff).norm(), 1e-12);
  EXPECT_LT((p.tip - (eff + g.Lztool() * p.axis)).norm(), 1e-12);
}

TEST(WristFK, AxisIsAUnitVectorIndependentOfTheLinkLengths) {
  const WristGeometry a;
  WristDimensions d;
  d.Lx5 = 300;
  d.Lyca = -50;
  const WristGeometry b(d);
  const Joints q{0.4, -1.2, 2.5};
  EXPECT_NEAR(forward_kinematics(a, q).axis.norm(), 1.0, 1e-15);
  EXPECT_LT((drill_axis(a, q) - drill_axis(b, q)).norm(), 1e-15);
}

TEST(DrillAxisJacobian, EqualsCentralDifferencesOfTheForwardKinematics) {
  const WristGeometry g;
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-3, 3);
  for (int k = 0; k < 50; ++k) {
    const Joints q{u(rng), u(rng), u(rng)};
    const Eigen::Matrix3d j = drill_axis_jacobian(g, q);
    const double h = 1e-6;
    for (int c = 0; c < 3; ++c) {
      Joints a = q, b = q;
      (c == 0 ? a.theta4 : c == 1 ? a.theta5 : a.theta6) += h;
      (c == 0 ? b.theta4 : c == 1 ? b.theta5 : b.theta6) -= h;
      const Eigen::Vector3d fd = (drill_axis(g, a) - drill_axis(g, b)) / (2 * h);
      EXPECT_LT((j.col(c) - fd).norm(), 1e-8) << k << " column " << c;
      EXPECT_LT(std::abs(j.col(c).dot(drill_axis(g, q))), 1e-12);  // tangent to the sphere
    }
  }
}

}  // namespace
}  // namespace axisid::wrist

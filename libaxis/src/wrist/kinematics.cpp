#include "axisid/wrist/kinematics.hpp"

#include <Eigen/Geometry>

#include <cmath>

namespace axisid::wrist {

namespace {

Eigen::Matrix4d trans(double x, double y, double z) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m(0, 3) = x;
  m(1, 3) = y;
  m(2, 3) = z;
  return m;
}

Eigen::Matrix4d rot(int axis, double a) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  const double c = std::cos(a), s = std::sin(a);
  const int i = (axis + 1) % 3, j = (axis + 2) % 3;
  m(i, i) = c;
  m(i, j) = -s;
  m(j, i) = s;
  m(j, j) = c;
  return m;
}

}  // namespace

Eigen::Vector3d drill_axis(const WristGeometry& g, const Joints& q) noexcept {
  const double s4 = std::sin(q.theta4), c4 = std::cos(q.theta4);
  const double s5 = std::sin(q.theta5), c5 = std::cos(q.theta5);
  const double s6 = std::sin(q.theta6), c6 = std::cos(q.theta6);
  const double sa = g.sin_alpha(), ca = g.cos_alpha();
  // Rz(t6) Rx(alpha) e_z = (s6 sa, -c6 sa, ca); then Rx(t5), then Ry(t4).
  const double wx = s6 * sa;
  const double wy = -c5 * c6 * sa - s5 * ca;
  const double wz = -s5 * c6 * sa + c5 * ca;
  return {c4 * wx + s4 * wz, wy, -s4 * wx + c4 * wz};
}

Eigen::Matrix3d drill_axis_jacobian(const WristGeometry& g, const Joints& q) noexcept {
  const Eigen::Vector3d a = drill_axis(g, q);
  const double s4 = std::sin(q.theta4), c4 = std::cos(q.theta4);
  const double s5 = std::sin(q.theta5), c5 = std::cos(q.theta5);
  const Eigen::Vector3d z4(0, 1, 0);                // theta4 turns about the flag y axis
  const Eigen::Vector3d z5(c4, 0, -s4);             // Ry(t4) e_x
  const Eigen::Vector3d z6(s4 * c5, -s5, c4 * c5);  // Ry(t4) Rx(t5) e_z
  Eigen::Matrix3d j;
  j.col(0) = z4.cross(a);
  j.col(1) = z5.cross(a);
  j.col(2) = z6.cross(a);
  return j;
}

WristPose forward_kinematics(const WristGeometry& g, const Joints& q) noexcept {
  const double s4 = std::sin(q.theta4), c4 = std::cos(q.theta4);
  const double s5 = std::sin(q.theta5), c5 = std::cos(q.theta5);
  const double s6 = std::sin(q.theta6), c6 = std::cos(q.theta6);
  const double sa = g.sin_alpha(), ca = g.cos_alpha();
  // Effector offset after RotX(alpha): Rx(alpha) (0, Lyca, Lzca) = (0, hy, hz).
  const double hy = ca * g.Lyca() - sa * g.Lzca();
  const double hz = sa * g.Lyca() + ca * g.Lzca();
  // Frame after Rz(t6), then + (0,0,Lz6): a point (px, py, pz) and the axis (ax, ay, az).
  const double px = -s6 * hy, py = c6 * hy, pz = hz + g.Lz6();
  const double ax = s6 * sa, ay = -c6 * sa, az = ca;
  // Rx(t5), then + (Lx5, 0, 0).
  const double p5x = px + g.Lx5(), p5y = c5 * py - s5 * pz, p5z = s5 * py + c5 * pz;
  const double a5y = c5 * ay - s5 * az, a5z = s5 * ay + c5 * az;
  // Ry(t4), then + (Lx0, Ly0, Lz0).
  WristPose pose;
  pose.axis = {c4 * ax + s4 * a5z, a5y, -s4 * ax + c4 * a5z};
  pose.effector = {g.Lx0() + c4 * p5x + s4 * p5z, g.Ly0() + p5y, g.Lz0() - s4 * p5x + c4 * p5z};
  pose.tip = pose.effector + g.Lztool() * pose.axis;
  return pose;
}

Eigen::Matrix4d chain_transform(const WristGeometry& g, const Joints& q) {
  return trans(g.Lx0(), g.Ly0(), g.Lz0()) * rot(1, q.theta4) * trans(g.Lx5(), 0, 0) *
         rot(0, q.theta5) * trans(0, 0, g.Lz6()) * rot(2, q.theta6) * rot(0, g.alpha()) *
         trans(0, g.Lyca(), g.Lzca());
}

}  // namespace axisid::wrist

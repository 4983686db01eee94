/// @file
/// Forward kinematics of the nominal wrist, paper eqs. (2)-(3):
/// T = Trans(Lx0,Ly0,Lz0) RotY(theta4) Trans(Lx5,0,0) RotX(theta5) Trans(0,0,Lz6) RotZ(theta6)
///     RotX(alpha) Trans(0,Lyca,Lzca).
/// Drill axis = T [0 0 1 0], effector point = T [0 0 0 1], drill tip = T [0 0 Lztool 1].
#pragma once

#include <Eigen/Core>

#include "axisid/wrist/geometry.hpp"

namespace axisid::wrist {

/// Drill axis (unit vector) and points, in the flag frame, mm.
struct WristPose {
  Eigen::Vector3d axis;      ///< unit drill axis
  Eigen::Vector3d effector;  ///< effector point (head of the contra-angle), mm
  Eigen::Vector3d tip;       ///< drill tip = effector + Lztool * axis, mm
};

/// Closed-form forward kinematics (one sincos per joint, no matrix products).
WristPose forward_kinematics(const WristGeometry& geometry, const Joints& q) noexcept;

/// Drill axis only; depends on the rotations alone (theta4, theta5, theta6, alpha).
Eigen::Vector3d drill_axis(const WristGeometry& geometry, const Joints& q) noexcept;

/// d drill_axis / d(theta4, theta5, theta6): column j is (joint j's axis) x (drill axis), the
/// joint axes in the flag frame being e_y, Ry(theta4) e_x and Ry(theta4) Rx(theta5) e_z. The
/// drill axis is a unit vector, so the columns lie in its tangent plane (rank <= 2).
Eigen::Matrix3d drill_axis_jacobian(const WristGeometry& geometry, const Joints& q) noexcept;

/// The homogeneous transform T of eq. (2) as the plain product of its six 4x4 matrices
/// (reference implementation, slow).
Eigen::Matrix4d chain_transform(const WristGeometry& geometry, const Joints& q);

}  // namespace axisid::wrist

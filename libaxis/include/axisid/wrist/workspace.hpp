/// @file
/// The reachable set of drill axes on the unit sphere for the geometry's joint limits (paper
/// Fig. 14): an axis is reachable when its feasible theta4 set (inverse_kinematics.hpp) is not
/// empty.
#pragma once

#include <Eigen/Core>

#include <string>
#include <vector>

#include "axisid/wrist/geometry.hpp"

namespace axisid::wrist {

struct WorkspaceOptions {
  /// rad, grid step in tilt and azimuth, in [0.01, 90] deg.
  double step = 2.0 * 3.14159265358979323846 / 180.0;
  /// Empty when valid, else the problem naming the field.
  std::string check() const;
};

/// One grid direction v = (sin(tilt) cos(azimuth), sin(tilt) sin(azimuth), cos(tilt)).
struct WorkspaceSample {
  double tilt = 0.0;     ///< rad, angle from +z (the drill axis at zero joints is alpha from +z)
  double azimuth = 0.0;  ///< rad, from +x towards +y
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();
  double theta4_measure = 0.0;  ///< rad, measure of the feasible theta4 set (0: unreachable)
  bool reachable = false;
};

struct Workspace {
  std::vector<WorkspaceSample> samples;  ///< tilt-major: tilt 0..pi, azimuth -pi..pi
  int tilt_count = 0;
  int azimuth_count = 0;
  double reachable_fraction = 0.0;  ///< area-weighted share of the sphere that is reachable
};

/// @throws std::invalid_argument when options.check() fails (a step below 0.01 deg, above
/// 90 deg or not a number), the message prefixed "workspace: ".
Workspace reachable_workspace(const WristGeometry& geometry, const WorkspaceOptions& options = {});

}  // namespace axisid::wrist

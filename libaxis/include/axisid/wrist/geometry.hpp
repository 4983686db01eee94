/// @file
/// The wrist's nominal geometry (paper eq. (2)): link lengths, contra angle and joint limits, as
/// one immutable value, and its JSON geometry file. Conventions and the default: docs/wrist.md.
#pragma once

#include <filesystem>
#include <string>
#include <string_view>

namespace axisid::wrist {

/// The three wrist joint angles, rad. theta4 turns about y, theta5 about x, theta6 about z.
struct Joints {
  double theta4 = 0.0;  ///< rad
  double theta5 = 0.0;  ///< rad
  double theta6 = 0.0;  ///< rad
};

/// A closed joint range [lower, upper], rad, with -pi <= lower < upper <= pi.
struct JointRange {
  double lower = -3.141592653589793;  ///< rad
  double upper = 3.141592653589793;   ///< rad
  bool contains(double q) const noexcept { return q >= lower && q <= upper; }
};

/// Joint limits of the three wrist joints.
struct JointLimits {
  JointRange theta4;
  JointRange theta5;
  JointRange theta6;
  bool contains(const Joints& q) const noexcept {
    return theta4.contains(q.theta4) && theta5.contains(q.theta5) && theta6.contains(q.theta6);
  }
};

/// Plain description of a wrist, as read from a geometry file (lengths in mm, angles in rad).
/// The defaults are the documented default wrist (docs/wrist.md, "Default geometry").
struct WristDimensions {
  double Lx0 = 40.0;     ///< mm, flag frame to joint 4, along x
  double Ly0 = 0.0;      ///< mm, flag frame to joint 4, along y
  double Lz0 = 60.0;     ///< mm, flag frame to joint 4, along z
  double Lx5 = 30.0;     ///< mm, joint 4 to joint 5, along x
  double Lz6 = 40.0;     ///< mm, joint 5 to joint 6, along z
  double Lyca = 12.0;    ///< mm, joint 6 to the effector (head of the contra-angle), along y
  double Lzca = 75.0;    ///< mm, joint 6 to the effector, along z
  double Lztool = 20.0;  ///< mm, drill length, effector to drill tip, >= 0
  double alpha = 0.3490658503988659;  ///< rad, contra angle, 0 < alpha < pi/2 (default 20 deg)
  JointLimits limits = {{-2.0943951023931953, 2.0943951023931953},  // theta4 +-120 deg
                        {-1.0471975511965976, 1.0471975511965976},  // theta5 +-60 deg
                        {-3.141592653589793, 3.141592653589793}};   // theta6 full turn
  /// Empty when valid, else the problem naming the field: every value finite, alpha in
  /// (0, pi/2), Lztool >= 0, each joint range -pi <= lower < upper <= pi.
  std::string check() const;
};

/// Immutable nominal wrist geometry. Built once (validated), then passed by const reference to
/// the free functions of kinematics.hpp, inverse_kinematics.hpp, tolerance.hpp.
class WristGeometry {
 public:
  /// The documented default wrist.
  WristGeometry() : WristGeometry(WristDimensions{}) {}
  /// @throws std::invalid_argument when d.check() fails (a value not finite, alpha outside
  /// (0, pi/2), Lztool < 0, a joint range not -pi <= lower < upper <= pi), the message naming
  /// the field, prefixed "wrist geometry: ".
  explicit WristGeometry(const WristDimensions& d);

  const WristDimensions& dimensions() const noexcept { return d_; }
  const JointLimits& limits() const noexcept { return d_.limits; }
  double Lx0() const noexcept { return d_.Lx0; }
  double Ly0() const noexcept { return d_.Ly0; }
  double Lz0() const noexcept { return d_.Lz0; }
  double Lx5() const noexcept { return d_.Lx5; }
  double Lz6() const noexcept { return d_.Lz6; }
  double Lyca() const noexcept { return d_.Lyca; }
  double Lzca() const noexcept { return d_.Lzca; }
  double Lztool() const noexcept { return d_.Lztool; }
  double alpha() const noexcept { return d_.alpha; }  ///< rad
  double sin_alpha() const noexcept { return sin_alpha_; }
  double cos_alpha() const noexcept { return cos_alpha_; }

 private:
  WristDimensions d_;
  double sin_alpha_ = 0.0;
  double cos_alpha_ = 1.0;
};

/// Parses a geometry file's text (docs/wrist.md, "2. Default geometry and why"):
/// `{"Lx0":..,"Ly0":..,"Lz0":..,"Lx5":..,"Lz6":..,"Lyca":..,"Lzca":..,"Lztool":..}` in mm,
/// `"alpha"` in degrees, optional `"limits": {"theta4": [lo, hi], "theta5": [..], "theta6": [..]}`
/// in degrees (a missing joint keeps its default range) and an optional `"description"` string.
/// Every length and alpha is required; any other key is refused.
/// @param source the file name used in messages.
/// @throws axisid::InputError naming `source`, the key and the problem.
WristGeometry parse_geometry(std::string_view json_text, const std::string& source);

/// Reads and parses a geometry file. @throws axisid::InputError naming the file and key.
WristGeometry load_geometry(const std::filesystem::path& path);

/// The geometry as geometry-file JSON text (degrees for alpha and limits), parseable back.
std::string geometry_to_json(const WristGeometry& geometry);

/// Angle wrapped into (-pi, pi].
double wrap_angle(double a) noexcept;

}  // namespace axisid::wrist

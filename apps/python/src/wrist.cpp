// The wrist: geometry, forward and inverse kinematics (all solutions, the theta4 choice), the
// tolerance maps, the reachable workspace, calibration, and the closed-loop simulation with its
// time log and metrics. Angles in rad, lengths in mm (the library's units).
#include <filesystem>
#include <memory>
#include <numbers>

#include "axisid/axis/errors.hpp"
#include "axisid/wrist/calibration.hpp"
#include "axisid/wrist/closed_loop_simulation.hpp"
#include "axisid/wrist/geometry.hpp"
#include "axisid/wrist/inverse_kinematics.hpp"
#include "axisid/wrist/kinematics.hpp"
#include "axisid/wrist/scenario.hpp"
#include "axisid/wrist/tolerance.hpp"
#include "axisid/wrist/workspace.hpp"
#include "common.hpp"

namespace axisid::python {

namespace {

using wrist::Joints;
using wrist::WristGeometry;

constexpr double kDeg = std::numbers::pi / 180.0;

const WristGeometry& geometry_or_default(const std::optional<WristGeometry>& g) {
  static const WristGeometry kDefault;
  return g ? *g : kDefault;
}

Joints joints_of(const std::array<double, 3>& a) { return {a[0], a[1], a[2]}; }

py::array_t<double> joints_array(const Joints& q) {
  py::array_t<double> a(3);
  a.mutable_data()[0] = q.theta4;
  a.mutable_data()[1] = q.theta5;
  a.mutable_data()[2] = q.theta6;
  return a;
}

py::array_t<double> vec3(const Eigen::Vector3d& v) {
  py::array_t<double> a(3);
  std::copy(v.data(), v.data() + 3, a.mutable_data());
  return a;
}

template <class Get>
py::array_t<double> rows3(std::size_t n, Get get) {
  py::array_t<double> a({static_cast<py::ssize_t>(n), py::ssize_t(3)});
  double* p = a.mutable_data();
  for (std::size_t k = 0; k < n; ++k) {
    const Eigen::Vector3d v = get(k);
    p[3 * k] = v.x();
    p[3 * k + 1] = v.y();
    p[3 * k + 2] = v.z();
  }
  return a;
}

/// A unit axis as the CLI takes it: within 1e-3 of unit length it is normalised, otherwise
/// refused (typed directions carry rounding).
Eigen::Vector3d unit_axis(py::handle obj, const std::string& what) {
  const auto rows = to_rows3(obj, what);
  if (rows.size() != 1) throw py::value_error(what + ": expected 3 numbers");
  Eigen::Vector3d a(rows[0][0], rows[0][1], rows[0][2]);
  if (!(std::abs(a.norm() - 1.0) <= 1e-3)) {
    throw py::value_error(what + " must be a unit vector (within 1e-3); its norm is " +
                          py::repr(py::float_(a.norm())).cast<std::string>());
  }
  a.normalize();
  return a;
}

wrist::ToleranceBox box_of(double length_mm, double angle_rad) {
  if (!(length_mm >= 0) || !(angle_rad >= 0)) throw py::value_error("tolerances must be >= 0");
  wrist::ToleranceBox b;
  b.length_mm = length_mm;
  b.angle_rad = angle_rad;
  return b;
}

wrist::ErrorVector error_vector(py::handle obj) {
  const Eigen::VectorXd v = to_vector(obj, "errors");
  if (v.size() != wrist::kErrorCount) {
    throw py::value_error("errors: expected 15 values (error_names() order), got " +
                          std::to_string(v.size()));
  }
  return v;
}

py::array_t<double> error_array(const wrist::ErrorVector& e) { return copy_array(e); }

std::vector<Joints> joint_list(py::handle obj, const std::string& what) {
  std::vector<Joints> out;
  for (const auto& r : to_rows3(obj, what)) out.push_back(joints_of(r));
  return out;
}

py::array_t<double> joints_rows(const std::vector<Joints>& qs) {
  return rows3(qs.size(), [&](std::size_t k) {
    return Eigen::Vector3d(qs[k].theta4, qs[k].theta5, qs[k].theta6);
  });
}

/// What wrist_simulate keeps: the result and the scenario (for the CSV log).
struct WristRun {
  wrist::ClosedLoopResult result;
  wrist::Scenario scenario;
};

py::array_t<double> std_array(const std::vector<double>& v) {
  py::array_t<double> a(static_cast<py::ssize_t>(v.size()));
  std::copy(v.begin(), v.end(), a.mutable_data());
  return a;
}

py::array_t<double> joint_columns(const std::array<std::vector<double>, 3>& c) {
  const std::size_t n = c[0].size();
  py::array_t<double> a({static_cast<py::ssize_t>(n), py::ssize_t(3)});
  double* p = a.mutable_data();
  for (std::size_t k = 0; k < n; ++k) {
    for (int j = 0; j < 3; ++j) p[3 * k + j] = c[j][k];
  }
  return a;
}

py::array_t<double> per_joint(const std::array<double, 3>& v) {
  py::array_t<double> a(3);
  std::copy(v.begin(), v.end(), a.mutable_data());
  return a;
}

py::dict metrics_dict(const wrist::ClosedLoopMetrics& m) {
  static const char* kJoint[3] = {"theta4", "theta5", "theta6"};
  py::dict d;
  d["rms_error"] = m.rms_error;
  d["max_error"] = m.max_error;
  d["final_error"] = m.final_error;
  py::list dist;
  for (const auto& x : m.disturbances) {
    py::dict e;
    e["kind"] = std::string(wrist::to_string(x.kind));
    e["index"] = x.index;
    e["start"] = x.start;
    e["end"] = x.end;
    e["time_to_within"] = x.time_to_within ? py::object(py::float_(*x.time_to_within)) : py::none();
    e["max_error"] = x.max_error;
    dist.append(e);
  }
  d["disturbances"] = dist;
  d["peak_speed"] = per_joint(m.peak_speed);
  d["peak_current"] = per_joint(m.peak_current);
  d["peak_command"] = per_joint(m.peak_command);
  d["joint_min"] = per_joint(m.joint_min);
  d["joint_max"] = per_joint(m.joint_max);
  d["joint_limits_respected"] = m.joint_limits_respected;
  d["speed_limits_respected"] = m.speed_limits_respected;
  d["current_limits_respected"] = m.current_limits_respected;
  d["controller_steps"] = m.controller_steps;
  d["stale_steps"] = m.stale_steps;
  d["unreachable_steps"] = m.unreachable_steps;
  d["rate_limited_steps"] = m.rate_limited_steps;
  d["saturated_samples"] = m.saturated_samples;
  d["switching_events"] = m.switching_events;
  d["final_state"] = std::string(wrist::to_string(m.final_state));
  py::list ev;
  for (const auto& e : m.events) {
    py::dict x;
    x["t"] = e.time;
    x["kind"] = std::string(wrist::to_string(e.kind));
    x["joint"] = e.joint >= 0 ? py::object(py::str(kJoint[e.joint])) : py::none();
    x["detail"] = e.detail;
    ev.append(x);
  }
  d["events"] = ev;
  return d;
}

}  // namespace

void init_wrist(py::module_& m) {
  py::class_<WristGeometry>(m, "Geometry", R"doc(
The wrist's nominal geometry (docs/wrist.md): link lengths Lx0, Ly0, Lz0, Lx5, Lz6, Lyca, Lzca,
Lztool [mm], contra angle alpha [rad], joint limits [rad]. Geometry() is the documented default;
load_geometry(path) or Geometry.from_dict(d) read a geometry file (lengths mm, alpha and limits
in degrees, as the CLI's --geometry).)doc")
      .def(py::init<>())
      .def_static(
          "from_dict",
          [](py::handle d, const std::string& source) {
            return wrist::parse_geometry(json_dumps(d), source);
          },
          py::arg("d"), py::kw_only(), py::arg("source") = "<dict>",
          "A geometry from a dict shaped like a geometry file (alpha, limits in degrees)")
      .def_property_readonly("Lx0", &WristGeometry::Lx0, "mm")
      .def_property_readonly("Ly0", &WristGeometry::Ly0, "mm")
      .def_property_readonly("Lz0", &WristGeometry::Lz0, "mm")
      .def_property_readonly("Lx5", &WristGeometry::Lx5, "mm")
      .def_property_readonly("Lz6", &WristGeometry::Lz6, "mm")
      .def_property_readonly("Lyca", &WristGeometry::Lyca, "mm")
      .def_property_readonly("Lzca", &WristGeometry::Lzca, "mm")
      .def_property_readonly("Lztool", &WristGeometry::Lztool, "mm")
      .def_property_readonly("alpha", &WristGeometry::alpha, "Contra angle [rad]")
      .def_property_readonly(
          "limits",
          [](const WristGeometry& g) {
            const auto& L = g.limits();
            py::dict d;
            d["theta4"] = py::make_tuple(L.theta4.lower, L.theta4.upper);
            d["theta5"] = py::make_tuple(L.theta5.lower, L.theta5.upper);
            d["theta6"] = py::make_tuple(L.theta6.lower, L.theta6.upper);
            return d;
          },
          "dict joint -> (lower, upper) [rad]");
  m.def(
      "load_geometry", [](const std::filesystem::path& p) { return wrist::load_geometry(p); },
      py::arg("path"), "Reads a geometry file. InputError naming the file and key.");

  using GeomArg = std::optional<WristGeometry>;

  // ---- fk ---------------------------------------------------------------------------------
  m.def(
      "fk",
      [](py::handle joints, const GeomArg& geometry) {
        const WristGeometry& g = geometry_or_default(geometry);
        bool single = false;
        const auto rows = to_rows3(joints, "joints", &single);
        std::vector<wrist::WristPose> poses(rows.size());
        std::vector<bool> within(rows.size());
        {
          py::gil_scoped_release release;
          for (std::size_t k = 0; k < rows.size(); ++k) {
            poses[k] = wrist::forward_kinematics(g, joints_of(rows[k]));
            within[k] = g.limits().contains(joints_of(rows[k]));
          }
        }
        py::dict d;
        if (single) {
          d["axis"] = vec3(poses[0].axis);
          d["tip"] = vec3(poses[0].tip);
          d["effector"] = vec3(poses[0].effector);
          d["within_limits"] = static_cast<bool>(within[0]);
        } else {
          d["axis"] = rows3(poses.size(), [&](std::size_t k) { return poses[k].axis; });
          d["tip"] = rows3(poses.size(), [&](std::size_t k) { return poses[k].tip; });
          d["effector"] = rows3(poses.size(), [&](std::size_t k) { return poses[k].effector; });
          py::array_t<bool> w(static_cast<py::ssize_t>(within.size()));
          for (std::size_t k = 0; k < within.size(); ++k) w.mutable_data()[k] = within[k];
          d["within_limits"] = w;
        }
        return d;
      },
      py::arg("joints"), py::kw_only(), py::arg("geometry") = py::none(),
      R"doc(Forward kinematics (paper eqs. (2)-(3)), as `axisid wrist fk`.

joints: (theta4, theta5, theta6) [rad], or an (N, 3) array. Returns a dict: axis (unit drill
axis), tip and effector [mm] in the flag frame, each (3,) or (N, 3) float64, and within_limits
(bool or (N,) bool).)doc");

  // ---- ik ---------------------------------------------------------------------------------
  static const std::string ik_doc =
      "Inverse kinematics of the drill axis, as `axisid wrist ik` (docs/wrist.md).\n\n"
      "axis: unit drill axis in the flag frame (normalised when within 1e-3 of unit length).\n"
      "theta4 [rad]: solve for this theta4; otherwise it is chosen from current (theta4, theta5,\n"
      "theta6) [rad] by strategy " +
      quoted_names<wrist::Theta4Strategy>() +
      " ('paper': 1-degree steps as in the paper). Returns a dict: solutions (within the limits)\n"
      "and outside_limits, lists of (3,) arrays [rad]; chosen ((3,) [rad], the solution within\n"
      "the limits nearest to current, or None); status (" +
      quoted_names<wrist::IkStatus>() +
      ",\n'outside_limits', 'unreachable_within_limits'); theta4 [rad]; feasible_theta4: (lower,\n"
      "upper, branch) intervals [rad]; strategy.";
  m.def(
      "ik",
      [](py::handle axis_arg, std::optional<double> theta4_arg, py::handle current_arg,
         const std::string& strategy, const GeomArg& geometry) {
        const WristGeometry& g = geometry_or_default(geometry);
        const Eigen::Vector3d axis = unit_axis(axis_arg, "axis");
        const auto cur_rows = to_rows3(current_arg, "current");
        const Joints current = joints_of(cur_rows.at(0));
        wrist::Theta4ChoiceOptions copt;
        copt.strategy = parse_enum<wrist::Theta4Strategy>(strategy);
        double theta4 = 0.0;
        std::string status;
        if (theta4_arg) {
          theta4 = *theta4_arg;
          if (!std::isfinite(theta4)) throw py::value_error("theta4 must be finite");
        } else {
          const wrist::Theta4Choice c = wrist::choose_theta4(g, axis, current, copt);
          theta4 = c.found ? c.joints.theta4 : current.theta4;
          if (!c.found) status = "unreachable_within_limits";
        }
        const wrist::IkResult r = wrist::inverse_kinematics(g, axis, theta4);
        const std::optional<Joints> chosen = wrist::nearest_within_limits(r, current);
        py::list sols, outside;
        for (int k = 0; k < r.count; ++k) {
          (r.solutions[k].within_limits ? sols : outside)
              .append(joints_array(r.solutions[k].joints));
        }
        if (status.empty()) {
          status = r.count == 0 ? "unreachable"
                   : !chosen    ? "outside_limits"
                                : wrist::to_string(r.status);
        }
        py::list feasible;
        const wrist::FeasibleTheta4 set = wrist::feasible_theta4(g, axis);
        for (int i = 0; i < set.count; ++i) {
          const auto& f = set.intervals[i];
          feasible.append(py::make_tuple(f.lower, f.upper, f.branch));
        }
        py::dict d;
        d["solutions"] = sols;
        d["chosen"] = chosen ? py::object(joints_array(*chosen)) : py::none();
        d["status"] = status;
        d["theta4"] = theta4;
        d["outside_limits"] = outside;
        d["feasible_theta4"] = feasible;
        d["strategy"] = theta4_arg ? std::string("given") : std::string(to_string(copt.strategy));
        return d;
      },
      py::arg("axis"), py::kw_only(), py::arg("theta4") = py::none(),
      py::arg("current") = std::array<double, 3>{0, 0, 0},
      py::arg("strategy") = std::string(to_string(wrist::Theta4Strategy::least_motion)),
      py::arg("geometry") = py::none(), ik_doc.c_str());

  // ---- tolerance --------------------------------------------------------------------------
  m.def(
      "error_names",
      [] {
        std::vector<std::string> n;
        for (auto s : wrist::error_names()) n.emplace_back(s);
        return n;
      },
      "The 15 geometric errors in order: lx0 ly0 lz0 lx5 lz6 lyca lzca [mm], e1 .. e8 [rad]");
  m.def(
      "worst_case_tip_error",
      [](py::handle joints, double tol_mm, double tol_rad, const GeomArg& geometry) {
        const auto rows = to_rows3(joints, "joints");
        const auto w = wrist::worst_case_tip_error(geometry_or_default(geometry),
                                                   box_of(tol_mm, tol_rad), joints_of(rows.at(0)));
        py::dict d;
        d["attained_mm"] = w.attained_mm;
        d["linearised_mm"] = w.linearised_mm;
        d["upper_bound_mm"] = w.upper_bound_mm;
        d["worst_errors"] = error_array(w.worst_errors);
        return d;
      },
      py::arg("joints"), py::kw_only(), py::arg("tolerance_mm") = 0.1,
      py::arg("tolerance_rad") = 0.1 * kDeg, py::arg("geometry") = py::none(),
      "Worst-case drill-tip error [mm] over the tolerance box at joints [rad]: attained (a lower "
      "bound), linearised, proven upper bound, and the maximising errors (15,)");
  m.def(
      "errormap",
      [](const std::string& pair, double step, double lower, double upper, double tol_mm,
         double tol_rad, const GeomArg& geometry) {
        wrist::ErrorMapOptions mo;
        mo.pair = parse_enum<wrist::JointPair>(pair);
        mo.step = step;
        mo.lower = lower;
        mo.upper = upper;
        const auto box = box_of(tol_mm, tol_rad);
        const WristGeometry& g = geometry_or_default(geometry);
        wrist::ErrorMap em;
        {
          py::gil_scoped_release release;
          em = wrist::worst_case_error_map(g, box, mo);
        }
        py::dict d;
        d["first"] = copy_array(em.first);
        d["second"] = copy_array(em.second);
        d["worst_mm"] = copy_matrix(em.worst_mm);
        d["upper_bound_mm"] = copy_matrix(em.upper_bound_mm);
        d["min_mm"] = em.min_mm;
        d["max_mm"] = em.max_mm;
        d["max_gap_mm"] = em.max_gap_mm;
        return d;
      },
      py::arg("pair") = "t4t5", py::kw_only(), py::arg("step") = 2.0 * kDeg,
      py::arg("lower") = -std::numbers::pi, py::arg("upper") = std::numbers::pi,
      py::arg("tolerance_mm") = 0.1, py::arg("tolerance_rad") = 0.1 * kDeg,
      py::arg("geometry") = py::none(),
      R"doc(Worst-case drill-tip error map (paper Figs. 4-6), as `axisid wrist errormap`.

pair: 't4t5' | 't4t6' | 't5t6' (the third joint at 0); both joints from lower to upper [rad]
by step [rad]. tolerance_mm, tolerance_rad: the tolerance box. Returns a dict: first, second
(grid [rad]), worst_mm and upper_bound_mm ((len(first), len(second)) [mm]), min_mm, max_mm,
max_gap_mm. Runs without the GIL.)doc");

  // ---- workspace --------------------------------------------------------------------------
  m.def(
      "workspace",
      [](double step, const GeomArg& geometry) {
        wrist::WorkspaceOptions wo;
        wo.step = step;
        const WristGeometry& g = geometry_or_default(geometry);
        wrist::Workspace w;
        {
          py::gil_scoped_release release;
          w = wrist::reachable_workspace(g, wo);
        }
        const std::size_t n = w.samples.size();
        py::array_t<double> tilt(n), az(n), measure(n);
        py::array_t<bool> reach(n);
        for (std::size_t k = 0; k < n; ++k) {
          tilt.mutable_data()[k] = w.samples[k].tilt;
          az.mutable_data()[k] = w.samples[k].azimuth;
          measure.mutable_data()[k] = w.samples[k].theta4_measure;
          reach.mutable_data()[k] = w.samples[k].reachable;
        }
        py::dict d;
        d["tilt"] = tilt;
        d["azimuth"] = az;
        d["axis"] = rows3(n, [&](std::size_t k) { return w.samples[k].axis; });
        d["theta4_measure"] = measure;
        d["reachable"] = reach;
        d["tilt_count"] = w.tilt_count;
        d["azimuth_count"] = w.azimuth_count;
        d["reachable_fraction"] = w.reachable_fraction;
        return d;
      },
      py::kw_only(), py::arg("step") = 2.0 * kDeg, py::arg("geometry") = py::none(),
      R"doc(Reachable drill axes (paper Fig. 14), as `axisid wrist workspace`.

step [rad]: grid step in tilt (0..pi from +z) and azimuth (-pi..pi from +x). Returns a dict of
per-direction arrays (tilt-major): tilt, azimuth [rad], axis (N, 3), theta4_measure [rad]
(measure of the feasible theta4 set, 0: unreachable), reachable (bool); tilt_count,
azimuth_count, reachable_fraction (area-weighted).)doc");

  // ---- calibration ------------------------------------------------------------------------
  m.def(
      "calibrate",
      [](py::handle joints, py::handle tip, py::handle axis, double noise_mm, double noise_rad,
         double rank_tolerance, int max_iterations, bool normalize, const GeomArg& geometry) {
        const auto q = to_rows3(joints, "joints");
        const auto p = to_rows3(tip, "tip");
        const auto a = to_rows3(axis, "axis");
        if (p.size() != q.size() || a.size() != q.size()) {
          throw py::value_error("joints, tip and axis must have the same number of rows");
        }
        std::vector<wrist::Measurement> ms(q.size());
        for (std::size_t k = 0; k < q.size(); ++k) {
          ms[k].joints = joints_of(q[k]);
          ms[k].tip = {p[k][0], p[k][1], p[k][2]};
          Eigen::Vector3d v(a[k][0], a[k][1], a[k][2]);
          if (std::abs(v.norm() - 1.0) > 1e-3) {
            throw InputError("axis", "row " + std::to_string(k), "axis is not a unit vector");
          }
          if (normalize) v.normalize();
          ms[k].axis = v;
        }
        wrist::CalibrationOptions o;
        o.noise.tip_mm = noise_mm;
        o.noise.axis_rad = noise_rad;
        o.rank_tolerance = rank_tolerance;
        o.max_iterations = max_iterations;
        const WristGeometry& g = geometry_or_default(geometry);
        wrist::CalibrationResult r;
        {
          py::gil_scoped_release release;
          r = wrist::calibrate(g, ms, o);
        }
        auto names = [](const std::vector<int>& idx) {
          std::vector<std::string> n;
          for (int k : idx) n.emplace_back(wrist::error_names()[k]);
          return n;
        };
        py::dict d;
        d["estimate"] = error_array(r.estimate);
        d["standard_error"] = error_array(r.standard_error);
        d["identified"] = names(r.identified);
        d["not_identifiable"] = names(r.not_identifiable);
        d["rank"] = r.rank;
        d["iterations"] = r.iterations;
        d["converged"] = r.converged;
        d["rms_tip_mm"] = r.rms_tip_mm;
        d["rms_axis_rad"] = r.rms_axis_rad;
        d["pivots"] = copy_array(r.pivots);
        return d;
      },
      py::arg("joints"), py::arg("tip"), py::arg("axis"), py::kw_only(),
      py::arg("noise_tip_mm") = 0.1, py::arg("noise_axis_rad") = 0.05 * kDeg,
      py::arg("rank_tolerance") = 1e-6, py::arg("max_iterations") = 20, py::arg("normalize") = true,
      py::arg("geometry") = py::none(),
      R"doc(Calibrates the 15 geometric errors from measured poses, as `axisid wrist calibrate`.

joints (N, 3) [rad], tip (N, 3) [mm], axis (N, 3) unit vectors (within 1e-3 of unit length;
normalised, as the CLI does with a measurement file, unless normalize=False, e.g. for the exact
unit vectors of simulate_measurements), N >= 3. noise_tip_mm [mm], noise_axis_rad [rad]: measurement noise, the weights.
Returns a dict: estimate and standard_error ((15,), error_names() order, mm and rad; 0 where
not identified), identified and not_identifiable (names), rank, iterations, converged,
rms_tip_mm, rms_axis_rad, pivots.)doc");
  m.def(
      "random_errors",
      [](std::uint64_t seed, double tol_mm, double tol_rad) {
        return error_array(wrist::random_errors(box_of(tol_mm, tol_rad), seed));
      },
      py::arg("seed"), py::kw_only(), py::arg("tolerance_mm") = 0.1,
      py::arg("tolerance_rad") = 0.1 * kDeg,
      "15 errors uniform inside the tolerance box [mm, rad], seeded");
  m.def(
      "random_configurations",
      [](int count, std::uint64_t seed, const GeomArg& geometry) {
        return joints_rows(
            wrist::random_configurations(geometry_or_default(geometry), count, seed));
      },
      py::arg("count"), py::arg("seed"), py::kw_only(), py::arg("geometry") = py::none(),
      "(count, 3) joint configurations [rad] uniform within the limits, seeded");
  m.def(
      "informative_configurations",
      [](int count, std::uint64_t seed, int candidates, const GeomArg& geometry) {
        const WristGeometry& g = geometry_or_default(geometry);
        std::vector<Joints> qs;
        {
          py::gil_scoped_release release;
          qs = wrist::informative_configurations(g, count, seed, candidates);
        }
        return joints_rows(qs);
      },
      py::arg("count"), py::arg("seed"), py::kw_only(), py::arg("candidates") = 2000,
      py::arg("geometry") = py::none(),
      "(count, 3) configurations [rad] chosen D-optimally among random candidates, seeded");
  m.def(
      "simulate_measurements",
      [](py::handle errors, py::handle joints, double noise_mm, double noise_rad,
         std::uint64_t seed, const GeomArg& geometry) {
        wrist::MeasurementNoise n;
        n.tip_mm = noise_mm;
        n.axis_rad = noise_rad;
        const auto ms =
            wrist::simulate_measurements(geometry_or_default(geometry), error_vector(errors),
                                         joint_list(joints, "joints"), n, seed);
        py::dict d;
        d["tip"] = rows3(ms.size(), [&](std::size_t k) { return ms[k].tip; });
        d["axis"] = rows3(ms.size(), [&](std::size_t k) { return ms[k].axis; });
        return d;
      },
      py::arg("errors"), py::arg("joints"), py::kw_only(), py::arg("noise_tip_mm") = 0.1,
      py::arg("noise_axis_rad") = 0.05 * kDeg, py::arg("seed") = 1,
      py::arg("geometry") = py::none(),
      "Simulated navigation measurements of a wrist with these errors (15,) at joints (N, 3) "
      "[rad]: dict tip (N, 3) [mm], axis (N, 3)");
  m.def(
      "max_tip_discrepancy",
      [](py::handle actual, py::handle model, py::handle joints, const GeomArg& geometry) {
        return wrist::max_tip_discrepancy(geometry_or_default(geometry), error_vector(actual),
                                          error_vector(model), joint_list(joints, "joints"));
      },
      py::arg("actual"), py::arg("model"), py::arg("joints"), py::kw_only(),
      py::arg("geometry") = py::none(),
      "Largest |tip(q, actual) - tip(q, model)| [mm] over the configurations (N, 3) [rad]");

  // ---- closed loop ------------------------------------------------------------------------
  py::class_<wrist::Scenario>(m, "Scenario",
                              "A closed-loop scenario file (docs/closed_loop.md): load_scenario")
      .def_readonly("name", &wrist::Scenario::name)
      .def_readonly("source", &wrist::Scenario::source)
      .def_readonly("description", &wrist::Scenario::description)
      .def_readonly("duration", &wrist::Scenario::duration, "s")
      .def_property_readonly(
          "controller_hz", [](const wrist::Scenario& s) { return s.controller.rate_hz; }, "Hz")
      .def_readonly("axis_hz", &wrist::Scenario::axis_hz, "Hz")
      .def_readonly("settle_threshold", &wrist::Scenario::settle_threshold, "rad");
  m.def(
      "load_scenario", [](const std::filesystem::path& p) { return wrist::load_scenario(p); },
      py::arg("path"), "Reads a scenario file. InputError naming the file and key.");

  py::class_<WristRun, std::shared_ptr<WristRun>>(m, "WristSimulation",
                                                  "A closed-loop run (simulate_wrist())")
      .def_property_readonly(
          "log",
          [](const WristRun& r) {
            const auto& L = r.result.log;
            py::dict d;
            d["t"] = std_array(L.t);
            d["error"] = std_array(L.error);
            py::array_t<std::uint8_t> st(static_cast<py::ssize_t>(L.state.size()));
            std::copy(L.state.begin(), L.state.end(), st.mutable_data());
            py::array_t<std::uint32_t> fl(static_cast<py::ssize_t>(L.flags.size()));
            std::copy(L.flags.begin(), L.flags.end(), fl.mutable_data());
            d["state"] = st;
            d["flags"] = fl;
            d["setpoint"] = joint_columns(L.setpoint);
            d["reference"] = joint_columns(L.reference);
            d["q"] = joint_columns(L.q);
            d["q_m"] = joint_columns(L.q_m);
            d["w"] = joint_columns(L.w);
            d["i"] = joint_columns(L.i);
            d["u"] = joint_columns(L.u);
            return d;
          },
          "The time log, one row per axis sample: t [s], error (drill-axis angle) [rad], state "
          "(uint8), flags (uint32), and (N, 3) arrays per joint theta4..6: setpoint, reference, "
          "q, q_m [rad], w [rad/s], i [current unit], u [command unit]")
      .def_property_readonly(
          "metrics", [](const WristRun& r) { return metrics_dict(r.result.metrics); },
          "dict: rms_error, max_error, final_error [rad], disturbances, "
          "peak_speed [rad/s], peak_current, peak_command, joint_min/max "
          "[rad] (3,), the limits respected, counts, final_state, events")
      .def_property_readonly(
          "initial_joints", [](const WristRun& r) { return joints_array(r.result.initial_joints); },
          "Joints at t = 0 [rad]")
      .def_property_readonly(
          "servos",
          [](const WristRun& r) {
            py::list l;
            for (const auto& s : r.result.servos) {
              py::dict d;
              d["kpos"] = s.loop.kpos;
              d["kp"] = s.loop.kp;
              d["ki"] = s.loop.ki;
              d["u_max_pi"] = s.loop.u_max;
              d["command_limit"] = s.command_limit;
              d["w_max"] = s.loop.w_max;
              d["Ts"] = s.loop.Ts;
              d["play_half"] = s.compensation.play_half;
              d["dead_pos"] = s.compensation.dead_pos;
              d["dead_neg"] = s.compensation.dead_neg;
              l.append(d);
            }
            return l;
          },
          "The three servos' settings (gains, limits, compensation)")
      .def(
          "to_csv", [](const WristRun& r) { return wrist::format_log_csv(r.result, r.scenario); },
          "The time log as the CLI's --out CSV (angles in degrees)");

  static const std::string simulate_doc =
      "The closed loop (docs/closed_loop.md), as `axisid wrist simulate`: the orientation\n"
      "controller driving the three axis models through a scenario.\n\n"
      "scenario: a Scenario or a scenario path. axes: three Models or model paths (theta4,\n"
      "theta5, theta6). strategy: override the scenario's theta4 choice (" +
      quoted_names<wrist::Theta4Strategy>() +
      "). integrator: " + quoted_names<axis::IntegratorKind>() +
      ". log_every: log every k-th axis\n"
      "sample (0: metrics only). Runs without the GIL. Returns a WristSimulation (log, metrics).";
  m.def(
      "simulate_wrist",
      [](py::handle scenario_arg, py::handle axes_arg, const GeomArg& geometry,
         const std::string& integrator, std::optional<std::string> strategy, int log_every) {
        auto run = std::make_shared<WristRun>();
        run->scenario = py::isinstance<wrist::Scenario>(scenario_arg)
                            ? scenario_arg.cast<wrist::Scenario>()
                            : wrist::load_scenario(scenario_arg.cast<std::filesystem::path>());
        if (strategy) {
          run->scenario.controller.theta4.strategy = parse_enum<wrist::Theta4Strategy>(*strategy);
        }
        std::array<axis::ModelFile, 3> axes;
        int j = 0;
        for (auto a : axes_arg) {
          if (j == 3) throw py::value_error("axes: expected three models (theta4, theta5, theta6)");
          axes[j++] = model_argument(a, false).file;
        }
        if (j != 3) throw py::value_error("axes: expected three models (theta4, theta5, theta6)");
        wrist::ClosedLoopOptions o;
        o.integrator = parse_enum<axis::IntegratorKind>(integrator);
        o.log_every = log_every;
        const WristGeometry& g = geometry_or_default(geometry);
        {
          py::gil_scoped_release release;
          try {
            run->result = wrist::run_closed_loop(run->scenario, g, axes, o);
          } catch (const std::invalid_argument& e) {
            throw InputError(run->scenario.source, "", e.what());
          }
        }
        return run;
      },
      py::arg("scenario"), py::arg("axes"), py::kw_only(), py::arg("geometry") = py::none(),
      py::arg("integrator") = std::string(to_string(axis::IntegratorKind::exact)),
      py::arg("strategy") = py::none(), py::arg("log_every") = 1, simulate_doc.c_str());
}

}  // namespace axisid::python

// The closed-loop scenarios and the workspace map, checked on what they compute (rows of
// docs/behaviours.md, "The closed loop"): patient_motion run end to end with its metrics recomputed
// from the time log, and the content of `wrist workspace --out` checked row by row against an
// independent inverse-kinematics scan.
#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <array>
#include <cmath>
#include <fstream>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "axisid/axis/model_file.hpp"
#include "axisid/wrist/closed_loop_simulation.hpp"
#include "axisid/wrist/geometry.hpp"
#include "axisid/wrist/inverse_kinematics.hpp"
#include "axisid/wrist/kinematics.hpp"
#include "axisid/wrist/scenario.hpp"
#include "test_support.hpp"

namespace {

using namespace axisid::wrist;
namespace fs = std::filesystem;
constexpr double kDeg = std::numbers::pi / 180.0;

std::array<axisid::axis::ModelFile, 3> dataset_axes() {
  std::array<axisid::axis::ModelFile, 3> a;
  const char* names[3] = {"theta4.json", "theta5.json", "theta6.json"};
  for (int j = 0; j < 3; ++j) {
    a[j] = axisid::axis::load_model_file(axisid::testing::source_dir() / "datasets" / "models" /
                                         names[j]);
  }
  return a;
}

double angle_between(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

// The true angular error of docs/closed_loop.md: the drill axis R_CF(t) drill_axis(q(t)) against
// the planned axis R_CJ(t) R_JI a_I, from the true joints of the log.
double true_error(const Scenario& s, const WristGeometry& g, double t, const Joints& q) {
  const Eigen::Vector3d drill = s.arm.rotation_at(t) * drill_axis(g, q);
  const Eigen::Vector3d planned =
      s.jaw.rotation_at(t) * s.controller.image_to_jaw * s.controller.planned_axis;
  return angle_between(drill, planned);
}

TEST(PatientMotion, TheHeadTurnIsFollowedAndTheMetricsAreThoseOfTheLog) {
  const Scenario s =
      load_scenario(axisid::testing::source_dir() / "datasets/scenarios/patient_motion.json");
  const WristGeometry g;
  const ClosedLoopResult r = run_closed_loop(s, g, dataset_axes());
  const auto& m = r.metrics;
  const auto& L = r.log;
  ASSERT_GT(L.size(), 5000u);
  // The log's error is the true angular error, sample by sample, and the metrics are its RMS,
  // maximum and last value.
  double sum2 = 0, mx = 0;
  for (std::size_t k = 0; k < L.size(); ++k) {
    sum2 += L.error[k] * L.error[k];
    mx = std::max(mx, L.error[k]);
    if (k % 97 == 0 || k + 1 == L.size()) {
      const Joints q{L.q[0][k], L.q[1][k], L.q[2][k]};
      ASSERT_NEAR(L.error[k], true_error(s, g, L.t[k], q), 1e-9) << "t = " << L.t[k];
    }
  }
  EXPECT_NEAR(m.rms_error, std::sqrt(sum2 / static_cast<double>(L.size())), 1e-9);
  EXPECT_NEAR(m.max_error, mx, 1e-12);
  EXPECT_NEAR(m.final_error, L.error.back(), 1e-12);

  // Two jaw motions: the 3 deg head turn at 1 s (0.3 s, smooth) and the 1 deg rocking 3-5 s.
  ASSERT_EQ(m.disturbances.size(), 2u);
  const auto& turn = m.disturbances[0];
  const auto& rock = m.disturbances[1];
  EXPECT_EQ(turn.kind, DisturbanceKind::jaw_motion);
  EXPECT_EQ(rock.kind, DisturbanceKind::jaw_motion);
  EXPECT_NEAR(turn.start, 1.0, 1e-12);
  EXPECT_NEAR(turn.end, 1.3, 1e-12);
  EXPECT_NEAR(rock.start, 3.0, 1e-12);
  EXPECT_NEAR(rock.end, 5.0, 1e-12);
  // The turn was a real disturbance (the error left the 0.5 deg band) and the loop was back
  // within it well inside the half second the issue asks for; the slow rocking is followed.
  EXPECT_GT(turn.max_error, 0.5 * kDeg);
  EXPECT_LT(turn.max_error, 3.0 * kDeg);
  ASSERT_TRUE(turn.time_to_within.has_value());
  EXPECT_LE(*turn.time_to_within, 0.5);
  ASSERT_TRUE(rock.time_to_within.has_value());
  EXPECT_LE(*rock.time_to_within, 0.5);
  EXPECT_LT(rock.max_error, 1.0 * kDeg);
  EXPECT_LT(m.final_error, 0.2 * kDeg);
  EXPECT_LT(m.rms_error, 0.5 * kDeg);

  // The arm stands still, so the drill axis in the flag frame turned by what the planned axis
  // turned in the camera frame (to within the errors at both ends).
  const Eigen::Matrix3d& R_JI = s.controller.image_to_jaw;
  const Eigen::Vector3d a0 = s.jaw.rotation_at(0.0) * R_JI * s.controller.planned_axis;
  const Eigen::Vector3d a1 = s.jaw.rotation_at(s.duration) * R_JI * s.controller.planned_axis;
  const double planned_turn = angle_between(a0, a1);
  ASSERT_GT(planned_turn, 1.0 * kDeg);
  const Joints q0{L.q[0].front(), L.q[1].front(), L.q[2].front()};
  const Joints q1{L.q[0].back(), L.q[1].back(), L.q[2].back()};
  const double drill_turn = angle_between(drill_axis(g, q0), drill_axis(g, q1));
  EXPECT_NEAR(drill_turn, planned_turn, L.error.front() + L.error.back() + 1e-9);

  // No safety event but the steady-hold ripple flag (noisy navigation: the servos chase the
  // noise, docs/closed_loop.md); every limit held; the robot ends tracking.
  for (const auto& e : m.events)
    EXPECT_EQ(e.kind, SafetyEventKind::current_ripple) << e.detail;
  EXPECT_EQ(m.final_state, ControllerState::tracking);
  EXPECT_TRUE(m.joint_limits_respected);
  EXPECT_TRUE(m.speed_limits_respected);
  EXPECT_TRUE(m.current_limits_respected);
  EXPECT_EQ(m.stale_steps, 0);
  EXPECT_EQ(m.unreachable_steps, 0);
  for (int j = 0; j < 3; ++j) {
    EXPECT_LE(m.peak_speed[j], s.controller.speed_limit[j]) << j;
    EXPECT_LE(m.peak_current[j], s.limits.current[j]) << j;
  }
}

// ---- wrist workspace --out ------------------------------------------------------------------

struct Row {
  double tilt, azimuth, x, y, z, measure;
  int reachable;
};

std::vector<Row> read_workspace_csv(const fs::path& p, std::string* header) {
  std::ifstream in(p);
  std::getline(in, *header);
  std::vector<Row> rows;
  std::string line;
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    Row r{};
    char c;
    ss >> r.tilt >> c >> r.azimuth >> c >> r.x >> c >> r.y >> c >> r.z >> c >> r.reachable >> c >>
        r.measure;
    EXPECT_FALSE(ss.fail()) << line;
    rows.push_back(r);
  }
  return rows;
}

TEST(WorkspaceOutput, EveryRowIsItsDirectionAndItsReachabilityAsAnIkScanFindsIt) {
  const auto dir = axisid::testing::temp_dir("workspace-content");
  const auto csv = dir / "w.csv";
  const auto res = axisid::testing::run_axisid("wrist workspace --step 10 --out '" + csv.string() +
                                               "' --json");
  ASSERT_EQ(res.exit_code, 0) << res.err;
  const auto j = nlohmann::json::parse(res.out);
  std::string header;
  const auto rows = read_workspace_csv(csv, &header);
  EXPECT_EQ(header, "tilt_deg,azimuth_deg,x,y,z,reachable,theta4_measure_deg");
  // The grid: tilt 0..180 by 10 (19 values), azimuth -180..170 by 10 (36), tilt-major.
  ASSERT_EQ(rows.size(), 19u * 36u);
  EXPECT_EQ(j.at("directions").get<std::size_t>(), rows.size());
  const WristGeometry g;
  const auto& lim = g.limits();
  int reachable = 0, scan_agrees = 0, grazing = 0;
  double area = 0, reached = 0;
  for (std::size_t k = 0; k < rows.size(); ++k) {
    const Row& r = rows[k];
    ASSERT_NEAR(r.tilt, 10.0 * static_cast<double>(k / 36), 1e-9) << k;
    ASSERT_NEAR(r.azimuth, -180.0 + 10.0 * static_cast<double>(k % 36), 1e-9) << k;
    const double t = r.tilt * kDeg, a = r.azimuth * kDeg;
    const Eigen::Vector3d v(r.x, r.y, r.z);
    ASSERT_NEAR(v.x(), std::sin(t) * std::cos(a), 1e-9) << k;
    ASSERT_NEAR(v.y(), std::sin(t) * std::sin(a), 1e-9) << k;
    ASSERT_NEAR(v.z(), std::cos(t), 1e-9) << k;
    ASSERT_TRUE(r.reachable == 0 || r.reachable == 1);
    // Independent scan: theta4 over its limits in 0.25 deg steps, fixed-theta4 IK, a solution
    // within every limit whose forward kinematics points the drill along the row's axis.
    int hits = 0;
    std::string where;
    for (double t4 = lim.theta4.lower; t4 <= lim.theta4.upper + 1e-12; t4 += 0.25 * kDeg) {
      const IkResult ik = inverse_kinematics(g, v.normalized(), t4);
      bool hit = false;
      for (int s = 0; s < ik.count; ++s) {
        if (!ik.solutions[s].within_limits) continue;
        ASSERT_LT((drill_axis(g, ik.solutions[s].joints) - v.normalized()).norm(), 1e-9);
        hit = true;
        const Joints& j = ik.solutions[s].joints;
        where += " (" + std::to_string(j.theta4 / kDeg) + ", " + std::to_string(j.theta5 / kDeg) +
                 ", " + std::to_string(j.theta6 / kDeg) + ")";
      }
      hits += hit;
    }
    // A single hit can be a grazing point, a solution exactly on a limit (theta5 = +-60 deg at
    // theta4 = +-90, theta4 = +-120 itself): a feasible set of measure 0, which the workspace
    // may count either way. Two hits are an interval of at least the scan step.
    if (hits >= 2) {
      EXPECT_EQ(r.reachable, 1) << "tilt " << r.tilt << " azimuth " << r.azimuth << ": " << hits
                                << " scan hits" << where;
    }
    if (r.reachable == 1) {
      EXPECT_GT(r.measure, 0.0);
      // A feasible set wider than the scan step is seen by the scan, and its measure is what
      // the scan covers (per branch: the union of both branches' intervals is at most their sum).
      if (r.measure > 0.5) {
        EXPECT_GT(hits, 0) << "tilt " << r.tilt << " azimuth " << r.azimuth;
        EXPECT_NEAR(r.measure, hits * 0.25, 1.0 + 0.02 * r.measure)
            << "tilt " << r.tilt << " azimuth " << r.azimuth;
      }
    } else {
      EXPECT_EQ(r.measure, 0.0);
    }
    scan_agrees += (hits > 0) == (r.reachable == 1);
    if (hits == 1 && r.reachable == 0) ++grazing;
    reachable += r.reachable;
    area += std::sin(t);
    reached += r.reachable ? std::sin(t) : 0.0;
    // docs/wrist.md: axes more than about 140 deg from +z are out of reach.
    if (r.tilt >= 150.0) {
      EXPECT_EQ(r.reachable, 0) << "tilt " << r.tilt;
    }
  }
  EXPECT_EQ(scan_agrees + grazing, static_cast<int>(rows.size()));
  EXPECT_LE(grazing, 10);
  EXPECT_EQ(j.at("reachable_directions").get<int>(), reachable);
  EXPECT_NEAR(j.at("reachable_fraction").get<double>(), reached / area, 1e-12);
  EXPECT_GT(reachable, 100);
  EXPECT_LT(reachable, static_cast<int>(rows.size()));
  EXPECT_EQ(rows.front().reachable, 1);  // +z (tilt 0) is within reach
}

}  // namespace

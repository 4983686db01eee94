// CLI tests of `axisid wrist workspace` (runs the built binary): the content of
// `wrist workspace --out` checked row by row against an independent inverse-kinematics scan.
#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <cmath>
#include <fstream>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "axisid/wrist/geometry.hpp"
#include "axisid/wrist/inverse_kinematics.hpp"
#include "axisid/wrist/kinematics.hpp"
#include "test_support.hpp"

namespace {

using namespace axisid::wrist;
namespace fs = std::filesystem;
constexpr double kDeg = std::numbers::pi / 180.0;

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
  const auto res =
      axisid::testing::run_axisid("wrist workspace --step 10 --out '" + csv.string() + "' --json");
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

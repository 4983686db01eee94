// `axisid wrist calibrate`: estimate the geometric errors from measured tip positions and axes
// (a CSV file, or simulated optical navigation of a wrist with random errors inside tolerances).
#include <fmt/core.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <memory>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

#include "app_support.hpp"
#include "axisid/axis/errors.hpp"
#include "axisid/axis/file_io.hpp"
#include "axisid/wrist/calibration.hpp"
#include "commands.hpp"
#include "wrist_support.hpp"

namespace axisid::app {

namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

/// How the simulated calibration picks its configurations.
enum class ConfigurationChoice {
  informative,  ///< wrist::informative_configurations (D-optimal)
  random,       ///< wrist::random_configurations
};
inline constexpr EnumNames<ConfigurationChoice, 2> kConfigurationChoiceNames{
    "configuration choice",
    {{{ConfigurationChoice::informative, "informative"}, {ConfigurationChoice::random, "random"}}}};
static_assert(kConfigurationChoiceNames.well_formed());
constexpr const auto& enum_names(ConfigurationChoice) noexcept { return kConfigurationChoiceNames; }

struct CalibrateCliOptions {
  std::string geometry;
  std::string measurements;
  bool simulate = false;
  int configs = 30;
  ConfigurationChoice choose = ConfigurationChoice::informative;
  std::uint64_t seed = 1;
  int trials = 1;
  double noise_mm = 0.1;
  double noise_deg = 0.05;
  std::string write_measurements;
  std::string out;
  bool force = false;
  bool json = false;
};

std::string measurements_csv(const std::vector<wrist::Measurement>& ms) {
  std::string s = "t4_deg,t5_deg,t6_deg,tip_x,tip_y,tip_z,axis_x,axis_y,axis_z\n";
  for (const auto& m : ms) {
    s += fmt::format("{:.9f},{:.9f},{:.9f},{:.9f},{:.9f},{:.9f},{:.12f},{:.12f},{:.12f}\n",
                     m.joints.theta4 / kDeg, m.joints.theta5 / kDeg, m.joints.theta6 / kDeg,
                     m.tip.x(), m.tip.y(), m.tip.z(), m.axis.x(), m.axis.y(), m.axis.z());
  }
  return s;
}

nlohmann::json errors_json(const wrist::ErrorVector& e) {
  nlohmann::ordered_json j;
  for (int k = 0; k < wrist::kErrorCount; ++k) {
    j[std::string(wrist::error_names()[k])] = wrist::is_length_error(k) ? e[k] : e[k] / kDeg;
  }
  return j;
}

nlohmann::json names_json(const std::vector<int>& idx) {
  nlohmann::json j = nlohmann::json::array();
  for (int k : idx) j.push_back(std::string(wrist::error_names()[k]));
  return j;
}

void run_wrist_calibrate(const CalibrateCliOptions& o) {
  const wrist::WristGeometry g = wrist_cli::load_geometry_option(o.geometry);
  if (o.simulate == !o.measurements.empty()) {
    throw UsageError("give exactly one of --measurements FILE or --simulate");
  }
  if (!(o.noise_mm > 0 && o.noise_mm <= 1000)) throw UsageError("--noise-mm must lie in (0, 1000]");
  if (!(o.noise_deg > 0 && o.noise_deg <= 180))
    throw UsageError("--noise-deg must lie in (0, 180]");
  if (o.configs < 3) throw UsageError("--configs must be >= 3");
  if (o.trials < 1) throw UsageError("--trials must be >= 1");
  OutputSet outputs(o.force);  // --out and --write-measurements, committed together
  for (const auto& p : {o.out, o.write_measurements}) {
    if (!p.empty()) outputs.check_file(p);
  }
  wrist::CalibrationOptions copt;
  copt.noise.tip_mm = o.noise_mm;
  copt.noise.axis_rad = o.noise_deg * kDeg;
  const wrist::ToleranceBox box;
  nlohmann::json summary;
  wrist::CalibrationResult res;
  if (!o.simulate) {
    res = wrist::calibrate(g, wrist::load_measurements(o.measurements), copt);
  } else {
    // Worst case before/after over many configurations within the limits.
    const auto check = wrist::random_configurations(g, 2000, o.seed + 7777);
    double worst_before = 0, worst_after = 0, mean_before = 0, mean_after = 0;
    for (int t = 0; t < o.trials; ++t) {
      const std::uint64_t s = o.seed + 1000003ull * t;
      const wrist::ErrorVector truth = wrist::random_errors(box, s);
      const auto qs = o.choose == ConfigurationChoice::informative
                          ? wrist::informative_configurations(g, o.configs, s + 1)
                          : wrist::random_configurations(g, o.configs, s + 1);
      const auto ms = wrist::simulate_measurements(g, truth, qs, copt.noise, s + 2);
      if (t == 0 && !o.write_measurements.empty()) {
        outputs.add_file(o.write_measurements, measurements_csv(ms));
      }
      const auto r = wrist::calibrate(g, ms, copt);
      const double before = wrist::max_tip_discrepancy(g, truth, wrist::ErrorVector::Zero(), check);
      const double after = wrist::max_tip_discrepancy(g, truth, r.estimate, check);
      worst_before = std::max(worst_before, before);
      worst_after = std::max(worst_after, after);
      mean_before += before / o.trials;
      mean_after += after / o.trials;
      if (t == 0) {
        res = r;
        summary["truth"] = errors_json(truth);
      }
      if (!o.json) {
        fmt::print(stderr, "trial {}: worst tip error {:.4f} mm before, {:.4f} mm after\n", t,
                   before, after);
      }
    }
    summary["trials"] = o.trials;
    summary["configs"] = o.configs;
    summary["choose"] = std::string(to_string(o.choose));
    summary["worst_before_mm"] = worst_before;
    summary["worst_after_mm"] = worst_after;
    summary["mean_before_mm"] = mean_before;
    summary["mean_after_mm"] = mean_after;
  }
  summary["estimate"] = errors_json(res.estimate);
  summary["standard_error"] = errors_json(res.standard_error);
  summary["identified"] = names_json(res.identified);
  summary["not_identifiable"] = names_json(res.not_identifiable);
  summary["rank"] = res.rank;
  summary["iterations"] = res.iterations;
  summary["converged"] = res.converged;
  summary["rms_tip_mm"] = res.rms_tip_mm;
  summary["rms_axis_deg"] = res.rms_axis_rad / kDeg;
  summary["units"] = "lengths mm, angles deg";
  if (!o.out.empty()) {
    const nlohmann::json file = {{"errors", summary["estimate"]},
                                 {"standard_error", summary["standard_error"]},
                                 {"not_identifiable", summary["not_identifiable"]},
                                 {"units", summary["units"]}};
    outputs.add_file(o.out, file.dump(2) + "\n");
  }
  outputs.commit();
  if (o.json) {
    print_json(summary, JsonLayout::compact);
  } else {
    fmt::print("rank {} of 15; not identifiable (left out): {}\n", res.rank,
               summary["not_identifiable"].dump());
    fmt::print("RMS residual: tip {:.4f} mm, axis {:.4f} deg; {} iterations\n", res.rms_tip_mm,
               res.rms_axis_rad / kDeg, res.iterations);
    for (int k : res.identified) {
      const bool len = wrist::is_length_error(k);
      fmt::print("  {:5s} {:+.5f} +- {:.5f} {}\n", wrist::error_names()[k],
                 len ? res.estimate[k] : res.estimate[k] / kDeg,
                 len ? res.standard_error[k] : res.standard_error[k] / kDeg, len ? "mm" : "deg");
    }
    if (o.simulate) {
      fmt::print(
          "worst tip error over 2000 configurations: {:.4f} mm before, {:.4f} mm after "
          "(worst of {} simulated wrists)\n",
          summary["worst_before_mm"].get<double>(), summary["worst_after_mm"].get<double>(),
          o.trials);
    }
  }
}

}  // namespace

void add_wrist_calibrate(CLI::App& wrist) {
  auto o = std::make_shared<CalibrateCliOptions>();
  CLI::App* c =
      wrist.add_subcommand("calibrate",
                           "Estimate the 15 geometric errors from measured tip positions and axes "
                           "(least squares, rank-revealing), from a CSV file or simulated");
  c->add_option("--geometry", o->geometry, "Geometry file (JSON); default: built-in wrist");
  c->add_option("--measurements", o->measurements,
                "CSV with t4_deg,t5_deg,t6_deg,tip_x,tip_y,tip_z,axis_x,axis_y,axis_z");
  c->add_flag("--simulate", o->simulate,
              "Simulate a wrist with random errors inside the tolerances and measure it");
  c->add_option("--configs", o->configs, "Number of configurations measured (simulation)")
      ->capture_default_str();
  add_enum_option(c, "--choose", o->choose, "Configurations: D-optimal (informative) or random");
  c->add_option("--seed", o->seed, "Seed of the simulation")
      ->check(whole_number())
      ->capture_default_str();
  c->add_option("--trials", o->trials, "Number of simulated wrists")->capture_default_str();
  c->add_option("--noise-mm", o->noise_mm, "Tip noise (std per coordinate), mm")
      ->capture_default_str();
  c->add_option("--noise-deg", o->noise_deg, "Axis noise (std), degrees")->capture_default_str();
  c->add_option("--write-measurements", o->write_measurements,
                "Write the (first) simulated measurements as CSV");
  c->add_option("--out", o->out, "Write the estimated errors as JSON");
  c->add_flag("--force", o->force, "Overwrite existing output files");
  c->add_flag("--json", o->json, "Print one JSON object (estimate, identifiability, errors)");
  c->callback([o] { run_wrist_calibrate(*o); });
}

}  // namespace axisid::app

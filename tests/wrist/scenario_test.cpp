// Tests of the scenario file reader (libaxis/src/wrist/scenario.cpp, parse_scenario and
// load_scenario; format: docs/closed_loop.md, "Scenario files"; docs/reliability.md, "How it is
// tested"): the table of bad scenario files (each row a test case, each refused with
// axisid::InputError naming the file, the key path or line/column, and the problem), and the good
// cases (every bundled scenario, every key read, odd but valid text: BOM, CRLF, any key order,
// integers, underflow). There is no scenario writer, so there is no round trip; the good cases
// check the values read.
#include "axisid/wrist/scenario.hpp"

#include <gtest/gtest.h>
#include <Eigen/Dense>
#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <limits>
#include <numbers>
#include <set>
#include <string>
#include <vector>

#include "axisid/axis/errors.hpp"
#include "json_cases.hpp"
#include "test_support.hpp"

namespace {

using axisid::InputError;
using namespace axisid::wrist;
using nlohmann::json;
namespace at = axisid::testing;
namespace fs = std::filesystem;

constexpr double kDeg = std::numbers::pi / 180.0;
const char* const kSource = "scenarios/bad_scenario.json";

/// A scenario that sets every key of the format to a valid value that is not the default.
json full() {
  return json::parse(R"({
    "name": "every_key", "description": "every key of the format, none at its default",
    "duration": 3.5, "seed": 7,
    "rates": {"controller_hz": 25, "axis_hz": 2000},
    "planned_axis": {"direction": [0, 3, 4], "image_to_jaw_rpy_deg": [1, 2, 3]},
    "arm": {"rpy_deg": [10, -5, 30], "position_mm": [0, 0, 600],
            "motions": [{"start": 1.0, "duration": 1.0, "axis": [2, 0, 0], "angle_deg": 10,
                         "profile": "ramp"},
                        {"start": 2.5, "duration": 0.5, "axis": [0, 0, 1], "angle_deg": 1,
                         "profile": "sine", "frequency_hz": 0.5}]},
    "jaw": {"rpy_deg": [-20, 10, 0], "position_mm": [50, 0, 650],
            "motions": [{"start": 1.1, "duration": 0.3, "axis": [0, 1, 0], "angle_deg": 2,
                         "profile": "smooth"}]},
    "navigation": {"rate_hz": 40, "latency": 0.02, "rotation_noise_deg": 0.03,
                   "position_noise_mm": 0.07, "frame_loss_probability": 0.01,
                   "dropouts": [{"start": 1.0, "duration": 0.6, "marker": "jaw"},
                                {"start": 2.0, "duration": 0.1, "marker": "flag"},
                                {"start": 3.0, "duration": 0.2, "marker": "both"}]},
    "initial_joints_deg": [10, -20, 30],
    "controller": {"theta4_strategy": "paper", "timing": "clock"},
    "limits": {"speed_deg_s": [50, 55, 80], "current": [900, 800, 700], "joint_margin_deg": 2,
               "speed_margin": 0.5, "encoder_jump_factor": 4, "stale_periods": 3},
    "servo": {"velocity_bandwidth": 120, "damping": 0.7, "position_gain": 12, "kp": 2.5,
              "ki": 30, "velocity_feedforward": false, "compensation": 0.5,
              "compensation_smoothing": 4, "hold_window_deg": 0.02},
    "prediction": {"enabled": true, "measurement_noise_deg": 0.03,
                   "acceleration_noise_deg_s2": 1, "lead": 0.01},
    "faults": [{"type": "encoder_jump", "joint": "theta5", "time": 1.5, "offset_deg": 5},
               {"type": "encoder_jump", "joint": "theta6", "time": 2.5, "offset_deg": -3}],
    "metrics": {"settle_threshold_deg": 0.25, "ripple_limit": 12, "quiet_after": 0.4}
  })");
}

/// The smallest valid scenario: only the planned axis.
json minimal() { return json::parse(R"({"planned_axis": {"direction": [0, 0, 1]}})"); }

/// "line 1, column N" of the first occurrence of `needle` in one-line text.
std::string column_of(const std::string& text, const std::string& needle) {
  return "line 1, column " + std::to_string(text.find(needle) + 1);
}

using axisid::testing::json_cases::BadCase;
using axisid::testing::json_cases::with;
using axisid::testing::json_cases::with_raw;
using axisid::testing::json_cases::without;

BadCase raw_number(const std::string& name, const std::string& path, const std::string& lit) {
  const std::string text = with_raw(full(), path, lit);
  return {name, text, column_of(text, lit), {lit.substr(0, 40), "out of range", "finite number"}};
}

std::vector<BadCase> bad_cases() {
  const std::string deep =
      with_raw(full(), "/description", std::string(100000, '[') + std::string(100000, ']'));
  const std::string huge_integer = "1" + std::string(400, '0');
  // "1e400" first inside a string, then as a number: the location is the number's.
  json described = full();
  described["description"] = "duration: 1e400";
  const std::string string_then_number = with_raw(described, "/duration", "1e400");
  // clang-format off
  return {
      // --- not JSON at all
      {"empty", "", "", {"empty file", "not valid JSON"}},
      {"whitespace_only", " \r\n\t\n", "", {"empty file"}},
      {"bom_only", "\xEF\xBB\xBF", "", {"empty file"}},
      {"open_brace_only", "{", "line 1", {"not valid JSON"}},
      {"syntax_error_line_column", "{\n  \"duration\": x\n}\n", "line 2, column 15",
       {"not valid JSON"}},
      {"syntax_error_after_bom_crlf", "\xEF\xBB\xBF{\r\n\"duration\": 1,\r\n}", "line 3, column 1",
       {"not valid JSON"}},
      {"truncated", full().dump(2).substr(0, 400), "line", {"not valid JSON"}},
      {"trailing_comma", R"({"planned_axis": {"direction": [0, 0, 1]},})", "line 1",
       {"not valid JSON"}},
      {"single_quotes", "{'planned_axis': {'direction': [0, 0, 1]}}", "line 1, column 2",
       {"not valid JSON"}},
      {"comment", "{\"planned_axis\": {\"direction\": [0, 0, 1]} // plan\n}", "line 1",
       {"not valid JSON"}},
      {"binary_png", std::string("\x89PNG\r\n\x1a\n\0\0\0\rIHDR", 16), "line 1",
       {"not valid JSON"}},
      {"binary_zeros", std::string(32, '\0'), "line 1", {"not valid JSON"}},
      {"nan_literal", with_raw(full(), "/duration", "NaN"), "line 1", {"not valid JSON"}},
      {"infinity_literal", with_raw(full(), "/limits/current", "Infinity"), "line 1",
       {"not valid JSON"}},
      {"minus_infinity_literal", with_raw(full(), "/arm/rpy_deg/0", "-Infinity"), "line 1",
       {"not valid JSON"}},
      {"invalid_utf8_in_string", "{\"description\": \"m\xff\xfe\", \"planned_axis\": {}}",
       "line 1", {"not valid JSON"}},
      {"two_documents", minimal().dump() + "\n" + minimal().dump(), "line 2, column 1",
       {"not valid JSON"}},
      {"deeply_nested", deep, "key 'description", {"nested deeper than 64 levels"}},
      {"duplicate_top_level_key", with_raw(full(), "/duration", "3.5, \"duration\": 1"),
       "key 'duration'", {"duplicate key"}},
      {"duplicate_planned_axis",
       R"({"planned_axis": {"direction": [0, 0, 1]}, "planned_axis": {"direction": [1, 0, 0]}})",
       "key 'planned_axis'", {"duplicate key"}},
      {"duplicate_nested_key",
       with_raw(full(), "/arm/motions/1/angle_deg", "1, \"angle_deg\": 90"),
       "key 'arm.motions[1].angle_deg'", {"duplicate key"}},
      {"duplicate_key_in_dropout", with_raw(full(), "/navigation/dropouts/2/marker",
                                            "\"both\", \"marker\": \"jaw\""),
       "key 'navigation.dropouts[2].marker'", {"duplicate key"}},
      // --- numbers beyond a double
      raw_number("duration_1e400", "/duration", "1e400"),
      raw_number("rpy_minus_1e400", "/arm/rpy_deg/0", "-1e400"),
      raw_number("current_1e309", "/limits/current/1", "1e309"),
      raw_number("seed_400_digits", "/seed", huge_integer),
      {"number_1e400_after_same_text_in_string", string_then_number,
       "line 1, column " + std::to_string(string_then_number.rfind("1e400") + 1),
       {"1e400", "out of range"}},
      // --- wrong types
      {"top_level_array", "[1, 2, 3]", "", {"must be a JSON object", "an array"}},
      {"top_level_string", "\"scenario\"", "", {"must be a JSON object", "\"scenario\""}},
      {"top_level_null", "null", "", {"must be a JSON object", "null"}},
      {"name_number", with(full(), "/name", 3), "key 'name'", {"must be a string", "3"}},
      {"description_array", with(full(), "/description", json::array({"a"})),
       "key 'description'", {"must be a string", "an array"}},
      {"duration_string", with(full(), "/duration", "3.5"), "key 'duration'",
       {"must be a number", "\"3.5\""}},
      {"duration_bool", with(full(), "/duration", true), "key 'duration'",
       {"must be a number", "true"}},
      {"duration_null", with(full(), "/duration", nullptr), "key 'duration'",
       {"must be a number", "null"}},
      {"long_string_value_is_cut", with(full(), "/duration", std::string(5000, 'x')),
       "key 'duration'", {"must be a number", "\"" + std::string(40, 'x') + "\"..."}},
      {"seed_string", with(full(), "/seed", "7"), "key 'seed'", {"must be a number"}},
      {"rates_not_object", with(full(), "/rates", json::array({20, 1000})), "key 'rates'",
       {"must be a JSON object", "an array"}},
      {"controller_hz_string", with(full(), "/rates/controller_hz", "20"),
       "key 'rates.controller_hz'", {"must be a number"}},
      {"planned_axis_array", with(full(), "/planned_axis", json::array({0, 0, 1})),
       "key 'planned_axis'", {"must be a JSON object", "an array"}},
      {"direction_two_numbers", with(full(), "/planned_axis/direction", json::array({0, 1})),
       "key 'planned_axis.direction'", {"must be an array of 3 numbers", "of 2"}},
      {"direction_four_numbers",
       with(full(), "/planned_axis/direction", json::array({0, 1, 0, 0})),
       "key 'planned_axis.direction'", {"must be an array of 3 numbers", "of 4"}},
      {"direction_element_string", with(full(), "/planned_axis/direction/1", "1"),
       "key 'planned_axis.direction[1]'", {"must be a number", "\"1\""}},
      {"direction_object", with(full(), "/planned_axis/direction", json{{"x", 1}}),
       "key 'planned_axis.direction'", {"must be an array of 3 numbers", "an object"}},
      {"image_to_jaw_string", with(full(), "/planned_axis/image_to_jaw_rpy_deg", "0 0 0"),
       "key 'planned_axis.image_to_jaw_rpy_deg'", {"must be an array of 3 numbers"}},
      {"arm_not_object", with(full(), "/arm", 3), "key 'arm'", {"must be a JSON object", "3"}},
      {"arm_rpy_null", with(full(), "/arm/rpy_deg", nullptr), "key 'arm.rpy_deg'",
       {"must be an array of 3 numbers", "null"}},
      {"jaw_position_element_bool", with(full(), "/jaw/position_mm/2", false),
       "key 'jaw.position_mm[2]'", {"must be a number", "false"}},
      {"motions_not_array", with(full(), "/arm/motions", json::object()), "key 'arm.motions'",
       {"must be an array", "an object"}},
      {"motion_element_number", with(full(), "/arm/motions/0", 3), "key 'arm.motions[0]'",
       {"must be a JSON object", "3"}},
      {"motion_angle_string", with(full(), "/jaw/motions/0/angle_deg", "2"),
       "key 'jaw.motions[0].angle_deg'", {"must be a number"}},
      {"motion_axis_short", with(full(), "/arm/motions/1/axis", json::array({0, 1})),
       "key 'arm.motions[1].axis'", {"must be an array of 3 numbers"}},
      {"motion_profile_number", with(full(), "/arm/motions/0/profile", 1),
       "key 'arm.motions[0].profile'", {"must be a string"}},
      {"navigation_not_object", with(full(), "/navigation", "good"), "key 'navigation'",
       {"must be a JSON object", "\"good\""}},
      {"latency_string", with(full(), "/navigation/latency", "30 ms"),
       "key 'navigation.latency'", {"must be a number", "\"30 ms\""}},
      {"dropouts_not_array", with(full(), "/navigation/dropouts", json{{"start", 1}}),
       "key 'navigation.dropouts'", {"must be an array"}},
      {"dropout_element_string", with(full(), "/navigation/dropouts/1", "jaw"),
       "key 'navigation.dropouts[1]'", {"must be a JSON object"}},
      {"dropout_marker_number", with(full(), "/navigation/dropouts/0/marker", 2),
       "key 'navigation.dropouts[0].marker'", {"must be a string"}},
      {"initial_joints_not_array", with(full(), "/initial_joints_deg", 0),
       "key 'initial_joints_deg'", {"must be an array of 3 numbers"}},
      {"initial_joints_two", with(full(), "/initial_joints_deg", json::array({0, 0})),
       "key 'initial_joints_deg'", {"must be an array of 3 numbers", "of 2"}},
      {"controller_not_object", with(full(), "/controller", "least-motion"),
       "key 'controller'", {"must be a JSON object"}},
      {"strategy_number", with(full(), "/controller/theta4_strategy", 1),
       "key 'controller.theta4_strategy'", {"must be a string"}},
      {"timing_number", with(full(), "/controller/timing", 1), "key 'controller.timing'",
       {"must be a string"}},
      {"speed_string", with(full(), "/limits/speed_deg_s", "60"), "key 'limits.speed_deg_s'",
       {"must be a number or an array of 3 numbers", "\"60\""}},
      {"speed_two_numbers", with(full(), "/limits/speed_deg_s", json::array({10, 10})),
       "key 'limits.speed_deg_s'", {"3 numbers", "of 2"}},
      {"speed_element_string", with(full(), "/limits/speed_deg_s/2", "80"),
       "key 'limits.speed_deg_s[2]'", {"must be a number"}},
      {"current_object", with(full(), "/limits/current", json{{"theta4", 1}}),
       "key 'limits.current'", {"must be a number or an array of 3 numbers", "an object"}},
      {"stale_periods_string", with(full(), "/limits/stale_periods", "2"),
       "key 'limits.stale_periods'", {"must be a number"}},
      {"feedforward_string", with(full(), "/servo/velocity_feedforward", "true"),
       "key 'servo.velocity_feedforward'", {"must be true or false", "\"true\""}},
      {"feedforward_number", with(full(), "/servo/velocity_feedforward", 1),
       "key 'servo.velocity_feedforward'", {"must be true or false", "1"}},
      {"servo_kp_null", with(full(), "/servo/kp", nullptr), "key 'servo.kp'",
       {"must be a number", "null"}},
      {"faults_not_array", with(full(), "/faults", json::object()), "key 'faults'",
       {"must be an array"}},
      {"fault_element_null", with(full(), "/faults/1", nullptr), "key 'faults[1]'",
       {"must be a JSON object", "null"}},
      {"fault_joint_number", with(full(), "/faults/0/joint", 5), "key 'faults[0].joint'",
       {"must be a string"}},
      {"fault_offset_string", with(full(), "/faults/0/offset_deg", "5"),
       "key 'faults[0].offset_deg'", {"must be a number"}},
      {"metrics_not_object", with(full(), "/metrics", 0.5), "key 'metrics'",
       {"must be a JSON object"}},
      {"settle_threshold_string", with(full(), "/metrics/settle_threshold_deg", "0.5"),
       "key 'metrics.settle_threshold_deg'", {"must be a number"}},
      // --- unknown keys and names
      {"unknown_top_level_key", with(full(), "/durration", 3), "key 'durration'",
       {"unknown key", "valid here", "duration", "planned_axis", "navigation"}},
      {"top_level_key_wrong_case", with(minimal(), "/Duration", 3), "key 'Duration'",
       {"unknown key", "duration"}},
      {"unknown_rates_key", with(full(), "/rates/camera_hz", 20), "key 'rates.camera_hz'",
       {"unknown key", "axis_hz", "controller_hz"}},
      {"unknown_planned_axis_key", with(full(), "/planned_axis/entry_mm", json::array({0, 0, 0})),
       "key 'planned_axis.entry_mm'", {"unknown key", "direction", "image_to_jaw_rpy_deg"}},
      {"unknown_arm_key", with(full(), "/arm/rpy", json::array({0, 0, 0})), "key 'arm.rpy'",
       {"unknown key", "rpy_deg", "position_mm", "motions"}},
      {"unknown_motion_key", with(full(), "/arm/motions/1/speed", 3),
       "key 'arm.motions[1].speed'",
       {"unknown key", "angle_deg", "axis", "duration", "frequency_hz", "profile", "start"}},
      {"unknown_jaw_key", with(full(), "/jaw/velocity", 1), "key 'jaw.velocity'",
       {"unknown key"}},
      {"unknown_navigation_key", with(full(), "/navigation/latency_ms", 30),
       "key 'navigation.latency_ms'", {"unknown key", "latency", "dropouts"}},
      {"unknown_dropout_key", with(full(), "/navigation/dropouts/0/end", 1.6),
       "key 'navigation.dropouts[0].end'", {"unknown key", "duration", "marker", "start"}},
      {"unknown_controller_key", with(full(), "/controller/strategy", "paper_step"),
       "key 'controller.strategy'", {"unknown key", "theta4_strategy"}},
      {"unknown_limits_key", with(full(), "/limits/torque", 1), "key 'limits.torque'",
       {"unknown key", "speed_deg_s", "current", "stale_periods"}},
      {"unknown_servo_key", with(full(), "/servo/kd", 1), "key 'servo.kd'",
       {"unknown key", "kp", "ki", "compensation"}},
      {"unknown_fault_key", with(full(), "/faults/1/duration", 1), "key 'faults[1].duration'",
       {"unknown key", "joint", "offset_deg", "time", "type"}},
      {"unknown_metrics_key", with(full(), "/metrics/rms", true), "key 'metrics.rms'",
       {"unknown key", "settle_threshold_deg"}},
      {"unknown_profile", with(full(), "/jaw/motions/0/profile", "step"),
       "key 'jaw.motions[0].profile'", {"unknown profile 'step'", "valid: ramp, smooth, sine"}},
      {"unknown_marker", with(full(), "/navigation/dropouts/0/marker", "nose"),
       "key 'navigation.dropouts[0].marker'", {"unknown marker 'nose'", "flag, jaw, both"}},
      {"unknown_strategy", with(full(), "/controller/theta4_strategy", "random"),
       "key 'controller.theta4_strategy'",
       {"unknown strategy 'random'", "(valid: paper, least-motion, largest-margin)"}},
      {"unknown_timing", with(full(), "/controller/timing", "sometimes"),
       "key 'controller.timing'",
       {"unknown controller timing 'sometimes'", "(valid: frame-arrival, clock)"}},
      {"unknown_joint", with(full(), "/faults/0/joint", "theta7"), "key 'faults[0].joint'",
       {"unknown joint 'theta7'", "theta4, theta5, theta6"}},
      {"joint_wrong_case", with(full(), "/faults/1/joint", "Theta6"), "key 'faults[1].joint'",
       {"unknown joint 'Theta6'"}},
      {"unknown_fault_type", with(full(), "/faults/0/type", "encoder_drift"),
       "key 'faults[0].type'", {"unknown fault type 'encoder_drift'", "encoder_jump"}},
      // --- missing keys
      {"empty_object", "{}", "key 'planned_axis'", {"is required"}},
      {"missing_planned_axis", without(full(), "/planned_axis"), "key 'planned_axis'",
       {"is required"}},
      {"missing_direction", without(full(), "/planned_axis/direction"),
       "key 'planned_axis.direction'", {"is required"}},
      {"missing_motion_axis", without(full(), "/arm/motions/0/axis"),
       "key 'arm.motions[0].axis'", {"is required"}},
      {"missing_motion_angle", without(full(), "/jaw/motions/0/angle_deg"),
       "key 'jaw.motions[0].angle_deg'", {"is required"}},
      {"missing_fault_type", without(full(), "/faults/1/type"), "key 'faults[1].type'",
       {"is required", "encoder_jump"}},
      {"missing_fault_joint", without(full(), "/faults/0/joint"), "key 'faults[0].joint'",
       {"is required", "theta4, theta5, theta6"}},
      {"missing_fault_offset", without(full(), "/faults/0/offset_deg"),
       "key 'faults[0].offset_deg'", {"is required"}},
      // --- out-of-range values
      {"duration_zero", with(full(), "/duration", 0), "key 'duration'", {"must be > 0", "0"}},
      {"duration_negative", with(full(), "/duration", -1), "key 'duration'",
       {"must be > 0", "-1"}},
      {"duration_over_an_hour", with(full(), "/duration", 3600.5), "key 'duration'",
       {"must be <= 3600 s", "3600.5"}},
      {"seed_negative", with(full(), "/seed", -1), "key 'seed'", {"whole number >= 0", "-1"}},
      {"seed_fraction", with(full(), "/seed", 1.5), "key 'seed'", {"whole number", "1.5"}},
      {"seed_beyond_2_64", with(full(), "/seed", 1e30), "key 'seed'",
       {"whole number", "2^64"}},
      {"controller_hz_zero", with(full(), "/rates/controller_hz", 0),
       "key 'rates.controller_hz'", {"must be > 0"}},
      {"axis_hz_negative", with(full(), "/rates/axis_hz", -1000), "key 'rates.axis_hz'",
       {"must be > 0", "-1000"}},
      {"axis_hz_above_100k", with(full(), "/rates/axis_hz", 200000), "key 'rates.axis_hz'",
       {"must be <= 100000 Hz", "200000"}},
      {"rates_not_a_multiple", with(full(), "/rates/controller_hz", 30), "key 'rates.axis_hz'",
       {"integer multiple of controller_hz", "2000 / 30"}},
      {"controller_faster_than_axis", with(full(), "/rates/controller_hz", 4000),
       "key 'rates.axis_hz'", {"integer multiple", "from 1 to 100000"}},
      {"controller_hz_tiny", with(full(), "/rates/controller_hz", 1e-3), "key 'rates.axis_hz'",
       {"integer multiple", "from 1 to 100000", "2000000"}},
      {"direction_zero", with(full(), "/planned_axis/direction", json::array({0, 0, 0})),
       "key 'planned_axis.direction'", {"non-zero vector"}},
      {"direction_tiny", with(full(), "/planned_axis/direction", json::array({1e-10, 0, 0})),
       "key 'planned_axis.direction'", {"non-zero vector", "1e-9"}},
      {"motion_axis_zero", with(full(), "/jaw/motions/0/axis", json::array({0, 0, 0})),
       "key 'jaw.motions[0].axis'", {"non-zero vector"}},
      {"motion_start_negative", with(full(), "/arm/motions/0/start", -0.5),
       "key 'arm.motions[0].start'", {"must be >= 0", "-0.5"}},
      {"motion_start_beyond_an_hour", with(full(), "/arm/motions/0/start", 1e300),
       "key 'arm.motions[0].start'", {"must be <= 3600 s", "1e+300"}},
      {"motion_duration_zero", with(full(), "/arm/motions/0/duration", 0),
       "key 'arm.motions[0].duration'", {"must be > 0"}},
      {"motion_duration_beyond_an_hour", with(full(), "/jaw/motions/0/duration", 1e6),
       "key 'jaw.motions[0].duration'", {"must be <= 3600 s"}},
      {"motion_frequency_zero", with(full(), "/arm/motions/1/frequency_hz", 0),
       "key 'arm.motions[1].frequency_hz'", {"must be > 0"}},
      {"camera_rate_zero", with(full(), "/navigation/rate_hz", 0), "key 'navigation.rate_hz'",
       {"must be > 0"}},
      {"camera_rate_above_1000", with(full(), "/navigation/rate_hz", 5000),
       "key 'navigation.rate_hz'", {"must be <= 1000 Hz", "5000"}},
      {"latency_negative", with(full(), "/navigation/latency", -0.01),
       "key 'navigation.latency'", {"must be >= 0", "-0.01"}},
      {"latency_beyond_an_hour", with(full(), "/navigation/latency", 1e5),
       "key 'navigation.latency'", {"must be <= 3600 s"}},
      {"rotation_noise_negative", with(full(), "/navigation/rotation_noise_deg", -0.02),
       "key 'navigation.rotation_noise_deg'", {"must be >= 0"}},
      {"rotation_noise_above_180", with(full(), "/navigation/rotation_noise_deg", 200),
       "key 'navigation.rotation_noise_deg'", {"must be <= 180 deg", "200"}},
      {"position_noise_negative", with(full(), "/navigation/position_noise_mm", -1),
       "key 'navigation.position_noise_mm'", {"must be >= 0"}},
      {"position_noise_huge", with(full(), "/navigation/position_noise_mm", 1e308),
       "key 'navigation.position_noise_mm'", {"must be <= 1000 mm"}},
      {"frame_loss_one", with(full(), "/navigation/frame_loss_probability", 1),
       "key 'navigation.frame_loss_probability'", {"must be < 1", "[0, 1)"}},
      {"frame_loss_negative", with(full(), "/navigation/frame_loss_probability", -0.1),
       "key 'navigation.frame_loss_probability'", {"must be >= 0"}},
      {"dropout_duration_zero", with(full(), "/navigation/dropouts/1/duration", 0),
       "key 'navigation.dropouts[1].duration'", {"must be > 0"}},
      {"dropout_start_negative", with(full(), "/navigation/dropouts/2/start", -3),
       "key 'navigation.dropouts[2].start'", {"must be >= 0"}},
      {"dropout_start_beyond_an_hour", with(full(), "/navigation/dropouts/0/start", 4000),
       "key 'navigation.dropouts[0].start'", {"must be <= 3600 s"}},
      {"initial_joint_beyond_180", with(full(), "/initial_joints_deg/1", 190),
       "key 'initial_joints_deg[1]'", {"must lie in [-180, 180] deg", "190"}},
      {"initial_joint_below_minus_180", with(full(), "/initial_joints_deg/2", -1e300),
       "key 'initial_joints_deg[2]'", {"must lie in [-180, 180] deg"}},
      {"speed_zero", with(full(), "/limits/speed_deg_s", 0), "key 'limits.speed_deg_s'",
       {"every value must be > 0"}},
      {"speed_element_negative", with(full(), "/limits/speed_deg_s/1", -55),
       "key 'limits.speed_deg_s'", {"every value must be > 0"}},
      {"speed_underflows_to_zero", with(full(), "/limits/speed_deg_s", 1e-323),
       "key 'limits.speed_deg_s'", {"every value must be > 0"}},
      {"current_zero_element", with(full(), "/limits/current/2", 0), "key 'limits.current'",
       {"every value must be > 0"}},
      {"joint_margin_negative", with(full(), "/limits/joint_margin_deg", -1),
       "key 'limits.joint_margin_deg'", {"must be >= 0"}},
      {"joint_margin_180", with(full(), "/limits/joint_margin_deg", 180),
       "key 'limits.joint_margin_deg'", {"must be < 180 deg"}},
      {"speed_margin_zero", with(full(), "/limits/speed_margin", 0), "key 'limits.speed_margin'",
       {"must be > 0"}},
      {"speed_margin_above_one", with(full(), "/limits/speed_margin", 1.5),
       "key 'limits.speed_margin'", {"must be <= 1", "1.5"}},
      {"encoder_jump_factor_one", with(full(), "/limits/encoder_jump_factor", 1),
       "key 'limits.encoder_jump_factor'", {"must be > 1"}},
      {"encoder_jump_factor_negative", with(full(), "/limits/encoder_jump_factor", -3),
       "key 'limits.encoder_jump_factor'", {"must be > 0"}},
      {"stale_periods_zero", with(full(), "/limits/stale_periods", 0),
       "key 'limits.stale_periods'", {"must be > 0"}},
      {"stale_periods_fraction", with(full(), "/limits/stale_periods", 2.5),
       "key 'limits.stale_periods'", {"whole number", "2.5"}},
      {"stale_periods_huge", with(full(), "/limits/stale_periods", 1e300),
       "key 'limits.stale_periods'", {"whole number from 1 to 1000000"}},
      {"servo_bandwidth_zero", with(full(), "/servo/velocity_bandwidth", 0),
       "key 'servo.velocity_bandwidth'", {"must be > 0"}},
      {"servo_damping_negative", with(full(), "/servo/damping", -0.8), "key 'servo.damping'",
       {"must be > 0", "-0.8"}},
      {"servo_position_gain_zero", with(full(), "/servo/position_gain", 0),
       "key 'servo.position_gain'", {"must be > 0"}},
      {"servo_kp_zero", with(full(), "/servo/kp", 0), "key 'servo.kp'", {"must be > 0"}},
      {"servo_ki_negative", with(full(), "/servo/ki", -1), "key 'servo.ki'", {"must be >= 0"}},
      {"servo_compensation_above_one", with(full(), "/servo/compensation", 1.1),
       "key 'servo.compensation'", {"must be <= 1", "1.1"}},
      {"servo_compensation_negative", with(full(), "/servo/compensation", -0.1),
       "key 'servo.compensation'", {"must be >= 0"}},
      {"servo_smoothing_zero", with(full(), "/servo/compensation_smoothing", 0),
       "key 'servo.compensation_smoothing'", {"must be > 0"}},
      {"fault_time_negative", with(full(), "/faults/0/time", -1.5), "key 'faults[0].time'",
       {"must be >= 0"}},
      {"fault_time_beyond_an_hour", with(full(), "/faults/1/time", 7200),
       "key 'faults[1].time'", {"must be <= 3600 s"}},
      {"fault_offset_zero", with(full(), "/faults/1/offset_deg", 0),
       "key 'faults[1].offset_deg'", {"must be != 0"}},
      {"hold_window_negative", with(full(), "/servo/hold_window_deg", -0.01),
       "key 'servo.hold_window_deg'", {"must be >= 0"}},
      {"prediction_lead_negative", with(full(), "/prediction/lead", -0.01),
       "key 'prediction.lead'", {"must be >= 0"}},
      {"prediction_lead_beyond_a_second", with(full(), "/prediction/lead", 2),
       "key 'prediction.lead'", {"must be <= 1 s"}},
      {"prediction_acceleration_noise_zero",
       with(full(), "/prediction/acceleration_noise_deg_s2", 0),
       "key 'prediction.acceleration_noise_deg_s2'", {"must be > 0"}},
      {"prediction_enabled_string", with(full(), "/prediction/enabled", "yes"),
       "key 'prediction.enabled'", {"must be true or false"}},
      {"prediction_unknown_key", with(full(), "/prediction/horizon", 1),
       "key 'prediction.horizon'", {"unknown key", "lead"}},
      {"ripple_limit_zero", with(full(), "/metrics/ripple_limit", 0),
       "key 'metrics.ripple_limit'", {"must be > 0"}},
      {"settle_threshold_zero", with(full(), "/metrics/settle_threshold_deg", 0),
       "key 'metrics.settle_threshold_deg'", {"must be > 0"}},
      {"settle_threshold_above_180", with(full(), "/metrics/settle_threshold_deg", 360),
       "key 'metrics.settle_threshold_deg'", {"must be <= 180 deg"}},
      {"unknown_key_with_line_break", with(full(), "/arm/motions/0/pro\nfile", "ramp"),
       "key 'arm.motions[0].pro\\nfile'", {"unknown key"}},
      {"unknown_profile_with_control_character",
       with(full(), "/arm/motions/0/profile", "st\x01" "ep"), "key 'arm.motions[0].profile'",
       {"unknown profile 'st\\u0001ep'"}},
      {"very_long_unknown_key", with(full(), "/" + std::string(5000, 'k'), 1),
       "key '" + std::string(60, 'k') + "...'", {"unknown key"}},
      {"name_with_line_break", with(full(), "/name", "steady\n# injected"), "key 'name'",
       {"line break"}},
  };
  // clang-format on
}

std::vector<BadCase> table() { return bad_cases(); }

class BadScenarioFile : public ::testing::TestWithParam<BadCase> {};

TEST_P(BadScenarioFile, RefusedWithFileKeyAndProblem) {
  axisid::testing::json_cases::expect_refused(
      GetParam(), kSource, "scenario file", [](const std::string& text, const std::string& source) {
        (void)parse_scenario(text, source);
      });
}

INSTANTIATE_TEST_SUITE_P(Table, BadScenarioFile, ::testing::ValuesIn(table()),
                         [](const ::testing::TestParamInfo<BadCase>& info) {
                           return info.param.name;
                         });

TEST(BadScenarioFileTable, EveryCaseHasAUniqueNameAndAnExpectation) {
  axisid::testing::json_cases::expect_well_formed(table(), 150);
}

TEST(BadScenarioFileTable, TheBaseOfEveryCaseIsAccepted) {
  // Otherwise a case could be refused for a reason other than the one it is about.
  EXPECT_NO_THROW((void)parse_scenario(full().dump(), "full.json"));
  EXPECT_NO_THROW((void)parse_scenario(minimal().dump(), "minimal.json"));
}

// ------------------------------------------------------------------------------ good files

/// Everything parse_scenario reads, compared exactly.
void expect_same(const Scenario& a, const Scenario& b) {
  EXPECT_EQ(a.name, b.name);
  EXPECT_EQ(a.description, b.description);
  EXPECT_EQ(a.duration, b.duration);
  EXPECT_EQ(a.controller.rate_hz, b.controller.rate_hz);
  EXPECT_EQ(a.axis_hz, b.axis_hz);
  EXPECT_EQ(a.seed, b.seed);
  EXPECT_TRUE(a.controller.planned_axis == b.controller.planned_axis);
  EXPECT_TRUE(a.controller.image_to_jaw == b.controller.image_to_jaw);
  for (const auto& [m, n] : {std::pair{&a.arm, &b.arm}, std::pair{&a.jaw, &b.jaw}}) {
    EXPECT_TRUE(m->initial_rotation == n->initial_rotation);
    EXPECT_TRUE(m->position_mm == n->position_mm);
    ASSERT_EQ(m->segments.size(), n->segments.size());
    for (std::size_t k = 0; k < m->segments.size(); ++k) {
      EXPECT_EQ(m->segments[k].start, n->segments[k].start);
      EXPECT_EQ(m->segments[k].duration, n->segments[k].duration);
      EXPECT_TRUE(m->segments[k].axis == n->segments[k].axis);
      EXPECT_EQ(m->segments[k].angle, n->segments[k].angle);
      EXPECT_EQ(m->segments[k].profile, n->segments[k].profile);
      EXPECT_EQ(m->segments[k].frequency_hz, n->segments[k].frequency_hz);
    }
  }
  EXPECT_EQ(a.navigation.rate_hz, b.navigation.rate_hz);
  EXPECT_EQ(a.navigation.latency, b.navigation.latency);
  EXPECT_EQ(a.navigation.rotation_noise, b.navigation.rotation_noise);
  EXPECT_EQ(a.navigation.position_noise_mm, b.navigation.position_noise_mm);
  EXPECT_EQ(a.navigation.frame_loss_probability, b.navigation.frame_loss_probability);
  ASSERT_EQ(a.navigation.dropouts.size(), b.navigation.dropouts.size());
  for (std::size_t k = 0; k < a.navigation.dropouts.size(); ++k) {
    EXPECT_EQ(a.navigation.dropouts[k].start, b.navigation.dropouts[k].start);
    EXPECT_EQ(a.navigation.dropouts[k].duration, b.navigation.dropouts[k].duration);
    EXPECT_EQ(a.navigation.dropouts[k].flag, b.navigation.dropouts[k].flag);
    EXPECT_EQ(a.navigation.dropouts[k].jaw, b.navigation.dropouts[k].jaw);
  }
  ASSERT_EQ(a.initial_joints.has_value(), b.initial_joints.has_value());
  if (a.initial_joints) {
    EXPECT_EQ(a.initial_joints->theta4, b.initial_joints->theta4);
    EXPECT_EQ(a.initial_joints->theta5, b.initial_joints->theta5);
    EXPECT_EQ(a.initial_joints->theta6, b.initial_joints->theta6);
  }
  EXPECT_EQ(a.controller.theta4.strategy, b.controller.theta4.strategy);
  EXPECT_EQ(a.controller.speed_limit, b.controller.speed_limit);
  EXPECT_EQ(a.limits.current, b.limits.current);
  EXPECT_EQ(a.controller.joint_margin, b.controller.joint_margin);
  EXPECT_EQ(a.limits.speed_margin, b.limits.speed_margin);
  EXPECT_EQ(a.controller.encoder_jump_factor, b.controller.encoder_jump_factor);
  EXPECT_EQ(a.controller.stale_periods, b.controller.stale_periods);
  EXPECT_EQ(a.servo.velocity_bandwidth, b.servo.velocity_bandwidth);
  EXPECT_EQ(a.servo.damping, b.servo.damping);
  EXPECT_EQ(a.servo.position_gain, b.servo.position_gain);
  EXPECT_EQ(a.servo.kp, b.servo.kp);
  EXPECT_EQ(a.servo.ki, b.servo.ki);
  EXPECT_EQ(a.servo.velocity_feedforward, b.servo.velocity_feedforward);
  EXPECT_EQ(a.servo.compensation, b.servo.compensation);
  EXPECT_EQ(a.servo.compensation_smoothing, b.servo.compensation_smoothing);
  ASSERT_EQ(a.faults.size(), b.faults.size());
  for (std::size_t k = 0; k < a.faults.size(); ++k) {
    EXPECT_EQ(a.faults[k].joint, b.faults[k].joint);
    EXPECT_EQ(a.faults[k].time, b.faults[k].time);
    EXPECT_EQ(a.faults[k].offset, b.faults[k].offset);
  }
  EXPECT_EQ(a.settle_threshold, b.settle_threshold);
}

bool is_rotation(const Eigen::Matrix3d& r) {
  return (r * r.transpose() - Eigen::Matrix3d::Identity()).norm() < 1e-12 &&
         std::abs(r.determinant() - 1.0) < 1e-12;
}

TEST(GoodScenarioFile, EveryKeyOfTheFormatIsReadInItsUnits) {
  const Scenario s = parse_scenario(full().dump(2), "full.json");
  EXPECT_EQ(s.check(), "");
  EXPECT_EQ(s.name, "every_key");
  EXPECT_EQ(s.description, "every key of the format, none at its default");
  EXPECT_EQ(s.duration, 3.5);
  EXPECT_EQ(s.seed, 7u);
  EXPECT_EQ(s.controller.rate_hz, 25.0);
  EXPECT_EQ(s.controller_timing, ControllerTiming::clock);
  EXPECT_EQ(s.axis_hz, 2000.0);
  EXPECT_NEAR((s.controller.planned_axis - Eigen::Vector3d(0, 0.6, 0.8)).norm(), 0.0, 1e-15);
  EXPECT_TRUE(
      s.controller.image_to_jaw.isApprox(rpy_rotation(1 * kDeg, 2 * kDeg, 3 * kDeg), 1e-15));
  EXPECT_TRUE(s.arm.initial_rotation.isApprox(rpy_rotation(10 * kDeg, -5 * kDeg, 30 * kDeg)));
  EXPECT_TRUE(s.arm.position_mm == Eigen::Vector3d(0, 0, 600));
  ASSERT_EQ(s.arm.segments.size(), 2u);
  EXPECT_TRUE(s.arm.segments[0].axis == Eigen::Vector3d(1, 0, 0));  // normalised from [2, 0, 0]
  EXPECT_EQ(s.arm.segments[0].angle, 10 * kDeg);
  EXPECT_EQ(s.arm.segments[0].profile, MotionProfile::ramp);
  EXPECT_EQ(s.arm.segments[1].start, 2.5);
  EXPECT_EQ(s.arm.segments[1].duration, 0.5);
  EXPECT_EQ(s.arm.segments[1].profile, MotionProfile::sine);
  EXPECT_EQ(s.arm.segments[1].frequency_hz, 0.5);
  ASSERT_EQ(s.jaw.segments.size(), 1u);
  EXPECT_EQ(s.jaw.segments[0].profile, MotionProfile::smooth);
  EXPECT_TRUE(s.jaw.position_mm == Eigen::Vector3d(50, 0, 650));
  EXPECT_EQ(s.navigation.rate_hz, 40.0);
  EXPECT_EQ(s.navigation.latency, 0.02);
  EXPECT_EQ(s.navigation.rotation_noise, 0.03 * kDeg);
  EXPECT_EQ(s.navigation.position_noise_mm, 0.07);
  EXPECT_EQ(s.navigation.frame_loss_probability, 0.01);
  ASSERT_EQ(s.navigation.dropouts.size(), 3u);
  EXPECT_TRUE(!s.navigation.dropouts[0].flag && s.navigation.dropouts[0].jaw);
  EXPECT_TRUE(s.navigation.dropouts[1].flag && !s.navigation.dropouts[1].jaw);
  EXPECT_TRUE(s.navigation.dropouts[2].flag && s.navigation.dropouts[2].jaw);
  ASSERT_TRUE(s.initial_joints.has_value());
  EXPECT_EQ(s.initial_joints->theta5, -20 * kDeg);
  EXPECT_EQ(s.controller.theta4.strategy, Theta4Strategy::paper_step);
  EXPECT_EQ(s.controller.speed_limit[2], 80 * kDeg);
  EXPECT_EQ(s.limits.current[1], 800.0);
  EXPECT_EQ(s.controller.joint_margin, 2 * kDeg);
  EXPECT_EQ(s.limits.speed_margin, 0.5);
  EXPECT_EQ(s.controller.encoder_jump_factor, 4.0);
  EXPECT_EQ(s.controller.stale_periods, 3);
  EXPECT_EQ(s.servo.velocity_bandwidth, 120.0);
  EXPECT_EQ(s.servo.damping, 0.7);
  EXPECT_EQ(s.servo.position_gain, 12.0);
  EXPECT_EQ(s.servo.kp, 2.5);
  EXPECT_EQ(s.servo.ki, 30.0);
  EXPECT_FALSE(s.servo.velocity_feedforward);
  EXPECT_EQ(s.servo.compensation, 0.5);
  EXPECT_EQ(s.servo.compensation_smoothing, 4.0);
  ASSERT_EQ(s.faults.size(), 2u);
  EXPECT_EQ(s.faults[0].joint, 1);
  EXPECT_EQ(s.faults[1].joint, 2);
  EXPECT_EQ(s.faults[1].offset, -3 * kDeg);
  EXPECT_EQ(s.faults[0].time, 1.5);
  EXPECT_EQ(s.settle_threshold, 0.25 * kDeg);
  EXPECT_DOUBLE_EQ(s.servo.hold_window, 0.02 * kDeg);
  EXPECT_TRUE(s.controller.prediction.enabled);
  EXPECT_DOUBLE_EQ(s.controller.prediction.filter.measurement_noise, 0.03 * kDeg);
  EXPECT_DOUBLE_EQ(s.controller.prediction.filter.acceleration_noise, 1.0 * kDeg);
  EXPECT_EQ(s.controller.prediction.lead, 0.01);
  EXPECT_EQ(s.ripple_limit, 12.0);
  EXPECT_EQ(s.quiet_after, 0.4);
}

TEST(GoodScenarioFile, OnlyThePlannedAxisIsRequiredAndEverythingElseHasItsDefault) {
  const Scenario s = parse_scenario(minimal().dump(), "minimal.json");
  const Scenario d;  // the documented defaults
  EXPECT_EQ(s.check(), "");
  EXPECT_EQ(s.name, "");  // load_scenario names it after the file
  EXPECT_EQ(s.duration, d.duration);
  EXPECT_EQ(s.seed, d.seed);
  EXPECT_EQ(s.controller.rate_hz, d.controller.rate_hz);
  EXPECT_EQ(s.axis_hz, d.axis_hz);
  EXPECT_EQ(s.navigation.rate_hz, d.navigation.rate_hz);
  EXPECT_EQ(s.navigation.latency, d.navigation.latency);
  EXPECT_EQ(s.controller.speed_limit, d.controller.speed_limit);
  EXPECT_EQ(s.controller.stale_periods, d.controller.stale_periods);
  EXPECT_EQ(s.servo.compensation, d.servo.compensation);
  EXPECT_FALSE(s.servo.kp.has_value());
  EXPECT_FALSE(s.initial_joints.has_value());
  EXPECT_TRUE(s.arm.segments.empty() && s.faults.empty() && s.navigation.dropouts.empty());
  EXPECT_EQ(s.controller.theta4.strategy, Theta4Strategy::least_motion);
  EXPECT_EQ(s.controller_timing, ControllerTiming::frame_arrival);
  EXPECT_EQ(s.controller_timing, d.controller_timing);
}

/// `j` written with its keys in reverse order at every level (nlohmann sorts them otherwise).
std::string reversed_keys(const json& j) {
  if (j.is_object()) {
    std::vector<std::string> parts;
    for (auto it = j.begin(); it != j.end(); ++it) {
      parts.push_back(json(it.key()).dump() + ": " + reversed_keys(it.value()));
    }
    std::string out = "{";
    for (auto it = parts.rbegin(); it != parts.rend(); ++it) {
      out += (it == parts.rbegin() ? "" : ", ") + *it;
    }
    return out + "}";
  }
  if (j.is_array()) {
    std::string out = "[";
    for (std::size_t k = 0; k < j.size(); ++k) out += (k ? ", " : "") + reversed_keys(j[k]);
    return out + "]";
  }
  return j.dump();
}

TEST(GoodScenarioFile, BomCrlfAndAnyKeyOrderReadTheSameScenario) {
  const Scenario ref = parse_scenario(full().dump(), "full.json");
  std::string crlf;
  for (char c : full().dump(2)) {
    if (c == '\n') crlf += '\r';
    crlf += c;
  }
  const std::string reversed = reversed_keys(full());
  ASSERT_LT(reversed.find("\"arm\""), reversed.size());
  ASSERT_GT(reversed.find("\"arm\""), reversed.find("\"servo\""));  // really reversed
  for (const std::string& text : {"\xEF\xBB\xBF" + full().dump(), crlf, "\xEF\xBB\xBF" + crlf,
                                  reversed, "\r\n\t " + reversed + "\r\n\r\n"}) {
    SCOPED_TRACE(text.substr(0, 60));
    expect_same(parse_scenario(text, "odd.json"), ref);
  }
}

TEST(GoodScenarioFile, IntegersFloatsAndScalarLimitsAreEquivalent) {
  json f = full();
  f["duration"] = 3.5;
  f["rates"] = {{"controller_hz", 25.0}, {"axis_hz", 2.0e3}};
  f["limits"]["speed_deg_s"] = 60;
  f["limits"]["current"] = 1000.0;
  f["limits"]["stale_periods"] = 3.0;
  f["seed"] = 7.0;
  const Scenario s = parse_scenario(f.dump(), "f.json");
  EXPECT_EQ(s.seed, 7u);
  EXPECT_EQ(s.axis_hz, 2000.0);
  EXPECT_EQ(s.controller.stale_periods, 3);
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(s.controller.speed_limit[k], 60 * kDeg);
    EXPECT_EQ(s.limits.current[k], 1000.0);
  }
}

TEST(GoodScenarioFile, ExtremeButValidValuesAreReadExactly) {
  json f = full();
  f["seed"] = std::numeric_limits<std::uint64_t>::max();  // 18446744073709551615, exact
  f["planned_axis"]["direction"] = {1e308, -1e308, 0};    // its norm overflows a double
  f["arm"]["motions"][0]["axis"] = {0, 3e-9, 0};          // short, but longer than 1e-9
  f["duration"] = 3600;
  f["rates"] = {{"controller_hz", 1}, {"axis_hz", 100000}};
  f["initial_joints_deg"] = {-180, 180, 0};
  f["limits"]["stale_periods"] = 1000000;
  f["navigation"]["frame_loss_probability"] = 0.999;
  std::string text = with_raw(f, "/navigation/rotation_noise_deg", "1e-400");  // underflow: 0
  const Scenario s = parse_scenario(text, "extreme.json");
  EXPECT_EQ(s.check(), "");
  EXPECT_EQ(s.seed, std::numeric_limits<std::uint64_t>::max());
  EXPECT_NEAR((s.controller.planned_axis - Eigen::Vector3d(1, -1, 0).normalized()).norm(), 0.0,
              1e-15);
  EXPECT_TRUE(s.arm.segments[0].axis == Eigen::Vector3d(0, 1, 0));
  EXPECT_EQ(s.navigation.rotation_noise, 0.0);
  EXPECT_EQ(s.duration, 3600.0);
  EXPECT_EQ(s.controller.stale_periods, 1000000);
}

TEST(GoodScenarioFile, EveryBundledScenarioLoadsWithFiniteValuesAndUnitDirections) {
  int count = 0;
  for (const auto& e : fs::directory_iterator(at::source_dir() / "datasets" / "scenarios")) {
    if (e.path().extension() != ".json") continue;
    SCOPED_TRACE(e.path().string());
    const Scenario s = load_scenario(e.path());
    ++count;
    EXPECT_EQ(s.name, e.path().stem().string());
    EXPECT_EQ(s.check(), "");
    EXPECT_FALSE(s.description.empty());
    EXPECT_TRUE(s.duration > 0 && s.duration <= 3600);
    EXPECT_NEAR(s.controller.planned_axis.norm(), 1.0, 1e-12);
    EXPECT_TRUE(is_rotation(s.controller.image_to_jaw));
    for (const MarkerMotion* m : {&s.arm, &s.jaw}) {
      EXPECT_TRUE(is_rotation(m->initial_rotation));
      EXPECT_TRUE(m->position_mm.allFinite());
      for (const auto& seg : m->segments) {
        EXPECT_NEAR(seg.axis.norm(), 1.0, 1e-12);
        EXPECT_TRUE(seg.duration > 0 && std::isfinite(seg.angle));
      }
      EXPECT_TRUE(is_rotation(m->rotation_at(s.duration / 2)));
    }
    for (const auto& d : s.navigation.dropouts) EXPECT_GT(d.duration, 0.0);
    for (const auto& f : s.faults) EXPECT_NE(f.offset, 0.0);
    // The file's name wins only when the file has none.
    json j = json::parse(at::read_text(e.path()));
    j["name"] = "renamed";
    EXPECT_EQ(parse_scenario(j.dump(), e.path().string()).name, "renamed");
  }
  EXPECT_GE(count, 6);
}

TEST(LoadScenarioFile, MissingFileFolderAndBadFileNameThePath) {
  const auto dir = at::temp_dir("scenario-load");
  try {
    (void)load_scenario(dir / "absent.json");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("absent.json"), std::string::npos) << e.what();
  }
  try {
    (void)load_scenario(dir);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("folder"), std::string::npos) << e.what();
  }
  at::write_text(dir / "bad.json", with(full(), "/arm/motions/0/duration", -1));
  try {
    (void)load_scenario(dir / "bad.json");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(e.source(), (dir / "bad.json").string());
    EXPECT_EQ(e.location(), "key 'arm.motions[0].duration'") << e.what();
  }
  at::write_text(dir / "empty.json", "");
  try {
    (void)load_scenario(dir / "empty.json");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(e.source(), (dir / "empty.json").string());
    EXPECT_NE(e.problem().find("empty file"), std::string::npos) << e.what();
  }
  at::write_text(dir / "named_by_file.json", minimal().dump());
  EXPECT_EQ(load_scenario(dir / "named_by_file.json").name, "named_by_file");
  fs::remove_all(dir);
}

// ---- the bundled scenarios ------------------------------------------------------------------

TEST(Scenario, EveryDatasetScenarioLoadsAndIsConsistent) {
  int count = 0;
  for (const auto& e :
       fs::directory_iterator(axisid::testing::source_dir() / "datasets" / "scenarios")) {
    if (e.path().extension() != ".json") continue;
    const Scenario s = load_scenario(e.path());
    EXPECT_EQ(s.name, e.path().stem().string());
    EXPECT_EQ(s.check(), "") << e.path();
    ++count;
  }
  EXPECT_GE(count, 5);
}

TEST(Scenario, RampSegmentRotatesAtConstantSpeedAboutItsCameraAxis) {
  const Scenario s = load_scenario(axisid::testing::source_dir() / "datasets" / "scenarios" /
                                   "surgeon_repositioning.json");
  const RotationSegment& seg = s.arm.segments.at(0);
  EXPECT_NEAR(seg.angle_at(1.5), 5 * kDeg, 1e-15);
  EXPECT_NEAR(seg.angle_at(2.5), 10 * kDeg, 1e-15);
  const Eigen::Matrix3d r = s.arm.rotation_at(2.5) * s.arm.rotation_at(0.5).transpose();
  const Eigen::AngleAxisd aa(r);
  EXPECT_NEAR(aa.angle(), 10 * kDeg, 1e-12);
  EXPECT_NEAR(std::abs(aa.axis().x()), 1.0, 1e-12);
}

}  // namespace

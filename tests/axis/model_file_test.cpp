// Tests of libaxis/src/axis/model_file.cpp: the table of bad model files (each row a test case,
// each refused with axisid::InputError naming the file, the key and the problem), and the good
// cases (the paper's axis of docs/user-guide.md, "Model files and templates", exact round trips,
// partial fit templates, odd but valid text).
#include "axisid/axis/model_file.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <limits>
#include <set>
#include <string>
#include <vector>

#include "axisid/axis/errors.hpp"
#include "axisid/axis/file_io.hpp"
#include "json_cases.hpp"
#include "test_support.hpp"

namespace {

using axisid::InputError;
using namespace axisid::axis;
using nlohmann::json;
namespace at = axisid::testing;

const char* const kSource = "models/theta4_bad.json";

/// The paper's axis as docs/user-guide.md, "Model files and templates", shows its model file,
/// verbatim.
const char* const kBriefExample =
    R"({"structure": {"electronic": "second_order", "nonlinearity": "deadzone_hysteresis",
               "mechanics": "first_order"},
 "parameters": {"K": 0.9955, "w0": 730.97, "xi": 0.4258, "tau_z": 0.0,
                "h": 75.0, "d": 115.0, "k": 0.5969, "T": 0.539},
 "controller": {"type": "velocity_pi", "Ts": 0.001, "kp": 2.0, "ki": 20.0, "u_max": 1500.0},
 "units": {"u": "mA", "i": "mA", "w": "rad/s", "q": "rad"}}
)";

json brief() { return json::parse(kBriefExample); }

json coulomb_inertia() {
  return json::parse(R"({"structure": {"electronic": "static", "nonlinearity": "coulomb_viscous",
                                       "mechanics": "inertia"},
                         "parameters": {"K": 1.0, "Fc": 20.0, "offset": -1.5, "M": 0.02,
                                        "Fv": 0.1}})");
}

json asymmetric() {
  return json::parse(R"({"structure": {"electronic": "static",
                                       "nonlinearity": "coulomb_viscous_asymmetric",
                                       "mechanics": "inertia"},
                         "parameters": {"K": 1.0, "Fc_pos": 20.0, "Fc_neg": 18.0, "offset": 0.5,
                                        "M": 0.02, "Fv_pos": 0.1, "Fv_neg": 0.12}})");
}

json asymmetric_deadzone() {
  return json::parse(R"({"structure": {"electronic": "second_order",
                                       "nonlinearity": "deadzone_hysteresis_asymmetric",
                                       "mechanics": "first_order"},
                         "parameters": {"K": 1.0, "w0": 700, "xi": 0.4, "tau_z": 0, "h": 70,
                                        "d_pos": 60, "d_neg": 50, "k": 0.6, "T": 0.5}})");
}

/// brief() with a provenance and a fit record shaped as `axisid fit` writes them.
json fitted() {
  json j = brief();
  j["provenance"] = json::parse(R"({
    "tool": "axisid", "version": "0.1.0", "date": "2026-12-18T17:02:11Z",
    "command": "axisid fit --template t.json --log a.csv --out m.json",
    "template": {"path": "t.json", "sha256": "3afebd5312e8603300cc268e8b7e1db89bbf0804d6fada4762ceb4c399b2deb1"},
    "logs": [{"path": "a.csv", "sha256": "b3ed5473ef6866eff0e6fc8138712a4f273af79f60149127d2351d0c7b0758d7"}],
    "options": {"global": "crs2", "global_search": "auto", "local": "lm",
                "global_max_evaluations": 400, "local_max_evaluations": 1500, "max_iterations": 200,
                "multistart": 4, "threads": 2, "good_fit_cost": 0.01, "dispersion_starts": 0,
                "staged": true, "initial_state": "model", "integrator": "exact", "seed": 42,
                "weights": {"u": 1.0, "i": 1.0, "w": 1.0, "q": 0.2}, "map": [], "fix": []}})");
  j["fit"] = json::parse(R"({
    "cost": 0.00015798, "initial_cost": 0.171564, "evaluations": 41, "seconds": 0.22,
    "converged": true, "termination": "converged", "warnings": [],
    "free_parameters": ["K", "w0"], "initial_states": [{"log": "a.csv", "q": 0.0, "w": 0.0}],
    "correlation": [[1.0, 0.02], [0.02, 1.0]]})");
  return j;
}

using axisid::testing::json_cases::with;
using axisid::testing::json_cases::with_raw;
using axisid::testing::json_cases::without;

struct BadCase {
  std::string name;   ///< test name
  std::string text;   ///< file content
  bool partial;       ///< parse as a fit template
  std::string where;  ///< expected location in the message ("key 'parameters.xi'", "line 2")
  std::vector<std::string> problem;  ///< expected fragments of the problem
};

void PrintTo(const BadCase& c, std::ostream* os) { *os << c.name; }

std::vector<BadCase> bad_cases() {
  const std::string deep_nesting =
      R"({"structure": {"electronic": "static", "nonlinearity": "none", "mechanics": "inertia"},
          "parameters": {"K": 1, "M": 1, "Fv": 0}, "provenance": {"x": )" +
      std::string(100000, '[') + std::string(100000, ']') + "}}";
  // clang-format off
  return {
      // --- not JSON at all
      {"empty", "", false, "", {"not valid JSON"}},
      {"whitespace_only", " \n\t\r\n", false, "", {"not valid JSON"}},
      {"syntax_error_line_column", "{\n  \"structure\": x\n}\n", false, "line 2, column 16",
       {"not valid JSON"}},
      {"truncated", std::string(kBriefExample).substr(0, 120), false, "line 2",
       {"not valid JSON"}},
      {"trailing_comma", "{\"structure\": {\"electronic\": \"static\"},}", false, "line 1",
       {"not valid JSON"}},
      {"binary_png", std::string("\x89PNG\r\n\x1a\n\0\0\0\rIHDR", 16), false, "line 1",
       {"not valid JSON"}},
      {"nan_literal", R"({"parameters": {"xi": NaN}})", false, "line 1", {"not valid JSON"}},
      {"infinity_literal", R"({"parameters": {"xi": Infinity}})", false, "line 1",
       {"not valid JSON"}},
      {"invalid_utf8_in_string", "{\"units\": {\"u\": \"m\xff\xfe\"}}", false, "line 1",
       {"not valid JSON"}},
      {"two_documents", std::string(kBriefExample) + std::string(kBriefExample), false,
       "line 7, column 1",
       {"not valid JSON"}},
      {"deeply_nested", deep_nesting, false, "", {"nested"}},
      {"duplicate_parameter_key",
       R"({"structure": {"electronic": "static", "nonlinearity": "none", "mechanics": "inertia"},
           "parameters": {"K": 1, "M": 1, "Fv": 0, "M": 2}})",
       false, "'M'", {"duplicate"}},
      {"duplicate_top_level_key",
       R"({"structure": {"electronic": "static", "nonlinearity": "none", "mechanics": "inertia"},
           "parameters": {"K": 1, "M": 1, "Fv": 0}, "structure": {"electronic": "static"}})",
       false, "'structure'", {"duplicate"}},
      // --- wrong types
      {"top_level_array", "[1, 2, 3]", false, "", {"must be an object", "array"}},
      {"top_level_number", "42", false, "", {"must be an object"}},
      {"structure_not_object", with(brief(), "/structure", "second_order"), false,
       "key 'structure'", {"must be an object", "string"}},
      {"parameters_not_object", with(brief(), "/parameters", json::array({1, 2})), false,
       "key 'parameters'", {"must be an object", "array"}},
      {"parameter_string", with(brief(), "/parameters/K", "0.9955"), false,
       "key 'parameters.K'", {"must be a number", "string"}},
      {"parameter_bool", with(brief(), "/parameters/xi", true), false, "key 'parameters.xi'",
       {"must be a number", "boolean"}},
      {"parameter_null", with(brief(), "/parameters/T", nullptr), false, "key 'parameters.T'",
       {"must be a number", "null"}},
      {"parameter_array", with(brief(), "/parameters/w0", json::array({730.97})), false,
       "key 'parameters.w0'", {"must be a number", "array"}},
      {"parameter_nan_string", with(brief(), "/parameters/xi", "NaN"), false,
       "key 'parameters.xi'", {"must be a number"}},
      {"structure_name_number", with(brief(), "/structure/electronic", 2), false,
       "key 'structure.electronic'", {"must be a string", "number"}},
      {"units_not_string", with(brief(), "/units/u", 1), false, "key 'units.u'",
       {"must be a string"}},
      {"provenance_not_object", with(brief(), "/provenance", "axisid 0.1"), false,
       "key 'provenance'", {"must be an object"}},
      {"fit_not_object", with(brief(), "/fit", 3.0), false, "key 'fit'", {"must be an object"}},
      // --- the provenance and fit records: typed fields, each refused by its key
      {"provenance_tool_number", with(fitted(), "/provenance/tool", 1), false,
       "key 'provenance.tool'", {"must be a string", "number"}},
      {"provenance_date_not_utc", with(fitted(), "/provenance/date", "18/12/2026"), false,
       "key 'provenance.date'", {"YYYY-MM-DDTHH:MM:SSZ", "18/12/2026"}},
      {"provenance_command_array", with(fitted(), "/provenance/command", json::array()), false,
       "key 'provenance.command'", {"must be a string"}},
      {"provenance_template_string", with(fitted(), "/provenance/template", "t.json"), false,
       "key 'provenance.template'", {"must be an object"}},
      {"provenance_template_no_hash", without(fitted(), "/provenance/template/sha256"), false,
       "key 'provenance.template.sha256'", {"missing"}},
      {"provenance_log_hash_short", with(fitted(), "/provenance/logs/0/sha256", "00ff"), false,
       "key 'provenance.logs[0].sha256'", {"SHA-256", "64 hexadecimal digits", "00ff"}},
      {"provenance_log_hash_not_hex",
       with(fitted(), "/provenance/logs/0/sha256", std::string(63, 'a') + "g"), false,
       "key 'provenance.logs[0].sha256'", {"64 hexadecimal digits"}},
      {"provenance_log_path_number", with(fitted(), "/provenance/logs/0/path", 7), false,
       "key 'provenance.logs[0].path'", {"must be a string"}},
      {"provenance_log_unknown_key", with(fitted(), "/provenance/logs/0/size", 10), false,
       "key 'provenance.logs[0].size'", {"unknown key", "path, sha256"}},
      {"provenance_logs_object", with(fitted(), "/provenance/logs", json::object()), false,
       "key 'provenance.logs'", {"must be an array"}},
      {"provenance_options_array", with(fitted(), "/provenance/options", json::array()), false,
       "key 'provenance.options'", {"must be an object"}},
      {"provenance_options_negative_count",
       with(fitted(), "/provenance/options/multistart", -1), false,
       "key 'provenance.options.multistart'", {"whole number", "-1"}},
      {"provenance_options_fractional_count",
       with(fitted(), "/provenance/options/threads", 1.5), false,
       "key 'provenance.options.threads'", {"whole number", "1.5"}},
      {"provenance_options_staged_string",
       with(fitted(), "/provenance/options/staged", "yes"), false,
       "key 'provenance.options.staged'", {"true or false"}},
      {"provenance_options_unknown_integrator",
       with(fitted(), "/provenance/options/integrator", "rk4"), false,
       "key 'provenance.options.integrator'", {"unknown integrator 'rk4'", "cvode, odeint, exact"}},
      {"provenance_options_negative_seed", with(fitted(), "/provenance/options/seed", -3), false,
       "key 'provenance.options.seed'", {"whole number >= 0"}},
      {"provenance_options_weight_missing",
       without(fitted(), "/provenance/options/weights/q"), false,
       "key 'provenance.options.weights.q'", {"missing"}},
      {"provenance_options_weight_string",
       with(fitted(), "/provenance/options/weights/u", "1"), false,
       "key 'provenance.options.weights.u'", {"must be a number"}},
      {"provenance_options_map_numbers", with(fitted(), "/provenance/options/map/0", 3), false,
       "key 'provenance.options.map[0]'", {"must be a string"}},
      {"fit_cost_string", with(fitted(), "/fit/cost", "small"), false, "key 'fit.cost'",
       {"must be a number or null", "string"}},
      {"fit_evaluations_negative", with(fitted(), "/fit/evaluations", -41), false,
       "key 'fit.evaluations'", {"whole number"}},
      {"fit_seconds_negative", with(fitted(), "/fit/seconds", -0.5), false, "key 'fit.seconds'",
       {">= 0"}},
      {"fit_converged_number", with(fitted(), "/fit/converged", 1), false,
       "key 'fit.converged'", {"true or false"}},
      {"fit_warnings_string", with(fitted(), "/fit/warnings", "none"), false,
       "key 'fit.warnings'", {"must be an array of strings"}},
      {"fit_free_parameter_unknown", with(fitted(), "/fit/free_parameters/1", "omega"), false,
       "key 'fit.free_parameters[1]'", {"unknown parameter 'omega'"}},
      {"fit_free_parameter_unused", with(fitted(), "/fit/free_parameters/1", "M"), false,
       "key 'fit.free_parameters[1]'", {"not used by this structure"}},
      {"fit_free_parameter_twice", with(fitted(), "/fit/free_parameters/1", "K"), false,
       "key 'fit.free_parameters[1]'", {"listed twice"}},
      {"fit_initial_state_no_log", without(fitted(), "/fit/initial_states/0/log"), false,
       "key 'fit.initial_states[0].log'", {"missing"}},
      {"fit_initial_state_q_null", with(fitted(), "/fit/initial_states/0/q", nullptr), false,
       "key 'fit.initial_states[0].q'", {"must be a number"}},
      {"fit_correlation_ragged", with(fitted(), "/fit/correlation/1", json::array({0.02})), false,
       "key 'fit.correlation[1]'", {"row of 2 numbers"}},
      {"fit_correlation_entry_string", with(fitted(), "/fit/correlation/0/1", "0.02"), false,
       "key 'fit.correlation[0][1]'", {"must be a number or null"}},
      {"fit_correlation_size_mismatch",
       with(fitted(), "/fit/free_parameters", json::array({"K", "w0", "xi"})), false,
       "key 'fit.correlation'", {"2 rows", "lists 3 parameters"}},
      // --- unknown names
      {"unknown_electronic", with(brief(), "/structure/electronic", "third_order"), false,
       "key 'structure.electronic'", {"unknown", "'third_order'", "static", "second_order"}},
      {"unknown_nonlinearity", with(brief(), "/structure/nonlinearity", "backlash"), false,
       "key 'structure.nonlinearity'",
       {"unknown", "'backlash'", "none", "deadzone_hysteresis", "deadzone_hysteresis_asymmetric",
        "coulomb_viscous", "coulomb_viscous_asymmetric"}},
      {"unknown_mechanics", with(brief(), "/structure/mechanics", "spring"), false,
       "key 'structure.mechanics'", {"unknown", "'spring'", "first_order", "inertia"}},
      {"structure_name_wrong_case", with(brief(), "/structure/mechanics", "First_Order"), false,
       "key 'structure.mechanics'", {"unknown", "first_order"}},
      {"unknown_structure_key", with(brief(), "/structure/sensor", "encoder"), false,
       "key 'structure.sensor'", {"unknown", "electronic", "nonlinearity", "mechanics"}},
      {"missing_structure", without(brief(), "/structure"), false, "key 'structure'",
       {"missing"}},
      {"unknown_top_level_key", with(brief(), "/paramters", json::object()), false,
       "key 'paramters'", {"unknown top-level key", "parameters", "structure"}},
      // A key with a line break is quoted escaped, so the refusal stays one line.
      {"unknown_key_with_line_break", with(brief(), "/para\nmeters", json::object()), false,
       "key 'para\\nmeters'", {"unknown top-level key"}},
      {"unknown_parameter_with_line_break", with(brief(), "/parameters/x\ny", 1.0), false,
       "key 'parameters.x\\ny'", {"unknown parameter 'x\\ny'"}},
      {"unknown_parameter", with(brief(), "/parameters/Kp", 1.0), false, "key 'parameters.Kp'",
       {"unknown parameter 'Kp'", "w0", "xi"}},
      {"unused_parameter_Fc", with(brief(), "/parameters/Fc", 10.0), false,
       "key 'parameters.Fc'", {"not used by this structure", "h", "d"}},
      {"unused_parameter_M", with(brief(), "/parameters/M", 1.0), false, "key 'parameters.M'",
       {"not used by this structure"}},
      {"unused_parameter_w0_static", with(coulomb_inertia(), "/parameters/w0", 700.0), false,
       "key 'parameters.w0'", {"not used by this structure"}},
      {"unused_parameter_in_template", with(brief(), "/parameters/Fv", 0.1), true,
       "key 'parameters.Fv'", {"not used by this structure"}},
      {"unknown_units_signal", with(brief(), "/units/x", "mm"), false, "key 'units.x'",
       {"unknown signal", "u, i, w, q"}},
      {"units_with_comma", with(brief(), "/units/u", "m,A"), false, "key 'units.u'",
       {"comma"}},
      {"units_with_newline", with(brief(), "/units/w", "rad/s\n# injected: 1"), false,
       "key 'units.w'", {"line break"}},
      {"unknown_initial_state", with(brief(), "/initial_state", json{{"i", 0.0}}), false,
       "key 'initial_state.i'", {"unknown state", "q, w"}},
      {"initial_state_string", with(brief(), "/initial_state", json{{"q", "0"}}), false,
       "key 'initial_state.q'", {"must be a number"}},
      // --- missing parameters (complete model files only)
      {"missing_T", without(brief(), "/parameters/T"), false, "key 'parameters.T'",
       {"missing"}},
      {"missing_xi", without(brief(), "/parameters/xi"), false, "key 'parameters.xi'",
       {"missing"}},
      {"missing_parameters_object", without(brief(), "/parameters"), false,
       "key 'parameters.K'", {"missing"}},
      {"missing_offset_coulomb", without(coulomb_inertia(), "/parameters/offset"), false,
       "key 'parameters.offset'", {"missing"}},
      // --- out-of-range values
      {"xi_zero", with(brief(), "/parameters/xi", 0.0), false, "key 'parameters.xi'", {"> 0"}},
      {"xi_negative", with(brief(), "/parameters/xi", -0.4), false, "key 'parameters.xi'",
       {"> 0", "-0.4"}},
      {"w0_zero", with(brief(), "/parameters/w0", 0), false, "key 'parameters.w0'", {"> 0"}},
      {"w0_negative", with(brief(), "/parameters/w0", -730.97), false, "key 'parameters.w0'",
       {"> 0"}},
      {"T_zero", with(brief(), "/parameters/T", 0.0), false, "key 'parameters.T'", {"> 0"}},
      {"T_negative", with(brief(), "/parameters/T", -0.539), false, "key 'parameters.T'",
       {"> 0"}},
      {"T_negative_zero", with(brief(), "/parameters/T", -0.0), false, "key 'parameters.T'",
       {"> 0"}},
      {"h_negative", with(brief(), "/parameters/h", -75.0), false, "key 'parameters.h'",
       {">= 0"}},
      {"d_negative", with(brief(), "/parameters/d", -1e-9), false, "key 'parameters.d'",
       {">= 0"}},
      {"tau_z_negative", with(brief(), "/parameters/tau_z", -0.001), false,
       "key 'parameters.tau_z'", {">= 0"}},
      {"K_zero", with(brief(), "/parameters/K", 0.0), false, "key 'parameters.K'", {"nonzero"}},
      {"k_zero", with(brief(), "/parameters/k", 0), false, "key 'parameters.k'", {"nonzero"}},
      {"i_max_zero", with(brief(), "/parameters/i_max", 0.0), false, "key 'parameters.i_max'",
       {"> 0"}},
      {"Fc_negative", with(coulomb_inertia(), "/parameters/Fc", -20.0), false,
       "key 'parameters.Fc'", {">= 0"}},
      {"M_zero", with(coulomb_inertia(), "/parameters/M", 0.0), false, "key 'parameters.M'",
       {"> 0"}},
      {"M_negative", with(coulomb_inertia(), "/parameters/M", -0.02), false,
       "key 'parameters.M'", {"> 0"}},
      {"Fv_negative", with(coulomb_inertia(), "/parameters/Fv", -0.1), false,
       "key 'parameters.Fv'", {">= 0"}},
      {"Fc_pos_negative", with(asymmetric(), "/parameters/Fc_pos", -1.0), false,
       "key 'parameters.Fc_pos'", {">= 0"}},
      {"Fv_neg_negative", with(asymmetric(), "/parameters/Fv_neg", -0.1), false,
       "key 'parameters.Fv_neg'", {">= 0"}},
      {"d_neg_negative", with(asymmetric_deadzone(), "/parameters/d_neg", -5.0), false,
       "key 'parameters.d_neg'", {">= 0"}},
      {"out_of_range_in_template", with(brief(), "/parameters/T", -1.0), true,
       "key 'parameters.T'", {"> 0"}},
      {"asymmetric_friction_with_first_order",
       R"({"structure": {"electronic": "static", "nonlinearity": "coulomb_viscous_asymmetric",
                         "mechanics": "first_order"},
           "parameters": {"K": 1.0, "Fc_pos": 20.0, "Fc_neg": 18.0, "offset": 0.5, "k": 1.0,
                          "T": 0.5}})",
       false, "key 'structure", {"coulomb_viscous_asymmetric", "inertia"}},
      // --- NaN-like and huge values
      {"huge_exponent", R"({"structure": {"electronic": "static", "nonlinearity": "none",
                          "mechanics": "inertia"}, "parameters": {"K": 1, "M": 1e400, "Fv": 0}})",
       false, "line 2, column 80", {"1e400", "finite number"}},
      {"huge_negative_exponent", R"({"structure": {"electronic": "static", "nonlinearity": "none",
                          "mechanics": "inertia"}, "parameters": {"K": -1e999, "M": 1, "Fv": 0}})",
       false, "line 2, column", {"-1e999", "finite number"}},
      {"huge_integer_literal",
       R"({"structure": {"electronic": "static", "nonlinearity": "none", "mechanics": "inertia"},
           "parameters": {"K": 1, "M": )" + std::string("1") + std::string(400, '0') +
           R"(, "Fv": 0}})",
       false, "line 2, column", {"finite number", "10000000000"}},
      {"huge_std", R"({"structure": {"electronic": "static", "nonlinearity": "none",
                      "mechanics": "inertia"}, "parameters": {"K": 1, "M": 1, "Fv": 0},
                      "std": {"M": 1e309}})",
       false, "line 3, column", {"1e309", "finite number"}},
      {"huge_initial_state", R"({"structure": {"electronic": "static", "nonlinearity": "none",
                                "mechanics": "inertia"}, "parameters": {"K": 1, "M": 1, "Fv": 0},
                                "initial_state": {"q": 0, "w": -1e400}})",
       false, "line 3, column", {"-1e400", "finite number"}},
      // --- ranges that bound the integrators' work, bounds and fixed values (docs/reliability.md,
      // "Budgets")
      {"w0_beyond_the_work_limit", R"({"structure": {"electronic": "second_order", "nonlinearity": "none",
                          "mechanics": "first_order"}, "parameters": {"K": 1, "w0": 1e12, "xi": 0.5,
                          "tau_z": 0, "k": 1, "T": 0.5}})",
       false, "key 'parameters.w0'", {"<= 100000", "got 1000000000000"}},
      {"bounds_reach_beyond_the_work_limit", R"({"structure": {"electronic": "second_order", "nonlinearity": "none", "mechanics": "first_order"},
           "parameters": {"K": 1, "w0": 700, "xi": 0.5, "k": 1, "T": 0.5}, "bounds": {"w0": [100, 1e12]}})",
       true, "key 'bounds.w0[1]'", {"<= 100000"}},
      {"bounds_lower_end_invalid", R"({"structure": {"electronic": "second_order", "nonlinearity": "none", "mechanics": "first_order"},
           "parameters": {"K": 1, "w0": 700, "xi": 0.5, "k": 1, "T": 0.5}, "bounds": {"xi": [-1, 1]}})",
       true, "key 'bounds.xi[0]'", {"'xi' must be > 0"}},
      {"bounds_across_zero_for_a_gain", R"({"structure": {"electronic": "second_order", "nonlinearity": "none", "mechanics": "first_order"},
           "parameters": {"K": 1, "w0": 700, "xi": 0.5, "k": 1, "T": 0.5}, "bounds": {"K": [-1, 1]}})",
       true, "key 'bounds.K'", {"includes 0", "nonzero"}},
      {"fixed_without_value", R"({"structure": {"electronic": "static", "nonlinearity": "none",
                          "mechanics": "first_order"}, "parameters": {"k": 1}, "fixed": ["K"]})",
       true, "key 'fixed[0]'", {"'K' is fixed but has no value"}},
      // --- controller
      {"controller_not_object", with(brief(), "/controller", "velocity_pi"), false,
       "key 'controller'", {"must be an object"}},
      {"controller_unknown_type", with(brief(), "/controller/type", "pid"), false,
       "key 'controller.type'",
       {"unknown controller type 'pid'", "velocity_pi", "position_p_velocity_pi", "cascade_p_pd"}},
      {"controller_type_number", with(brief(), "/controller/type", 1), false,
       "key 'controller.type'", {"must be a string"}},
      {"controller_missing_type", without(brief(), "/controller/type"), false,
       "key 'controller.type'", {"missing"}},
      {"controller_Ts_zero", with(brief(), "/controller/Ts", 0.0), false, "key 'controller",
       {"Ts", "> 0"}},
      {"controller_Ts_negative", with(brief(), "/controller/Ts", -0.001), false,
       "key 'controller", {"Ts", "> 0"}},
      {"controller_Ts_string", with(brief(), "/controller/Ts", "1 ms"), false,
       "key 'controller.Ts'", {"must be a number"}},
      {"controller_missing_Ts", without(brief(), "/controller/Ts"), false,
       "key 'controller.Ts'", {"missing"}},
      {"controller_missing_kp", without(brief(), "/controller/kp"), false, "key 'controller",
       {"kp"}},
      {"controller_missing_ki", without(brief(), "/controller/ki"), false,
       "key 'controller.ki'", {"missing"}},
      {"controller_kp_negative", with(brief(), "/controller/kp", -2.0), false,
       "key 'controller", {"kp > 0"}},
      {"controller_ki_negative", with(brief(), "/controller/ki", -20.0), false,
       "key 'controller", {"ki >= 0"}},
      {"controller_u_max_zero", with(brief(), "/controller/u_max", 0.0), false,
       "key 'controller", {"u_max", "> 0"}},
      {"controller_huge_gain", with_raw(brief(), "/controller/kp", "1e999"), false,
       "line 1", {"1e999", "finite"}},
      {"controller_unknown_key", with(brief(), "/controller/kd", 0.1), false,
       "key 'controller.kd'", {"unknown controller key", "kp", "ki"}},
      {"controller_encoder_counts_zero", with(brief(), "/controller/encoder_counts_per_rev", 0),
       false, "key 'controller.encoder_counts_per_rev'", {"> 0"}},
      {"controller_unknown_velocity_estimate",
       with(brief(), "/controller/velocity_estimate", "kalman"), false,
       "key 'controller.velocity_estimate'", {"unknown velocity estimate", "difference"}},
      {"cascade_missing_kv",
       with(brief(), "/controller",
            json{{"type", "cascade_p_pd"}, {"Ts", 0.001}, {"kp", 160.0}, {"u_max", 1500}}),
       false, "key 'controller.kv'", {"missing"}},
      {"position_pi_missing_kpos",
       with(brief(), "/controller",
            json{{"type", "position_p_velocity_pi"}, {"Ts", 0.001}, {"kp", 2.0}, {"ki", 20.0}}),
       false, "key 'controller.kpos'", {"missing"}},
      // --- templates: bounds, fixed, std, ci95
      {"bounds_lo_above_hi", with(brief(), "/bounds", json{{"T", {1.0, 0.5}}}), true,
       "key 'bounds.T'", {"lower bound 1 exceeds upper bound 0.5"}},
      {"bounds_not_pair", with(brief(), "/bounds", json{{"T", {0.5}}}), true, "key 'bounds.T'",
       {"two numbers"}},
      {"bounds_three_numbers", with(brief(), "/bounds", json{{"T", {0.1, 0.5, 1.0}}}), true,
       "key 'bounds.T'", {"two numbers"}},
      {"bounds_string", with(brief(), "/bounds", json{{"T", {"0.1", 1.0}}}), true,
       "key 'bounds.T[0]'", {"must be a number"}},
      {"bounds_huge", with_raw(brief(), "/bounds/T", "[0.1, 1e999]"), true,
       "line 1", {"1e999", "finite"}},
      {"bounds_unknown_parameter", with(brief(), "/bounds", json{{"Q", {0.0, 1.0}}}), true,
       "key 'bounds.Q'", {"unknown parameter"}},
      {"bounds_unused_parameter", with(brief(), "/bounds", json{{"Fc", {0.0, 1.0}}}), true,
       "key 'bounds.Fc'", {"not used by this structure"}},
      {"bounds_not_object", with(brief(), "/bounds", json::array({0, 1})), true, "key 'bounds'",
       {"must be an object"}},
      {"fixed_not_array", with(brief(), "/fixed", "K"), true, "key 'fixed'", {"array"}},
      {"fixed_unknown_name", with(brief(), "/fixed", json::array({"K", "Kt"})), true,
       "key 'fixed[1]'", {"unknown parameter 'Kt'"}},
      {"fixed_number", with(brief(), "/fixed", json::array({1})), true, "key 'fixed[0]'",
       {"must be a string"}},
      {"std_negative", with(brief(), "/std", json{{"T", -0.01}}), false, "key 'std.T'",
       {">= 0"}},
      {"ci95_reversed", with(brief(), "/ci95", json{{"T", {0.6, 0.5}}}), false, "key 'ci95.T'",
       {"exceeds"}},
  };
  // clang-format on
}

class BadModelFile : public ::testing::TestWithParam<BadCase> {};

TEST_P(BadModelFile, RefusedWithFileKeyAndProblem) {
  const BadCase& c = GetParam();
  try {
    (void)parse_model_file(c.text, kSource, c.partial);
    FAIL() << "accepted a bad model file: " << c.text.substr(0, 300);
  } catch (const InputError& e) {
    const std::string msg = e.what();
    EXPECT_EQ(e.source(), kSource);
    EXPECT_EQ(msg.rfind(kSource, 0), 0u) << msg;
    if (!c.where.empty()) {
      EXPECT_NE(e.location().find(c.where), std::string::npos) << msg;
    }
    for (const auto& p : c.problem) EXPECT_NE(msg.find(p), std::string::npos) << p << " | " << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << "a refusal is one line: " << msg;
    EXPECT_FALSE(e.problem().empty()) << msg;
  } catch (const std::exception& e) {
    FAIL() << "expected axisid::InputError, got: " << e.what();
  }
}

std::vector<BadCase> table() { return bad_cases(); }

INSTANTIATE_TEST_SUITE_P(Table, BadModelFile, ::testing::ValuesIn(table()),
                         [](const ::testing::TestParamInfo<BadCase>& info) {
                           return info.param.name;
                         });

TEST(BadModelFileTable, EveryCaseHasAUniqueNameAndAnExpectation) {
  std::set<std::string> names;
  for (const auto& c : table()) {
    EXPECT_TRUE(names.insert(c.name).second) << c.name;
    EXPECT_FALSE(c.problem.empty()) << c.name;
  }
  EXPECT_GE(names.size(), 100u);
}

TEST(LoadModelFile, MissingFileAndFolderNameThePath) {
  const auto dir = at::temp_dir("model-load");
  try {
    (void)load_model_file(dir / "absent.json");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("absent.json"), std::string::npos) << e.what();
  }
  try {
    (void)load_model_file(dir);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("folder"), std::string::npos) << e.what();
  }
  at::write_text(dir / "bad.json", with(brief(), "/parameters/xi", -1));
  try {
    (void)load_model_file(dir / "bad.json");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(e.source(), (dir / "bad.json").string());
    EXPECT_NE(e.location().find("parameters.xi"), std::string::npos) << e.what();
  }
  std::filesystem::remove_all(dir);
}

// ------------------------------------------------------------------------------ good files

TEST(GoodModelFile, BriefExample) {
  const ModelFile f = parse_model_file(kBriefExample, "brief.json");
  const auto& s = f.model.structure();
  EXPECT_EQ(s.electronic, Electronic::second_order);
  EXPECT_EQ(s.nonlinearity, Nonlinearity::deadzone_hysteresis);
  EXPECT_EQ(s.mechanics, Mechanics::first_order);
  EXPECT_EQ(f.model[Param::K], 0.9955);
  EXPECT_EQ(f.model[Param::w0], 730.97);
  EXPECT_EQ(f.model[Param::xi], 0.4258);
  EXPECT_EQ(f.model[Param::tau_z], 0.0);
  EXPECT_EQ(f.model[Param::h], 75.0);
  EXPECT_EQ(f.model[Param::d], 115.0);
  EXPECT_EQ(f.model[Param::k], 0.5969);
  EXPECT_EQ(f.model[Param::T], 0.539);
  EXPECT_TRUE(std::isinf(f.model[Param::i_max]));
  for (Param p : structure_parameters(s)) EXPECT_TRUE(f.record(p).given) << parameter_name(p);
  ASSERT_TRUE(f.controller.has_value());
  EXPECT_EQ(f.controller->type, ControllerType::velocity_pi);
  EXPECT_EQ(f.controller->Ts, 0.001);
  EXPECT_EQ(f.controller->kp, 2.0);
  EXPECT_EQ(f.controller->ki, 20.0);
  EXPECT_EQ(f.controller->u_max, 1500.0);
  EXPECT_EQ(f.units.u, "mA");
  EXPECT_EQ(f.units.w, "rad/s");
  EXPECT_FALSE(f.initial_state.has_value());
  EXPECT_EQ(f.model.check(), "");
}

TEST(GoodModelFile, OddButValidText) {
  // UTF-8 BOM, CRLF line ends, integer literals, key order shuffled, null i_max, no controller.
  const std::string text =
      "\xEF\xBB\xBF{\r\n  \"units\": {\"q\": \"rad\"},\r\n  \"parameters\": {\"T\": 1, \"k\": 2,"
      " \"d\": 0, \"h\": 0, \"tau_z\": 0, \"xi\": 1, \"w0\": 1000, \"K\": -1, \"i_max\": null},"
      "\r\n  \"structure\": {\"mechanics\": \"first_order\", \"electronic\": \"second_order\","
      " \"nonlinearity\": \"deadzone_hysteresis\"},\r\n  \"controller\": null\r\n}\r\n";
  const ModelFile f = parse_model_file(text, "odd.json");
  EXPECT_EQ(f.model[Param::K], -1.0);
  EXPECT_EQ(f.model[Param::T], 1.0);
  EXPECT_TRUE(std::isinf(f.model[Param::i_max]));
  EXPECT_FALSE(f.controller.has_value());
}

TEST(GoodModelFile, EveryStructureVariantParses) {
  for (const json& j : {brief(), coulomb_inertia(), asymmetric(), asymmetric_deadzone()}) {
    const ModelFile f = parse_model_file(j.dump(), "v.json");
    EXPECT_EQ(f.model.check(), "") << j.dump();
    const ModelFile g = parse_model_file(format_model_file(f), "v2.json");
    EXPECT_EQ(g.model.structure(), f.model.structure());
    for (int p = 0; p < kParamCount; ++p) {
      EXPECT_EQ(g.model[static_cast<Param>(p)], f.model[static_cast<Param>(p)]);
    }
  }
}

ModelFile odd_values_file(ControllerType type) {
  ModelFile f;
  f.model = AxisModel(AxisStructure{Electronic::second_order,
                                    Nonlinearity::deadzone_hysteresis_asymmetric,
                                    Mechanics::first_order});
  f.model.set(Param::K, 1.0 / 3.0);
  f.model.set(Param::w0, std::nextafter(730.97, 1e9));
  f.model.set(Param::xi, 0.42580000000000001);
  f.model.set(Param::tau_z, 4.9406564584124654e-324);  // smallest subnormal
  f.model.set(Param::h, 75.123456789012345);
  f.model.set(Param::d_pos, 1e-300);
  f.model.set(Param::d_neg, 0.0);
  f.model.set(Param::k, -0.5969);
  f.model.set(Param::T, 1.7976931348623157e308);  // largest double: finite, so valid
  f.model.set(Param::i_max, 2.5e3);
  f.record(Param::K).std = 1e-17;
  f.record(Param::K).ci95 = std::array<double, 2>{0.33, 0.3366666666666667};
  f.record(Param::T).bounds = std::array<double, 2>{0.1, 1e308};
  f.record(Param::h).fixed = true;
  for (Param p : structure_parameters(f.model.structure())) f.record(p).given = true;
  ControllerConfig c;
  c.type = type;
  c.Ts = 1.0 / 3000.0;
  c.kp = 2.0000000000000004;
  c.ki = 20.0 / 3.0;
  c.kpos = 30.1;
  c.kv = 0.7;
  c.u_max = 1500.0;
  c.w_max = type == ControllerType::position_p_velocity_pi ? 12.5 : c.w_max;
  c.sensor.resolution = 2 * 3.141592653589793 / 200000;
  c.sensor.velocity = VelocityEstimate::averaged;
  c.sensor.velocity_filter_hz = 150.0;
  f.controller = c;
  f.units = Units{"V", "A", "m/s", "m"};
  f.initial_state = InitialState{};
  f.initial_state->q = -0.1;
  f.initial_state->w = 1e-3;
  Provenance& p = f.provenance.emplace();
  p.tool = "axisid";
  p.version = "0.1.0";
  p.date = "2026-12-18T23:59:60Z";  // a leap second is still the form
  p.command = "axisid fit --template 't 1.json' --log 'a\"b.csv' --out m.json";
  p.template_file = InputFileRecord{"t 1.json", std::string(64, 'f')};
  p.logs = std::vector<InputFileRecord>{{"a\"b.csv", std::string(64, '0')},
                                        {"\xc3\xa9t\xc3\xa9.mat",
                                         "0123456789abcdef0123456789ABCDEF"
                                         "0123456789abcdef0123456789abcdef"}};
  FitOptionsRecord& o = p.options.emplace();
  o.global = "direct_l";
  o.global_search = "always";
  o.local = "bobyqa";
  o.global_max_evaluations = 0;
  o.local_max_evaluations = 2147483647;
  o.max_iterations = 1;
  o.multistart = 7;
  o.threads = 3;
  o.dispersion_starts = 5;
  o.good_fit_cost = 1.0 / 3.0;
  o.staged = false;
  o.initial_state = "estimate";
  o.integrator = IntegratorKind::cvode;
  o.seed = 18446744073709551615ull;  // the largest seed
  o.weights = ChannelWeights{0.0, 1e-300, 2.5, 0.2};
  o.map = std::vector<std::string>{"u=vir", "q=qm", "q_ref=qg"};
  o.fix = std::vector<std::string>{};
  o.other["new_option"] = R"({"nested":[1,2.5,"x"]})";
  p.other["note"] = R"("hand-written")";
  FitRecord& r = f.fit.emplace();
  r.cost = 0.125;
  r.initial_cost = 1.7976931348623157e308;
  r.evaluations = 0;
  r.seconds = 0.0;
  r.converged = false;
  r.termination = "max_iterations";
  r.warnings = std::vector<std::string>{"K and w0 are correlated (0.995)", ""};
  r.free_parameters = std::vector<Param>{Param::T, Param::K, Param::i_max};
  r.initial_states = std::vector<LogInitialState>{{"a\"b.csv", InitialState{-0.1, 1e-3}},
                                                  {"x.mat", InitialState{0.0, -2.5}}};
  r.correlation = std::vector<std::vector<double>>{
      {1.0, -0.99999999999999989, 0.0}, {-0.99999999999999989, 1.0, 1e-17}, {0.0, 1e-17, 1.0}};
  r.other["iterations"] = "120";
  return f;
}

TEST(GoodModelFile, RoundTripIsExact) {
  for (ControllerType type : {ControllerType::velocity_pi, ControllerType::position_p_velocity_pi,
                              ControllerType::cascade_p_pd}) {
    const ModelFile f = odd_values_file(type);
    const std::string text = format_model_file(f);
    const ModelFile g = parse_model_file(text, "rt.json");
    EXPECT_EQ(format_model_file(g), text) << "formatting is not stable";
    EXPECT_EQ(g.model.structure(), f.model.structure());
    for (int k = 0; k < kParamCount; ++k) {
      const Param p = static_cast<Param>(k);
      const bool used = p == Param::i_max || [&] {
        for (Param q : structure_parameters(f.model.structure()))
          if (q == p) return true;
        return false;
      }();
      if (!used) continue;
      EXPECT_EQ(g.model[p], f.model[p]) << parameter_name(p);
      EXPECT_EQ(std::signbit(g.model[p]), std::signbit(f.model[p])) << parameter_name(p);
      EXPECT_EQ(g.record(p).std, f.record(p).std) << parameter_name(p);
      EXPECT_EQ(g.record(p).ci95, f.record(p).ci95) << parameter_name(p);
      EXPECT_EQ(g.record(p).bounds, f.record(p).bounds) << parameter_name(p);
      EXPECT_EQ(g.record(p).fixed, f.record(p).fixed) << parameter_name(p);
    }
    ASSERT_TRUE(g.controller.has_value());
    EXPECT_EQ(g.controller->type, type);
    EXPECT_EQ(g.controller->Ts, f.controller->Ts);
    EXPECT_EQ(g.controller->kp, f.controller->kp);
    if (type != ControllerType::cascade_p_pd) {
      EXPECT_EQ(g.controller->ki, f.controller->ki);
    }
    if (type == ControllerType::position_p_velocity_pi) {
      EXPECT_EQ(g.controller->kpos, f.controller->kpos);
      EXPECT_EQ(g.controller->w_max, f.controller->w_max);
    }
    if (type == ControllerType::cascade_p_pd) {
      EXPECT_EQ(g.controller->kv, f.controller->kv);
    }
    EXPECT_EQ(g.controller->u_max, f.controller->u_max);
    EXPECT_EQ(g.controller->sensor.resolution, f.controller->sensor.resolution);
    EXPECT_EQ(g.controller->sensor.velocity, f.controller->sensor.velocity);
    EXPECT_EQ(g.controller->sensor.velocity_filter_hz, f.controller->sensor.velocity_filter_hz);
    EXPECT_EQ(g.units.u, "V");
    EXPECT_EQ(g.units.i, "A");
    EXPECT_EQ(g.units.w, "m/s");
    EXPECT_EQ(g.units.q, "m");
    ASSERT_TRUE(g.initial_state.has_value());
    EXPECT_EQ(g.initial_state->q, -0.1);
    EXPECT_EQ(g.initial_state->w, 1e-3);
    EXPECT_EQ(g.provenance, f.provenance);
    EXPECT_EQ(g.fit, f.fit);
  }
}

TEST(GoodModelFile, PartialTemplateWithFixedAndBounds) {
  const std::string text = R"({
    "structure": {"electronic": "second_order", "nonlinearity": "deadzone_hysteresis",
                  "mechanics": "first_order"},
    "parameters": {"K": 1.0, "w0": 700.0, "T": 0.5, "tau_z": 0.0},
    "fixed": ["tau_z", "K"],
    "bounds": {"w0": [100, 2000], "h": [0, 200], "T": [0.5, 0.5]}
  })";
  const ModelFile f = parse_model_file(text, "template.json", /*partial=*/true);
  EXPECT_TRUE(f.record(Param::K).given);
  EXPECT_TRUE(f.record(Param::w0).given);
  EXPECT_TRUE(f.record(Param::T).given);
  EXPECT_FALSE(f.record(Param::xi).given);
  EXPECT_FALSE(f.record(Param::h).given);
  EXPECT_FALSE(f.record(Param::d).given);
  EXPECT_TRUE(f.record(Param::tau_z).fixed);
  EXPECT_TRUE(f.record(Param::K).fixed);
  EXPECT_FALSE(f.record(Param::w0).fixed);
  ASSERT_TRUE(f.record(Param::w0).bounds.has_value());
  EXPECT_EQ((*f.record(Param::w0).bounds)[0], 100.0);
  EXPECT_EQ((*f.record(Param::w0).bounds)[1], 2000.0);
  ASSERT_TRUE(f.record(Param::h).bounds.has_value());
  ASSERT_TRUE(f.record(Param::T).bounds.has_value());  // lo == hi is allowed
  EXPECT_FALSE(f.record(Param::k).bounds.has_value());
  EXPECT_EQ(f.model.check(), "") << "the neutral defaults of missing parameters must be valid";
  // The same text is not a complete model file.
  try {
    (void)parse_model_file(text, "template.json", /*partial=*/false);
    FAIL() << "a partial template was accepted as a complete model file";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("template.json"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("missing"), std::string::npos) << e.what();
  }
  // A template survives a format/parse round trip with its fixed and bounds lists.
  const ModelFile g = parse_model_file(format_model_file(f), "again.json", true);
  EXPECT_TRUE(g.record(Param::tau_z).fixed);
  EXPECT_EQ(g.record(Param::w0).bounds, f.record(Param::w0).bounds);
}

TEST(GoodModelFile, EmptyTemplateOfAStructureIsAValidPartialFile) {
  const ModelFile f = parse_model_file(
      R"({"structure": {"electronic": "static", "nonlinearity": "coulomb_viscous",
                        "mechanics": "inertia"}})",
      "t.json", true);
  EXPECT_EQ(f.model.check(), "");
  for (Param p : structure_parameters(f.model.structure())) EXPECT_FALSE(f.record(p).given);
}

// ---- The provenance and fit records (typed; libaxis serialises them) ---------------------------

std::string bytes_of(const std::filesystem::path& rel) {
  return at::read_text(at::source_dir() / rel);
}

TEST(FitRecords, RoundTripOfEveryFieldEqualsTheOriginal) {
  const ModelFile f = odd_values_file(ControllerType::velocity_pi);
  const std::string text = format_model_file(f);
  const ModelFile g = parse_model_file(text, "rt.json");
  ASSERT_TRUE(g.provenance && g.fit);
  EXPECT_EQ(*g.provenance, *f.provenance);
  EXPECT_EQ(*g.fit, *f.fit);
  EXPECT_EQ(format_model_file(g), text);
  // The other keys are written as the JSON they hold, beside the typed fields.
  const json j = json::parse(text);
  EXPECT_EQ(j.at("provenance").at("note"), "hand-written");
  EXPECT_EQ(j.at("provenance").at("options").at("new_option").at("nested")[2], "x");
  EXPECT_EQ(j.at("provenance").at("options").at("seed").get<std::uint64_t>(),
            18446744073709551615ull);
  EXPECT_EQ(j.at("provenance").at("options").at("integrator"), "cvode");
  EXPECT_EQ(j.at("fit").at("iterations"), 120);
  EXPECT_EQ(j.at("fit").at("free_parameters"), json::array({"T", "K", "i_max"}));
}

TEST(FitRecords, NonFiniteCostsAndCorrelationsAreWrittenAsNullAndReadAsNaN) {
  ModelFile f = odd_values_file(ControllerType::velocity_pi);
  f.fit->cost = std::numeric_limits<double>::quiet_NaN();
  f.fit->initial_cost = std::numeric_limits<double>::infinity();
  (*f.fit->correlation)[0][1] = std::numeric_limits<double>::quiet_NaN();
  const std::string text = format_model_file(f);
  const json j = json::parse(text);
  EXPECT_TRUE(j.at("fit").at("cost").is_null());
  EXPECT_TRUE(j.at("fit").at("initial_cost").is_null());
  EXPECT_TRUE(j.at("fit").at("correlation")[0][1].is_null());
  const ModelFile g = parse_model_file(text, "nan.json");
  EXPECT_TRUE(std::isnan(*g.fit->cost));
  EXPECT_TRUE(std::isnan(*g.fit->initial_cost));
  EXPECT_TRUE(std::isnan((*g.fit->correlation)[0][1]));
  EXPECT_EQ((*g.fit->correlation)[1][2], 1e-17);
  EXPECT_EQ(format_model_file(g), text);
}

TEST(FitRecords, AFileWrittenByTodaysFitReadsIntoTheTypedFieldsAndWritesBackByteForByte) {
  // tests/axis/data/fitted_by_c5bf688.json: `axisid fit` of commit c5bf688 (before the records
  // were typed) on the theta4 logs with --initial-state zero --weight-q 0.2 --seed 7
  // --multistart 2 --threads 1 --local bobyqa --global-search never.
  const std::string bytes = bytes_of("tests/axis/data/fitted_by_c5bf688.json");
  const ModelFile f = parse_model_file(bytes, "fitted_by_c5bf688.json");
  ASSERT_TRUE(f.provenance && f.fit);
  const Provenance& p = *f.provenance;
  EXPECT_EQ(p.tool, "axisid");
  EXPECT_EQ(p.version, "0.1.0");
  ASSERT_TRUE(p.date);
  EXPECT_EQ(p.date->size(), 20u);
  ASSERT_TRUE(p.command);
  EXPECT_EQ(p.command->rfind("axisid fit --template datasets/templates/theta4.json", 0), 0u);
  ASSERT_TRUE(p.template_file);
  EXPECT_EQ(p.template_file->path, "datasets/templates/theta4.json");
  EXPECT_EQ(p.template_file->sha256,
            axisid::sha256_hex(bytes_of("datasets/templates/theta4.json")));
  ASSERT_TRUE(p.logs);
  ASSERT_EQ(p.logs->size(), 2u);
  EXPECT_EQ((*p.logs)[1].path, "datasets/theta4/estimation_velocity.csv");
  EXPECT_EQ((*p.logs)[1].sha256,
            axisid::sha256_hex(bytes_of("datasets/theta4/estimation_velocity.csv")));
  ASSERT_TRUE(p.options);
  const FitOptionsRecord& o = *p.options;
  EXPECT_EQ(o.global, "crs2");
  EXPECT_EQ(o.global_search, "never");
  EXPECT_EQ(o.local, "bobyqa");
  EXPECT_EQ(o.multistart, 2);
  EXPECT_EQ(o.threads, 1);
  EXPECT_EQ(o.max_iterations, 200);
  EXPECT_EQ(o.seed, 7u);
  EXPECT_EQ(o.initial_state, "zero");
  EXPECT_EQ(o.integrator, IntegratorKind::exact);
  EXPECT_EQ(o.staged, true);
  ASSERT_TRUE(o.weights);
  EXPECT_EQ(o.weights->q, 0.2);
  EXPECT_EQ(o.weights->u, 1.0);
  EXPECT_EQ(o.map, std::vector<std::string>{});
  EXPECT_TRUE(o.other.empty());
  EXPECT_TRUE(p.other.empty());
  const FitRecord& r = *f.fit;
  EXPECT_EQ(r.converged, true);
  ASSERT_TRUE(r.cost && r.initial_cost);
  EXPECT_GT(*r.initial_cost, *r.cost);
  EXPECT_GT(r.evaluations.value_or(0), 0);
  ASSERT_TRUE(r.free_parameters);
  EXPECT_EQ(r.free_parameters->size(), 8u);
  ASSERT_TRUE(r.correlation);
  ASSERT_EQ(r.correlation->size(), 8u);
  for (std::size_t a = 0; a < 8; ++a) EXPECT_EQ((*r.correlation)[a][a], 1.0);
  ASSERT_TRUE(r.initial_states);
  ASSERT_EQ(r.initial_states->size(), 2u);
  EXPECT_EQ((*r.initial_states)[0].log, "datasets/theta4/estimation_current.csv");
  EXPECT_TRUE(r.other.empty());
  EXPECT_EQ(format_model_file(f), bytes);
}

TEST(FitRecords, FilesOfTheFirstVersionReadWithTheLaterFieldsAbsent) {
  for (const char* axis : {"theta4", "theta5", "theta6"}) {
    const std::string rel = std::string("datasets/fitted/") + axis + ".json";
    const std::string bytes = bytes_of(rel);
    const ModelFile f = parse_model_file(bytes, rel);
    ASSERT_TRUE(f.provenance && f.fit) << rel;
    EXPECT_FALSE(f.provenance->command) << rel;
    ASSERT_TRUE(f.provenance->options) << rel;
    EXPECT_FALSE(f.provenance->options->global_search) << rel;
    EXPECT_FALSE(f.provenance->options->max_iterations) << rel;
    EXPECT_FALSE(f.provenance->options->threads) << rel;
    EXPECT_EQ(f.provenance->options->local, "bobyqa") << rel;
    EXPECT_EQ(f.provenance->options->seed, 42u) << rel;
    ASSERT_TRUE(f.provenance->logs) << rel;
    EXPECT_EQ(f.provenance->logs->size(), 2u) << rel;
    EXPECT_EQ(f.fit->termination, "success") << rel;  // NLopt's word, before the Termination enum
    EXPECT_FALSE(f.fit->initial_states) << rel;
    EXPECT_TRUE(f.fit->warnings && f.fit->warnings->empty()) << rel;
    EXPECT_EQ(format_model_file(f), bytes) << rel << " is not written back byte for byte";
  }
}

TEST(FitRecords, HandWrittenKeysAreKeptAndWrittenBack) {
  const ModelFile ref = load_model_file(at::source_dir() / "datasets/emps/idim_ls_reference.json");
  ASSERT_TRUE(ref.provenance);
  EXPECT_FALSE(ref.provenance->tool);
  EXPECT_EQ(ref.provenance->other.size(), 2u);
  EXPECT_EQ(json::parse(ref.provenance->other.at("note")),
            "parameter file only; the EMPS data are read from ../shared/datasets/emps/");
  EXPECT_TRUE(json::parse(format_model_file(ref)).at("provenance").contains("source"));
  EXPECT_FALSE(ref.fit);
  // The fuzz corpus's early shape: "tool" with the version in it, "inputs", "iterations".
  const ModelFile old = load_model_file(
      at::source_dir() / "tests/fuzz/corpus/model_file/asymmetric_position_loop.json");
  ASSERT_TRUE(old.provenance && old.fit);
  EXPECT_EQ(old.provenance->tool, "axisid 0.1.0");
  EXPECT_EQ(json::parse(old.provenance->other.at("inputs"))[0].at("sha256"), "ab12");
  EXPECT_EQ(old.fit->cost, 0.5);
  EXPECT_EQ(old.fit->other.at("iterations"), "120");
  EXPECT_FALSE(old.fit->free_parameters);
  // Empty records stay present and empty.
  json j = brief();
  j["provenance"] = json::object();
  j["fit"] = json::object();
  const ModelFile e = parse_model_file(j.dump(), "empty.json");
  ASSERT_TRUE(e.provenance && e.fit);
  EXPECT_EQ(*e.provenance, Provenance{});
  EXPECT_EQ(*e.fit, FitRecord{});
  const json back = json::parse(format_model_file(e));
  EXPECT_EQ(back.at("provenance"), json::object());
  EXPECT_EQ(back.at("fit"), json::object());
}

TEST(FitRecords, ATypedFieldIsWrittenFromItsFieldNotFromAnOtherKeyOfTheSameName) {
  ModelFile f = parse_model_file(kBriefExample, "b.json");
  Provenance& p = f.provenance.emplace();
  p.tool = "axisid";
  p.other["tool"] = R"("something else")";
  p.other["x"] = "[1,2]";
  const json j = json::parse(format_model_file(f));
  EXPECT_EQ(j.at("provenance").at("tool"), "axisid");
  EXPECT_EQ(j.at("provenance").at("x"), json::array({1, 2}));
  p.other["x"] = "not json";
  EXPECT_THROW(format_model_file(f), std::invalid_argument);
}

TEST(FitRecords, TheFixtureIsWhatTheFitDatasetsLookLike) {
  // Every key of a fit record written today is typed: none falls into `other`.
  const ModelFile f = parse_model_file(bytes_of("tests/axis/data/fitted_by_c5bf688.json"), "x");
  const json j = json::parse(bytes_of("tests/axis/data/fitted_by_c5bf688.json"));
  EXPECT_EQ(j.at("provenance").size(), 7u);  // tool version date command template logs options
  EXPECT_EQ(j.at("provenance").at("options").size(), 17u);
  EXPECT_EQ(j.at("fit").size(), 10u);
  EXPECT_TRUE(f.provenance->other.empty() && f.provenance->options->other.empty() &&
              f.fit->other.empty());
}

}  // namespace

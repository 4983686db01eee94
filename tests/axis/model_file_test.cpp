// Tests of libaxis/src/axis/model_file.cpp: the table of bad model files (each row a test case,
// each refused with axisid::InputError naming the file, the key and the problem), and the good
// cases (the paper's axis of docs/user-guide.md, "Model files and templates", exact round trips,
// partial fit templates, odd but valid text).
#include "axisid/axis/model_file.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <functional>
#include <limits>
#include <set>
#include <string>
#include <vector>

#include "axisid/axis/errors.hpp"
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
const char* const kBriefExample = R"({"structure": {"electronic": "second_order", "nonlinearity": "deadzone_hysteresis",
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
  f.provenance_json = R"({"files":[{"path":"a.csv","sha256":"00ff"}],"tool":"axisid 0.1"})";
  f.fit_json = R"({"cost":0.125})";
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
    EXPECT_EQ(json::parse(g.provenance_json), json::parse(f.provenance_json));
    EXPECT_EQ(json::parse(g.fit_json), json::parse(f.fit_json));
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

}  // namespace

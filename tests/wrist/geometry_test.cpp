#include "axisid/wrist/geometry.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include <filesystem>
#include <limits>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <vector>
#include "axisid/axis/errors.hpp"
#include "json_cases.hpp"
#include "test_support.hpp"

namespace axisid::wrist {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

const char* kGood = R"({"Lx0": 1, "Ly0": 2, "Lz0": 3, "Lx5": 30, "Lz6": 40, "Lyca": 12,
  "Lzca": 75, "Lztool": 20, "alpha": 25, "limits": {"theta5": [-45, 30]}})";

std::string message_of(const std::string& text) {
  try {
    parse_geometry(text, "G.json");
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(WristGeometry, DefaultIsATwentyDegreeContraAngleWithDocumentedLimits) {
  const WristGeometry g;
  EXPECT_NEAR(g.alpha(), 20 * kDeg, 1e-15);
  EXPECT_NEAR(g.sin_alpha(), std::sin(20 * kDeg), 1e-15);
  EXPECT_DOUBLE_EQ(g.Lzca(), 75.0);
  EXPECT_NEAR(g.limits().theta4.upper, 120 * kDeg, 1e-15);
  EXPECT_NEAR(g.limits().theta5.lower, -60 * kDeg, 1e-15);
}

TEST(WristGeometry, FileIsReadInMillimetresAndDegreesAndMissingLimitsKeepDefaults) {
  const WristGeometry g = parse_geometry(kGood, "G.json");
  EXPECT_DOUBLE_EQ(g.Ly0(), 2.0);
  EXPECT_NEAR(g.alpha(), 25 * kDeg, 1e-15);
  EXPECT_NEAR(g.limits().theta5.lower, -45 * kDeg, 1e-15);
  EXPECT_NEAR(g.limits().theta5.upper, 30 * kDeg, 1e-15);
  EXPECT_NEAR(g.limits().theta4.upper, 120 * kDeg, 1e-15);
}

TEST(WristGeometry, WrittenFileParsesBackToTheSameGeometry) {
  const WristGeometry g = parse_geometry(kGood, "G.json");
  const WristGeometry h = parse_geometry(geometry_to_json(g), "round trip");
  EXPECT_DOUBLE_EQ(h.Lzca(), g.Lzca());
  EXPECT_NEAR(h.alpha(), g.alpha(), 1e-15);
  EXPECT_NEAR(h.limits().theta5.upper, g.limits().theta5.upper, 1e-15);
}

TEST(WristGeometry, MissingLengthIsRefusedNamingTheFileAndTheKey) {
  const std::string m = message_of(R"({"Lx0": 1, "Ly0": 2, "Lz0": 3, "Lx5": 30, "Lz6": 40,
    "Lyca": 12, "Lztool": 20, "alpha": 20})");
  EXPECT_NE(m.find("G.json"), std::string::npos) << m;
  EXPECT_NE(m.find("'Lzca'"), std::string::npos) << m;
  EXPECT_NE(m.find("missing"), std::string::npos) << m;
}

TEST(WristGeometry, MisspelledKeyIsRefusedAndTheValidKeysListed) {
  std::string text = kGood;
  text.replace(text.find("\"Lx0\""), 5, "\"Lx_0\"");
  const std::string m = message_of(text);
  EXPECT_NE(m.find("'Lx_0'"), std::string::npos) << m;
  EXPECT_NE(m.find("valid: Lx0"), std::string::npos) << m;
}

TEST(WristGeometry, NonNumericLengthIsRefusedNamingTheKey) {
  std::string text = kGood;
  text.replace(text.find("75"), 2, "\"75\"");
  const std::string m = message_of(text);
  EXPECT_NE(m.find("'Lzca'"), std::string::npos) << m;
  EXPECT_NE(m.find("must be a number"), std::string::npos) << m;
}

TEST(WristGeometry, ContraAngleOutsideZeroToNinetyDegreesIsRefused) {
  std::string text = kGood;
  text.replace(text.find("\"alpha\": 25"), 11, "\"alpha\": 90");
  EXPECT_NE(message_of(text).find("'alpha'"), std::string::npos);
  text.replace(text.find("\"alpha\": 90"), 11, "\"alpha\": -5");
  EXPECT_NE(message_of(text).find("'alpha'"), std::string::npos);
}

TEST(WristGeometry, ReversedOrOversizedLimitsAreRefusedNamingTheJoint) {
  std::string text = kGood;
  text.replace(text.find("[-45, 30]"), 9, "[30, -45]");
  EXPECT_NE(message_of(text).find("'limits.theta5'"), std::string::npos);
  text.replace(text.find("[30, -45]"), 9, "[-190, 0]");
  EXPECT_NE(message_of(text).find("'limits.theta5'"), std::string::npos);
  text.replace(text.find("theta5"), 6, "theta7");
  EXPECT_NE(message_of(text).find("unknown joint"), std::string::npos);
}

TEST(WristGeometry, NegativeDrillLengthAndInvalidJsonAreRefused) {
  std::string text = kGood;
  text.replace(text.find("\"Lztool\": 20"), 12, "\"Lztool\": -1");
  EXPECT_NE(message_of(text).find("'Lztool'"), std::string::npos);
  EXPECT_NE(message_of("{\"Lx0\": ").find("not valid JSON"), std::string::npos);
  EXPECT_NE(message_of("[1, 2]").find("JSON object"), std::string::npos);
}

TEST(WristGeometry, MissingFileIsRefusedNamingIt) {
  try {
    load_geometry("/nonexistent/wrist.json");
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/wrist.json"), std::string::npos);
  }
}

TEST(WristGeometry, ConstructorRefusesInvalidDimensionsWithTheFieldName) {
  WristDimensions d;
  d.Lx5 = std::nan("");
  EXPECT_THROW(WristGeometry{d}, std::invalid_argument);
  d = {};
  d.limits.theta4 = {1.0, 0.5};
  try {
    WristGeometry{d};
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("theta4"), std::string::npos);
  }
}

TEST(WristGeometry, WrapAngleMapsIntoMinusPiExclusiveToPiInclusive) {
  EXPECT_DOUBLE_EQ(wrap_angle(std::numbers::pi), std::numbers::pi);
  EXPECT_DOUBLE_EQ(wrap_angle(-std::numbers::pi), std::numbers::pi);
  EXPECT_NEAR(wrap_angle(3 * std::numbers::pi / 2), -std::numbers::pi / 2, 1e-15);
  EXPECT_NEAR(wrap_angle(-7.0), -7.0 + 2 * std::numbers::pi, 1e-15);
}

}  // namespace
}  // namespace axisid::wrist

// ==== Tests of the geometry file reader (libaxis/src/wrist/geometry.cpp, parse_geometry; format:
// docs/wrist.md; docs/reliability.md, "How it is tested"): the table of bad geometry files
// geometry_test.cpp does not cover (each row a test case, each refused with axisid::InputError
// naming the file, the key or line/column, and the problem), and good cases (BOM, CRLF, any key
// order, integers, the bundled geometry, exact round trips of extreme but valid values through
// geometry_to_json).
// (was tests/wrist/geometry_file_test.cpp; its cases and helpers in namespace geometry_file_cases)
namespace geometry_file_cases {

namespace {

using axisid::InputError;
using namespace axisid::wrist;
using nlohmann::json;
namespace at = axisid::testing;
namespace fs = std::filesystem;

constexpr double kDeg = std::numbers::pi / 180.0;
const char* const kSource = "wrist/bad_geometry.json";
const char* const kLengths[] = {"Lx0", "Ly0", "Lz0", "Lx5", "Lz6", "Lyca", "Lzca", "Lztool"};

/// A geometry with every key of the format.
json full() {
  return json::parse(R"({"description": "bench wrist", "Lx0": 41.5, "Ly0": -0.2, "Lz0": 59.8,
    "Lx5": 30.1, "Lz6": 39.9, "Lyca": 12.05, "Lzca": 74.9, "Lztool": 20, "alpha": 19.5,
    "limits": {"theta4": [-120, 120], "theta5": [-45, 45.5], "theta6": [-180, 180]}})");
}

using axisid::testing::json_cases::BadCase;
using axisid::testing::json_cases::with;
using axisid::testing::json_cases::with_raw;
using axisid::testing::json_cases::without;

BadCase raw_number(const std::string& name, const std::string& path, const std::string& lit) {
  const std::string text = with_raw(full(), path, lit);
  return {name,
          text,
          "line 1, column " + std::to_string(text.find(lit) + 1),
          {lit.substr(0, 40), "out of range", "finite number"}};
}

/// {"a": {"a": ... 1 ...}} nested `depth` levels deep.
std::string nested_objects(int depth) {
  std::string text;
  for (int k = 0; k < depth; ++k) text += "{\"a\": ";
  return text + "1" + std::string(static_cast<std::size_t>(depth), '}');
}

std::vector<BadCase> bad_cases() {
  // clang-format off
  std::vector<BadCase> c = {
      // --- not JSON at all
      {"empty", "", "", {"empty file", "not valid JSON"}},
      {"whitespace_only", "\r\n  \n", "", {"empty file"}},
      {"bom_only", "\xEF\xBB\xBF\n", "", {"empty file"}},
      {"syntax_error_line_column", "{\n  \"Lx0\": 40,\n  \"Ly0\" 0\n}", "line 3, column 9",
       {"not valid JSON"}},
      {"syntax_error_after_bom", "\xEF\xBB\xBF{\"Lx0\": ]}", "line 1, column 9",
       {"not valid JSON"}},
      {"truncated", full().dump(2).substr(0, 100), "line", {"not valid JSON"}},
      {"trailing_comma", R"({"Lx0": 40,})", "line 1", {"not valid JSON"}},
      {"comment", "{\"Lx0\": 40 /* mm */}", "line 1", {"not valid JSON"}},
      {"binary_png", std::string("\x89PNG\r\n\x1a\n\0\0\0\rIHDR", 16), "line 1",
       {"not valid JSON"}},
      {"binary_zeros", std::string(8, '\0'), "line 1", {"not valid JSON"}},
      {"nan_literal", with_raw(full(), "/alpha", "NaN"), "line 1", {"not valid JSON"}},
      {"infinity_literal", with_raw(full(), "/Lzca", "Infinity"), "line 1", {"not valid JSON"}},
      {"minus_infinity_in_limits", with_raw(full(), "/limits/theta6/0", "-Infinity"), "line 1",
       {"not valid JSON"}},
      {"invalid_utf8_in_description", "{\"description\": \"\xc3\x28\"}", "line 1",
       {"not valid JSON"}},
      {"two_documents", full().dump() + "\n" + full().dump(), "line 2, column 1",
       {"not valid JSON"}},
      {"deeply_nested", with_raw(full(), "/description",
                                 std::string(100000, '[') + std::string(100000, ']')),
       "key 'description", {"nested deeper than 64 levels"}},
      {"deeply_nested_objects", nested_objects(20000), "key 'a.a.a.a",
       {"nested deeper than 64 levels"}},
      {"duplicate_length", with_raw(full(), "/Lzca", "74.9, \"Lzca\": 7490"), "key 'Lzca'",
       {"duplicate key"}},
      {"duplicate_alpha", with_raw(full(), "/alpha", "19.5, \"alpha\": 89"), "key 'alpha'",
       {"duplicate key"}},
      {"duplicate_joint_limits",
       with_raw(full(), "/limits/theta5", "[-45, 45], \"theta5\": [-180, 180]"),
       "key 'limits.theta5'", {"duplicate key"}},
      // --- numbers beyond a double
      raw_number("alpha_minus_1e400", "/alpha", "-1e400"),
      raw_number("limit_1e309", "/limits/theta4/1", "1e309"),
      raw_number("length_400_digits", "/Lzca", "1" + std::string(400, '0')),
      // --- wrong types
      {"top_level_string", "\"wrist\"", "", {"must be a JSON object", "\"wrist\""}},
      {"top_level_null", "null", "", {"must be a JSON object", "null"}},
      {"top_level_number", "20", "", {"must be a JSON object", "20"}},
      {"alpha_string", with(full(), "/alpha", "20 deg"), "key 'alpha'",
       {"must be a number", "\"20 deg\""}},
      {"alpha_bool", with(full(), "/alpha", true), "key 'alpha'", {"must be a number", "true"}},
      {"alpha_null", with(full(), "/alpha", nullptr), "key 'alpha'", {"must be a number", "null"}},
      {"alpha_array", with(full(), "/alpha", json::array({20})), "key 'alpha'",
       {"must be a number", "an array"}},
      {"description_number", with(full(), "/description", 2024), "key 'description'",
       {"must be a string", "2024"}},
      {"description_object", with(full(), "/description", json{{"by", "me"}}),
       "key 'description'", {"must be a string", "an object"}},
      {"limits_array", with(full(), "/limits", json::array({-120, 120})), "key 'limits'",
       {"must be an object", "an array"}},
      {"limits_null", with(full(), "/limits", nullptr), "key 'limits'",
       {"must be an object", "null"}},
      {"joint_limits_number", with(full(), "/limits/theta4", 120), "key 'limits.theta4'",
       {"[lower, upper] in degrees", "120"}},
      {"joint_limits_three", with(full(), "/limits/theta4", json::array({-1, 0, 1})),
       "key 'limits.theta4'", {"[lower, upper] in degrees", "an array"}},
      {"joint_limits_one", with(full(), "/limits/theta6", json::array({180})),
       "key 'limits.theta6'", {"[lower, upper] in degrees"}},
      {"joint_limits_object", with(full(), "/limits/theta5", json{{"lower", -45}}),
       "key 'limits.theta5'", {"[lower, upper] in degrees", "an object"}},
      {"joint_limit_string", with(full(), "/limits/theta5/0", "-45"), "key 'limits.theta5[0]'",
       {"must be a number", "\"-45\""}},
      {"joint_limit_null", with(full(), "/limits/theta6/1", nullptr), "key 'limits.theta6[1]'",
       {"must be a number", "null"}},
      {"long_string_is_cut", with(full(), "/Lx0", std::string(3000, 'm')), "key 'Lx0'",
       {"must be a number", "\"" + std::string(40, 'm') + "\"..."}},
      // --- unknown names
      {"unknown_length", with(full(), "/Lx6", 10), "key 'Lx6'",
       {"unknown key", "Lx0, Ly0, Lz0, Lx5, Lz6, Lyca, Lzca, Lztool, alpha, limits, description"}},
      {"key_wrong_case", with(full(), "/lzca", 75), "key 'lzca'", {"unknown key", "Lzca"}},
      {"unit_in_key", with(full(), "/alpha_deg", 20), "key 'alpha_deg'", {"unknown key"}},
      {"joint_wrong_case", with(full(), "/limits/Theta4", json::array({-1, 1})),
       "key 'limits.Theta4'", {"unknown joint", "theta4, theta5, theta6"}},
      {"joint_limits_for_theta1", with(full(), "/limits/theta1", json::array({-1, 1})),
       "key 'limits.theta1'", {"unknown joint"}},
      {"unknown_joint_with_line_break", with(full(), "/limits/theta\n7", json::array({0, 1})),
       "key 'limits.theta\\n7'", {"unknown joint"}},
      {"very_long_unknown_key", with(full(), "/" + std::string(5000, 'L'), 1),
       "key '" + std::string(60, 'L') + "...'", {"unknown key"}},
      // --- missing keys
      {"empty_object", "{}", "key 'Lx0'", {"missing (mm)"}},
      {"missing_alpha", without(full(), "/alpha"), "key 'alpha'",
       {"missing (contra angle, deg)"}},
      // --- out-of-range values
      {"alpha_zero", with(full(), "/alpha", 0), "key 'alpha'", {"(0, 90) deg", "got 0"}},
      {"alpha_180", with(full(), "/alpha", 180), "key 'alpha'", {"(0, 90) deg", "got 180"}},
      {"alpha_tiny_negative", with(full(), "/alpha", -1e-300), "key 'alpha'", {"(0, 90) deg"}},
      {"drill_length_slightly_negative", with(full(), "/Lztool", -0.001), "key 'Lztool'",
       {">= 0 mm"}},
      {"joint_limits_equal", with(full(), "/limits/theta6", json::array({10, 10})),
       "key 'limits.theta6'", {"-180 <= lower < upper <= 180", "got [10, 10]"}},
      {"joint_limit_beyond_180", with(full(), "/limits/theta4/1", 180.5), "key 'limits.theta4'",
       {"-180 <= lower < upper <= 180", "180.5"}},
      {"joint_limit_huge", with(full(), "/limits/theta5/0", -1e300), "key 'limits.theta5'",
       {"-180 <= lower < upper <= 180"}},
  };
  for (const char* k : kLengths) {
    const std::string key = k, ptr = "/" + key;
    c.push_back({"missing_" + key, without(full(), ptr), "key '" + key + "'", {"missing (mm)"}});
    c.push_back({key + "_string", with(full(), ptr, "40"), "key '" + key + "'",
                 {"must be a number, got \"40\""}});
    c.push_back({key + "_bool", with(full(), ptr, false), "key '" + key + "'",
                 {"must be a number, got false"}});
    c.push_back({key + "_null", with(full(), ptr, nullptr), "key '" + key + "'",
                 {"must be a number, got null"}});
    c.push_back({key + "_object", with(full(), ptr, json{{"mm", 40}}), "key '" + key + "'",
                 {"must be a number, got an object"}});
    c.push_back({key + "_beyond_10_m", with(full(), ptr, 10000.5), "key '" + key + "'",
                 {"out of range", "[-10000, 10000] mm", "10000.5"}});
    if (key != "Lztool") {
      c.push_back({key + "_below_minus_10_m", with(full(), ptr, -1e300), "key '" + key + "'",
                   {"out of range", "[-10000, 10000] mm"}});
    }
    c.push_back(raw_number(key + "_1e400", ptr, "1e400"));
  }
  for (const char* j : {"theta4", "theta5", "theta6"}) {
    const std::string joint = j, ptr = "/limits/" + joint;
    c.push_back({joint + "_limits_reversed", with(full(), ptr, json::array({30, -30})),
                 "key 'limits." + joint + "'", {"lower < upper", "got [30, -30]"}});
    c.push_back({joint + "_lower_below_minus_180", with(full(), ptr, json::array({-181, 0})),
                 "key 'limits." + joint + "'", {"-180 <= lower", "got [-181, 0]"}});
    c.push_back({joint + "_limits_empty_array", with(full(), ptr, json::array()),
                 "key 'limits." + joint + "'", {"[lower, upper] in degrees"}});
  }
  // clang-format on
  return c;
}

std::vector<BadCase> table() { return bad_cases(); }

class BadGeometryFile : public ::testing::TestWithParam<BadCase> {};

TEST_P(BadGeometryFile, RefusedWithFileKeyAndProblem) {
  axisid::testing::json_cases::expect_refused(
      GetParam(), kSource, "geometry file", [](const std::string& text, const std::string& source) {
        (void)parse_geometry(text, source);
      });
}

INSTANTIATE_TEST_SUITE_P(Table, BadGeometryFile, ::testing::ValuesIn(table()),
                         [](const ::testing::TestParamInfo<BadCase>& info) {
                           return info.param.name;
                         });

TEST(BadGeometryFileTable, EveryCaseHasAUniqueNameAndAnExpectation) {
  axisid::testing::json_cases::expect_well_formed(table(), 100);
}

TEST(BadGeometryFileTable, TheBaseOfEveryCaseIsAccepted) {
  EXPECT_NO_THROW((void)parse_geometry(full().dump(), "full.json"));
}

// ------------------------------------------------------------------------------ good files

void expect_same(const WristDimensions& a, const WristDimensions& b) {
  EXPECT_EQ(a.Lx0, b.Lx0);
  EXPECT_EQ(a.Ly0, b.Ly0);
  EXPECT_EQ(a.Lz0, b.Lz0);
  EXPECT_EQ(a.Lx5, b.Lx5);
  EXPECT_EQ(a.Lz6, b.Lz6);
  EXPECT_EQ(a.Lyca, b.Lyca);
  EXPECT_EQ(a.Lzca, b.Lzca);
  EXPECT_EQ(a.Lztool, b.Lztool);
  EXPECT_EQ(a.alpha, b.alpha);
  for (const auto& [r, s] : {std::pair{&a.limits.theta4, &b.limits.theta4},
                             std::pair{&a.limits.theta5, &b.limits.theta5},
                             std::pair{&a.limits.theta6, &b.limits.theta6}}) {
    EXPECT_EQ(r->lower, s->lower);
    EXPECT_EQ(r->upper, s->upper);
  }
}

/// `j` written with its keys in reverse order (nlohmann sorts them otherwise).
std::string reversed_keys(const json& j) {
  if (!j.is_object()) return j.dump();
  std::vector<std::string> parts;
  for (auto it = j.begin(); it != j.end(); ++it) {
    parts.push_back(json(it.key()).dump() + ": " + reversed_keys(it.value()));
  }
  std::string out = "{";
  for (auto it = parts.rbegin(); it != parts.rend(); ++it) {
    out += (it == parts.rbegin() ? "" : ",\n ") + *it;
  }
  return out + "}";
}

TEST(GoodGeometryFile, EveryKeyIsReadInMillimetresAndDegrees) {
  const WristGeometry g = parse_geometry(full().dump(2), "full.json");
  EXPECT_EQ(g.Lx0(), 41.5);
  EXPECT_EQ(g.Ly0(), -0.2);
  EXPECT_EQ(g.Lzca(), 74.9);
  EXPECT_EQ(g.Lztool(), 20.0);
  EXPECT_EQ(g.alpha(), 19.5 * kDeg);
  EXPECT_EQ(g.limits().theta5.upper, 45.5 * kDeg);
  EXPECT_EQ(g.limits().theta6.lower, -std::numbers::pi);
}

TEST(GoodGeometryFile, BomCrlfAnyKeyOrderAndIntegersReadTheSameGeometry) {
  const WristDimensions ref = parse_geometry(full().dump(), "full.json").dimensions();
  std::string crlf;
  for (char c : full().dump(2)) {
    if (c == '\n') crlf += '\r';
    crlf += c;
  }
  const std::string reversed = reversed_keys(full());
  ASSERT_LT(reversed.find("\"limits\""), reversed.find("\"Lx0\""));  // really reversed
  json integers = full();
  integers["Lztool"] = 20.0;  // full() writes 20: the same value either way
  integers["limits"]["theta4"] = {-120.0, 120.0};
  for (const std::string& text : {"\xEF\xBB\xBF" + full().dump(), crlf, "\xEF\xBB\xBF" + crlf,
                                  reversed, "\n\t" + reversed + "\r\n", integers.dump()}) {
    SCOPED_TRACE(text.substr(0, 60));
    expect_same(parse_geometry(text, "odd.json").dimensions(), ref);
  }
}

TEST(GoodGeometryFile, DescriptionAndLimitsAreOptional) {
  const WristGeometry g =
      parse_geometry(without(json::parse(without(full(), "/limits")), "/description"), "x.json");
  const WristDimensions d;  // default limits
  EXPECT_EQ(g.limits().theta4.upper, d.limits.theta4.upper);
  EXPECT_EQ(g.limits().theta5.lower, d.limits.theta5.lower);
  const WristGeometry h = parse_geometry(with(full(), "/limits", json::object()), "y.json");
  EXPECT_EQ(h.limits().theta6.upper, d.limits.theta6.upper);
}

TEST(GoodGeometryFile, ExtremeButValidValuesRoundTripExactly) {
  json f = full();
  f["Lx0"] = 10000;
  f["Ly0"] = -10000;
  f["Lz0"] = 4.9406564584124654e-324;  // smallest subnormal
  f["Lx5"] = -0.0;
  f["Lz6"] = 1.0 / 3.0;
  f["Lztool"] = 0;
  f["alpha"] = 89.99999999999999;
  f["limits"] = {{"theta4", {-180, 180}}, {"theta5", {-1e-300, 1e-300}}, {"theta6", {179, 180}}};
  std::string text = with_raw(f, "/Lyca", "1e-400");  // underflow: 0
  const WristGeometry g = parse_geometry(text, "extreme.json");
  EXPECT_EQ(g.Lyca(), 0.0);
  EXPECT_EQ(g.Lz0(), 4.9406564584124654e-324);
  EXPECT_LT(g.alpha(), std::numbers::pi / 2);
  const std::string once = geometry_to_json(g);
  const WristGeometry back = parse_geometry(once, "once.json");
  EXPECT_EQ(back.Lx0(), 10000.0);
  EXPECT_EQ(back.Lz6(), 1.0 / 3.0);
  EXPECT_NEAR(back.alpha(), g.alpha(), 1e-15);
  EXPECT_NEAR(back.limits().theta5.lower, g.limits().theta5.lower, 1e-300);
  EXPECT_EQ(back.limits().theta4.lower, -std::numbers::pi);
  EXPECT_EQ(back.limits().theta4.upper, std::numbers::pi);
  EXPECT_EQ(geometry_to_json(back), geometry_to_json(parse_geometry(geometry_to_json(back), "t")))
      << "the second round trip is not exact";
}

TEST(GoodGeometryFile, BundledGeometryLoadsAndIsTheDefaultWrist) {
  const fs::path p = at::source_dir() / "datasets" / "wrist" / "default_geometry.json";
  const WristGeometry g = load_geometry(p);
  expect_same(g.dimensions(), WristGeometry{}.dimensions());
}

TEST(LoadGeometryFile, BadFileNamesItsPathAndTheKey) {
  const auto dir = at::temp_dir("geometry-load");
  at::write_text(dir / "g.json", with(full(), "/Lzca", "far"));
  try {
    (void)load_geometry(dir / "g.json");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(e.source(), (dir / "g.json").string());
    EXPECT_EQ(e.location(), "key 'Lzca'");
    EXPECT_EQ(e.problem(), "must be a number, got \"far\"");  // the example of docs/wrist.md
  }
  try {
    (void)load_geometry(dir);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("folder"), std::string::npos) << e.what();
  }
  fs::remove_all(dir);
}

}  // namespace

}  // namespace geometry_file_cases

#include "axisid/wrist/geometry.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "axisid/axis/errors.hpp"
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

// The signals `axisid generate` (ident::generate_log) promises, docs/datasets.md: step levels and
// times, current steps, PRBS switching, the chirp's frequency range, encoder resolution, the
// velocity estimate, noise level and seed, and the refusals.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <set>
#include <string>
#include <vector>

#include "axisid/axis/model_file.hpp"
#include "axisid/ident/synthetic.hpp"
#include "test_support.hpp"

namespace {

using namespace axisid;
using axis::Param;

axis::ModelFile theta4() {
  return axis::load_model_file(axisid::testing::source_dir() / "datasets/models/theta4.json");
}

// theta4's axis in another controller, or none ("" leaves the controller out).
axis::ModelFile theta4_with(const std::string& controller) {
  return axis::parse_model_file(
      std::string(R"({"structure": {"electronic": "second_order",
        "nonlinearity": "deadzone_hysteresis", "mechanics": "first_order"},
        "parameters": {"K": 0.9955, "w0": 730.97, "xi": 0.4258, "tau_z": 0, "h": 75, "d": 115,
                       "k": 0.5969, "T": 0.539},)") +
          (controller.empty() ? "" : "\"controller\": " + controller + ",") +
          R"("units": {"u": "mA", "i": "mA", "w": "rad/s", "q": "rad"}})",
      "<test>");
}

std::string meta(const ident::Experiment& e, const char* key) {
  const std::string* v = e.find_metadata(key);
  return v ? *v : "<absent>";
}

ident::GenerateOptions kind(ident::Excitation k, double duration) {
  ident::GenerateOptions g;
  g.kind = k;
  g.duration = duration;
  return g;
}

constexpr double kPattern[] = {1.0, 0.0, -1.0, 0.0, 0.5, -0.5, 0.0, 0.25, -1.0, 0.0};

TEST(Generate, VelocityStepsFollowTheFig8PatternAtTheDocumentedDefaults) {
  const auto m = theta4();
  const auto e = ident::generate_log(m, kind(ident::Excitation::velocity_steps, 12.0));
  EXPECT_EQ(e.Ts(), m.controller->Ts);
  ASSERT_EQ(e.size(), 12001);
  EXPECT_EQ(e.channel_names(), (std::vector<std::string>{"w_ref", "u", "i", "w", "q"}));
  // Default amplitude: 40 % of the velocity the command limit allows, 0.4 K k u_max.
  const double A = 0.4 * m.model[Param::K] * m.model[Param::k] * m.controller->u_max;
  const auto& r = e.channel("w_ref");
  for (Eigen::Index k = 0; k < e.size(); ++k) {
    const auto step = static_cast<int>(std::floor(e.t()(k) + 1e-12));  // 1 s steps
    ASSERT_DOUBLE_EQ(r(k), kPattern[step % 10] * A) << "t = " << e.t()(k);
  }
  // Explicit amplitude and step period.
  auto g = kind(ident::Excitation::velocity_steps, 3.0);
  g.amplitude = 100.0;
  g.step_period = 0.25;
  const auto f = ident::generate_log(m, g);
  for (Eigen::Index k = 0; k < f.size(); ++k) {
    const auto step = static_cast<int>(std::floor(f.t()(k) / 0.25 + 1e-12));
    ASSERT_DOUBLE_EQ(f.channel("w_ref")(k), kPattern[step % 10] * 100.0) << k;
  }
}

TEST(Generate, PositionLoopsGetTheIntegralOfThePatternAsRamps) {
  const auto m = theta4_with(R"({"type": "position_p_velocity_pi", "Ts": 0.001, "kpos": 20,
                                 "kp": 2, "ki": 20, "u_max": 1500})");
  auto g = kind(ident::Excitation::velocity_steps, 4.0);
  g.amplitude = 2.0;  // q units per step period
  const auto e = ident::generate_log(m, g);
  ASSERT_TRUE(e.has("q_ref"));
  EXPECT_FALSE(e.has("w_ref"));
  const auto& q = e.channel("q_ref");
  EXPECT_EQ(q(0), 0.0);
  for (Eigen::Index k = 1; k < e.size(); ++k) {
    const auto step = static_cast<int>(std::floor(e.t()(k - 1) + 1e-12));
    ASSERT_NEAR((q(k) - q(k - 1)) / e.Ts(), kPattern[step % 10] * 2.0, 1e-9) << k;
  }
}

TEST(Generate, CurrentStepsAlternateSignWithRestsAndHeightsOfFortyToAHundredPercent) {
  const auto m = theta4();
  const auto e = ident::generate_log(m, kind(ident::Excitation::current_steps, 0.3));
  EXPECT_NEAR(e.Ts(), 1e-4, 1e-15);  // 10 kHz by default
  ASSERT_EQ(e.size(), 3001);
  EXPECT_FALSE(e.has("w_ref"));
  EXPECT_EQ(meta(e, "controller"), "none");
  const auto& u = e.channel("u");
  const double A = 500.0;  // default amplitude of current steps
  int positive = 0, negative = 0;
  for (int p = 0; p < 15; ++p) {  // 20 ms periods
    const Eigen::Index k0 = p * 200, k1 = std::min<Eigen::Index>(k0 + 200, e.size());
    const double level = u(k0 + 1);
    for (Eigen::Index k = k0; k < k1; ++k) ASSERT_EQ(u(k), level) << "period " << p << " k " << k;
    if (p % 2 == 0) {
      EXPECT_EQ(level, 0.0) << p;
    } else {
      const double sign = ((p / 2) % 2 == 0) ? 1.0 : -1.0;
      EXPECT_GE(sign * level, 0.4 * A) << p;
      EXPECT_LE(sign * level, A) << p;
      (sign > 0 ? positive : negative)++;
    }
  }
  EXPECT_EQ(positive, 4);
  EXPECT_EQ(negative, 3);
}

TEST(Generate, PrbsSwitchesBetweenTwoLevelsOnlyAtHoldBoundaries) {
  const auto m = theta4();
  auto g = kind(ident::Excitation::prbs, 8.0);
  g.amplitude = 50.0;
  const auto e = ident::generate_log(m, g);
  const auto& r = e.channel("w_ref");
  int switches = 0;
  std::set<double> levels;
  for (Eigen::Index k = 0; k < e.size(); ++k) {
    levels.insert(r(k));
    if (k > 0 && r(k) != r(k - 1)) {
      ++switches;
      const double holds = e.t()(k) / 0.25;  // default hold 0.25 s
      ASSERT_NEAR(holds, std::round(holds), 1e-9) << "switch at t = " << e.t()(k);
    }
  }
  EXPECT_EQ(levels, (std::set<double>{-50.0, 50.0}));
  EXPECT_GE(switches, 8);  // 32 holds of a fair coin
  EXPECT_LE(switches, 31);
  // Without a controller the PRBS drives u open loop.
  const auto open = ident::generate_log(theta4_with(""), g);
  EXPECT_FALSE(open.has("w_ref"));
  std::set<double> u_levels(open.channel("u").begin(), open.channel("u").end());
  EXPECT_EQ(u_levels, (std::set<double>{-50.0, 50.0}));
}

TEST(Generate, ChirpSweepsFromF0ToF1OverTheDuration) {
  const auto m = theta4();
  auto g = kind(ident::Excitation::chirp, 8.0);
  g.amplitude = 80.0;
  g.chirp_f0 = 0.2;
  g.chirp_f1 = 4.0;
  const auto e = ident::generate_log(m, g);
  const auto& r = e.channel("w_ref");
  const auto& t = e.t();
  for (Eigen::Index k = 0; k < e.size(); ++k) {
    const double phase = 2 * std::numbers::pi * (0.2 * t(k) + (4.0 - 0.2) * t(k) * t(k) / 16.0);
    ASSERT_NEAR(r(k), 80.0 * std::sin(phase), 1e-9) << k;
  }
  // The instantaneous frequency from zero crossings: f0 at the start, f1 at the end.
  std::vector<double> crossings;
  for (Eigen::Index k = 1; k < e.size(); ++k) {
    if ((r(k - 1) < 0) != (r(k) < 0)) {
      crossings.push_back(t(k - 1) + r(k - 1) / (r(k - 1) - r(k)) * e.Ts());
    }
  }
  ASSERT_GE(crossings.size(), 10u);
  // Each half period between zero crossings is that of f0 + (f1 - f0) t / D at its middle,
  // from about f0 (the first crossings, around 1 s) to f1 at the end.
  for (std::size_t c = 1; c < crossings.size(); ++c) {
    const double f = 0.5 / (crossings[c] - crossings[c - 1]);
    const double t_mid = 0.5 * (crossings[c] + crossings[c - 1]);
    ASSERT_NEAR(f, 0.2 + 3.8 * t_mid / 8.0, 0.02 * f) << "t = " << t_mid;
  }
  EXPECT_LT(0.5 / (crossings[1] - crossings[0]), 1.0);
  EXPECT_NEAR(0.5 / (crossings.back() - crossings[crossings.size() - 2]), 4.0, 0.1);
}

TEST(Generate, PositionIsTheEncoderReadingAndVelocityItsDifferenceEstimate) {
  const auto m = theta4();  // 200 000 counts/rev, difference estimate
  const auto e = ident::generate_log(m, kind(ident::Excitation::velocity_steps, 3.0));
  const double r = 2 * std::numbers::pi / 200000;
  const auto& q = e.channel("q");
  const auto& w = e.channel("w");
  EXPECT_GT(q.maxCoeff(), 100 * r);
  for (Eigen::Index k = 0; k < e.size(); ++k) {
    ASSERT_NEAR(q(k) / r, std::round(q(k) / r), 1e-6) << k;
    if (k > 0) {
      ASSERT_NEAR(w(k), (q(k) - q(k - 1)) / e.Ts(), 1e-9 * std::abs(w(k)) + 1e-9) << k;
    }
  }
  EXPECT_EQ(w(0), 0.0);
  // encoder_resolution in position units gives that step.
  const auto coarse = ident::generate_log(
      theta4_with(R"({"type": "velocity_pi", "Ts": 0.001, "kp": 2, "ki": 20, "u_max": 1500,
                      "encoder_resolution": 0.001})"),
      kind(ident::Excitation::velocity_steps, 3.0));
  std::set<long> counts;
  for (double v : coarse.channel("q")) {
    ASSERT_NEAR(v / 1e-3, std::round(v / 1e-3), 1e-6);
    counts.insert(std::lround(v / 1e-3));
  }
  EXPECT_GT(counts.size(), 100u);
}

TEST(Generate, NoiseHasTheRequestedLevelAndTheSeedMakesItRepeatable) {
  const auto m = theta4();
  auto clean = kind(ident::Excitation::velocity_steps, 8.0);
  clean.seed = 5;
  auto noisy = clean;
  noisy.noise_i = 5.0;
  noisy.noise_w = 2.0;
  const auto a = ident::generate_log(m, clean);
  const auto b = ident::generate_log(m, noisy);
  const auto b2 = ident::generate_log(m, noisy);
  auto other_seed = noisy;
  other_seed.seed = 6;
  const auto c = ident::generate_log(m, other_seed);
  const double n = static_cast<double>(a.size());
  for (const auto& [ch, sigma] : {std::pair<std::string, double>{"i", 5.0}, {"w", 2.0}}) {
    const Eigen::VectorXd d = b.channel(ch) - a.channel(ch);
    const double mean = d.mean();
    const double sd = std::sqrt((d.array() - mean).square().mean());
    EXPECT_NEAR(sd, sigma, 4 * sigma / std::sqrt(2 * n)) << ch;  // 4 standard errors
    EXPECT_LT(std::abs(mean), 4 * sigma / std::sqrt(n)) << ch;
    EXPECT_EQ(b.channel(ch), b2.channel(ch)) << ch << ": same seed, same noise";
    EXPECT_NE(b.channel(ch), c.channel(ch)) << ch << ": another seed, other noise";
  }
  // The noise is measurement noise: the loop (command, position) is the same with or without it.
  EXPECT_EQ(a.channel("u"), b.channel("u"));
  EXPECT_EQ(a.channel("q"), b.channel("q"));
  EXPECT_EQ(a.channel("w_ref"), b.channel("w_ref"));
  EXPECT_EQ(meta(b, "seed"), "5");
  EXPECT_EQ(meta(b, "noise_i"), "5");
  EXPECT_EQ(meta(b, "noise_w"), "2");
  EXPECT_EQ(meta(b, "excitation"), "velocity_steps");
}

TEST(Generate, ClosedLoopKindsNeedAControllerAndItsRate) {
  EXPECT_THROW(ident::generate_log(theta4_with(""), kind(ident::Excitation::velocity_steps, 1.0)),
               std::invalid_argument);
  auto g = kind(ident::Excitation::chirp, 1.0);
  g.rate_hz = 2000;
  try {
    ident::generate_log(theta4(), g);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("1/Ts = 1000 Hz"), std::string::npos) << e.what();
  }
  g.rate_hz = 0;
  g.chirp_f1 = 0.1;  // below f0
  EXPECT_THROW(ident::generate_log(theta4(), g), std::invalid_argument);
  EXPECT_THROW(axisid::parse_enum<ident::Excitation>("sine"), std::invalid_argument);
}

}  // namespace

#include "axisid/ident/fit.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "axisid/axis/model_file.hpp"
#include "axisid/ident/synthetic.hpp"
#include "axisid/axis/errors.hpp"
#include "test_support.hpp"

namespace {

using namespace axisid;
using axis::Param;

axis::ModelFile paper_axis() {
  return axis::load_model_file(axisid::testing::source_dir() / "datasets/models/theta4.json");
}

// A template with the structure and controller of the paper's axis and no parameter values.
axis::ModelFile empty_template() {
  return axis::load_model_file(axisid::testing::source_dir() / "datasets/templates/theta4.json",
                               /*partial=*/true);
}

ident::DataSet paper_logs(double noise_i, double noise_w, std::uint64_t seed) {
  const auto truth = paper_axis();
  ident::GenerateOptions cur;
  cur.kind = ident::Excitation::current_steps;
  cur.duration = 0.3;
  cur.noise_i = noise_i;
  cur.seed = seed;
  ident::GenerateOptions vel;
  vel.kind = ident::Excitation::velocity_steps;
  vel.duration = 10.0;
  vel.amplitude = 100.0;
  vel.noise_i = noise_i;
  vel.noise_w = noise_w;
  vel.seed = seed + 1;
  ident::DataSet d;
  d.experiments.push_back(ident::generate_log(truth, cur));
  d.experiments.push_back(ident::generate_log(truth, vel));
  return d;
}

const Param kPaperParams[] = {Param::K, Param::w0, Param::xi, Param::h,
                              Param::d, Param::k,  Param::T};

TEST(Fit, NoiseFreePaperAxisIsRecoveredWithinHalfAPercentFromNoGuess) {
  const auto truth = paper_axis();
  ident::FitOptions o;
  const auto r = ident::fit(empty_template(), paper_logs(0.0, 0.0, 3), o);
  for (Param p : kPaperParams) {
    const double est = r.model.model[p], ref = truth.model[p];
    EXPECT_NEAR(est / ref, 1.0, 5e-3) << axis::parameter_name(p) << " = " << est;
  }
  // tau_z is 0 in the paper: the estimate stays negligible against the loop's time scale.
  EXPECT_LT(r.model.model[Param::tau_z] * truth.model[Param::w0], 5e-3);
  EXPECT_TRUE(r.summary.converged) << r.summary.full_report();
  EXPECT_GE(r.summary.stages.size(), 3u);
}

TEST(Fit, NoisyPaperAxisEstimatesLieWithinThreeStandardErrorsAndFivePercent) {
  const auto truth = paper_axis();
  const auto r = ident::fit(empty_template(), paper_logs(5.0, 2.0, 21), ident::FitOptions{});
  for (const auto& pe : r.parameters) {
    if (pe.id == Param::tau_z) continue;
    const double ref = truth.model[pe.id];
    EXPECT_NEAR(pe.value / ref, 1.0, 0.05) << pe.name;
    EXPECT_GT(pe.std_error, 0.0) << pe.name;
    EXPECT_LE(std::abs(pe.value - ref), 3.0 * pe.std_error)
        << pe.name << " = " << pe.value << " +- " << pe.std_error << " (true " << ref << ")";
  }
}

TEST(Fit, FixedParametersStayAtTheirValue) {
  auto tmpl = empty_template();
  tmpl.model.set(Param::h, 70.0);
  tmpl.record(Param::h).fixed = true;
  tmpl.record(Param::h).given = true;
  ident::FitOptions o;
  o.global_max_evaluations = 50;
  o.local_max_evaluations = 100;
  const auto r = ident::fit(tmpl, paper_logs(0.0, 0.0, 5), o);
  EXPECT_EQ(r.model.model[Param::h], 70.0);
  for (const auto& pe : r.parameters) {
    if (pe.id == Param::h) {
      EXPECT_TRUE(pe.fixed);
    }
  }
}

TEST(Fit, ALogWithoutTheNeededChannelsIsRefusedNamingIt) {
  ident::Experiment e("bad", "bad.csv", Eigen::VectorXd::LinSpaced(100, 0, 0.099), 1e-3);
  e.add_channel({"w", "rad/s", Eigen::VectorXd::Zero(100)});
  ident::DataSet d;
  d.experiments.push_back(e);
  try {
    ident::fit(empty_template(), d, ident::FitOptions{});
    FAIL();
  } catch (const InputError& err) {
    EXPECT_NE(std::string(err.what()).find("bad.csv"), std::string::npos) << err.what();
    EXPECT_NE(std::string(err.what()).find("'u'"), std::string::npos) << err.what();
  }
}

TEST(Fit, BadOptionsAreRefused) {
  ident::FitOptions o;
  o.multistart = 0;
  EXPECT_THROW(ident::fit(empty_template(), paper_logs(0, 0, 1), o), std::invalid_argument);
}

}  // namespace

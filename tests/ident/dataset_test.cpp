// Tests of libident/src/dataset.cpp.
#include "axisid/ident/dataset.hpp"

#include <gtest/gtest.h>

#include "axisid/axis/errors.hpp"

namespace {

using namespace axisid::ident;

Experiment make(Eigen::Index n) {
  Experiment e("run1", "run1.csv", Eigen::VectorXd::LinSpaced(n, 0.0, 0.001 * double(n - 1)),
               0.001);
  e.add_channel({"u", "V", Eigen::VectorXd::LinSpaced(n, 0.0, double(n - 1))});
  e.add_channel({"w", "m/s", Eigen::VectorXd::Constant(n, 2.0)});
  e.set_metadata("kp", "160.18");
  return e;
}

TEST(Experiment, HoldsChannelsByNameInOrder) {
  const auto e = make(10);
  EXPECT_EQ(e.size(), 10);
  EXPECT_TRUE(e.has("u"));
  EXPECT_FALSE(e.has("q"));
  EXPECT_EQ(e.channel("u")[3], 3.0);
  EXPECT_EQ(e.unit("w"), "m/s");
  EXPECT_EQ(e.channel_names(), (std::vector<std::string>{"u", "w"}));
  EXPECT_EQ(*e.find_metadata("kp"), "160.18");
  EXPECT_EQ(e.find_metadata("kv"), nullptr);
}

TEST(Experiment, MissingChannelNamesTheSourceAndTheChannel) {
  const auto e = make(5);
  try {
    (void)e.channel("q_ref");
    FAIL() << "no exception";
  } catch (const axisid::InputError& err) {
    const std::string m = err.what();
    EXPECT_NE(m.find("run1.csv"), std::string::npos) << m;
    EXPECT_NE(m.find("'q_ref'"), std::string::npos) << m;
    EXPECT_NE(m.find("u, w"), std::string::npos) << m;
  }
}

TEST(Experiment, RefusesInconsistentChannels) {
  auto e = make(5);
  EXPECT_THROW(e.add_channel({"u", "", Eigen::VectorXd::Zero(5)}), std::invalid_argument);
  EXPECT_THROW(e.add_channel({"q", "", Eigen::VectorXd::Zero(4)}), std::invalid_argument);
  EXPECT_THROW(e.add_channel({"t", "", Eigen::VectorXd::Zero(5)}), std::invalid_argument);
  EXPECT_THROW(e.add_channel({"a,b", "", Eigen::VectorXd::Zero(5)}), std::invalid_argument);
  EXPECT_THROW(e.add_channel({"", "", Eigen::VectorXd::Zero(5)}), std::invalid_argument);
  EXPECT_THROW(e.set_metadata("units", "x"), std::invalid_argument);
  EXPECT_THROW(e.set_metadata("a key", "x"), std::invalid_argument);
  EXPECT_THROW(e.set_metadata("k", "two\nlines"), std::invalid_argument);
  EXPECT_THROW(Experiment("x", "", Eigen::VectorXd::Zero(2), 0.0), std::invalid_argument);
}

TEST(Experiment, SetRenameAndRemoveChannels) {
  auto e = make(5);
  e.set_channel({"w", "rad/s", Eigen::VectorXd::Constant(5, 4.0)});
  EXPECT_EQ(e.channel("w")[0], 4.0);
  EXPECT_EQ(e.unit("w"), "rad/s");
  e.rename_channel("w", "w_meas");
  EXPECT_FALSE(e.has("w"));
  EXPECT_THROW(e.rename_channel("w_meas", "u"), std::invalid_argument);
  EXPECT_THROW(e.rename_channel("nope", "x"), std::invalid_argument);
  EXPECT_TRUE(e.remove_channel("w_meas"));
  EXPECT_FALSE(e.remove_channel("w_meas"));
}

TEST(Experiment, SegmentCopiesTheSamplesAndKeepsTheRest) {
  const auto e = make(10);
  const auto s = e.segment(3, 4);
  EXPECT_EQ(s.size(), 4);
  EXPECT_DOUBLE_EQ(s.t()[0], 0.003);
  EXPECT_EQ(s.channel("u")[0], 3.0);
  EXPECT_EQ(s.channel("u")[3], 6.0);
  EXPECT_EQ(s.unit("u"), "V");
  EXPECT_EQ(s.Ts(), e.Ts());
  EXPECT_EQ(s.metadata(), e.metadata());
  EXPECT_EQ(e.segment(10, 0).size(), 0);
  EXPECT_THROW(e.segment(8, 3), std::invalid_argument);
  EXPECT_THROW(e.segment(-1, 2), std::invalid_argument);
}

TEST(DataSet, HoldsExperimentsOfDifferentLengthsAndRates) {
  DataSet d;
  d.experiments.push_back(make(10));
  d.experiments.push_back(Experiment("fast", "", Eigen::VectorXd::LinSpaced(3, 0, 2e-4), 1e-4));
  EXPECT_EQ(d.experiments[0].size(), 10);
  EXPECT_EQ(d.experiments[1].Ts(), 1e-4);
}

}  // namespace

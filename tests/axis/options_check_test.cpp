// The one validity idiom of libaxis's options and parameter structs (docs/user-guide.md, "Using
// axisid from C++"): `std::string check() const`, empty when usable, else one line naming the
// field and its allowed range; the function that takes the struct calls it first and throws
// std::invalid_argument with that line. Every default passes; for each struct a bad value is
// refused naming its field, and the entry functions refuse it with the check's message.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "axisid/axis/controllers.hpp"
#include "axisid/axis/model_file.hpp"
#include "axisid/axis/simulator.hpp"
#include "axisid/wrist/calibration.hpp"
#include "axisid/wrist/closed_loop_simulation.hpp"
#include "axisid/wrist/geometry.hpp"
#include "axisid/wrist/inverse_kinematics.hpp"
#include "axisid/wrist/orientation_controller.hpp"
#include "axisid/wrist/pose_prediction.hpp"
#include "axisid/wrist/scenario.hpp"
#include "axisid/wrist/tolerance.hpp"
#include "axisid/wrist/workspace.hpp"
#include "options_check.hpp"

namespace {

using axisid::testing::expect_refused;
using axisid::testing::expect_throws;

using namespace axisid;
using namespace axisid::wrist;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

TEST(AxisOptionsCheck, EveryDefaultPasses) {
  EXPECT_EQ(axis::SimulationOptions{}.check(), "");
  EXPECT_EQ(axis::SensorConfig{}.check(), "");
  EXPECT_EQ(axis::ControllerConfig{}.check(), "");
  EXPECT_EQ(ToleranceBox{}.check(), "");
  EXPECT_EQ(MonteCarloOptions{}.check(), "");
  EXPECT_EQ(ErrorMapOptions{}.check(), "");
  EXPECT_EQ(JointWeights{}.check(), "");
  EXPECT_EQ(Theta4ChoiceOptions{}.check(), "");
  EXPECT_EQ(WorkspaceOptions{}.check(), "");
  EXPECT_EQ(MeasurementNoise{}.check(), "");
  EXPECT_EQ(CalibrationOptions{}.check(), "");
  EXPECT_EQ(WristDimensions{}.check(), "");
  EXPECT_EQ(PosePredictorOptions{}.check(), "");
  EXPECT_EQ(PredictionOptions{}.check(), "");
  EXPECT_EQ(OrientationControllerOptions{}.check(), "");
  EXPECT_EQ(NonlinearityCompensation{}.check(), "");
  EXPECT_EQ(ClosedLoopOptions{}.check(), "");
  EXPECT_EQ(Scenario{}.check(), "");
  // Every strategy with the other defaults.
  for (auto s :
       {Theta4Strategy::paper_step, Theta4Strategy::least_motion, Theta4Strategy::largest_margin}) {
    Theta4ChoiceOptions o;
    o.strategy = s;
    EXPECT_EQ(o.check(), "");
  }
}

// The one exception: a joint servo's loop gains come from the axis model
// (design_joint_servo), so its default has no loop and says so.
TEST(AxisOptionsCheck, AJointServoWithoutADesignedLoopIsRefusedNamingTheLoop) {
  expect_refused(JointServoOptions{}.check(), "loop");
}

TEST(AxisOptionsCheck, BadValuesAreRefusedNamingTheField) {
  {
    axis::SensorConfig s;
    s.resolution = -1e-3;
    expect_refused(s.check(), "resolution");
    s = {};
    s.velocity_filter_hz = kNaN;
    expect_refused(s.check(), "velocity_filter_hz");
    axis::ControllerConfig c;  // the controller's check includes its sensor's
    c.sensor.velocity_filter_hz = -1;
    expect_refused(c.check(), "velocity_filter_hz");
  }
  {
    ToleranceBox b;
    b.length_mm = -0.1;
    expect_refused(b.check(), "length_mm");
    b = {};
    b.angle_rad = kInf;
    expect_refused(b.check(), "angle_rad");
  }
  {
    MonteCarloOptions o;
    o.samples = 0;
    expect_refused(o.check(), "samples");
  }
  {
    ErrorMapOptions o;
    o.step = 0;
    expect_refused(o.check(), "step");
    o = {};
    o.step = kNaN;
    expect_refused(o.check(), "step");
    o = {};
    o.upper = o.lower;
    expect_refused(o.check(), "lower < upper");
    o = {};
    o.second_lower = 1.0;
    o.second_upper = 0.5;
    expect_refused(o.check(), "second_lower < second_upper");
    o = {};
    o.second_upper = kInf;
    expect_refused(o.check(), "second_upper");
    o = {};
    o.step = 1e-4;  // 62832 x 62832 points
    expect_refused(o.check(), "10^7");
  }
  {
    JointWeights w;
    w.theta5 = -1;
    expect_refused(w.check(), "weights.theta5");
    Theta4ChoiceOptions o;
    o.weights.theta6 = kNaN;
    expect_refused(o.check(), "weights.theta6");
    o = {};
    o.strategy = Theta4Strategy::paper_step;
    o.paper_step = 0;
    expect_refused(o.check(), "paper_step");
    o.paper_step = kInf;
    expect_refused(o.check(), "paper_step");
    o = {};
    o.max_iterations = 0;
    expect_refused(o.check(), "max_iterations");
    o = {};
    o.strategy = Theta4Strategy::largest_margin;
    o.margin_samples = 1;
    expect_refused(o.check(), "margin_samples");
    // A field the strategy does not use is ignored, as a controller's unused gains are.
    o = {};
    o.strategy = Theta4Strategy::least_motion;
    o.paper_step = 0;
    EXPECT_EQ(o.check(), "");
  }
  {
    WorkspaceOptions o;
    o.step = 0;
    expect_refused(o.check(), "step");
    o.step = 2.0;  // above 90 deg
    expect_refused(o.check(), "step");
    o.step = kNaN;
    expect_refused(o.check(), "step");
  }
  {
    MeasurementNoise n;
    n.tip_mm = -0.1;
    expect_refused(n.check(), "tip_mm");
    n = {};
    n.axis_rad = kNaN;
    expect_refused(n.check(), "axis_rad");
    n = {};
    n.tip_mm = n.axis_rad = 0;  // noise-free measurements are fine to simulate
    EXPECT_EQ(n.check(), "");
  }
  {
    CalibrationOptions o;
    o.noise.tip_mm = 0;  // it divides the residuals
    expect_refused(o.check(), "noise.tip_mm");
    o = {};
    o.noise.axis_rad = kInf;
    expect_refused(o.check(), "noise.axis_rad");
    o = {};
    o.scale.length_mm = 0;  // it divides the parameters
    expect_refused(o.check(), "scale.length_mm");
    o = {};
    o.scale.angle_rad = kNaN;
    expect_refused(o.check(), "scale.angle_rad");
    o = {};
    o.rank_tolerance = 1;
    expect_refused(o.check(), "rank_tolerance");
    o = {};
    o.max_iterations = 0;
    expect_refused(o.check(), "max_iterations");
  }
  {
    WristDimensions d;
    d.Lz6 = kNaN;
    expect_refused(d.check(), "Lz6");
    d = {};
    d.alpha = 2.0;
    expect_refused(d.check(), "alpha");
    d = {};
    d.Lztool = -1;
    expect_refused(d.check(), "Lztool");
    d = {};
    d.limits.theta5 = {0.5, 0.5};
    expect_refused(d.check(), "theta5");
  }
  {
    OrientationControllerOptions o;
    o.theta4.weights.theta4 = -1;
    expect_refused(o.check(), "weights.theta4");
    o = {};
    o.image_to_jaw = -Eigen::Matrix3d::Identity();  // orthogonal, but a reflection
    expect_refused(o.check(), "image_to_jaw");
    o = {};
    o.prediction.lead = -0.01;
    expect_refused(o.check(), "lead");
    o = {};
    o.stale_periods = 0;
    expect_refused(o.check(), "stale_periods");
  }
  {
    PosePredictorOptions p;
    p.max_horizon = 0;
    expect_refused(p.check(), "max_horizon");
    PredictionOptions o;
    o.speed_fraction = 1.5;
    expect_refused(o.check(), "speed_fraction");
  }
  {
    NonlinearityCompensation c;
    c.smoothing = 0;
    expect_refused(c.check(), "smoothing");
  }
  {
    ClosedLoopOptions o;
    o.log_every = -1;
    expect_refused(o.check(), "log_every");
  }
}

TEST(AxisOptionsCheck, EntryFunctionsRefuseWithTheChecksMessage) {
  const WristGeometry g;
  const Joints q{0.1, 0.2, 0.3};
  {
    MonteCarloOptions mc;
    mc.samples = 0;
    expect_throws([&] { monte_carlo_tip_error(g, ToleranceBox{}, q, mc); },
                  {"monte carlo: ", "samples must be >= 1", "got 0"});
    ToleranceBox box;
    box.length_mm = -0.1;
    expect_throws([&] { monte_carlo_tip_error(g, box, q, MonteCarloOptions{}); },
                  {"monte carlo: ", "length_mm"});
    expect_throws([&] { random_errors(box, 1); }, {"random errors: ", "length_mm"});
  }
  {
    ErrorMapOptions o;
    o.second_lower = 1.0;
    o.second_upper = 0.0;
    expect_throws([&] { worst_case_error_map(g, ToleranceBox{}, o); },
                  {"error map: ", "second_lower < second_upper"});
    o = {};
    o.step = -1;
    expect_throws([&] { worst_case_error_map(g, ToleranceBox{}, o); }, {"error map: ", "step"});
  }
  {
    Theta4ChoiceOptions o;
    o.weights.theta5 = kNaN;
    expect_throws([&] { choose_theta4(g, Eigen::Vector3d::UnitZ(), Joints{}, o); },
                  {"theta4 choice: ", "weights.theta5"});
    // Refused whether or not the axis is reachable (it used to be checked per interval).
    o = {};
    o.max_iterations = 0;
    expect_throws([&] { choose_theta4(g, Eigen::Vector3d::UnitZ(), Joints{}, o); },
                  {"theta4 choice: ", "max_iterations"});
  }
  {
    WorkspaceOptions o;
    o.step = 1e-9;
    expect_throws([&] { reachable_workspace(g, o); }, {"workspace: ", "step must lie in"});
  }
  {
    const std::vector<Joints> qs = random_configurations(g, 6, 3);
    const auto ms = simulate_measurements(g, ErrorVector::Zero(), qs, MeasurementNoise{}, 4);
    CalibrationOptions o;
    o.rank_tolerance = 0;
    expect_throws([&] { calibrate(g, ms, o); }, {"calibration: ", "rank_tolerance"});
    o = {};
    o.scale.angle_rad = 0;
    expect_throws([&] { calibrate(g, ms, o); }, {"calibration: ", "scale.angle_rad"});
    EXPECT_NO_THROW(calibrate(g, ms, CalibrationOptions{}));
    MeasurementNoise n;
    n.axis_rad = -1;
    expect_throws([&] { simulate_measurements(g, ErrorVector::Zero(), qs, n, 4); },
                  {"measurement noise: ", "axis_rad"});
  }
  {
    WristDimensions d;
    d.alpha = 0;
    expect_throws([&] { WristGeometry{d}; }, {"wrist geometry: ", "alpha must lie in (0, 90) deg"});
  }
  {
    axis::ControllerConfig c;
    c.type = axis::ControllerType::velocity_pi;
    c.kp = 1;
    c.sensor.resolution = -1;
    expect_throws([&] { axis::Controller{c}; }, {"encoder resolution"});
  }
  {
    OrientationControllerOptions o;
    o.theta4.strategy = Theta4Strategy::paper_step;
    o.theta4.paper_step = kNaN;
    expect_throws([&] { OrientationController(g, o); },
                  {"orientation controller: ", "theta4 choice: ", "paper_step"});
  }
  {
    ClosedLoopOptions o;
    o.log_every = -2;
    std::array<axis::ModelFile, 3> axes;
    expect_throws([&] { run_closed_loop(Scenario{}, g, axes, o); }, {"log_every", "got -2"});
  }
}

}  // namespace

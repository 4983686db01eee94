// Models and logs shared by the identification tests (tests/ident) and the report tests
// (tests/report), which exercise the same computations from both sides of the layering.
#pragma once

#include "axisid/axis/model_file.hpp"
#include "axisid/ident/synthetic.hpp"
#include "axisid/ident/validation.hpp"
#include "test_support.hpp"

namespace axisid::testing::fixtures {

/// The bundled theta4 model (datasets/models/theta4.json).
inline axis::ModelFile theta4() {
  return axis::load_model_file(source_dir() / "datasets/models/theta4.json");
}

/// A noisy closed-loop log made by the theta4 model.
inline ident::Experiment noisy_log() {
  ident::GenerateOptions g;
  g.kind = ident::Excitation::velocity_steps;
  g.duration = 3.0;
  g.noise_i = 3.0;   // mA
  g.noise_w = 0.02;  // rad/s
  g.seed = 7;
  return ident::generate_log(theta4(), g);
}

/// Closed-loop validation of the sensor outputs.
inline ident::ValidationOptions closed_loop() {
  ident::ValidationOptions o;
  o.closed_loop = true;
  o.outputs = ident::ModelOutputs::sensor;
  return o;
}

/// The paper's axis with its velocity PI loop (1 kHz, 1500 mA saturation).
inline axis::ModelFile paper_closed_loop() {
  axis::ModelFile mf;
  mf.model = axis::AxisModel::paper();
  axis::ControllerConfig c;
  c.type = axis::ControllerType::velocity_pi;
  c.Ts = 1e-3;
  c.kp = 2.0;
  c.ki = 20.0;
  c.u_max = 1500.0;
  mf.controller = c;
  return mf;
}

/// 4 s of velocity steps through `mf`'s loop, seed 7.
inline ident::Experiment velocity_steps_log(const axis::ModelFile& mf, double noise_i = 0.0) {
  ident::GenerateOptions g;
  g.kind = ident::Excitation::velocity_steps;
  g.duration = 4.0;
  g.noise_i = noise_i;
  g.seed = 7;
  return ident::generate_log(mf, g);
}

}  // namespace axisid::testing::fixtures

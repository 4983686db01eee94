// A program outside axisid that uses it as a library (tests/package/run.sh): it fits the
// EMPS-like axis to a log it generates, and checks the estimate, so a broken package (missing
// headers, a dependency not exported, a C++ standard not propagated) fails to build or to run.
#include <cmath>
#include <cstdio>

#include "axisid/axis/model_file.hpp"
#include "axisid/axis/sensitivity.hpp"
#include "axisid/ident/fit.hpp"
#include "axisid/ident/synthetic.hpp"

int main() {
  using namespace axisid;
  axis::AxisStructure s;
  s.electronic = axis::Electronic::static_gain;
  s.nonlinearity = axis::Nonlinearity::coulomb_viscous;
  s.mechanics = axis::Mechanics::inertia;
  axis::ModelFile truth;
  truth.model = axis::AxisModel(s);
  truth.model.set(axis::Param::K, 35.15);
  truth.model.set(axis::Param::M, 95.0);
  truth.model.set(axis::Param::Fv, 200.0);
  truth.model.set(axis::Param::Fc, 20.0);
  truth.model.set(axis::Param::offset, -3.0);
  axis::ControllerConfig c;
  c.type = axis::ControllerType::cascade_p_pd;
  c.kp = 160.18;
  c.kv = 243.45;
  c.u_max = 10.0;
  c.sensor.velocity = axis::VelocityEstimate::averaged;
  truth.controller = c;
  ident::GenerateOptions g;
  g.kind = ident::Excitation::chirp;
  g.duration = 4.0;
  g.amplitude = 0.01;
  g.chirp_f1 = 1.5;
  ident::DataSet data;
  data.experiments.push_back(ident::generate_log(truth, g));

  axis::ModelFile tmpl = truth;
  for (auto p : {axis::Param::M, axis::Param::Fv, axis::Param::Fc, axis::Param::offset})
    tmpl.record(p).given = false;
  tmpl.record(axis::Param::K).given = tmpl.record(axis::Param::K).fixed = true;
  const ident::FitResult r = ident::fit(tmpl, data);
  std::printf("%s", r.summary.full_report().c_str());
  const double M = r.model.model[axis::Param::M];
  std::printf("M = %.6g (true 95)\n", M);
  return std::abs(M / 95.0 - 1.0) < 1e-3 && r.summary.converged ? 0 : 1;
}

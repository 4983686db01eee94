// A program outside axisid that uses it as a library (tests/package/run.sh): it fits the
// EMPS-like axis to a log it generates, checks the estimate, and builds an HTML page of the
// parameters (axisid::report, no file written), so a broken package (missing headers, a
// dependency not exported, a C++ standard not propagated) fails to build or to run.
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "axisid/axis/model_file.hpp"
#include "axisid/axis/sensitivity.hpp"
#include "axisid/ident/fit.hpp"
#include "axisid/ident/synthetic.hpp"
#include "axisid/report/report.hpp"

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
  report::HtmlReport page("consumer <fit>");
  std::vector<report::ParameterRow> rows;
  for (const auto& p : r.parameters) rows.push_back({p.name, p.unit, p.value});
  page.add_parameter_table("Estimated parameters", rows);
  const std::string html = page.html(".");
  const bool page_ok = html.find("consumer &lt;fit&gt;") != std::string::npos &&
                       html.find("Estimated parameters") != std::string::npos;
  std::printf("M = %.6g (true 95), report page %zu bytes\n", M, html.size());
  return std::abs(M / 95.0 - 1.0) < 1e-3 && r.summary.converged && page_ok ? 0 : 1;
}

// Several models on the same logs: validation of each, information criteria and per-sample output
// (docs/validation.md, "Comparing models"; the comparison report:
// libreport/src/compare_report.cpp).
#include "axisid/ident/compare.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <set>
#include <stdexcept>

#include "axisid/axis/errors.hpp"

namespace axisid::ident {

namespace fs = std::filesystem;

int estimated_parameter_count(const axis::ModelFile& model) {
  if (model.fit && model.fit->free_parameters) {
    return static_cast<int>(model.fit->free_parameters->size());
  }
  int n = 0;
  for (const auto p : axis::structure_parameters(model.model.structure())) {
    if (!model.record(p).fixed) ++n;
  }
  return n;
}

namespace {

InformationCriteria criteria_of(const std::vector<ValidationResult>& results,
                                const std::vector<std::vector<std::string>>& channels, int d) {
  InformationCriteria ic;
  ic.parameters = d;
  double sum_log = 0.0;
  for (std::size_t l = 0; l < results.size(); ++l) {
    const ValidationResult& r = results[l];
    for (const auto& ch : channels[l]) {
      const ChannelValidation* c = r.find(ch);
      const Eigen::Index nb = c->measured.size() - r.skip;
      const Eigen::VectorXd e = c->measured.tail(nb) - c->simulated.tail(nb);
      const double s = e.squaredNorm() / static_cast<double>(nb);
      const double ls = s > 0 ? std::log(s) : -std::numeric_limits<double>::infinity();
      ic.samples += nb;
      sum_log += static_cast<double>(nb) * ls;
      ic.neg2_log_likelihood += static_cast<double>(nb) * (std::log(2.0 * std::numbers::pi) + 1.0) +
                                static_cast<double>(nb) * ls;
    }
  }
  const double N = static_cast<double>(ic.samples);
  ic.aic = ic.neg2_log_likelihood + 2.0 * d;
  ic.bic = ic.neg2_log_likelihood + d * std::log(N);
  ic.fpe = d < N ? std::exp(sum_log / N) * (1.0 + d / N) / (1.0 - d / N)
                 : std::numeric_limits<double>::infinity();
  return ic;
}

}  // namespace

ModelComparison compare_models(const std::vector<ComparedModel>& models, const DataSet& logs,
                               const ValidationOptions& options) {
  if (models.empty()) throw std::invalid_argument("compare: no model");
  if (logs.experiments.empty()) throw std::invalid_argument("compare: no log");
  if (const std::string why = options.check(); !why.empty()) {
    throw std::invalid_argument("validation options: " + why);
  }
  ModelComparison c;
  std::set<std::string> seen;
  for (const auto& m : models) {
    if (!seen.insert(m.label).second) {
      throw std::invalid_argument("compare: the model '" + m.label + "' is given twice");
    }
    c.labels.push_back(m.label);
    c.parameter_counts.push_back(estimated_parameter_count(m.model));
    std::vector<ValidationResult> per_log;
    for (const auto& log : logs.experiments)
      per_log.push_back(validate_model(m.model, log, options));
    c.results.push_back(std::move(per_log));
  }
  for (std::size_t l = 0; l < logs.experiments.size(); ++l) {
    std::vector<std::string> common;
    for (const auto& ch : c.results.front()[l].channels) {
      const bool everywhere = std::all_of(c.results.begin(), c.results.end(), [&](const auto& r) {
        return r[l].find(ch.metrics.channel) != nullptr;
      });
      if (everywhere) common.push_back(ch.metrics.channel);
    }
    c.channels.push_back(std::move(common));
  }
  for (std::size_t m = 0; m < models.size(); ++m) {
    c.criteria.push_back(criteria_of(c.results[m], c.channels, c.parameter_counts[m]));
  }
  return c;
}

Experiment per_sample_log(const Experiment& log, const std::vector<ValidationResult>& results,
                          const std::vector<std::string>& labels) {
  if (results.empty()) throw std::invalid_argument("per_sample_log: no result");
  if (labels.size() != results.size()) {
    throw std::invalid_argument("per_sample_log: one label per result needed");
  }
  const ValidationResult& r0 = results.front();
  for (const auto& r : results) {
    if (r.source != log.source() || r.t.size() != log.size()) {
      throw std::invalid_argument("per_sample_log: the results are not on the same log");
    }
  }
  Experiment e(r0.experiment, log.source(), log.t(), log.Ts());
  const bool several = results.size() > 1;
  for (std::size_t k = 0; k < labels.size(); ++k) {
    e.set_metadata(several ? fmt::format("model{}", k + 1) : "model", labels[k]);
  }
  e.set_metadata("criterion", std::string(to_string(r0.criterion)));
  e.set_metadata("mode", r0.closed_loop ? "closed_loop" : "open_loop");
  e.set_metadata("skip", std::to_string(r0.skip));
  // Inputs as logged: the simulation input, and the disturbance d in closed loop.
  std::vector<std::string> inputs{r0.input_name};
  if (r0.closed_loop && r0.disturbance) inputs.push_back(std::string(channel_names::disturbance));
  for (const auto& name : inputs) {
    if (log.has(name) && r0.find(name) == nullptr) e.add_channel(log.channel_info(name));
  }
  for (const auto& c : r0.channels) {
    const std::string& ch = c.metrics.channel;
    e.add_channel({ch, c.metrics.unit, c.measured});
    for (std::size_t k = 0; k < results.size(); ++k) {
      const ChannelValidation* ck = results[k].find(ch);
      if (ck == nullptr) continue;
      const std::string suffix = several ? std::to_string(k + 1) : std::string();
      e.add_channel({ch + "_model" + suffix, c.metrics.unit, ck->simulated});
      e.add_channel({ch + "_residual" + suffix, c.metrics.unit, c.measured - ck->simulated});
    }
  }
  return e;
}

}  // namespace axisid::ident

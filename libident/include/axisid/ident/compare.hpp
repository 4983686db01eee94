/// @file
/// Several models on the same logs, like MATLAB's `compare(z, m1, m2, ...)`: each model is
/// validated on every log (validate_model(), same options for all), and the results are put side
/// by side: fit %, relative error and RMSE per channel, the number of estimated parameters, and
/// the information criteria AIC, BIC and FPE of the residuals. The report that draws them:
/// axisid/report/compare_report.hpp (libreport). Definitions: docs/validation.md, "Comparing
/// models".
#pragma once

#include <Eigen/Core>

#include <filesystem>
#include <string>
#include <vector>

#include "axisid/axis/model_file.hpp"
#include "axisid/ident/dataset.hpp"
#include "axisid/ident/validation.hpp"

namespace axisid::ident {

/// One model to compare: a label (e.g. its file) and the model file.
struct ComparedModel {
  std::string label;
  axis::ModelFile model;
};

/// Information criteria of one model from its residuals on the compared logs. Every (log,
/// channel) pair compared is a block b of N_b = N - skip residuals e with mean square
/// s_b = e'e / N_b, taken as independent Gaussian noise of its own variance (channels have
/// different units). With N = sum N_b, d = `parameters` and
/// L = sum_b N_b (ln(2 pi s_b) + 1) (-2 log-likelihood at the variance estimates):
/// AIC = L + 2 d, BIC = L + d ln N, FPE = exp(sum_b N_b ln s_b / N) (1 + d/N) / (1 - d/N)
/// (for a single channel these are MATLAB's aic(m, 'AIC'), aic(m, 'BIC') and fpe(m)). On the
/// logs a model was fitted on they rank model structures (lower is better); a zero residual
/// gives -infinity.
struct InformationCriteria {
  Eigen::Index samples = 0;          ///< N, residuals over all blocks
  int parameters = 0;                ///< d
  double neg2_log_likelihood = 0.0;  ///< L
  double aic = 0.0, bic = 0.0, fpe = 0.0;
};

/// The comparison: results[m][l] is model m validated on log l.
struct ModelComparison {
  std::vector<std::string> labels;    ///< one per model, in the given order
  std::vector<int> parameter_counts;  ///< estimated parameters of each model (see below)
  std::vector<std::vector<ValidationResult>> results;
  std::vector<InformationCriteria> criteria;  ///< one per model
  /// Per log, the channels every model was compared on (the blocks of the criteria).
  std::vector<std::vector<std::string>> channels;
};

/// Number of estimated parameters of a model file: the length of `free_parameters` in its fit
/// results (a model written by `axisid fit`, initial-state unknowns included), otherwise the
/// parameters its structure uses that are not listed in `fixed`.
int estimated_parameter_count(const axis::ModelFile& model);

/// Validates every model on every log with `options` and computes the criteria.
/// @throws std::invalid_argument when there is no model or no log, or a label is repeated; as
/// validate_model() otherwise.
ModelComparison compare_models(const std::vector<ComparedModel>& models, const DataSet& logs,
                               const ValidationOptions& options = {});

/// Per-sample output of one log: the time, the log's inputs as logged (u in open loop; the
/// reference and d in closed loop, where u is a compared channel), and for each compared channel
/// `ch` the measured values (`ch`), each model's (`ch_model`, or `ch_model<k>` for model k = 1,
/// 2, ... when there are several) and its
/// residual measured - model (`ch_residual`, `ch_residual<k>`), with the channel's unit;
/// metadata `model` (or `model<k>`) names the models, `mode`, `criterion` and `skip` say how
/// they were obtained. `results` holds one result per model, all validate_model() on `log`.
/// @throws std::invalid_argument when `results` is empty, a result is not from `log` or
/// `labels` has another length.
Experiment per_sample_log(const Experiment& log, const std::vector<ValidationResult>& results,
                          const std::vector<std::string>& labels);

}  // namespace axisid::ident

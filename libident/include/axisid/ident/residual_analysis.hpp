/// @file
/// Residual analysis (Ljung, System Identification, ch. 16.6): whiteness of the residuals by their
/// normalised autocorrelation, and their independence of an input by the cross-correlation, both
/// against a confidence bound. For closed-loop logs test against the reference, not u (u is
/// correlated with the noise through the controller). Definitions in docs/data-formats.md.
#pragma once

#include <Eigen/Core>

#include <string>

namespace axisid::ident {

/// Options of the correlation tests. Defaults: 25 lags, 99 % bound, at most 5 % of lags outside
/// and none beyond twice the bound.
struct CorrelationOptions {
  int max_lag = 25;                    ///< M: lags 1..M (auto) or -M..M (cross); 1 <= M < N
  double z = 2.58;                     ///< bound = z / sqrt(N); 2.58 is the 99 % normal quantile
  double max_fraction_outside = 0.05;  ///< verdict: pass when at most this fraction is outside
  /// ... and no lag exceeds strong_factor * bound (one clear peak, e.g. a missed delay, fails
  /// even when it is a small fraction of the lags; for white residuals a value beyond 2 bounds,
  /// 5.2 sigma, has a probability of 2e-7 per lag). Default 2; must be >= 1.
  double strong_factor = 2.0;
  bool subtract_mean = true;  ///< remove the sample means before correlating

  /// Empty when usable, else what is wrong.
  std::string check() const;
};

/// A correlation sequence with its bound and verdict.
struct CorrelationResult {
  Eigen::VectorXi lags;  ///< the lags, ascending
  /// normalised correlation at each lag (1 at lag 0 of an autocorrelation)
  Eigen::VectorXd values;
  double bound = 0.0;             ///< z / sqrt(N)
  int lags_tested = 0;            ///< lags counted in the verdict (auto: 1..M; cross: -M..M)
  int lags_outside = 0;           ///< of them, |value| > bound
  double fraction_outside = 0.0;  ///< lags_outside / lags_tested
  /// fraction_outside <= max_fraction_outside, no lag beyond strong_factor * bound
  bool passed = false;
  int peak_lag = 0;         ///< tested lag of the largest |value|
  double peak_value = 0.0;  ///< value there
};

/// Normalised autocorrelation r(k) = sum_t e(t) e(t-k) / sum_t e(t)^2 for k = 0..M (sums over
/// the available samples, divided by N like Ljung's estimate). Whiteness verdict over lags 1..M.
/// @throws std::invalid_argument on invalid options, fewer than M+2 samples or a zero residual.
CorrelationResult residual_autocorrelation(const Eigen::VectorXd& e,
                                           const CorrelationOptions& options = {});

/// Normalised cross-correlation r(k) = sum_t e(t+k) u(t) / sqrt(sum e^2 sum u^2) for
/// k = -M..M: a peak at k > 0 means the residual follows the input k samples later.
/// Independence verdict over all lags. @throws std::invalid_argument on different lengths, a zero
/// signal, invalid options or too few samples.
CorrelationResult input_residual_crosscorrelation(const Eigen::VectorXd& u,
                                                  const Eigen::VectorXd& e,
                                                  const CorrelationOptions& options = {});

}  // namespace axisid::ident

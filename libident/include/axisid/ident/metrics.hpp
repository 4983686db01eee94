/// @file
/// Fit metrics of a simulated (or predicted) signal against a measured one, defined exactly as in
/// docs/data-formats.md, "Metrics (exact definitions)", and the EMPS benchmark's velocity
/// convention ("EMPS velocity convention" there).
#pragma once

#include <Eigen/Core>

#include <string>
#include <vector>

#include "axisid/ident/dataset.hpp"

namespace axisid::ident {

/// fit % = 100 (1 - ||y - y_sim|| / ||y - mean(y)||) (MATLAB compare). NaN when y is constant.
/// @throws std::invalid_argument when the sizes differ or the vectors are empty.
double fit_percent(const Eigen::VectorXd& y, const Eigen::VectorXd& y_sim);
/// relerr % = 100 ||y - y_sim|| / ||y|| (robotics, EMPS). NaN when y is zero.
double relerr_percent(const Eigen::VectorXd& y, const Eigen::VectorXd& y_sim);
/// RMSE = ||y - y_sim|| / sqrt(N), in the unit of y.
double rmse(const Eigen::VectorXd& y, const Eigen::VectorXd& y_sim);
/// max |y - y_sim|, in the unit of y.
double max_abs_error(const Eigen::VectorXd& y, const Eigen::VectorXd& y_sim);

/// The four metrics of one channel.
struct ChannelMetrics {
  std::string channel;          ///< channel name ("w", "q", ...)
  std::string unit;             ///< unit of rmse and max_abs_error (the channel's)
  double fit_percent = 0.0;     ///< %, 100 = perfect, may be negative
  double relerr_percent = 0.0;  ///< %, 0 = perfect
  double rmse = 0.0;            ///< root mean square error
  double max_abs_error = 0.0;   ///< largest absolute error
  Eigen::Index samples = 0;     ///< number of samples compared (after the skipped ones)
};

/// The four metrics of y_sim against y, leaving out the first `skip_leading` samples (>= 0, the
/// EMPS benchmark drops 50). @throws std::invalid_argument on different sizes or when nothing
/// is left after skipping.
ChannelMetrics channel_metrics(const std::string& channel, const Eigen::VectorXd& y,
                               const Eigen::VectorXd& y_sim, Eigen::Index skip_leading = 0);

/// Metrics of every listed channel of `simulated` against `measured` (same length).
/// @throws axisid::InputError when a channel is missing from either,
/// std::invalid_argument on different lengths.
std::vector<ChannelMetrics> compare(const Experiment& measured, const Experiment& simulated,
                                    const std::vector<std::string>& channels,
                                    Eigen::Index skip_leading = 0);

/// Velocity from measured position, EMPS benchmark convention: zero-phase (forward-backward)
/// 4th-order Butterworth low-pass at `cutoff_hz` (default 100 Hz), then central differences.
/// @param q position, @param Ts sample time in s. @throws std::invalid_argument on bad sizes.
Eigen::VectorXd emps_velocity(const Eigen::VectorXd& q, double Ts, double cutoff_hz = 100.0);

}  // namespace axisid::ident

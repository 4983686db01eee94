#include "axisid/ident/metrics.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>

#include "axisid/ident/filtering.hpp"

namespace axisid::ident {

namespace {

void check(const Eigen::VectorXd& y, const Eigen::VectorXd& y_sim, const char* what) {
  if (y.size() != y_sim.size()) {
    throw std::invalid_argument(std::string(what) + ": measured has " + std::to_string(y.size()) +
                                " samples, simulated " + std::to_string(y_sim.size()));
  }
  if (y.size() == 0) throw std::invalid_argument(std::string(what) + ": no samples");
}

double ratio_or_nan(double num, double den) {
  return den > 0.0 ? num / den : std::numeric_limits<double>::quiet_NaN();
}

}  // namespace

double fit_percent(const Eigen::VectorXd& y, const Eigen::VectorXd& y_sim) {
  check(y, y_sim, "fit_percent");
  const double den = (y.array() - y.mean()).matrix().norm();
  return 100.0 * (1.0 - ratio_or_nan((y - y_sim).norm(), den));
}

double relerr_percent(const Eigen::VectorXd& y, const Eigen::VectorXd& y_sim) {
  check(y, y_sim, "relerr_percent");
  return 100.0 * ratio_or_nan((y - y_sim).norm(), y.norm());
}

double rmse(const Eigen::VectorXd& y, const Eigen::VectorXd& y_sim) {
  check(y, y_sim, "rmse");
  return (y - y_sim).norm() / std::sqrt(static_cast<double>(y.size()));
}

double max_abs_error(const Eigen::VectorXd& y, const Eigen::VectorXd& y_sim) {
  check(y, y_sim, "max_abs_error");
  return (y - y_sim).cwiseAbs().maxCoeff();
}

ChannelMetrics channel_metrics(const std::string& channel, const Eigen::VectorXd& y,
                               const Eigen::VectorXd& y_sim, Eigen::Index skip_leading) {
  check(y, y_sim, "channel_metrics");
  if (skip_leading < 0 || skip_leading >= y.size()) {
    throw std::invalid_argument("channel_metrics: cannot skip " + std::to_string(skip_leading) +
                                " of " + std::to_string(y.size()) + " samples");
  }
  const Eigen::Index n = y.size() - skip_leading;
  const Eigen::VectorXd a = y.tail(n), b = y_sim.tail(n);
  ChannelMetrics m;
  m.channel = channel;
  m.fit_percent = fit_percent(a, b);
  m.relerr_percent = relerr_percent(a, b);
  m.rmse = rmse(a, b);
  m.max_abs_error = max_abs_error(a, b);
  m.samples = n;
  return m;
}

std::vector<ChannelMetrics> compare(const Experiment& measured, const Experiment& simulated,
                                    const std::vector<std::string>& channels,
                                    Eigen::Index skip_leading) {
  if (measured.size() != simulated.size()) {
    throw std::invalid_argument("compare: measured '" + measured.name() + "' has " +
                                std::to_string(measured.size()) + " samples, simulated " +
                                std::to_string(simulated.size()));
  }
  std::vector<ChannelMetrics> out;
  out.reserve(channels.size());
  for (const auto& c : channels) {
    auto m = channel_metrics(c, measured.channel(c), simulated.channel(c), skip_leading);
    m.unit = measured.unit(c);
    out.push_back(std::move(m));
  }
  return out;
}

Eigen::VectorXd emps_velocity(const Eigen::VectorXd& q, double Ts, double cutoff_hz) {
  const SosFilter lp = butterworth_lowpass(4, cutoff_hz, Ts);
  return central_difference(filtfilt(lp, q), Ts);
}

}  // namespace axisid::ident

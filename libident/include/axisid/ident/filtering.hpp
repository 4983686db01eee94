/// @file
/// Digital filters for measured signals: Butterworth low-pass designed by the bilinear transform
/// (with pre-warping, like MATLAB's butter), run as second-order sections, forward-backward
/// (zero phase, like MATLAB's filtfilt), and central differences. See docs/data-formats.md.
#pragma once

#include <Eigen/Core>

#include <complex>
#include <vector>

namespace axisid::ident {

/// One second-order section y = (b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2) x.
struct Biquad {
  double b0 = 1.0, b1 = 0.0, b2 = 0.0;
  double a1 = 0.0, a2 = 0.0;
};

/// A cascade of second-order sections.
struct SosFilter {
  std::vector<Biquad> sections;
};

/// Butterworth low-pass of `order` (1..16) with -3 dB cutoff `cutoff_hz` (0 < cutoff < 0.5/Ts)
/// at sample time `Ts` (s): analog prototype pre-warped to wc = 2/Ts tan(pi fc Ts), bilinear
/// transform. Unity gain at DC. @throws std::invalid_argument on a bad argument.
SosFilter butterworth_lowpass(int order, double cutoff_hz, double Ts);

/// Frequency response H(exp(j 2 pi f Ts)) of the filter at `f_hz`.
std::complex<double> frequency_response(const SosFilter& filter, double f_hz, double Ts);

/// Runs the filter forward from a zero state.
Eigen::VectorXd filter_forward(const SosFilter& filter, const Eigen::VectorXd& x);

/// Zero-phase forward-backward filtering like MATLAB filtfilt: the signal is extended at each end
/// by an odd reflection of 3*order samples, each pass starts from the steady state of its first
/// sample, and the extension is removed. The magnitude response is |H|^2, the phase zero.
/// @throws std::invalid_argument when x has no more than 3*order samples.
Eigen::VectorXd filtfilt(const SosFilter& filter, const Eigen::VectorXd& x);

/// Derivative by central differences (x(k+1) - x(k-1)) / (2 Ts), one-sided first differences at
/// both ends (MATLAB gradient). @throws std::invalid_argument when Ts <= 0 or x.size() < 2.
Eigen::VectorXd central_difference(const Eigen::VectorXd& x, double Ts);

}  // namespace axisid::ident

// The starting values and search boxes of the per-log initial state that
// `--initial-state estimate` (FitInitialStatePolicy::estimate) adds to a fit: q0 and w0 of each
// log that is not a current-loop log. Private to libident.
#pragma once

#include <Eigen/Core>

namespace axisid::ident::detail {

/// One log's initial position and velocity: start values and the half-widths of their search
/// boxes (each > 0 when present).
struct InitialStateGuess {
  bool has_q = false;  ///< the log has q: q0 is an unknown
  bool has_w = false;  ///< the log has q or w: w0 is an unknown
  double q0 = 0.0, q_span = 0.0;
  double w0 = 0.0, w_span = 0.0;
};

/// From a log's position `q` and velocity `w` (either may be null) sampled at `Ts`:
/// - q0 is the first sample of q (an encoder reading is what the model's encoder reports at
///   sample 0), searched within max(1e-3, 0.1 x spread(q));
/// - w0 is the slope at sample 0 of the least-squares quadratic through the first
///   min(N, 20) samples of q (an encoder's velocity estimate reads 0 at the first sample,
///   whatever the motion), else the first sample of w; searched within
///   max(1e-3, 0.25 x the velocity's spread, 0.5 |w0|), the spread being that of w, else of the
///   differences of q.
InitialStateGuess guess_initial_state(const Eigen::VectorXd* q, const Eigen::VectorXd* w,
                                      double Ts);

}  // namespace axisid::ident::detail

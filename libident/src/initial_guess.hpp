// Initial guesses derived from the data by linear least squares (no hand-given start):
// ARX(2,2) for the current loop, a (h, d) grid with a first-order ARX for the play/dead-zone
// mechanics, and IDIM-LS (inverse dynamic model, least squares) for Coulomb/viscous axes.
// Private to libident.
#pragma once

#include <Eigen/Core>

#include <optional>
#include <vector>

namespace axisid::ident::detail {

struct ElectronicGuess {
  double K, w0, xi;
};
/// From (u, i) sampled at Ts; std::nullopt when the fit gives no stable oscillatory pair.
std::optional<ElectronicGuess> guess_electronic(const std::vector<Eigen::VectorXd>& u,
                                                const std::vector<Eigen::VectorXd>& i,
                                                const std::vector<double>& Ts);

struct DeadzoneGuess {
  double h, d, k, T;
};
/// From (i, w) logs: best (h, d) on a grid, each with the least-squares first-order mechanics.
std::optional<DeadzoneGuess> guess_deadzone(const std::vector<Eigen::VectorXd>& i,
                                            const std::vector<Eigen::VectorXd>& w,
                                            const std::vector<double>& Ts);

struct FrictionGuess {
  double M, Fv_pos, Fv_neg, Fc_pos, Fc_neg, offset;
};
/// IDIM-LS: force = M a + Fv w + Fc sign(w) + offset, with w and a from the position filtered
/// forward-backward (Butterworth, 4th order, cutoff_hz) and central differences. With
/// `asymmetric`, separate Fv and Fc for each direction and no offset column (it is not separable
/// from the two Coulomb levels while moving): offset 0, absorbed into Fc_pos and Fc_neg.
std::optional<FrictionGuess> guess_friction(const std::vector<Eigen::VectorXd>& force,
                                            const std::vector<Eigen::VectorXd>& q,
                                            const std::vector<double>& Ts, bool asymmetric,
                                            double cutoff_hz = 20.0);

}  // namespace axisid::ident::detail

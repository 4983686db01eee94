// Forward sensitivities of the exact path (axisid/axis/sensitivity.hpp): the state's
// derivatives S = dz/dtheta are carried beside the trajectory, piece by piece as the exact
// integrator reports it (TrajectoryObserver), with the saltation correction at every event.
#include "axisid/axis/sensitivity.hpp"

#include <unsupported/Eigen/MatrixFunctions>

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <numbers>
#include <stdexcept>

#include <fmt/format.h>

#include "axisid/axis/errors.hpp"
#include "hybrid_plant.hpp"
#include "integrator.hpp"
#include "trajectory_record.hpp"

namespace axisid::axis {

std::string SensitivityRequest::check(const AxisModel& model) const {
  const auto used = structure_parameters(model.structure());
  for (std::size_t a = 0; a < parameters.size(); ++a) {
    const Param p = parameters[a];
    if (p != Param::i_max && std::find(used.begin(), used.end(), p) == used.end()) {
      return fmt::format("sensitivity requested for '{}', which this model structure does not use",
                         parameter_name(p));
    }
    for (std::size_t b = 0; b < a; ++b)
      if (parameters[b] == p) {
        return fmt::format("sensitivity requested twice for '{}'", parameter_name(p));
      }
  }
  return {};
}

namespace detail {
namespace {

// At most kMaxColumns derivatives: fixed-capacity storage, so the per-sample arithmetic never
// allocates (a heap allocation per sample cost more than the arithmetic).
constexpr int kMaxColumns = 32;
constexpr int S_ = S;  // the slope row: it and the constant row of S are zero
// Row-major: a sample's propagation sweeps the columns of a row at once (sensitivity.cpp,
// propagate()), and the outputs copy rows.
using Sens = Eigen::Matrix<double, kAug, Eigen::Dynamic, Eigen::RowMajor, kAug, kMaxColumns>;
using RowX = Eigen::Matrix<double, 1, Eigen::Dynamic, Eigen::RowMajor, 1, kMaxColumns>;

// Whether every entry of S is finite, checked after every sample, in one vectorised pass over
// its storage (kAug rows of cols() entries, a multiple of 8): x * 0 is 0 for a finite x and NaN
// for an infinite or NaN one, so the sums are NaN exactly when an entry is not finite. Eigen's
// allFinite() branches on each entry (a replayed run on DATA_EMPS: 1.23 ms with it, 1.10 now).
bool all_finite(const Sens& s) {
  using Block = Eigen::Array<double, 8, 1>;
  static_assert(kAug % 8 == 0);
  Block acc = Block::Zero();
  for (Eigen::Index k = 0; k < s.size(); k += 8) acc += Eigen::Map<const Block>(s.data() + k) * 0.0;
  return !std::isnan(acc.sum());
}

// Parameters that are > 0 (or != 0) in every valid model: their difference step is relative.
bool relative_step(Param p) {
  switch (p) {
    case Param::K:
    case Param::w0:
    case Param::xi:
    case Param::k:
    case Param::T:
    case Param::M: return true;
    default: return false;
  }
}

// S = dz/dtheta along the trajectory the exact integrator reports.
class SensitivityTracker final : public TrajectoryObserver {
 public:
  SensitivityTracker(const HybridPlant& plant, const SensitivityRequest& req)
      : plant_(plant), np_(static_cast<int>(req.parameters.size())), nc_(req.columns()) {
    S.setZero(kAug, nc_);
    int c = np_;
    if (req.initial_q) S(Q, c++) = 1.0;
    if (req.initial_w) S(W, c++) = 1.0;
    dtau_.setZero(nc_);
    const AxisModel& base = plant.model();
    for (int j = 0; j < np_; ++j) {
      const Param p = req.parameters[j];
      const double v = base[p];
      const double h = 1e-6 * (relative_step(p) ? std::abs(v) : std::max(std::abs(v), 1.0));
      AxisModel plus = base, minus = base;
      plus.set(p, v + h);
      minus.set(p, v - h);
      const bool ok_plus = plus.check().empty(), ok_minus = minus.check().empty();
      if (!ok_plus && !ok_minus) {
        throw std::invalid_argument(
            fmt::format("cannot differentiate with respect to '{}' at {} (no valid neighbour)",
                        parameter_name(p), v));
      }
      plus_.push_back(std::make_unique<HybridPlant>(ok_plus ? plus : base));
      minus_.push_back(std::make_unique<HybridPlant>(ok_minus ? minus : base));
      const double span = (ok_plus ? h : 0.0) + (ok_minus ? h : 0.0);
      inv_span_.push_back(1.0 / span);
      dh_.push_back((plus_.back()->play_width() - minus_.back()->play_width()) / span);
    }
  }

  void set_nominal_step(double dt) { nominal_dt_ = dt; }

  // di/dtheta at state z in mode m (row over the columns).
  RowX d_current(const Vec& z, const Mode& m) {
    const Deriv& d = deriv(m);
    RowX r = plant_.data(m).row_i * S;
    for (int j = 0; j < np_; ++j) r(j) += d.drow_i[j].dot(z);
    return r;
  }

  // Before HybridPlant::restart_fixup(z, m): the same snap of the play state, differentiated.
  void restart_fixup(const Vec& z, const Mode& m) {
    if (!plant_.deadzone() || m.play == Play::hold) return;
    const double i = plant_.current(z, m), h = plant_.play_width();
    switch (m.play) {
      case Play::direct: S.row(P) = d_current(z, m); break;
      case Play::up:
        if (i - h / 2 > z(P)) S.row(P) = d_current(z, m) - 0.5 * dh_row();
        break;
      case Play::down:
        if (i + h / 2 < z(P)) S.row(P) = d_current(z, m) + 0.5 * dh_row();
        break;
      case Play::hold: break;
    }
  }

  void flow(const Mode& m, const Vec& z0, double tau) override {
    if (tau <= 0) return;
    Deriv& d = deriv(m);
    const double eps = tau - nominal_dt_;
    if (nominal_dt_ > 0 && std::abs(eps) <= 1e-3 * nominal_dt_ &&
        std::abs(eps) * plant_.data(m).norm <= 1e-3) {
      // A whole sample. A jittering clock's step shares the cached blocks of the nominal step:
      // a small jitter is folded into them (below), a larger one carried by the series first.
      if (d.dt != nominal_dt_) build_propagator(d, m, nominal_dt_);
      // Only rows X1..Q move (U holds, S and the constant have zero derivative), and rows S
      // and ONE of the sensitivities are zero: per column, the rows of Phi that are not the
      // identity on their non-zero columns, plus Psi z0 (build_propagator lists them).
      // A clock's jitter eps with |M eps| <= 1e-7 (a log's clock: DATA_EMPS's 1.6e-8 s, |M eps|
      // ~ 5e-8) is folded in at first order, exp(Mbig (dt + eps)) = exp(Mbig dt) (I + eps Mbig)
      // with Mbig = [[M, 0], [dM, M]]: Phi + eps Phi M on S and Psi + eps (Psi M + Phi dM) on
      // z0 (the second-order term, below 5e-15 of the sample's step per sample, is left out). A
      // larger jitter is carried by the series first (jitter()).
      Vec z_eps = z0;
      double e1 = eps;
      // |M| without the slope's column when the input is held (rows S of z and S are zero).
      const double norm = z0(S_) == 0.0 ? plant_.data(m).norm_held : plant_.data(m).norm;
      if (eps != 0 && std::abs(eps) * norm > 1e-7) {
        z_eps = jitter(d, m, z0, eps);
        e1 = 0;
      }
      const Pack& pack = z_eps(S_) == 0.0 ? d.held : d.full;
      if (e1 == 0.0) {
        propagate<false>(pack, z_eps, 0.0);
      } else {
        propagate<true>(pack, z_eps, e1);
      }
      return;
    }
    taylor(d, m, z0, tau);
  }

  void event_begin(const Mode& m, const Vec& z, const Guard& g) override {
    const ModeData& md = plant_.data(m);
    const Deriv& d = deriv(m);
    const auto gi = static_cast<std::size_t>(&g - md.guards.data());
    const double slope = g.row_d.dot(z);  // dG/dt = row . M z
    RowX numer = g.row * S;
    if (gi < d.dguard.size()) {
      for (int j = 0; j < np_; ++j) numer(j) += d.dguard[gi][j].dot(z);
    }
    // A grazing event (slope ~ 0) has no finite time derivative: it is left without correction.
    const double scale = g.row.cwiseAbs().dot(z.cwiseAbs()) + 1e-300;
    dtau_ = std::abs(slope) > 1e-12 * scale / std::max(nominal_dt_, 1e-12) ? RowX(-numer / slope)
                                                                           : RowX::Zero(nc_);
    const Vec f_minus = md.M.lazyProduct(z);
    S.noalias() += f_minus * dtau_;
  }

  void transition(const Mode& before, const Vec& z, std::uint8_t tr) override {
    switch (tr) {
      case kPlayToUp: S.row(P) = d_current(z, before) - 0.5 * dh_row(); break;
      case kPlayToDown: S.row(P) = d_current(z, before) + 0.5 * dh_row(); break;
      case kFricFromPos:
      case kFricFromNeg: S.row(W).setZero(); break;
      default: break;
    }
  }

  void event_end(const Mode& m, const Vec& z) override {
    const Vec f_plus = plant_.data(m).M.lazyProduct(z);
    S.noalias() -= f_plus * dtau_;
    dtau_.setZero();
  }

  Sens S;

 private:
  // Rows among X1..Q that move over a sample; the columns (< S) of Phi and Phi M, and those of
  // the Psi_j and Psi_j M + Phi dM_j, that are non-zero on them (the slope's left out for a
  // held input). On the moving rows: Phi and Phi M dense (row k, column c), and the Psi blocks
  // transposed, [row k][column c][parameter j], so that a column's terms of every parameter
  // are contiguous.
  struct Pack {
    int nrows = 0, ncols = 0, npsi = 0;
    std::array<int, 5> rows{};
    std::array<int, 6> cols{};
    std::array<int, kAug> psi_cols{};
    double phi_p[5][kAug] = {}, phim_p[5][kAug] = {};
    int stride = 0;  // of the parameter index: np rounded up to a multiple of 4
    std::vector<double> psi_t, psim_t;
  };

  struct Deriv {
    std::vector<Mat> dM;
    std::vector<Row> drow_i;
    std::vector<std::vector<Row>> dguard;  // [guard][parameter], empty when guards differ
    double dt = -1.0;
    Mat phi, phim;               // Phi = exp(M dt) and Phi M
    std::vector<Mat> psi, psim;  // Psi_j = dPhi/dtheta_j and Psi_j M + Phi dM_j
    // The blocks that propagate() reads, packed: `full` for any input, `held` for a held one
    // (z(S) = 0), where the slope's column is left out and a row that moves only through it
    // (the current of static electronics follows the input's slope) does not move.
    Pack full, held;
    // The non-zero entries of each dM_j (those of M are ModeData::m_nz), for the short series
    // over a clock's jitter.
    std::vector<std::vector<MatEntry>> dm_nz;
  };

  // S over a whole sample on the moving rows: Phi S + Psi z, plus e1 (Phi M S + (Psi M + Phi dM)
  // z) with kJitter (see flow()), from the packed blocks of build_propagator, in blocks of four
  // columns.
  template <bool kJitter>
  void propagate(const Pack& d, const Vec& z, double e1) {
    int j0 = 0;
    for (; j0 + 4 <= nc_; j0 += 4) propagate_columns<kJitter, 4>(d, z, e1, j0);
    for (; j0 < nc_; ++j0) propagate_columns<kJitter, 1>(d, z, e1, j0);
  }

  // The moving rows on the columns [j0, j0 + kW), which no other call reads: every row's new
  // values are formed (in registers, row by row) before any is written, as the rows feed each
  // other.
  template <bool kJitter, int kW>
  void propagate_columns(const Pack& d, const Vec& z, double e1, int j0) {
    double y[5][kW];
    for (int k = 0; k < d.nrows; ++k) {
      double acc[kW] = {};
      for (int q = 0; q < d.ncols; ++q) {
        const int c = d.cols[q];
        const double a = kJitter ? d.phi_p[k][c] + e1 * d.phim_p[k][c] : d.phi_p[k][c];
        const double* sc = S.row(c).data() + j0;
        for (int t = 0; t < kW; ++t) acc[t] += a * sc[t];
      }
      if (j0 < np_) {  // the parameters' Psi z terms (zero-padded past np_ to a multiple of 4)
        for (int q = 0; q < d.npsi; ++q) {
          const int c = d.psi_cols[q];
          const double zc = z(c), ze = e1 * zc;
          const auto at = (static_cast<std::size_t>(k) * kAug + c) * d.stride + j0;
          const double* pq = d.psi_t.data() + at;
          const double* mq = d.psim_t.data() + at;
          for (int t = 0; t < kW; ++t) {
            acc[t] += pq[t] * zc;
            if constexpr (kJitter) acc[t] += mq[t] * ze;
          }
        }
      }
      for (int t = 0; t < kW; ++t) y[k][t] = acc[t];
    }
    for (int k = 0; k < d.nrows; ++k) {
      double* row = S.row(d.rows[k]).data() + j0;
      for (int t = 0; t < kW; ++t) row[t] = y[k][t];
    }
  }

  static void sparse_add(const std::vector<MatEntry>& a, const double* x, double* y) {
    for (const auto& e : a) y[e.r] += e.v * x[e.c];
  }

  // (z, S) carried over a clock's jitter eps (of either sign) too large to be folded into the
  // sample's propagator (|M eps| > 1e-7: a log's clock on a fast current loop, |M| ~ w0^2, or
  // a step of a first-order hold). Two terms of the series, exact to (|M| eps)^3 / 6 (<= 2e-10
  // below the threshold),
  // on the non-zero entries of M and dM (a handful of the 64): the general series cost ten
  // times the sample's propagation.
  Vec jitter(const Deriv& d, const Mode& m, const Vec& z0, double eps) {
    if (std::abs(eps) * plant_.data(m).norm > 1e-3) return taylor(d, m, z0, eps);
    const std::vector<MatEntry>& m_nz = plant_.data(m).m_nz;
    Vec z1 = Vec::Zero(), z2 = Vec::Zero();
    sparse_add(m_nz, z0.data(), z1.data());
    sparse_add(m_nz, z1.data(), z2.data());
    const double h2 = 0.5 * eps * eps;
    for (int j = 0; j < nc_; ++j) {
      Vec s1 = Vec::Zero(), s2 = Vec::Zero();
      const Vec sj = S.col(j);
      sparse_add(m_nz, sj.data(), s1.data());
      if (j < np_) sparse_add(d.dm_nz[j], z0.data(), s1.data());
      sparse_add(m_nz, s1.data(), s2.data());
      if (j < np_) sparse_add(d.dm_nz[j], z1.data(), s2.data());
      S.col(j) += eps * s1 + h2 * s2;
    }
    return z0 + eps * z1 + h2 * z2;
  }

  RowX dh_row() const {
    RowX r = RowX::Zero(nc_);
    for (int j = 0; j < np_; ++j) r(j) = dh_[j];
    return r;
  }

  Deriv& deriv(const Mode& m) {
    auto& slot = cache_[m.key()];
    if (slot) [[likely]]
      return *slot;
    slot = std::make_unique<Deriv>();
    Deriv& d = *slot;
    const ModeData& md = plant_.data(m);
    d.dguard.assign(md.guards.size(), std::vector<Row>(np_, Row::Zero()));
    for (int j = 0; j < np_; ++j) {
      const ModeData& a = plus_[j]->data(m);
      const ModeData& b = minus_[j]->data(m);
      d.dM.push_back((a.M - b.M) * inv_span_[j]);
      d.drow_i.push_back((a.row_i - b.row_i) * inv_span_[j]);
      const bool same = a.guards.size() == md.guards.size() && b.guards.size() == md.guards.size();
      for (std::size_t g = 0; same && g < md.guards.size(); ++g) {
        if (a.guards[g].transition != md.guards[g].transition ||
            b.guards[g].transition != md.guards[g].transition)
          continue;
        d.dguard[g][j] = (a.guards[g].row - b.guards[g].row) * inv_span_[j];
      }
    }
    for (int j = 0; j < np_; ++j) d.dm_nz.push_back(nonzero_entries(d.dM[j]));
    return d;
  }

  // Van Loan: exp([[M, 0], [dM, M]] dt) = [[Phi, 0], [Psi, Phi]], Psi = dPhi/dtheta.
  void build_propagator(Deriv& d, const Mode& m, double dt) {
    const Mat& M = plant_.data(m).M;
    d.phi = (M * dt).exp();
    d.psi.resize(np_);
    Eigen::Matrix<double, 2 * kAug, 2 * kAug> big;
    for (int j = 0; j < np_; ++j) {
      big.setZero();
      big.topLeftCorner<kAug, kAug>() = M * dt;
      big.bottomRightCorner<kAug, kAug>() = M * dt;
      big.bottomLeftCorner<kAug, kAug>() = d.dM[j] * dt;
      const Eigen::Matrix<double, 2 * kAug, 2 * kAug> e = big.exp();
      d.psi[j] = e.bottomLeftCorner<kAug, kAug>();
    }
    d.phim = d.phi * M;
    d.psim.resize(np_);
    for (int j = 0; j < np_; ++j) d.psim[j] = d.psi[j] * M + d.phi * d.dM[j];
    pack(d, false, d.full);
    pack(d, true, d.held);
    d.dt = dt;
  }

  void pack(const Deriv& d, bool held, Pack& p) const {
    auto column = [&](int c) { return !held || c != S_; };
    p.nrows = p.ncols = p.npsi = 0;
    for (int r = 0; r < 5; ++r) {
      bool moves = false;
      for (int c = 0; c < kAug; ++c) {
        if (!column(c)) continue;
        moves = moves || d.phi(r, c) != (r == c ? 1.0 : 0.0) || d.phim(r, c) != 0.0;
        for (int j = 0; j < np_; ++j)
          moves = moves || d.psi[j](r, c) != 0.0 || d.psim[j](r, c) != 0.0;
      }
      if (moves) p.rows[p.nrows++] = r;
    }
    for (int c = 0; c < kAug; ++c) {
      if (!column(c)) continue;
      bool phi_nz = false, psi_nz = false;
      for (int k = 0; k < p.nrows; ++k) {
        phi_nz = phi_nz || d.phi(p.rows[k], c) != 0.0 || d.phim(p.rows[k], c) != 0.0;
        for (int j = 0; j < np_; ++j)
          psi_nz = psi_nz || d.psi[j](p.rows[k], c) != 0.0 || d.psim[j](p.rows[k], c) != 0.0;
      }
      if (phi_nz && c < S_) p.cols[p.ncols++] = c;
      if (psi_nz) p.psi_cols[p.npsi++] = c;
    }
    p.stride = (np_ + 3) / 4 * 4;
    p.psi_t.assign(static_cast<std::size_t>(5) * kAug * p.stride, 0.0);
    p.psim_t.assign(p.psi_t.size(), 0.0);
    for (int k = 0; k < p.nrows; ++k) {
      const int r = p.rows[k];
      for (int c = 0; c < kAug; ++c) {
        p.phi_p[k][c] = d.phi(r, c);
        p.phim_p[k][c] = d.phim(r, c);
        for (int j = 0; j < np_; ++j) {
          const auto at = (static_cast<std::size_t>(k) * kAug + c) * p.stride + j;
          p.psi_t[at] = d.psi[j](r, c);
          p.psim_t[at] = d.psim[j](r, c);
        }
      }
    }
  }

  // Taylor series of (z, S) over tau (of either sign): z' = M z, S_j' = M S_j + dM_j z.
  // Returns z(tau). Substeps of |M| h <= 0.5; the terms are fixed-size products, column by
  // column, coefficient-based (Eigen sends an 8x8 times 8 product to its general gemv kernel,
  // which cost more than the arithmetic here: a
  // log's jittering clock sends almost every sample here, DATA_EMPS's t by about 1.6e-8 s).
  Vec taylor(const Deriv& d, const Mode& m, const Vec& z0, double tau) {
    const ModeData& md = plant_.data(m);
    const int n = std::max(1, static_cast<int>(std::ceil(md.norm * std::abs(tau) / 0.5)));
    const double h = tau / n;
    Vec z = z0;
    for (int s = 0; s < n; ++s) {
      // The z terms first (they feed the S terms): tz[k] = (h M)^k z / k!.
      std::array<Vec, 31> tz;
      tz[0] = z;
      int K = 30;
      for (int k = 1; k <= 30; ++k) {
        tz[k] = md.M.lazyProduct(tz[k - 1]) * (h / k);
        if (tz[k].cwiseAbs().maxCoeff() <= 1e-18 * z.cwiseAbs().maxCoeff()) {
          K = k;
          break;
        }
      }
      Vec sz = tz[0];
      for (int k = 1; k <= K; ++k) sz += tz[k];
      for (int j = 0; j < nc_; ++j) {
        Vec tS = S.col(j), sS = tS;
        const double big = tS.cwiseAbs().maxCoeff();
        for (int k = 1; k <= 30; ++k) {
          Vec next = md.M.lazyProduct(tS);
          if (j < np_ && k <= K + 1) next += d.dM[j].lazyProduct(tz[k - 1]);
          tS = next * (h / k);
          sS += tS;
          if (k > K && tS.cwiseAbs().maxCoeff() <= 1e-18 * std::max(big, sS.cwiseAbs().maxCoeff()))
            break;
        }
        S.col(j) = sS;
      }
      z = sz;
    }
    return z;
  }

  const HybridPlant& plant_;
  int np_, nc_;
  double nominal_dt_ = -1.0;
  std::vector<std::unique_ptr<HybridPlant>> plus_, minus_;
  std::vector<double> inv_span_, dh_;
  std::array<std::unique_ptr<Deriv>, kModeKeys> cache_;
  RowX dtau_;
};

// The derivative of the discrete controller's command with respect to the columns, along the
// branches its last step took (Controller::branches()); the measured position's derivative is
// that of the plant's (quantisation as identity).
class ControllerTangent {
 public:
  ControllerTangent(const ControllerConfig& cfg, const RowX& dq_m0)
      : cfg_(cfg),
        dq_prev_(dq_m0),
        dqf_prev_(dq_m0),
        dw_m_(RowX::Zero(dq_m0.size())),
        dw_filt_(dw_m_),
        dintegral_(dw_m_) {}

  RowX step(const Controller::Branches& b, const RowX& dq_m) {
    const double Ts = cfg_.Ts;
    RowX dw_raw;
    if (cfg_.sensor.velocity == VelocityEstimate::averaged) {
      const RowX dqf = 0.5 * (dq_m + dq_prev_);
      dw_raw = (dqf - dqf_prev_) / Ts;
      dqf_prev_ = dqf;
    } else {
      dw_raw = (dq_m - dq_prev_) / Ts;
    }
    dq_prev_ = dq_m;
    if (cfg_.sensor.velocity_filter_hz > 0) {
      const double a = 1.0 - std::exp(-2 * std::numbers::pi * cfg_.sensor.velocity_filter_hz * Ts);
      dw_filt_ += a * (dw_raw - dw_filt_);
      dw_m_ = dw_filt_;
    } else {
      dw_m_ = dw_raw;
    }
    auto velocity_pi = [&](const RowX& dw_ref) {
      const RowX de = dw_ref - dw_m_;
      RowX du = b.saturated ? RowX(RowX::Zero(de.size())) : RowX(cfg_.kp * de + dintegral_);
      if (b.integrated) dintegral_ += cfg_.ki * Ts * de;
      return du;
    };
    switch (cfg_.type) {
      case ControllerType::none: return RowX::Zero(dq_m.size());
      case ControllerType::velocity_pi: return velocity_pi(RowX::Zero(dq_m.size()));
      case ControllerType::position_p_velocity_pi:
        return velocity_pi(b.reference_clamped ? RowX(RowX::Zero(dq_m.size()))
                                               : RowX(-cfg_.kpos * dq_m));
      case ControllerType::cascade_p_pd:
        if (b.saturated) return RowX::Zero(dq_m.size());
        return -cfg_.kp * cfg_.kv * dq_m - cfg_.kv * dw_m_;
    }
    return RowX::Zero(dq_m.size());
  }
  const RowX& measured_velocity() const { return dw_m_; }

 private:
  ControllerConfig cfg_;
  RowX dq_prev_, dqf_prev_, dw_m_, dw_filt_, dintegral_;
};

// The n values of a row, four at a time: the per-sample copies of the loop below, which GCC
// would otherwise turn into calls of memcpy (a tenth of a sensitivity run on DATA_EMPS).
inline void copy_columns(const double* from, double* to, int n) {
  int j = 0;
  for (; j + 4 <= n; j += 4)
    Eigen::Map<Eigen::Array4d>(to + j) = Eigen::Map<const Eigen::Array4d>(from + j);
  for (; j < n; ++j) to[j] = from[j];
}

// The sample loop of AxisSimulator (set_input, then advance) with the tracker attached, fused
// as the plain exact path is (simulator.cpp, fused_exact): a sample whose guards are positive at
// its start and stay so over the step is one fast step and one flow of the tracker; any other
// takes the general route (make_consistent, then the integrator, both observed).
// `command(k, q_m, dq_m, du)` returns {u, slope} and sets du (left as it is when the input does
// not depend on the columns); `measured(k, q_m, dq_m, dw_m)` returns w_m and sets *dw_m when
// dw_m is not null; `step(k)` the length of sample k.
// A non-null `replay` is a record of the plain run of the same point, whose outputs r.sim holds
// (TrajectoryRecord::Data::matches): each sample's state and mode are then taken from it and
// from r.sim instead of being simulated again (a sample that took the one-product step is only
// the tracker's flow; one that took the general path is run again, observed, from its kept
// state), and r.sim is left as the plain run wrote it. The same numbers as without.
template <typename Command, typename Measured, typename Step>
void run_with_sensitivities(SensitivityResult& r, const AxisModel& model, const Eigen::VectorXd& t,
                            const SensorConfig& sensor, const SimulationOptions& opt,
                            const InitialState& x0, const SensitivityRequest& req,
                            double nominal_dt, Command&& command, Measured&& measured, Step&& step,
                            const TrajectoryRecord::Data* replay = nullptr) {
  if (auto msg = opt.check(); !msg.empty()) throw std::invalid_argument(msg);
  if (opt.integrator != IntegratorKind::exact) {
    throw std::invalid_argument(fmt::format("sensitivities need the exact integrator (got '{}')",
                                            to_string(opt.integrator)));
  }
  if (auto msg = req.check(model); !msg.empty()) throw std::invalid_argument(msg);
  r.replayed = replay != nullptr;
  const HybridPlant plant(model);
  auto integrator = make_exact_integrator(plant, opt, nominal_dt);
  ExactFastStep fast(plant, nominal_dt);
  SensitivityTracker tr(plant, req);
  tr.set_nominal_step(nominal_dt);
  std::vector<SwitchEvent> log;
  std::vector<SwitchEvent>* ev = opt.record_events && !replay ? &log : nullptr;
  long n_events = 0;
  Vec z = start_state(x0);
  Mode mode = plant.initial_mode(z);
  plant.make_consistent(z, mode, 0.0, ev, &tr);
  std::size_t general_at = 0;  // the replay's next kept general sample
  // Starting stuck, the velocity is held at 0 whatever its requested initial value.
  if (mode.fric == Fric::stick) tr.S.row(W).setZero();

  const Eigen::Index n = t.size();
  const int nc = req.columns();
  auto& s = r.sim;
  for (auto* v : {&s.t, &s.u, &s.i, &s.w, &s.q, &s.q_m, &s.w_m}) v->resize(n);
  if (!replay) s.run = 0;  // until the run completes
  const auto& want = req.outputs;
  r.du.resize(want.u ? n : 0, nc);
  r.di.resize(want.i ? n : 0, nc);
  r.dw.resize(want.w ? n : 0, nc);
  r.dq.resize(want.q ? n : 0, nc);
  r.dw_m.resize(want.w_m ? n : 0, nc);
  RowX dqm = RowX::Zero(nc), du = RowX::Zero(nc), dwm = RowX::Zero(nc);
  double time = 0.0;
  for (Eigen::Index k = 0; k < n; ++k) {
    bool replay_fast = false;
    if (replay) {
      const auto kk = static_cast<std::size_t>(k);
      const std::uint16_t st = replay->step[kk];
      mode = mode_from_key(st & TrajectoryRecord::Data::kKey);
      if (st & TrajectoryRecord::Data::kGeneral) {
        z = replay->general[general_at++];
      } else {
        replay_fast = true;
        z(W) = s.w(k);
        z(Q) = s.q(k);
      }
      const auto& in = replay->inner_moves ? replay->inner[kk] : replay->inner0;
      z(X1) = in[0];
      z(X2) = in[1];
      z(P) = in[2];
    }
    const double qm = sensor.quantize(z(Q));
    copy_columns(tr.S.row(Q).data(), dqm.data(), nc);
    const auto [u, slope] = command(k, qm, dqm, du);
    if (!std::isfinite(u) || !std::isfinite(slope)) {
      throw NumericalError(fmt::format("input is not finite at t = {} s (u = {})", time, u));
    }
    z(U) = u;
    z(S) = slope;
    copy_columns(du.data(), tr.S.row(U).data(), nc);  // row S stays zero: the slope is data
    tr.restart_fixup(z, mode);
    plant.restart_fixup(z, mode);
    const bool last = k + 1 == n;
    const double dt = last ? 0.0 : step(k);
    const Vec z0 = z;  // the sample's start (a fast sample advances z at once)
    double i0 = 0;
    int state = 0;
    if (replay_fast) {
      // Where the plain run's step rebuilt the caches, the same rebuild (elsewhere it only
      // looked them up).
      if (replay->step[static_cast<std::size_t>(k)] & TrajectoryRecord::Data::kRebuilt)
        fast.prepare(mode, dt);
    } else {
      state = (last || slope != 0.0) ? 1 : fast.sample(z, mode, dt, &i0);
    }
    const Vec* at = &z0;
    if (state == 1) {
      const auto before = log.size();
      plant.make_consistent(z, mode, time, ev, &tr);
      n_events += static_cast<long>(log.size() - before);
      i0 = plant.current(z, mode);
      at = &z;
      state = last ? 0 : 2;
    }
    const double wm = measured(k, qm, dqm, want.w_m ? &dwm : nullptr);
    if (!replay) {  // a replay leaves the plain run's outputs
      s.t(k) = t(k);
      s.u(k) = u;
      s.i(k) = i0;
      s.w(k) = (*at)(W);
      s.q(k) = (*at)(Q);
      s.q_m(k) = qm;
      s.w_m(k) = wm;
    }
    if (want.u) r.du.row(k) = du;
    if (want.i) r.di.row(k) = tr.d_current(*at, mode);
    if (want.w) r.dw.row(k) = tr.S.row(W);
    if (want.q) r.dq.row(k) = tr.S.row(Q);
    if (want.w_m) r.dw_m.row(k) = dwm;
    if (last) break;
    if (state == 0) {
      tr.flow(mode, z0, dt);  // z is already at the end of the step
    } else {
      integrator->integrate(z, mode, time, dt, &n_events, ev, &tr);
    }
    time += dt;
    if (replay) {  // the plain run checked the state
      if (!all_finite(tr.S)) {
        throw NumericalError(fmt::format(
            "sensitivities diverged at t = {} s; integrator exact (replayed run)", time));
      }
      continue;
    }
    if (!(std::abs(z(W)) < opt.blowup) || !(std::abs(plant.current(z, mode)) < opt.blowup) ||
        !std::isfinite(z(Q)) || !all_finite(tr.S)) {
      throw NumericalError(fmt::format(
          "simulation diverged at t = {} s (|w| = {}, |i| = {}; limit {}); integrator exact", time,
          std::abs(z(W)), std::abs(plant.current(z, mode)), opt.blowup));
    }
  }
  if (replay) return;
  s.n_events = n_events;
  s.integrator_steps = 0;
  s.events = std::move(log);
  s.run = next_run_number();
}

}  // namespace
}  // namespace detail

namespace {
void check_columns(const SensitivityRequest& req) {
  if (req.columns() > detail::kMaxColumns) {
    throw std::invalid_argument(fmt::format("at most {} sensitivities at once (asked for {})",
                                            detail::kMaxColumns, req.columns()));
  }
}
}  // namespace

void simulate_open_loop_sensitivities(SensitivityResult& r, const AxisModel& model,
                                      const Eigen::VectorXd& t, const Eigen::VectorXd& u,
                                      const SensitivityRequest& req, const SimulationOptions& opt,
                                      const InitialState& x0, const SensorConfig& sensor,
                                      const TrajectoryRecord* replay) {
  detail::check_sample_times(t);
  check_columns(req);
  if (u.size() != t.size()) {
    throw std::invalid_argument(fmt::format("u has {} samples but t has {}", u.size(), t.size()));
  }
  const Eigen::Index n = t.size();
  const bool foh = opt.hold == InputHold::foh;
  const int nc = req.columns();
  double qm_prev = sensor.quantize(x0.q);
  detail::RowX dqm_prev = detail::RowX::Zero(nc);
  if (req.initial_q) dqm_prev(static_cast<int>(req.parameters.size())) = 1.0;
  detail::run_with_sensitivities(
      r, model, t, sensor, opt, x0, req, detail::mean_step(t),
      [&](Eigen::Index k, double, const detail::RowX&, detail::RowX&) {
        const double slope = (foh && k + 1 < n) ? (u(k + 1) - u(k)) / (t(k + 1) - t(k)) : 0.0;
        return std::pair<double, double>(u(k), slope);  // du stays zero: u is the log's
      },
      [&](Eigen::Index k, double qm, const detail::RowX& dqm, detail::RowX* dwm) {
        const double dt = k > 0 ? t(k) - t(k - 1) : 1.0;
        const double w = k > 0 ? (qm - qm_prev) / dt : 0.0;
        qm_prev = qm;
        if (dwm) {
          if (k > 0) {
            *dwm = (dqm - dqm_prev) / dt;
          } else {
            dwm->setZero();
          }
          dqm_prev = dqm;
        }
        return w;
      },
      [&](Eigen::Index k) { return t(k + 1) - t(k); },
      replay && replay->data().matches(false, model, r.sim, t, u, nullptr, x0, opt, sensor, nullptr)
          ? &replay->data()
          : nullptr);
}

void simulate_closed_loop_sensitivities(SensitivityResult& r, const AxisModel& model,
                                        const ControllerConfig& cfg, const Eigen::VectorXd& t,
                                        const Eigen::VectorXd& reference,
                                        const Eigen::VectorXd& disturbance,
                                        const SensitivityRequest& req, const SimulationOptions& opt,
                                        const InitialState& x0, const TrajectoryRecord* replay) {
  detail::check_sample_times(t);
  check_columns(req);
  if (auto msg = cfg.check(); !msg.empty()) throw std::invalid_argument(msg);
  if (cfg.type == ControllerType::none) {
    throw std::invalid_argument("closed-loop simulation needs a controller (type is 'none')");
  }
  if (reference.size() != t.size()) {
    throw std::invalid_argument(
        fmt::format("reference has {} samples but t has {}", reference.size(), t.size()));
  }
  if (disturbance.size() != 0 && disturbance.size() != t.size()) {
    throw std::invalid_argument(
        fmt::format("disturbance has {} samples but t has {}", disturbance.size(), t.size()));
  }
  Controller ctl(cfg);
  ctl.reset(cfg.sensor.quantize(x0.q));
  detail::RowX dq0 = detail::RowX::Zero(req.columns());
  if (req.initial_q) dq0(static_cast<int>(req.parameters.size())) = 1.0;
  detail::ControllerTangent tangent(cfg, dq0);
  const bool has_d = disturbance.size() != 0;
  detail::run_with_sensitivities(
      r, model, t, cfg.sensor, opt, x0, req, cfg.Ts,
      [&](Eigen::Index k, double qm, const detail::RowX& dqm, detail::RowX& du) {
        double u = ctl.step(reference(k), qm);
        if (has_d) u += disturbance(k);
        du = tangent.step(ctl.branches(), dqm);
        return std::pair<double, double>(u, 0.0);
      },
      [&](Eigen::Index, double, const detail::RowX&, detail::RowX* dwm) {
        if (dwm) *dwm = tangent.measured_velocity();
        return ctl.measured_velocity();
      },
      [&](Eigen::Index) { return cfg.Ts; },
      replay && replay->data().matches(true, model, r.sim, t, reference, &disturbance, x0, opt,
                                       cfg.sensor, &cfg)
          ? &replay->data()
          : nullptr);
}

}  // namespace axisid::axis

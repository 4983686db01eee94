// The linear algebra of CVODE's corrector for affine modes (cvode_integrator.cpp): within a mode
// f(t, y) = A y + b(t), so BDF's implicit equation is linear in the correction and
// (I - gamma A) x = -r solves it exactly. Internal to libaxis; a header of its own so that the
// tests can check both solution paths against each other.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>

namespace axisid::axis::detail {

class AffineCorrector {
 public:
  static constexpr int kN = 5;                 // x1, x2, p, w, q
  using Matrix = std::array<double, kN * kN>;  // row-major

  // The cascade structure of the axis models (electronics -> play -> mechanics -> position):
  // A(0:2, 2:5) = 0 and A(2:5, 2:5) lower triangular. Every mode HybridPlant builds today has
  // it; the LU path is the fallback for any other structure.
  static bool is_cascade(const Matrix& A) {
    for (int r = 0; r < kN; ++r)
      for (int c = std::max(r + 1, 2); c < kN; ++c)
        if (A[r * kN + c] != 0) return false;
    return true;
  }

  // Factors I - gamma A: for a cascade the inverse of the leading 2 x 2 block and the inverse
  // diagonal of the rest, otherwise an LU with partial pivoting. Returns false when the matrix
  // is singular (a step so long that gamma is an inverse eigenvalue of A: CVODE then retries
  // shorter). `A` must outlive the factors (solve_negated reads it for a cascade).
  bool factor(const Matrix& A, double gamma, bool cascade) {
    A_ = &A;
    gamma_ = gamma;
    cascade_ = cascade;
    return cascade ? factor_cascade() : factor_lu();
  }

  // x = -(I - gamma A)^-1 r with the factors of the last successful factor().
  void solve_negated(const double* r, double* x) const {
    if (cascade_) solve_cascade(r, x);
    else solve_lu(r, x);
  }

 private:
  bool factor_lu() {
    const Matrix& A = *A_;
    auto& a = f_;
    for (int i = 0; i < kN * kN; ++i) a[i] = -gamma_ * A[i];
    for (int i = 0; i < kN; ++i) a[i * kN + i] += 1.0;
    for (int k = 0; k < kN; ++k) {
      int p = k;
      for (int i = k + 1; i < kN; ++i)
        if (std::abs(a[i * kN + k]) > std::abs(a[p * kN + k])) p = i;
      piv_[k] = p;
      if (!(std::abs(a[p * kN + k]) > 0)) return false;
      if (p != k)
        for (int j = 0; j < kN; ++j) std::swap(a[k * kN + j], a[p * kN + j]);
      const double inv = 1.0 / a[k * kN + k];
      for (int i = k + 1; i < kN; ++i) {
        const double l = a[i * kN + k] * inv;
        a[i * kN + k] = l;
        if (l != 0)
          for (int j = k + 1; j < kN; ++j) a[i * kN + j] -= l * a[k * kN + j];
      }
    }
    return true;
  }

  // factor_lu swaps whole rows (multipliers included, as LAPACK's getrf), so P A = L U with
  // P = P_{n-1} ... P_0: all the interchanges are applied first, then L, then U. (Interleaving
  // them with the elimination, as LINPACK's gesl does for its own factors, is wrong for these
  // factors as soon as a later pivot moves a row that holds multipliers.)
  void solve_lu(const double* r, double* x) const {
    const auto& a = f_;
    for (int i = 0; i < kN; ++i) x[i] = -r[i];
    for (int k = 0; k < kN; ++k)
      if (piv_[k] != k) std::swap(x[k], x[piv_[k]]);
    for (int k = 0; k < kN; ++k)
      for (int i = k + 1; i < kN; ++i) x[i] -= a[i * kN + k] * x[k];
    for (int i = kN - 1; i >= 0; --i) {
      double v = x[i];
      for (int j = i + 1; j < kN; ++j) v -= a[i * kN + j] * x[j];
      x[i] = v / a[i * kN + i];
    }
  }

  bool factor_cascade() {
    const Matrix& A = *A_;
    const double a00 = 1 - gamma_ * A[0], a01 = -gamma_ * A[1];
    const double a10 = -gamma_ * A[kN], a11 = 1 - gamma_ * A[kN + 1];
    const double det = a00 * a11 - a01 * a10;
    if (!(std::abs(det) > 0)) return false;
    f_[0] = a11 / det;
    f_[1] = -a01 / det;
    f_[2] = -a10 / det;
    f_[3] = a00 / det;
    for (int k = 2; k < kN; ++k) {
      const double d = 1 - gamma_ * A[k * kN + k];
      if (!(std::abs(d) > 0)) return false;
      f_[2 + k] = 1.0 / d;
    }
    return true;
  }

  // The 2 x 2 block, then forward substitution: (1 - g A_kk) x_k = -r_k + g sum_j<k A_kj x_j.
  void solve_cascade(const double* r, double* x) const {
    const Matrix& A = *A_;
    const auto& f = f_;
    x[0] = -(f[0] * r[0] + f[1] * r[1]);
    x[1] = -(f[2] * r[0] + f[3] * r[1]);
    for (int k = 2; k < kN; ++k) {
      double v = -r[k];
      for (int j = 0; j < k; ++j) v += gamma_ * A[k * kN + j] * x[j];
      x[k] = v * f[2 + k];
    }
  }

  const Matrix* A_ = nullptr;
  double gamma_ = 0;
  bool cascade_ = false;
  Matrix f_{};  // LU factors (unit lower triangle below the diagonal) or the cascade's factors
  std::array<int, kN> piv_{};
};

}  // namespace axisid::axis::detail

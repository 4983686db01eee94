// SUNDIALS CVODE back-end (BDF), root finding on the guards of the present mode. Every SUNDIALS
// object lives here, behind RAII.
//
// Only the five dynamic states (x1, x2, p, w, q) are integrated: the held input u and its slope
// are parameters of the interval (u(t) = u0 + slope (t - t0)), so they enter the right-hand side
// and the guards as known functions of time instead of as two more states with zero error.
// CVODE is restarted (CVodeReInit) at every sample, because the held input jumps there, and after
// every located event; each restart starts BDF again at order 1, so the first step is chosen
// from the exact second derivative of the mode's affine dynamics rather than by CVODE's
// finite-difference heuristic.
//
// The corrector equation. Within a mode the right-hand side is affine, f(t, y) = A y + b(t), so
// BDF's implicit equation  ycor - gamma f(t, ypred + ycor) + rl1 zn1 = 0  is linear in the
// correction ycor and (I - gamma A) ycor = -F(0) solves it exactly. nls_solve below is a
// SUNNonlinearSolver (the SUNDIALS interface for exactly this) that does that solve with a 5 x 5
// LU of I - gamma A for the step's own gamma: one right-hand side evaluation per step, no stale
// Jacobian, no SUNMatrix and no linear-solver setup heuristics. CVODE's own convergence test
// still judges every iterate (and sets the correction norm its error test uses); a second
// iterate, whose correction is rounding, is taken when the first correction is too large for
// the test (the step then usually fails CVODE's error test and is retried shorter).
//
// Per-step overhead. With 5 states CVODE's cost is bookkeeping, not arithmetic: the serial
// N_Vector's kernels are written for any length (a loop bound read from the content, branches
// for special coefficients), and CVODE calls about 20 of them per step. The vectors here are
// serial vectors whose hot operations are replaced by kernels for exactly kN entries (the
// SUNDIALS N_Vector ops table is the documented place for that); every vector CVODE uses is a
// clone of y_, so it inherits them. The error weights come from one fused function
// (CVodeWFtolerances) instead of five vector operations, and the corrector uses the cascade
// structure of the modes (electronics -> play -> mechanics -> position) when it is there.
// Together about 2.3x fewer instructions per step (callgrind, docs/simulation.md); the same
// steps, results equal to rounding.

#include <cvode/cvode.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sundials/sundials_nonlinearsolver.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include <fmt/format.h>

#include "affine_corrector.hpp"
#include "integrator.hpp"

namespace axisid::axis::detail {
namespace {

constexpr int kN = 5;  // x1, x2, p, w, q
static_assert(X1 == 0 && X2 == 1 && P == 2 && W == 3 && Q == 4 && U == 5 && S == 6);
static_assert(AffineCorrector::kN == kN);

// A row of A or of a guard, by its nonzero entries (about 8 of A's 25 in the paper's modes);
// dropping exact zeros leaves every finite sum bit-identical.
struct SparseRow {
  int n = 0;
  std::array<int, kN> col{};
  std::array<double, kN> val{};
  template <typename Dense>
  void set(const Dense& row) {
    n = 0;
    for (int c = 0; c < kN; ++c)
      if (row(c) != 0) {
        col[n] = c;
        val[n++] = row(c);
      }
  }
  double dot(const double* x) const {
    double v = 0;
    for (int k = 0; k < n; ++k) v += val[k] * x[col[k]];
    return v;
  }
};

// The mode's dynamics restricted to the integrated states, with the interval's input folded in:
// x' = A x + b + c (t - t0); guards g = r . x + e + f (t - t0).
struct Interval {
  const ModeData* mode = nullptr;
  double t0 = 0, u0 = 0, slope = 0;
  double rtol = 0, atol = 0;  // scalar tolerances, for the weight function
  std::array<double, kN * kN> A{};
  std::array<SparseRow, kN> a_rows;  // A by rows, for the right-hand side
  std::array<double, kN> b{}, c{};
  int ng = 0;                  // guards given to the root finder
  std::vector<SparseRow> gr;   // ng guard rows
  std::vector<double> ge, gf;  // ng, ng
  std::vector<int> guard;      // their indices in mode->guards
};

int rhs(realtype t, N_Vector y, N_Vector ydot, void* user) {
  const Interval& iv = *static_cast<const Interval*>(user);
  const double* x = NV_DATA_S(y);
  double* dx = NV_DATA_S(ydot);
  const double tau = t - iv.t0;
  for (int r = 0; r < kN; ++r) {
    const double v = iv.b[r] + iv.c[r] * tau + iv.a_rows[r].dot(x);
    if (!std::isfinite(v)) return 1;  // recoverable: CVODE retries with a smaller step
    dx[r] = v;
  }
  return 0;
}

int roots(realtype t, N_Vector y, realtype* g, void* user) {
  const Interval& iv = *static_cast<const Interval*>(user);
  const double* x = NV_DATA_S(y);
  const double tau = t - iv.t0;
  for (int j = 0; j < iv.ng; ++j) g[j] = iv.ge[j] + iv.gf[j] * tau + iv.gr[j].dot(x);
  return 0;
}

// Error weights w = 1 / (rtol |y| + atol), what CVodeSStolerances computes, in one pass.
int error_weights(N_Vector y, N_Vector w, void* user) {
  const Interval& iv = *static_cast<const Interval*>(user);
  const double* yp = NV_DATA_S(y);
  double* wp = NV_DATA_S(w);
  // atol > 0 (SimulationOptions::check), so like CVodeSStolerances this never fails; a
  // non-finite state is caught by the right-hand side and CVODE's error test.
  for (int k = 0; k < kN; ++k) wp[k] = 1.0 / (iv.rtol * std::abs(yp[k]) + iv.atol);
  return 0;
}

// ---- vector kernels for exactly kN entries ------------------------------------------------------
// Replacements for the serial N_Vector operations CVODE calls on every step, the same to rounding
// (the serial linear sum computes a (x + y) when a == b, these a x + b y; CVODE's calls use
// coefficients for which both agree); installed only on vectors of length kN.

inline double* data(N_Vector v) { return NV_DATA_S(v); }

void k_linear_sum(realtype a, N_Vector x, realtype b, N_Vector y, N_Vector z) {
  const double *xp = data(x), *yp = data(y);
  double* zp = data(z);
  for (int i = 0; i < kN; ++i) zp[i] = a * xp[i] + b * yp[i];
}
void k_const(realtype c, N_Vector z) {
  double* zp = data(z);
  for (int i = 0; i < kN; ++i) zp[i] = c;
}
void k_prod(N_Vector x, N_Vector y, N_Vector z) {
  const double *xp = data(x), *yp = data(y);
  double* zp = data(z);
  for (int i = 0; i < kN; ++i) zp[i] = xp[i] * yp[i];
}
void k_div(N_Vector x, N_Vector y, N_Vector z) {
  const double *xp = data(x), *yp = data(y);
  double* zp = data(z);
  for (int i = 0; i < kN; ++i) zp[i] = xp[i] / yp[i];
}
void k_scale(realtype c, N_Vector x, N_Vector z) {
  const double* xp = data(x);
  double* zp = data(z);
  for (int i = 0; i < kN; ++i) zp[i] = c * xp[i];
}
void k_abs(N_Vector x, N_Vector z) {
  const double* xp = data(x);
  double* zp = data(z);
  for (int i = 0; i < kN; ++i) zp[i] = std::abs(xp[i]);
}
void k_inv(N_Vector x, N_Vector z) {
  const double* xp = data(x);
  double* zp = data(z);
  for (int i = 0; i < kN; ++i) zp[i] = 1.0 / xp[i];
}
void k_add_const(N_Vector x, realtype b, N_Vector z) {
  const double* xp = data(x);
  double* zp = data(z);
  for (int i = 0; i < kN; ++i) zp[i] = xp[i] + b;
}
realtype k_wsqr_sum(N_Vector x, N_Vector w) {
  const double *xp = data(x), *wp = data(w);
  double sum = 0;
  for (int i = 0; i < kN; ++i) {
    const double v = xp[i] * wp[i];
    sum += v * v;
  }
  return sum;
}
realtype k_wrms_norm(N_Vector x, N_Vector w) { return std::sqrt(k_wsqr_sum(x, w) / kN); }
realtype k_min(N_Vector x) {
  const double* xp = data(x);
  double m = xp[0];
  for (int i = 1; i < kN; ++i) m = std::min(m, xp[i]);
  return m;
}
realtype k_max_norm(N_Vector x) {
  const double* xp = data(x);
  double m = 0;
  for (int i = 0; i < kN; ++i) m = std::max(m, std::abs(xp[i]));
  return m;
}
int k_linear_combination(int n, realtype* c, N_Vector* X, N_Vector z) {
  double acc[kN];
  const double* x0 = data(X[0]);
  for (int i = 0; i < kN; ++i) acc[i] = c[0] * x0[i];
  for (int j = 1; j < n; ++j) {
    const double* xj = data(X[j]);
    for (int i = 0; i < kN; ++i) acc[i] += c[j] * xj[i];
  }
  double* zp = data(z);  // z may be one of the X
  for (int i = 0; i < kN; ++i) zp[i] = acc[i];
  return 0;
}
int k_scale_add_multi(int n, realtype* a, N_Vector x, N_Vector* Y, N_Vector* Z) {
  double xv[kN];
  const double* xp = data(x);
  for (int i = 0; i < kN; ++i) xv[i] = xp[i];
  for (int j = 0; j < n; ++j) {
    const double* yp = data(Y[j]);
    double* zp = data(Z[j]);
    for (int i = 0; i < kN; ++i) zp[i] = a[j] * xv[i] + yp[i];
  }
  return 0;
}
int k_scale_vector_array(int n, realtype* c, N_Vector* X, N_Vector* Z) {
  for (int j = 0; j < n; ++j) {
    const double* xp = data(X[j]);
    double* zp = data(Z[j]);
    for (int i = 0; i < kN; ++i) zp[i] = c[j] * xp[i];
  }
  return 0;
}

void install_fixed_length_kernels(N_Vector v) {
  if (N_VGetLength(v) != kN) throw NumericalError("CVODE: fixed-length kernels on a wrong vector");
  N_Vector_Ops o = v->ops;
  o->nvlinearsum = k_linear_sum;
  o->nvconst = k_const;
  o->nvprod = k_prod;
  o->nvdiv = k_div;
  o->nvscale = k_scale;
  o->nvabs = k_abs;
  o->nvinv = k_inv;
  o->nvaddconst = k_add_const;
  o->nvwrmsnorm = k_wrms_norm;
  o->nvwsqrsumlocal = k_wsqr_sum;
  o->nvmin = k_min;
  o->nvminlocal = k_min;
  o->nvmaxnorm = k_max_norm;
  o->nvmaxnormlocal = k_max_norm;
  o->nvlinearcombination = k_linear_combination;
  o->nvscaleaddmulti = k_scale_add_multi;
  o->nvscalevectorarray = k_scale_vector_array;
}

// ---- the corrector solver for affine modes ---------------------------------------------------

struct AffineNlsContent {
  const Interval* iv = nullptr;
  SUNNonlinSolSysFn sys = nullptr;
  SUNNonlinSolConvTestFn ctest = nullptr;
  void* ctest_data = nullptr;
  N_Vector res = nullptr, delta = nullptr;
  int max_iters = 3, cur_iter = 0;
  bool cascade = false;  // the interval's A has the cascade structure (AffineCorrector)
  long n_iters = 0, n_conv_fails = 0;
  // Factors of I - gamma A for lu_gamma and the interval's mode (lu_mode; null: none valid).
  AffineCorrector corrector;
  double lu_gamma = 0;
  const ModeData* lu_mode = nullptr;
};

AffineNlsContent& content(SUNNonlinearSolver nls) {
  return *static_cast<AffineNlsContent*>(nls->content);
}

SUNNonlinearSolver_Type nls_type(SUNNonlinearSolver) { return SUNNONLINEARSOLVER_ROOTFIND; }

int nls_solve(SUNNonlinearSolver nls, N_Vector, N_Vector ycor, N_Vector w, realtype tol,
              booleantype, void* mem) {
  AffineNlsContent& c = content(nls);
  c.n_iters = 0;  // CVODE adds these counts up after every solve
  c.n_conv_fails = 0;
  double gamma = 0;
  if (CVodeGetCurrentGamma(mem, &gamma) != CV_SUCCESS) return SUN_NLS_MEM_NULL;
  if (gamma != c.lu_gamma || c.iv->mode != c.lu_mode) {
    c.lu_gamma = gamma;
    c.lu_mode = c.iv->mode;
    if (!c.corrector.factor(c.iv->A, gamma, c.cascade)) {
      c.lu_mode = nullptr;
      ++c.n_conv_fails;
      return SUN_NLS_CONV_RECVR;
    }
  }
  for (c.cur_iter = 0; c.cur_iter < c.max_iters; ++c.cur_iter) {
    const int r = c.sys(ycor, c.res, mem);
    if (r != 0) {
      ++c.n_conv_fails;
      return r;  // CVODE's own codes: > 0 recoverable (a non-finite right-hand side), < 0 fatal
    }
    c.corrector.solve_negated(NV_DATA_S(c.res), NV_DATA_S(c.delta));
    N_VLinearSum(1.0, ycor, 1.0, c.delta, ycor);
    ++c.n_iters;
    const int t = c.ctest(nls, ycor, c.delta, tol, w, c.ctest_data);
    if (t == SUN_NLS_SUCCESS) return SUN_NLS_SUCCESS;
    if (t != SUN_NLS_CONTINUE) {
      ++c.n_conv_fails;
      return t;
    }
  }
  ++c.n_conv_fails;
  return SUN_NLS_CONV_RECVR;
}

int nls_set_sys(SUNNonlinearSolver nls, SUNNonlinSolSysFn f) {
  content(nls).sys = f;
  return SUN_NLS_SUCCESS;
}
int nls_set_ctest(SUNNonlinearSolver nls, SUNNonlinSolConvTestFn f, void* data) {
  content(nls).ctest = f;
  content(nls).ctest_data = data;
  return SUN_NLS_SUCCESS;
}
int nls_set_max_iters(SUNNonlinearSolver nls, int n) {
  if (n < 1) return SUN_NLS_ILL_INPUT;
  content(nls).max_iters = n;
  return SUN_NLS_SUCCESS;
}
int nls_num_iters(SUNNonlinearSolver nls, long* n) {
  *n = content(nls).n_iters;
  return SUN_NLS_SUCCESS;
}
int nls_cur_iter(SUNNonlinearSolver nls, int* m) {
  *m = content(nls).cur_iter;
  return SUN_NLS_SUCCESS;
}
int nls_conv_fails(SUNNonlinearSolver nls, long* n) {
  *n = content(nls).n_conv_fails;
  return SUN_NLS_SUCCESS;
}

void silent_error_handler(int, const char*, const char*, char*, void*) {}

class CvodeIntegrator final : public Integrator {
 public:
  CvodeIntegrator(const HybridPlant& plant, const SimulationOptions& opt)
      : plant_(plant), opt_(opt) {
    check(SUNContext_Create(nullptr, &ctx_), "SUNContext_Create");
    y_ = N_VNew_Serial(kN, ctx_);
    mem_ = CVodeCreate(CV_BDF, ctx_);
    nls_ = SUNNonlinSolNewEmpty(ctx_);
    if (!y_ || !mem_ || !nls_) throw NumericalError("CVODE: cannot allocate the solver");
    N_VConst(0.0, y_);
    // Fused vector kernels: one loop for CVODE's multi-vector updates of the Nordsieck array;
    // the hot ones, and the single-vector kernels, then replaced by fixed-length ones.
    N_VEnableFusedOps_Serial(y_, SUNTRUE);
    install_fixed_length_kernels(y_);
    nls_content_.iv = &iv_;
    nls_content_.res = N_VClone(y_);
    nls_content_.delta = N_VClone(y_);
    if (!nls_content_.res || !nls_content_.delta)
      throw NumericalError("CVODE: cannot allocate the solver");
    nls_->content = &nls_content_;
    nls_->ops->gettype = nls_type;
    nls_->ops->solve = nls_solve;
    nls_->ops->setsysfn = nls_set_sys;
    nls_->ops->setctestfn = nls_set_ctest;
    nls_->ops->setmaxiters = nls_set_max_iters;
    nls_->ops->getnumiters = nls_num_iters;
    nls_->ops->getcuriter = nls_cur_iter;
    nls_->ops->getnumconvfails = nls_conv_fails;
    check(CVodeInit(mem_, rhs, 0.0, y_), "CVodeInit");
    check(CVodeSetErrHandlerFn(mem_, silent_error_handler, nullptr), "CVodeSetErrHandlerFn");
    iv_.rtol = opt.rtol;
    iv_.atol = opt.atol;
    check(CVodeWFtolerances(mem_, error_weights), "CVodeWFtolerances");
    check(CVodeSetNonlinearSolver(mem_, nls_), "CVodeSetNonlinearSolver");
    check(CVodeSetUserData(mem_, &iv_), "CVodeSetUserData");
    check(CVodeSetMaxNumSteps(mem_, 100000), "CVodeSetMaxNumSteps");
    // The corrector is solved exactly, so CVODE's convergence test on it only has to agree with
    // its error test: accept a correction the error test can accept (CVODE's default 0.1 would
    // demand a second, rounding-sized iterate on most steps).
    check(CVodeSetNonlinConvCoef(mem_, 1.0), "CVodeSetNonlinConvCoef");
    // CVODE keeps the step size unless it may grow by 1.5 or more (its default), to save
    // Jacobian and factorisation work; here a new factorisation is a 5 x 5 LU, so let every
    // step take the size the error estimate allows (about 15 % fewer steps per sample).
    check(CVodeSetEtaFixedStepBounds(mem_, 0.0, 1.01), "CVodeSetEtaFixedStepBounds");
  }
  ~CvodeIntegrator() override {
    if (mem_) CVodeFree(&mem_);
    if (nls_) {
      nls_->content = nullptr;
      SUNNonlinSolFreeEmpty(nls_);
    }
    if (nls_content_.res) N_VDestroy(nls_content_.res);
    if (nls_content_.delta) N_VDestroy(nls_content_.delta);
    if (y_) N_VDestroy(y_);
    if (ctx_) SUNContext_Free(&ctx_);
  }
  CvodeIntegrator(const CvodeIntegrator&) = delete;
  CvodeIntegrator& operator=(const CvodeIntegrator&) = delete;

  void integrate(Vec& z, Mode& m, double t0, double dt, long* n_events,
                 std::vector<SwitchEvent>* events, TrajectoryObserver*) override {
    const double t_end = t0 + dt;
    const double u0 = z(U), slope = z(S);
    double t = t0;
    restart(z, m, t, t0, u0, slope, t_end);
    for (int n = 0; n < 100000; ++n) {
      realtype tret = t;
      const int flag = CVode(mem_, t_end, y_, &tret, CV_NORMAL);
      if (flag < 0) {
        throw NumericalError(
            fmt::format("CVODE failed at t = {} s with flag {} ({}); tried rtol {}, atol {}", tret,
                        flag, CVodeGetReturnFlagName(flag), opt_.rtol, opt_.atol));
      }
      const double* x = N_VGetArrayPointer(y_);
      for (int k = 0; k < kN; ++k) z(k) = x[k];
      z(U) = u0 + slope * (tret - t0);
      z(S) = slope;
      z(ONE) = 1.0;
      plant_.project(z, m);
      long nst = 0;
      check(CVodeGetNumSteps(mem_, &nst), "CVodeGetNumSteps");
      steps_ += nst;  // since the last restart
      if (flag == CV_ROOT_RETURN) {
        check(CVodeGetRootInfo(mem_, found_.data()), "CVodeGetRootInfo");
        int j = 0;
        while (j < iv_.ng && found_[j] == 0) ++j;
        if (j == iv_.ng) throw NumericalError("CVODE reported a root but no guard");
        t = tret;
        const Guard g = iv_.mode->guards[iv_.guard[j]];
        handle_event(plant_, z, m, g, t, n_events, events);
        if (t_end - t <= 1e-15 * std::max(1.0, std::abs(t_end))) {
          z(U) = u0 + slope * dt;
          return;
        }
        restart(z, m, t, t0, u0, slope, t_end);
        continue;
      }
      z(U) = u0 + slope * dt;  // exactly as the other integrators hold it
      return;
    }
    throw NumericalError("CVODE: too many switching events in one sample");
  }

  long steps() const noexcept override { return steps_; }

 private:
  // Loads the mode and the interval's input, copies the state in and restarts CVODE at t.
  void restart(const Vec& z, const Mode& m, double t, double t0, double u0, double slope,
               double t_end) {
    const ModeData& d = plant_.data(m);
    if (iv_.mode != &d || iv_.u0 != u0 || iv_.slope != slope || iv_.t0 != t0) {
      const bool new_mode = iv_.mode != &d;
      iv_.mode = &d;
      iv_.t0 = t0;
      iv_.u0 = u0;
      iv_.slope = slope;
      for (int r = 0; r < kN; ++r) {
        if (new_mode) {
          for (int c = 0; c < kN; ++c) iv_.A[r * kN + c] = d.M(r, c);
          iv_.a_rows[r].set(d.M.row(r));
        }
        iv_.b[r] = d.M(r, ONE) + d.M(r, U) * u0 + d.M(r, S) * slope;
        iv_.c[r] = d.M(r, U) * slope;
      }
      if (new_mode) {
        nls_content_.cascade = AffineCorrector::is_cascade(iv_.A);
        iv_.guard.clear();
        for (int j = 0; j < static_cast<int>(d.guards.size()); ++j)
          if (!d.guards[j].flow_invariant) iv_.guard.push_back(j);
      }
      const int ng = static_cast<int>(iv_.guard.size());
      if (new_mode) {
        iv_.gr.resize(ng);
        iv_.ge.resize(ng);
        iv_.gf.resize(ng);
      }
      iv_.ng = ng;
      for (int j = 0; j < ng; ++j) {
        const Row& row = d.guards[iv_.guard[j]].row;
        if (new_mode) iv_.gr[j].set(row);
        iv_.ge[j] = row(ONE) + row(U) * u0 + row(S) * slope;
        iv_.gf[j] = row(U) * slope;
      }
    }
    double* x = N_VGetArrayPointer(y_);
    for (int k = 0; k < kN; ++k) x[k] = z(k);
    check(CVodeReInit(mem_, t, y_), "CVodeReInit");
    const int ng = iv_.ng;
    if (ng != n_roots_) {
      check(CVodeRootInit(mem_, ng, ng > 0 ? roots : nullptr), "CVodeRootInit");
      n_roots_ = ng;
      dirs_.assign(ng, -1);  // a guard fires when it decreases through zero
      found_.assign(ng, 0);
    }
    if (ng > 0) check(CVodeSetRootDirection(mem_, dirs_.data()), "CVodeSetRootDirection");
    check(CVodeSetStopTime(mem_, t_end), "CVodeSetStopTime");
    check(CVodeSetInitStep(mem_, initial_step(z, t_end - t)), "CVodeSetInitStep");
  }

  // First step after a restart: BDF restarts at order 1, whose local error is about
  // h^2/2 |x''|; x'' = M^2 z is known exactly for the affine mode. Choose h so that the
  // weighted norm of that error is 0.5 (CVODE's own heuristic aims at the same with x''
  // estimated by finite differences, at the cost of extra right-hand-side evaluations).
  double initial_step(const Vec& z, double span) const {
    const Mat& M = iv_.mode->M;
    const Vec z1 = M * z;
    const Vec z2 = M * z1;
    double sum = 0;
    for (int k = 0; k < kN; ++k) {
      const double w = opt_.rtol * std::abs(z(k)) + opt_.atol;
      const double v = z2(k) / w;
      sum += v * v;
    }
    const double ydd = std::sqrt(sum / kN);
    double h = ydd > 0 ? std::sqrt(2.0 * 0.5 / ydd) : span;
    return std::clamp(h, 1e-12 * std::max(1.0, span), span);
  }

  static void check(int flag, const char* what) {
    if (flag < 0) throw NumericalError(fmt::format("CVODE: {} failed with flag {}", what, flag));
  }

  const HybridPlant& plant_;
  SimulationOptions opt_;
  Interval iv_;
  SUNContext ctx_ = nullptr;
  N_Vector y_ = nullptr;
  void* mem_ = nullptr;
  SUNNonlinearSolver nls_ = nullptr;
  AffineNlsContent nls_content_;
  long steps_ = 0;
  int n_roots_ = 0;
  std::vector<int> dirs_, found_;
};

}  // namespace

std::unique_ptr<Integrator> make_cvode_integrator(const HybridPlant& plant,
                                                  const SimulationOptions& opt) {
  return std::make_unique<CvodeIntegrator>(plant, opt);
}

}  // namespace axisid::axis::detail

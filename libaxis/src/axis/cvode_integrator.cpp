// SUNDIALS CVODE back-end (BDF, dense direct linear solver with the exact Jacobian of the mode),
// root finding on the guards of the present mode. Every SUNDIALS object lives here, behind RAII.
//
// Only the five dynamic states (x1, x2, p, w, q) are integrated: the held input u and its slope
// are parameters of the interval (u(t) = u0 + slope (t - t0)), so they enter the right-hand side
// and the guards as known functions of time instead of as two more states with zero error.
// CVODE is restarted (CVodeReInit) at every sample, because the held input jumps there, and after
// every located event; each restart starts BDF again at order 1, so the first step is chosen
// from the exact second derivative of the mode's affine dynamics rather than by CVODE's
// finite-difference heuristic.
#include <cvode/cvode.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include <fmt/format.h>

#include "integrator.hpp"

namespace axisid::axis::detail {
namespace {

constexpr int kN = 5;  // x1, x2, p, w, q
static_assert(X1 == 0 && X2 == 1 && P == 2 && W == 3 && Q == 4 && U == 5 && S == 6);

// The mode's dynamics restricted to the integrated states, with the interval's input folded in:
// x' = A x + b + c (t - t0); guards g = r . x + e + f (t - t0).
struct Interval {
  const ModeData* mode = nullptr;
  double t0 = 0, u0 = 0, slope = 0;
  std::array<double, kN * kN> A{};
  std::array<double, kN> b{}, c{};
  int ng = 0;
  std::vector<double> gr, ge, gf;  // ng x kN, ng, ng
};

int rhs(realtype t, N_Vector y, N_Vector ydot, void* user) {
  const Interval& iv = *static_cast<const Interval*>(user);
  const double* x = N_VGetArrayPointer(y);
  double* dx = N_VGetArrayPointer(ydot);
  const double tau = t - iv.t0;
  for (int r = 0; r < kN; ++r) {
    const double* a = &iv.A[r * kN];
    const double v = iv.b[r] + iv.c[r] * tau + a[0] * x[0] + a[1] * x[1] + a[2] * x[2] +
                     a[3] * x[3] + a[4] * x[4];
    if (!std::isfinite(v)) return 1;  // recoverable: CVODE retries with a smaller step
    dx[r] = v;
  }
  return 0;
}

int jacobian(realtype, N_Vector, N_Vector, SUNMatrix J, void* user, N_Vector, N_Vector,
             N_Vector) {
  const Interval& iv = *static_cast<const Interval*>(user);
  for (int r = 0; r < kN; ++r)
    for (int c = 0; c < kN; ++c) SM_ELEMENT_D(J, r, c) = iv.A[r * kN + c];
  return 0;
}

int roots(realtype t, N_Vector y, realtype* g, void* user) {
  const Interval& iv = *static_cast<const Interval*>(user);
  const double* x = N_VGetArrayPointer(y);
  const double tau = t - iv.t0;
  for (int j = 0; j < iv.ng; ++j) {
    const double* r = &iv.gr[j * kN];
    g[j] = iv.ge[j] + iv.gf[j] * tau + r[0] * x[0] + r[1] * x[1] + r[2] * x[2] + r[3] * x[3] +
           r[4] * x[4];
  }
  return 0;
}

void silent_error_handler(int, const char*, const char*, char*, void*) {}

class CvodeIntegrator final : public Integrator {
 public:
  CvodeIntegrator(const HybridPlant& plant, const SimulationOptions& opt)
      : plant_(plant), opt_(opt) {
    check(SUNContext_Create(nullptr, &ctx_), "SUNContext_Create");
    y_ = N_VNew_Serial(kN, ctx_);
    A_ = SUNDenseMatrix(kN, kN, ctx_);
    mem_ = CVodeCreate(CV_BDF, ctx_);
    if (!y_ || !A_ || !mem_) throw NumericalError("CVODE: cannot allocate the solver");
    N_VConst(0.0, y_);
    // Fused vector kernels: one loop for CVODE's multi-vector updates of the Nordsieck array.
    N_VEnableFusedOps_Serial(y_, SUNTRUE);
    check(CVodeInit(mem_, rhs, 0.0, y_), "CVodeInit");
    check(CVodeSetErrHandlerFn(mem_, silent_error_handler, nullptr), "CVodeSetErrHandlerFn");
    check(CVodeSStolerances(mem_, opt.rtol, opt.atol), "CVodeSStolerances");
    LS_ = SUNLinSol_Dense(y_, A_, ctx_);
    if (!LS_) throw NumericalError("CVODE: cannot create the dense linear solver");
    check(CVodeSetLinearSolver(mem_, LS_, A_), "CVodeSetLinearSolver");
    check(CVodeSetJacFn(mem_, jacobian), "CVodeSetJacFn");
    check(CVodeSetUserData(mem_, &iv_), "CVodeSetUserData");
    check(CVodeSetMaxNumSteps(mem_, 100000), "CVodeSetMaxNumSteps");
    // The corrector equation of an affine mode is linear and the Jacobian exact, so a Newton
    // iterate is exact up to a stale gamma: accept the first one whose correction passes the
    // error test's own bound (CVODE's default 0.1 forces a second iteration on most steps).
    check(CVodeSetNonlinConvCoef(mem_, 1.0), "CVodeSetNonlinConvCoef");
  }
  ~CvodeIntegrator() override {
    if (mem_) CVodeFree(&mem_);
    if (LS_) SUNLinSolFree(LS_);
    if (A_) SUNMatDestroy(A_);
    if (y_) N_VDestroy(y_);
    if (ctx_) SUNContext_Free(&ctx_);
  }
  CvodeIntegrator(const CvodeIntegrator&) = delete;
  CvodeIntegrator& operator=(const CvodeIntegrator&) = delete;

  void integrate(Vec& z, Mode& m, double t0, double dt, long* n_events,
                 std::vector<SwitchEvent>* events) override {
    const double t_end = t0 + dt;
    const double u0 = z(U), slope = z(S);
    double t = t0;
    restart(z, m, t, t0, u0, slope, t_end);
    for (int n = 0; n < 100000; ++n) {
      realtype tret = t;
      const int flag = CVode(mem_, t_end, y_, &tret, CV_NORMAL);
      if (flag < 0) {
        throw NumericalError(fmt::format(
            "CVODE failed at t = {} s with flag {} ({}); tried rtol {}, atol {}", tret, flag,
            CVodeGetReturnFlagName(flag), opt_.rtol, opt_.atol));
      }
      const double* x = N_VGetArrayPointer(y_);
      for (int k = 0; k < kN; ++k) z(k) = x[k];
      z(U) = u0 + slope * (tret - t0);
      z(S) = slope;
      z(ONE) = 1.0;
      if (flag == CV_ROOT_RETURN) {
        check(CVodeGetRootInfo(mem_, found_.data()), "CVodeGetRootInfo");
        int j = 0;
        while (j < iv_.ng && found_[j] == 0) ++j;
        if (j == iv_.ng) throw NumericalError("CVODE reported a root but no guard");
        t = tret;
        const Guard g = iv_.mode->guards[j];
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
        if (new_mode)
          for (int c = 0; c < kN; ++c) iv_.A[r * kN + c] = d.M(r, c);
        iv_.b[r] = d.M(r, ONE) + d.M(r, U) * u0 + d.M(r, S) * slope;
        iv_.c[r] = d.M(r, U) * slope;
      }
      const int ng = static_cast<int>(d.guards.size());
      if (new_mode) {
        iv_.gr.resize(static_cast<std::size_t>(ng) * kN);
        iv_.ge.resize(ng);
        iv_.gf.resize(ng);
      }
      iv_.ng = ng;
      for (int j = 0; j < ng; ++j) {
        const Row& row = d.guards[j].row;
        if (new_mode)
          for (int c = 0; c < kN; ++c) iv_.gr[j * kN + c] = row(c);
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
  SUNMatrix A_ = nullptr;
  SUNLinearSolver LS_ = nullptr;
  void* mem_ = nullptr;
  int n_roots_ = 0;
  std::vector<int> dirs_, found_;
};

}  // namespace

std::unique_ptr<Integrator> make_cvode_integrator(const HybridPlant& plant,
                                                  const SimulationOptions& opt) {
  return std::make_unique<CvodeIntegrator>(plant, opt);
}

}  // namespace axisid::axis::detail

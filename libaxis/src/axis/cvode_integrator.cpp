// SUNDIALS CVODE back-end (BDF, dense direct linear solver with the exact Jacobian of the mode),
// root finding on the guards of the present mode. Every SUNDIALS object lives here, behind RAII.
#include <cvode/cvode.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

#include <cmath>
#include <vector>

#include <fmt/format.h>

#include "integrator.hpp"

namespace axisid::axis::detail {
namespace {

struct CallbackData {
  const ModeData* mode = nullptr;
};

int rhs(realtype, N_Vector y, N_Vector ydot, void* user) {
  const ModeData& d = *static_cast<CallbackData*>(user)->mode;
  const double* x = N_VGetArrayPointer(y);
  double* dx = N_VGetArrayPointer(ydot);
  for (int r = 0; r < kStates; ++r) {
    double s = d.M(r, ONE);
    for (int c = 0; c < kStates; ++c) s += d.M(r, c) * x[c];
    if (!std::isfinite(s)) return 1;  // recoverable: CVODE retries with a smaller step
    dx[r] = s;
  }
  return 0;
}

int jacobian(realtype, N_Vector, N_Vector, SUNMatrix J, void* user, N_Vector, N_Vector,
             N_Vector) {
  const ModeData& d = *static_cast<CallbackData*>(user)->mode;
  for (int r = 0; r < kStates; ++r)
    for (int c = 0; c < kStates; ++c) SM_ELEMENT_D(J, r, c) = d.M(r, c);
  return 0;
}

int roots(realtype, N_Vector y, realtype* g, void* user) {
  const ModeData& d = *static_cast<CallbackData*>(user)->mode;
  const double* x = N_VGetArrayPointer(y);
  for (std::size_t j = 0; j < d.guards.size(); ++j) {
    const Row& row = d.guards[j].row;
    double s = row(ONE);
    for (int c = 0; c < kStates; ++c) s += row(c) * x[c];
    g[j] = s;
  }
  return 0;
}

void silent_error_handler(int, const char*, const char*, char*, void*) {}

class CvodeIntegrator final : public Integrator {
 public:
  CvodeIntegrator(const HybridPlant& plant, const SimulationOptions& opt)
      : plant_(plant), opt_(opt) {
    check(SUNContext_Create(nullptr, &ctx_), "SUNContext_Create");
    y_ = N_VNew_Serial(kStates, ctx_);
    A_ = SUNDenseMatrix(kStates, kStates, ctx_);
    mem_ = CVodeCreate(CV_BDF, ctx_);
    if (!y_ || !A_ || !mem_) throw NumericalError("CVODE: cannot allocate the solver");
    N_VConst(0.0, y_);
    check(CVodeInit(mem_, rhs, 0.0, y_), "CVodeInit");
    check(CVodeSetErrHandlerFn(mem_, silent_error_handler, nullptr), "CVodeSetErrHandlerFn");
    check(CVodeSStolerances(mem_, opt.rtol, opt.atol), "CVodeSStolerances");
    LS_ = SUNLinSol_Dense(y_, A_, ctx_);
    if (!LS_) throw NumericalError("CVODE: cannot create the dense linear solver");
    check(CVodeSetLinearSolver(mem_, LS_, A_), "CVodeSetLinearSolver");
    check(CVodeSetJacFn(mem_, jacobian), "CVodeSetJacFn");
    check(CVodeSetUserData(mem_, &data_), "CVodeSetUserData");
    check(CVodeSetMaxNumSteps(mem_, 100000), "CVodeSetMaxNumSteps");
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
    double t = t0;
    restart(z, m, t);
    check(CVodeSetStopTime(mem_, t_end), "CVodeSetStopTime");
    for (int n = 0; n < 100000; ++n) {
      realtype tret = t;
      const int flag = CVode(mem_, t_end, y_, &tret, CV_NORMAL);
      const double* x = N_VGetArrayPointer(y_);
      for (int k = 0; k < kStates; ++k) z(k) = x[k];
      z(ONE) = 1.0;
      if (flag == CV_ROOT_RETURN) {
        std::vector<int> found(data_.mode->guards.size());
        check(CVodeGetRootInfo(mem_, found.data()), "CVodeGetRootInfo");
        std::size_t j = 0;
        while (j < found.size() && found[j] == 0) ++j;
        if (j == found.size()) throw NumericalError("CVODE reported a root but no guard");
        t = tret;
        const Guard g = data_.mode->guards[j];
        handle_event(plant_, z, m, g, t, n_events, events);
        if (t_end - t <= 1e-15 * std::max(1.0, std::abs(t_end))) return;
        restart(z, m, t);
        check(CVodeSetStopTime(mem_, t_end), "CVodeSetStopTime");
        continue;
      }
      if (flag == CV_SUCCESS || flag == CV_TSTOP_RETURN) {
        return;
      }
      throw NumericalError(fmt::format("CVODE failed at t = {} s with flag {} ({}); tried rtol {}, "
                                       "atol {}", tret, flag, CVodeGetReturnFlagName(flag),
                                       opt_.rtol, opt_.atol));
    }
    throw NumericalError("CVODE: too many switching events in one sample");
  }

 private:
  void restart(const Vec& z, const Mode& m, double t) {
    data_.mode = &plant_.data(m);
    double* x = N_VGetArrayPointer(y_);
    for (int k = 0; k < kStates; ++k) x[k] = z(k);
    check(CVodeReInit(mem_, t, y_), "CVodeReInit");
    const int ng = static_cast<int>(data_.mode->guards.size());
    if (ng != n_roots_) {
      check(CVodeRootInit(mem_, ng, ng > 0 ? roots : nullptr), "CVodeRootInit");
      n_roots_ = ng;
    }
    if (ng > 0) {
      std::vector<int> dirs(ng, -1);  // a guard fires when it decreases through zero
      check(CVodeSetRootDirection(mem_, dirs.data()), "CVodeSetRootDirection");
    }
  }

  static void check(int flag, const char* what) {
    if (flag < 0) throw NumericalError(fmt::format("CVODE: {} failed with flag {}", what, flag));
  }

  const HybridPlant& plant_;
  SimulationOptions opt_;
  CallbackData data_;
  SUNContext ctx_ = nullptr;
  N_Vector y_ = nullptr;
  SUNMatrix A_ = nullptr;
  SUNLinearSolver LS_ = nullptr;
  void* mem_ = nullptr;
  int n_roots_ = 0;
};

}  // namespace

std::unique_ptr<Integrator> make_cvode_integrator(const HybridPlant& plant,
                                                  const SimulationOptions& opt) {
  return std::make_unique<CvodeIntegrator>(plant, opt);
}

}  // namespace axisid::axis::detail

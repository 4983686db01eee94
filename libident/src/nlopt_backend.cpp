#include "nlopt_backend.hpp"

#include <nlopt.hpp>

#include <algorithm>
#include <exception>
#include <limits>
#include <thread>

namespace axisid::ident::detail {
namespace {

struct Trampoline {
  const Cost* f;
  const Visit* visit;
  nlopt::opt* opt;
  std::exception_ptr error;
  int evaluations = 0;
  double best = std::numeric_limits<double>::infinity();
  Eigen::VectorXd best_x;
};

double call(unsigned n, const double* x, double* grad, void* data) {
  auto* t = static_cast<Trampoline*>(data);
  if (grad) {
    for (unsigned k = 0; k < n; ++k) grad[k] = 0.0;  // derivative-free algorithms only
  }
  try {
    const Eigen::Map<const Eigen::VectorXd> xv(x, n);
    const double f = (*t->f)(xv);
    ++t->evaluations;
    if (f < t->best) {
      t->best = f;
      t->best_x = xv;
    }
    if (t->visit && *t->visit) (*t->visit)(xv, f);
    return f;
  } catch (...) {
    t->error = std::current_exception();
    t->opt->force_stop();
    return std::numeric_limits<double>::infinity();
  }
}

std::string describe(nlopt::result r) {
  switch (r) {
    case nlopt::SUCCESS: return "success";
    case nlopt::STOPVAL_REACHED: return "stop value reached";
    case nlopt::FTOL_REACHED: return "ftol reached";
    case nlopt::XTOL_REACHED: return "xtol reached";
    case nlopt::MAXEVAL_REACHED: return "max evaluations reached";
    case nlopt::MAXTIME_REACHED: return "max time reached";
    case nlopt::FAILURE: return "failure";
    case nlopt::INVALID_ARGS: return "invalid arguments";
    case nlopt::OUT_OF_MEMORY: return "out of memory";
    case nlopt::ROUNDOFF_LIMITED: return "roundoff limited";
    case nlopt::FORCED_STOP: return "forced stop";
    default: return "unknown";
  }
}

MinimizeResult run(nlopt::opt& opt, const Cost& f, const Visit* visit, const Eigen::VectorXd& x0) {
  const auto n = static_cast<unsigned>(x0.size());
  Trampoline t{&f, visit, &opt, nullptr, 0, std::numeric_limits<double>::infinity(), {}};
  opt.set_lower_bounds(std::vector<double>(n, 0.0));
  opt.set_upper_bounds(std::vector<double>(n, 1.0));
  opt.set_min_objective(call, &t);
  std::vector<double> x(x0.data(), x0.data() + n);
  for (double& v : x) v = std::clamp(v, 0.0, 1.0);
  double fmin = 0;
  MinimizeResult r;
  try {
    const nlopt::result res = opt.optimize(x, fmin);
    r.termination = describe(res);
    r.success = res > 0;
  } catch (const nlopt::roundoff_limited&) {
    r.termination = "roundoff limited";
    r.success = true;  // the best point found is still valid
  } catch (const nlopt::forced_stop&) {
    r.termination = "forced stop";
  } catch (const std::runtime_error& e) {
    if (!t.error) r.termination = std::string("NLopt failure: ") + e.what();
  }
  if (t.error) std::rethrow_exception(t.error);
  r.evaluations = t.evaluations;
  if (t.best_x.size() == static_cast<Eigen::Index>(n)) {
    r.x = t.best_x;
    r.f = t.best;
  } else {
    r.x = Eigen::Map<const Eigen::VectorXd>(x.data(), n);
    r.f = fmin;
  }
  return r;
}

}  // namespace

MinimizeResult minimize_global(const Cost& f, const Eigen::VectorXd& x0, GlobalAlgorithm algo,
                               int max_evaluations, std::uint64_t seed, const Visit& visit) {
  nlopt::algorithm a = nlopt::GN_CRS2_LM;
  if (algo == GlobalAlgorithm::isres) a = nlopt::GN_ISRES;
  if (algo == GlobalAlgorithm::direct_l) a = nlopt::GN_DIRECT_L;
  // NLopt's generator is thread-local (its Mersenne twister state is in TLS, readelf shows
  // the .tbss of libnlopt.so.0), so the search runs on a thread of its own: seeding it leaves
  // the generator of every thread of a host program (Python, say) as it was.
  MinimizeResult r;
  std::exception_ptr error;
  std::thread worker([&] {
    try {
      nlopt::srand(seed);
      nlopt::opt opt(a, static_cast<unsigned>(x0.size()));
      opt.set_maxeval(max_evaluations);
      r = run(opt, f, &visit, x0);
    } catch (...) {
      error = std::current_exception();
    }
  });
  worker.join();
  if (error) std::rethrow_exception(error);
  return r;
}

MinimizeResult minimize_local(const Cost& f, const Eigen::VectorXd& x0, LocalAlgorithm algo,
                              int max_evaluations, double xtol_rel, double ftol_rel) {
  nlopt::algorithm a = nlopt::LN_BOBYQA;
  if (algo == LocalAlgorithm::sbplx) a = nlopt::LN_SBPLX;
  if (algo == LocalAlgorithm::neldermead) a = nlopt::LN_NELDERMEAD;
  nlopt::opt opt(a, static_cast<unsigned>(x0.size()));
  opt.set_maxeval(max_evaluations);
  opt.set_xtol_rel(xtol_rel);
  opt.set_ftol_rel(ftol_rel);
  opt.set_xtol_abs(std::vector<double>(x0.size(), xtol_rel));
  // Initial trust region / simplex: a tenth of the box.
  opt.set_initial_step(std::vector<double>(x0.size(), 0.05));
  return run(opt, f, nullptr, x0);
}

}  // namespace axisid::ident::detail

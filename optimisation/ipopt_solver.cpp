#include "optimisation/ipopt_solver.hpp"

#include <cmath>
#include <coin/IpIpoptApplication.hpp>
#include <coin/IpTNLP.hpp>
#include <mutex>
#include <stdexcept>

namespace dempref {
namespace {

using Ipopt::Index;
using Ipopt::Number;

// Debian's Ipopt factorises with sequential MUMPS, whose Fortran modules keep global state: two
// solves at once crash. Solves hold this lock, and let go of it while our callbacks evaluate the
// objective, so that evaluations (nearly all the time) still run in parallel.
std::mutex mumps_mutex;

// Releases the solve's lock for the duration of one callback.
class Unlocked {
 public:
  explicit Unlocked(std::unique_lock<std::mutex>& lock) : lock_(lock) { lock_.unlock(); }
  ~Unlocked() { lock_.lock(); }
  Unlocked(const Unlocked&) = delete;
  Unlocked& operator=(const Unlocked&) = delete;

 private:
  std::unique_lock<std::mutex>& lock_;
};

// The query as an Ipopt NLP with bounds only: minimise −f.
class BoundedProblem : public Ipopt::TNLP {
 public:
  BoundedProblem(const IpoptCallbacks& callbacks, const Eigen::VectorXd& lower,
                 const Eigen::VectorXd& upper, const Eigen::VectorXd& x0,
                 std::unique_lock<std::mutex>& lock)
      : callbacks_(callbacks), lower_(lower), upper_(upper), x0_(x0), lock_(lock) {}

  bool get_nlp_info(Index& n, Index& m, Index& nnz_jac_g, Index& nnz_h_lag,
                    IndexStyleEnum& style) override {
    n = static_cast<Index>(x0_.size());
    m = 0;
    nnz_jac_g = 0;
    nnz_h_lag = 0;
    style = TNLP::C_STYLE;
    return true;
  }
  bool get_bounds_info(Index n, Number* x_l, Number* x_u, Index, Number*, Number*) override {
    for (Index i = 0; i < n; ++i) {
      x_l[i] = lower_[i];
      x_u[i] = upper_[i];
    }
    return true;
  }
  bool get_starting_point(Index n, bool, Number* x, bool, Number*, Number*, Index, bool,
                          Number*) override {
    for (Index i = 0; i < n; ++i) x[i] = x0_[i];
    return true;
  }
  bool eval_f(Index n, const Number* x, bool, Number& obj_value) override {
    const Unlocked unlocked(lock_);
    obj_value = -callbacks_.value_and_gradient(Eigen::Map<const Eigen::VectorXd>(x, n), nullptr);
    return std::isfinite(obj_value);
  }
  bool eval_grad_f(Index n, const Number* x, bool, Number* grad_f) override {
    const Unlocked unlocked(lock_);
    const double v = callbacks_.value_and_gradient(Eigen::Map<const Eigen::VectorXd>(x, n), grad_f);
    for (Index i = 0; i < n; ++i) grad_f[i] = -grad_f[i];
    return std::isfinite(v);
  }
  bool eval_g(Index, const Number*, bool, Index, Number*) override { return true; }
  bool eval_jac_g(Index, const Number*, bool, Index, Index, Index*, Index*, Number*) override {
    return true;
  }
  bool intermediate_callback(Ipopt::AlgorithmMode, Index, Number, Number, Number, Number, Number,
                             Number, Number, Number, Index, const Ipopt::IpoptData*,
                             Ipopt::IpoptCalculatedQuantities*) override {
    return !callbacks_.should_stop();
  }
  void finalize_solution(Ipopt::SolverReturn, Index, const Number*, const Number*, const Number*,
                         Index, const Number*, const Number*, Number, const Ipopt::IpoptData*,
                         Ipopt::IpoptCalculatedQuantities*) override {}

 private:
  const IpoptCallbacks& callbacks_;
  const Eigen::VectorXd& lower_;
  const Eigen::VectorXd& upper_;
  const Eigen::VectorXd& x0_;
  std::unique_lock<std::mutex>& lock_;
};

}  // namespace

bool MaximizeWithIpopt(const IpoptCallbacks& callbacks, const Eigen::VectorXd& lower,
                       const Eigen::VectorXd& upper, const Eigen::VectorXd& x0, int max_iterations,
                       double tolerance, std::string* message) {
  std::unique_lock<std::mutex> lock(mumps_mutex);
  Ipopt::SmartPtr<Ipopt::TNLP> problem = new BoundedProblem(callbacks, lower, upper, x0, lock);
  Ipopt::SmartPtr<Ipopt::IpoptApplication> app = IpoptApplicationFactory();
  app->Options()->SetIntegerValue("print_level", 0);
  app->Options()->SetStringValue("sb", "yes");
  app->Options()->SetStringValue("hessian_approximation", "limited-memory");
  app->Options()->SetIntegerValue("max_iter", max_iterations);
  app->Options()->SetNumericValue("tol", std::max(tolerance, 1e-10));
  app->Options()->SetNumericValue("acceptable_tol", std::max(10 * tolerance, 1e-8));
  // Bounded variables may sit on their bounds; keep them there rather than relaxing them.
  app->Options()->SetNumericValue("bound_relax_factor", 0.0);
  app->Options()->SetStringValue("honor_original_bounds", "yes");
  if (app->Initialize() != Ipopt::Solve_Succeeded) {
    *message = "ipopt: initialisation failed";
    return false;
  }
  const Ipopt::ApplicationReturnStatus status = app->OptimizeTNLP(problem);
  *message = "ipopt status " + std::to_string(static_cast<int>(status));
  return status >= Ipopt::Solve_Succeeded || status == Ipopt::User_Requested_Stop ||
         status == Ipopt::Maximum_Iterations_Exceeded || status == Ipopt::Restoration_Failed ||
         status == Ipopt::Error_In_Step_Computation;
}

}  // namespace dempref

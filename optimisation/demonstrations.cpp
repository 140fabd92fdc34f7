#include "optimisation/demonstrations.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <nlopt.hpp>
#include <stdexcept>
#include <thread>

#include "common/parallel_for.hpp"
#include "optimisation/random.hpp"

namespace dempref {
namespace {

void CheckWeight(const Domain& domain, const Eigen::VectorXd& w) {
  if (w.size() != domain.FeatureDim() || !w.allFinite() || w.norm() == 0.0) {
    throw std::invalid_argument("demonstration: the true weight needs " +
                                std::to_string(domain.FeatureDim()) +
                                " finite values, not all zero");
  }
}

// Maximises f(controls) = w·Φ(scenario, controls) − cost·‖controls‖² from x0 with bounded L-BFGS.
struct RewardProblem {
  RewardProblem(const Domain& d, DomainWorkspace& ws, const Eigen::VectorXd& s,
                Eigen::VectorXd weight, double cost, int max_evals)
      : domain(d),
        workspace(ws),
        scenario(s),
        w(std::move(weight)),
        control_cost(cost),
        max_evaluations(max_evals) {}
  const Domain& domain;
  DomainWorkspace& workspace;
  const Eigen::VectorXd& scenario;
  Eigen::VectorXd w;
  double control_cost = 0.0;
  int max_evaluations = 0;
  int evaluations = 0;
  // The best point evaluated: the answer whatever the solver reports.
  double best_value = -std::numeric_limits<double>::infinity();
  Eigen::VectorXd best_x;
  Eigen::VectorXd features;
  Eigen::MatrixXd d_scenario, d_controls;

  double Evaluate(const Eigen::Ref<const Eigen::VectorXd>& u, double* grad) {
    const double value = EvaluateOnly(u, grad);
    if (std::isfinite(value) && value > best_value) {
      best_value = value;
      best_x = u;
    }
    return value;
  }

  double EvaluateOnly(const Eigen::Ref<const Eigen::VectorXd>& u, double* grad) {
    ++evaluations;
    if (grad) {
      domain.FeaturesAndJacobians(workspace, scenario, u, features, d_scenario, d_controls);
      Eigen::Map<Eigen::VectorXd> g(grad, u.size());
      g = d_controls.transpose() * w - 2.0 * control_cost * u;
    } else {
      domain.Features(workspace, scenario, u, features);
    }
    return w.dot(features) - control_cost * u.squaredNorm();
  }

  static double Callback(unsigned n, const double* x, double* grad, void* data) {
    auto* p = static_cast<RewardProblem*>(data);
    if (p->evaluations >= p->max_evaluations) throw nlopt::forced_stop();
    return p->Evaluate(Eigen::Map<const Eigen::VectorXd>(x, n), grad);
  }

  // Returns the maximiser found; `value` gets its objective.
  Eigen::VectorXd Maximize(const Eigen::VectorXd& x0, double* value) {
    features.resize(domain.FeatureDim());
    d_scenario.resize(domain.FeatureDim(), domain.ScenarioDim());
    d_controls.resize(domain.FeatureDim(), domain.ControlDim());
    evaluations = 0;
    const auto n = static_cast<unsigned>(x0.size());
    Eigen::VectorXd lo(n), hi(n);
    domain.ControlBounds(lo, hi);
    nlopt::opt opt(nlopt::LD_LBFGS, n);
    opt.set_lower_bounds(std::vector<double>(lo.data(), lo.data() + n));
    opt.set_upper_bounds(std::vector<double>(hi.data(), hi.data() + n));
    opt.set_max_objective(&RewardProblem::Callback, this);
    opt.set_ftol_rel(1e-9);
    opt.set_xtol_rel(1e-8);
    std::vector<double> x(x0.data(), x0.data() + n);
    double f = -std::numeric_limits<double>::infinity();
    best_value = -std::numeric_limits<double>::infinity();
    Evaluate(x0, nullptr);
    try {
      opt.optimize(x, f);
    } catch (const std::exception&) {
      // Forced stop, round-off, or a failure on a non-smooth rollout: the best point seen stands.
    }
    *value = best_value;
    return best_x;
  }
};

}  // namespace

bool MpcOptions::IsValid(std::string* why) const {
  if (horizon < 1 || control_cost < 0.0 || max_evaluations < 1) {
    if (why) *why = "MPC needs horizon >= 1, control_cost >= 0 and max_evaluations >= 1";
    return false;
  }
  return true;
}

bool DemonstrationOptions::IsValid(std::string* why) const {
  if (num_starts < 1 || max_evaluations < 1 || threads < 1) {
    if (why) *why = "demonstrations need num_starts, max_evaluations and threads >= 1";
    return false;
  }
  return true;
}

Trajectory DriverMpcDemonstration(const DriverDomain& demo_domain, const Eigen::VectorXd& w_true,
                                  const MpcOptions& options) {
  CheckWeight(demo_domain, w_true);
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument("MPC options: " + why);
  DriverOptions plan_options = demo_domain.options();
  plan_options.steps = options.horizon;
  plan_options.store_initial_state = false;  // the plan scores the states its controls reach
  const DriverDomain planner(plan_options);
  auto plan_workspace = planner.MakeWorkspace();
  const double dt = plan_options.dt, friction = plan_options.friction;

  const int steps = demo_domain.options().steps;
  const int executed = steps + (demo_domain.options().store_initial_state ? -1 : 0);
  const Eigen::VectorXd scenario = demo_domain.DefaultScenario();
  const Eigen::VectorXd other_controls = scenario.tail(2 * steps);
  CarState agent = scenario.head<4>(), other = scenario.segment<4>(4);
  Eigen::VectorXd controls = Eigen::VectorXd::Zero(2 * steps);
  Eigen::VectorXd plan = Eigen::VectorXd::Zero(2 * options.horizon);
  for (int t = 0; t < executed; ++t) {
    // The other car's controls over the plan (zero past the end of the demonstration).
    Eigen::VectorXd other_plan = Eigen::VectorXd::Zero(2 * options.horizon);
    for (int k = 0; k < options.horizon && t + k < steps; ++k)
      other_plan.segment<2>(2 * k) = other_controls.segment<2>(2 * (t + k));
    const Eigen::VectorXd plan_scenario = planner.MakeScenario(agent, other, other_plan);
    RewardProblem problem(planner, *plan_workspace, plan_scenario, w_true.normalized(),
                          options.control_cost, options.max_evaluations);
    double value = 0.0;
    plan = problem.Maximize(plan, &value);
    const Eigen::Vector2d u = plan.head<2>();
    controls.segment<2>(2 * t) = u;
    agent = DriverCarStep(agent, u, dt, friction);
    other = DriverCarStep(other, other_controls.segment<2>(2 * t), dt, friction);
    // Warm start: shift the plan by one step, the last control set to zero.
    plan.head(plan.size() - 2) = plan.tail(plan.size() - 2).eval();
    plan.tail<2>().setZero();
  }
  auto ws = demo_domain.MakeWorkspace();
  return demo_domain.Rollout(*ws, scenario, controls);
}

Trajectory OptimizedDemonstration(const Domain& domain, const Eigen::VectorXd& w_true,
                                  const DemonstrationOptions& options) {
  CheckWeight(domain, w_true);
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument("demonstration options: " + why);
  const Eigen::VectorXd scenario = domain.DefaultScenario();
  const Eigen::VectorXd w = w_true.normalized();
  const int n = domain.ControlDim();
  Eigen::VectorXd lo(n), hi(n);
  domain.ControlBounds(lo, hi);
  std::vector<double> values(static_cast<size_t>(options.num_starts),
                             -std::numeric_limits<double>::infinity());
  std::vector<Eigen::VectorXd> solutions(static_cast<size_t>(options.num_starts));
  // One workspace per lane, made on first use by that lane.
  std::vector<std::unique_ptr<DomainWorkspace>> workspaces(
      static_cast<size_t>(std::clamp(options.threads, 1, options.num_starts)));
  ParallelFor(options.threads, options.num_starts, [&](int k, int lane) {
    auto& ws = workspaces[static_cast<size_t>(lane)];
    if (!ws) ws = domain.MakeWorkspace();
    SplitMix64 rng(MixSeed(options.seed, static_cast<std::uint64_t>(k)));
    Eigen::VectorXd x0(n);
    for (int i = 0; i < n; ++i) x0[i] = lo[i] + (hi[i] - lo[i]) * rng.Uniform();
    RewardProblem problem(domain, *ws, scenario, w, 0.0, options.max_evaluations);
    solutions[static_cast<size_t>(k)] = problem.Maximize(x0, &values[static_cast<size_t>(k)]);
  });
  const auto best = std::max_element(values.begin(), values.end()) - values.begin();
  auto ws = domain.MakeWorkspace();
  return domain.Rollout(*ws, scenario, solutions[static_cast<size_t>(best)]);
}

Trajectory SimulateDemonstration(const Domain& domain, const Eigen::VectorXd& w_true,
                                 const DemonstrationOptions& options) {
  if (const auto* driver = dynamic_cast<const DriverDomain*>(&domain)) {
    return DriverMpcDemonstration(*driver, w_true);
  }
  return OptimizedDemonstration(domain, w_true, options);
}

}  // namespace dempref

#pragma once
// Multi-start local optimisation of a query: the new options' controls (and, where the domain has
// one, the shared scenario) are chosen to maximise a QueryObjective. The gradient is
// (∂objective/∂Φ)(∂Φ/∂x): the objective is never differentiated numerically over the samples unless
// the paper-style baseline is asked for.
//
// Start k's initial point depends only on (seed, k), so any process that runs start k gets the same
// candidate: starts can be shared out between threads, processes and machines.

#include <Eigen/Core>
#include <atomic>
#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "common/json_option.hpp"
#include "domains/domain.hpp"
#include "learning/query_objective.hpp"

namespace dempref {

// Gradient-based (L-BFGS, SLSQP, MMA, Ipopt: a Jacobian per new option per step) or
// derivative-free (NLopt's BOBYQA, Subplex, COBYLA: values only, one rollout per new option per
// evaluation; what Lander and Fetch use, whose Jacobians cost dozens of rollouts).
enum class LocalOptimizer {
  kNloptLbfgs,
  kNloptSlsqp,
  kNloptMma,
  kIpopt,
  kNloptBobyqa,
  kNloptSbplx,
  kNloptCobyla
};
std::string ToString(LocalOptimizer optimizer);
// True for the derivative-free optimisers (no gradient is ever computed).
bool IsDerivativeFree(LocalOptimizer optimizer);
// "lbfgs", "slsqp", "mma", "ipopt", "bobyqa", "sbplx", "cobyla"; throws std::invalid_argument
// naming the text otherwise.
LocalOptimizer LocalOptimizerFromString(const std::string& text);

enum class GradientMode {
  kAnalytic,                   // chain rule through the features (the default)
  kFiniteDifferenceObjective,  // forward differences of the whole objective (the paper's baseline)
};

struct QueryOptimizerOptions {
  LocalOptimizer optimizer = LocalOptimizer::kNloptLbfgs;
  GradientMode gradient = GradientMode::kAnalytic;
  int num_starts = 4;  // independent random starts
  // Local-solver evaluations (screening not included); 0: no local search, the best screened
  // point is the start's result.
  int max_evaluations_per_start = 200;
  // Random points scored (value only, no derivatives) per start; the best becomes the start's
  // initial point. Cheap where derivatives cost many rollouts (Lander, Fetch).
  int start_candidates = 1;
  // Pooled screening: the candidates' new options (start_candidates x NumNew rollouts) are one
  // pool, and every choice of NumNew of them is scored as a query, from the same rollouts (for
  // two new options, 8 candidates give 120 queries instead of 8). Where rollouts cost far more
  // than the objective (Fetch). Ignored where x holds scenario variables (each candidate's options
  // belong to its own scenario) and for one new option.
  bool pool_screening = false;
  // Samples (evenly thinned from the chain) the local search evaluates; 0 = all. A start's result
  // is always re-scored on the full set. The chain is autocorrelated (its effective sample size is
  // a few thousand of 50,000), so a thinned set is nearly as informative and many times cheaper.
  int search_samples = 5000;
  // Coarse to fine: when > 0 (and fewer than the search set's samples), a start first runs its
  // screening and local search on this many samples, evenly thinned from the search set, then
  // goes on from the best coarse point on the search set itself for at most refine_evaluations.
  // Most evaluations are then cheap, and the start still ends at an optimum of the search set.
  int coarse_samples = 0;
  int refine_evaluations = 30;
  double relative_tolerance = 1e-5;  // on x and on the objective, per start
  // The derivative-free solvers' first step per variable, as a fraction of its bound width (their
  // initial trust radius or simplex size); 0 = NLopt's own choice. Ignored by the others.
  double initial_step = 0.0;
  double deadline_seconds = std::numeric_limits<double>::infinity();  // for all starts together
  int threads = 1;  // starts run in parallel on this many threads
  std::uint64_t seed = 0;

  // Every value within its field's range (QueryOptimizerOptionsFields); `why` names the first that
  // is not.
  bool IsValid(std::string* why) const;
  nlohmann::json ToJson() const;  // every key (deadline_seconds only when finite)
  // Missing keys keep their defaults; unknown keys and bad values are errors that name the key
  // under `path` ("session.optimizer.num_starts must be ...").
  static QueryOptimizerOptions FromJson(const nlohmann::json& json,
                                        const std::string& path = "optimizer");
};

// The JSON keys of QueryOptimizerOptions with their types and ranges (the README's "optimizer").
const JsonFields<QueryOptimizerOptions>& QueryOptimizerOptionsFields();

// What is being optimised: fixed options (IC incumbents, features only) plus num_new new options.
struct QueryProblem {
  const Domain* domain = nullptr;
  const QueryObjective* objective = nullptr;
  Eigen::MatrixXd fixed_options;  // k x F rows, shown first; may have zero rows
  bool optimize_scenario = true;  // ignored where domain->ScenarioDim() == 0
  Eigen::VectorXd scenario;       // used when the scenario is not optimised (defaults if empty)

  int NumNew() const { return objective->num_options() - static_cast<int>(fixed_options.rows()); }
  int ScenarioVariables() const;  // scenario variables in x (0 when fixed)
  int NumVariables() const;       // x = [scenario variables, controls of new option 1, 2, ...]
  bool IsValid(std::string* why) const;
  void Bounds(Eigen::VectorXd* lower, Eigen::VectorXd* upper) const;
  Eigen::VectorXd ScenarioOf(const Eigen::Ref<const Eigen::VectorXd>& x) const;
  Eigen::VectorXd ControlsOf(const Eigen::Ref<const Eigen::VectorXd>& x, int new_option) const;
};

enum class StartStatus { kConverged, kEvaluationLimit, kDeadline, kFailed };
std::string ToString(StartStatus status);

struct StartResult {
  int start_index = -1;
  StartStatus status = StartStatus::kFailed;
  double value = -std::numeric_limits<double>::infinity();
  Eigen::VectorXd x;
  Eigen::MatrixXd new_features;  // NumNew x F
  int evaluations = 0;
  double seconds = 0.0;
  std::string message;
};

// Per-thread buffers for one start's evaluations.
class QueryEvaluator {
 public:
  explicit QueryEvaluator(const QueryProblem& problem);
  // Objective of x; fills `gradient` (size NumVariables) when not null. Also keeps the new options'
  // features of the last call in last_new_features().
  double Evaluate(const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::VectorXd* gradient);
  // Objective of the fixed options plus these new options' features (NumNew x F rows), without a
  // rollout: the score of a point whose features are already known. options() shows them after.
  double Score(const Eigen::Ref<const Eigen::MatrixXd>& new_features);
  // The new options' features at x (NumNew x F), simulated, without evaluating the objective.
  Eigen::MatrixXd NewFeatures(const Eigen::Ref<const Eigen::VectorXd>& x);
  const Eigen::MatrixXd& options() const { return options_; }
  int evaluations() const { return evaluations_; }

 private:
  const QueryProblem& problem_;
  std::unique_ptr<DomainWorkspace> domain_workspace_;
  ObjectiveWorkspace objective_workspace_;
  Eigen::MatrixXd options_, d_options_;
  std::vector<Eigen::MatrixXd> d_scenario_, d_controls_;  // one Jacobian pair per new option
  Eigen::VectorXd features_, scenario_;
  int evaluations_ = 0;
};

// The initial point of start `start_index`: uniform in the bounds, from (seed, start_index) only.
// Candidate c > 0 of a start (for screening) comes from (seed, start_index, c).
Eigen::VectorXd StartingPoint(const QueryProblem& problem, std::uint64_t seed, int start_index,
                              int candidate = 0);

// `count` evenly spaced rows of `samples` (all of them when count <= 0 or >= rows).
Eigen::MatrixXd ThinSamples(const Eigen::MatrixXd& samples, int count);

// Runs one start. `stop` (may be null) ends it early when set; `deadline` is a steady-clock time in
// seconds since epoch of std::chrono::steady_clock (infinity for none).
StartResult RunStart(const QueryProblem& problem, const QueryOptimizerOptions& options,
                     int start_index, double deadline, const std::atomic<bool>* stop = nullptr);

struct QueryOptimizerSummary {
  StartResult best;  // the best start (highest value; ties go to the lower index)
  int starts_done = 0;
  int starts_requested = 0;
  long evaluations = 0;
  double seconds = 0.0;
  bool deadline_hit = false;
  std::vector<StartResult> starts;  // every finished start, by index
};

// Runs options.num_starts starts on options.threads threads. Throws std::invalid_argument on an
// invalid problem or options.
QueryOptimizerSummary OptimizeQuery(const QueryProblem& problem,
                                    const QueryOptimizerOptions& options);

// Steady-clock seconds now, the clock deadlines are measured on.
double SteadyNow();

}  // namespace dempref

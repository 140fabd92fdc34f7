#include "optimisation/query_optimizer.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <nlopt.hpp>
#include <stdexcept>
#include <thread>

#include "common/json_option.hpp"
#include "common/parallel_for.hpp"
#include "optimisation/ipopt_solver.hpp"
#include "optimisation/random.hpp"

namespace dempref {

double SteadyNow() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

std::string ToString(LocalOptimizer optimizer) {
  switch (optimizer) {
    case LocalOptimizer::kNloptLbfgs:
      return "lbfgs";
    case LocalOptimizer::kNloptSlsqp:
      return "slsqp";
    case LocalOptimizer::kNloptMma:
      return "mma";
    case LocalOptimizer::kIpopt:
      return "ipopt";
    case LocalOptimizer::kNloptBobyqa:
      return "bobyqa";
    case LocalOptimizer::kNloptSbplx:
      return "sbplx";
    case LocalOptimizer::kNloptCobyla:
      return "cobyla";
  }
  return "?";
}

bool IsDerivativeFree(LocalOptimizer optimizer) {
  return optimizer == LocalOptimizer::kNloptBobyqa || optimizer == LocalOptimizer::kNloptSbplx ||
         optimizer == LocalOptimizer::kNloptCobyla;
}

namespace {

// Every local optimiser with its name: the one list the parser and the JSON field list read.
const std::vector<std::pair<std::string, LocalOptimizer>>& LocalOptimizerNames() {
  static const auto names = NamesByToString(
      {LocalOptimizer::kNloptLbfgs, LocalOptimizer::kNloptSlsqp, LocalOptimizer::kNloptMma,
       LocalOptimizer::kIpopt, LocalOptimizer::kNloptBobyqa, LocalOptimizer::kNloptSbplx,
       LocalOptimizer::kNloptCobyla});
  return names;
}

}  // namespace

LocalOptimizer LocalOptimizerFromString(const std::string& text) {
  std::string known;
  for (const auto& [name, o] : LocalOptimizerNames()) {
    if (name == text) return o;
    known += (known.empty() ? "" : ", ") + name;
  }
  throw std::invalid_argument("unknown optimizer \"" + text + "\" (known: " + known + ")");
}

std::string ToString(StartStatus status) {
  switch (status) {
    case StartStatus::kConverged:
      return "converged";
    case StartStatus::kEvaluationLimit:
      return "evaluation_limit";
    case StartStatus::kDeadline:
      return "deadline";
    case StartStatus::kFailed:
      return "failed";
  }
  return "?";
}

const JsonFields<QueryOptimizerOptions>& QueryOptimizerOptionsFields() {
  using O = QueryOptimizerOptions;
  static const JsonFields<O> fields =
      JsonFields<O>("optimizer")
          .Choice("optimizer", &O::optimizer, LocalOptimizerNames())
          .Choice("gradient", &O::gradient,
                  {{"analytic", GradientMode::kAnalytic},
                   {"finite_difference", GradientMode::kFiniteDifferenceObjective}})
          .Integer("num_starts", &O::num_starts, 1, 1000000)
          .Integer("max_evaluations_per_start", &O::max_evaluations_per_start, 0, 100000000)
          .Integer("start_candidates", &O::start_candidates, 1, 1000000)
          .Flag("pool_screening", &O::pool_screening)
          .Integer("search_samples", &O::search_samples, 0, 100000000)
          .Integer("coarse_samples", &O::coarse_samples, 0, 100000000)
          .Integer("refine_evaluations", &O::refine_evaluations, 1, 100000000)
          .Number("relative_tolerance", &O::relative_tolerance, Interval::AtLeast(0.0))
          .Number("initial_step", &O::initial_step, Interval::Closed(0.0, 1.0))
          .Number("deadline_seconds", &O::deadline_seconds, Interval::Above(0.0).OrInfinite())
          .Integer("threads", &O::threads, 1, 1024)
          .Integer("seed", &O::seed);
  return fields;
}

bool QueryOptimizerOptions::IsValid(std::string* why) const {
  return QueryOptimizerOptionsFields().Check(*this, why);
}

nlohmann::json QueryOptimizerOptions::ToJson() const {
  return QueryOptimizerOptionsFields().ToJson(*this);
}

QueryOptimizerOptions QueryOptimizerOptions::FromJson(const nlohmann::json& json,
                                                      const std::string& path) {
  return QueryOptimizerOptionsFields().FromJson(json, path);
}

int QueryProblem::ScenarioVariables() const {
  return optimize_scenario ? domain->ScenarioDim() : 0;
}

int QueryProblem::NumVariables() const {
  return ScenarioVariables() + NumNew() * domain->ControlDim();
}

bool QueryProblem::IsValid(std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (!domain || !objective) return fail("query problem needs a domain and an objective");
  if (objective->feature_dim() != domain->FeatureDim()) {
    return fail("the objective's samples have " + std::to_string(objective->feature_dim()) +
                " dimensions, the domain has " + std::to_string(domain->FeatureDim()) +
                " features");
  }
  if (fixed_options.rows() > 0 && fixed_options.cols() != domain->FeatureDim()) {
    return fail("fixed options have " + std::to_string(fixed_options.cols()) + " features, need " +
                std::to_string(domain->FeatureDim()));
  }
  if (NumNew() < 1) return fail("a query needs at least one new option");
  if (!fixed_options.allFinite()) return fail("fixed options contain a value that is not finite");
  if (!optimize_scenario && scenario.size() != 0 && scenario.size() != domain->ScenarioDim()) {
    return fail("scenario has " + std::to_string(scenario.size()) + " values, need " +
                std::to_string(domain->ScenarioDim()));
  }
  return true;
}

void QueryProblem::Bounds(Eigen::VectorXd* lower, Eigen::VectorXd* upper) const {
  lower->resize(NumVariables());
  upper->resize(NumVariables());
  const int s = ScenarioVariables(), c = domain->ControlDim();
  if (s > 0) domain->ScenarioBounds(lower->head(s), upper->head(s));
  for (int j = 0; j < NumNew(); ++j) {
    domain->ControlBounds(lower->segment(s + j * c, c), upper->segment(s + j * c, c));
  }
}

Eigen::VectorXd QueryProblem::ScenarioOf(const Eigen::Ref<const Eigen::VectorXd>& x) const {
  if (ScenarioVariables() > 0) return x.head(ScenarioVariables());
  return scenario.size() == domain->ScenarioDim() ? scenario : domain->DefaultScenario();
}

Eigen::VectorXd QueryProblem::ControlsOf(const Eigen::Ref<const Eigen::VectorXd>& x,
                                         int new_option) const {
  return x.segment(ScenarioVariables() + new_option * domain->ControlDim(), domain->ControlDim());
}

QueryEvaluator::QueryEvaluator(const QueryProblem& problem)
    : problem_(problem), domain_workspace_(problem.domain->MakeWorkspace()) {
  const int f = problem.domain->FeatureDim(), n = problem.objective->num_options();
  options_.resize(n, f);
  if (problem.fixed_options.rows() > 0)
    options_.topRows(problem.fixed_options.rows()) = problem.fixed_options;
  d_options_.resize(n, f);
  d_scenario_.assign(static_cast<size_t>(problem.NumNew()),
                     Eigen::MatrixXd::Zero(f, problem.domain->ScenarioDim()));
  d_controls_.assign(static_cast<size_t>(problem.NumNew()),
                     Eigen::MatrixXd::Zero(f, problem.domain->ControlDim()));
  features_.resize(f);
  scenario_ = problem.ScenarioOf(Eigen::VectorXd::Zero(problem.NumVariables()));
}

double QueryEvaluator::Evaluate(const Eigen::Ref<const Eigen::VectorXd>& x,
                                Eigen::VectorXd* gradient) {
  ++evaluations_;
  const Domain& domain = *problem_.domain;
  const int s = problem_.ScenarioVariables(), c = domain.ControlDim();
  const int k = static_cast<int>(problem_.fixed_options.rows());
  if (!gradient) return Score(NewFeatures(x));
  if (s > 0) scenario_ = x.head(s);
  gradient->setZero(x.size());
  // Jacobians first (one per new option), then the objective's gradient with respect to features.
  for (int j = 0; j < problem_.NumNew(); ++j) {
    domain.FeaturesAndJacobians(*domain_workspace_, scenario_, x.segment(s + j * c, c), features_,
                                d_scenario_[j], d_controls_[j]);
    options_.row(k + j) = features_.transpose();
  }
  const double value = problem_.objective->Evaluate(options_, objective_workspace_, &d_options_);
  for (int j = 0; j < problem_.NumNew(); ++j) {
    const auto g = d_options_.row(k + j).transpose();
    if (s > 0) gradient->head(s).noalias() += d_scenario_[j].transpose() * g;
    gradient->segment(s + j * c, c).noalias() = d_controls_[j].transpose() * g;
  }
  return value;
}

Eigen::MatrixXd QueryEvaluator::NewFeatures(const Eigen::Ref<const Eigen::VectorXd>& x) {
  const Domain& domain = *problem_.domain;
  const int s = problem_.ScenarioVariables(), c = domain.ControlDim();
  if (s > 0) scenario_ = x.head(s);
  Eigen::MatrixXd features(problem_.NumNew(), domain.FeatureDim());
  for (int j = 0; j < problem_.NumNew(); ++j) {
    domain.Features(*domain_workspace_, scenario_, x.segment(s + j * c, c), features_);
    features.row(j) = features_.transpose();
  }
  return features;
}

double QueryEvaluator::Score(const Eigen::Ref<const Eigen::MatrixXd>& new_features) {
  const int k = static_cast<int>(problem_.fixed_options.rows());
  if (new_features.rows() != problem_.NumNew() || new_features.cols() != options_.cols()) {
    throw std::invalid_argument(
        "QueryEvaluator::Score: features are " + std::to_string(new_features.rows()) + " x " +
        std::to_string(new_features.cols()) + ", need " + std::to_string(problem_.NumNew()) +
        " x " + std::to_string(options_.cols()));
  }
  options_.bottomRows(options_.rows() - k) = new_features;
  return problem_.objective->Evaluate(options_, objective_workspace_, nullptr);
}

Eigen::VectorXd StartingPoint(const QueryProblem& problem, std::uint64_t seed, int start_index,
                              int candidate) {
  Eigen::VectorXd lower, upper;
  problem.Bounds(&lower, &upper);
  std::uint64_t stream = MixSeed(seed, static_cast<std::uint64_t>(start_index));
  if (candidate > 0) stream = MixSeed(stream, static_cast<std::uint64_t>(candidate));
  SplitMix64 rng(stream);
  Eigen::VectorXd x(lower.size());
  for (Eigen::Index i = 0; i < x.size(); ++i)
    x[i] = lower[i] + (upper[i] - lower[i]) * rng.Uniform();
  return x;
}

namespace {

// The state one start's local solver sees through its callbacks.
class StartContext {
 public:
  StartContext(const QueryProblem& problem, const QueryOptimizerOptions& options, double deadline,
               const std::atomic<bool>* stop)
      : evaluator_(problem),
        options_(options),
        deadline_(deadline),
        stop_(stop),
        num_fixed_(static_cast<int>(problem.fixed_options.rows())) {
    problem.Bounds(&lower_, &upper_);
  }

  // True when the start must end now (deadline, stop flag or evaluation budget).
  bool ShouldStop() {
    if ((stop_ && stop_->load(std::memory_order_relaxed)) || SteadyNow() > deadline_) {
      stopped_by_deadline_ = true;
      return true;
    }
    if (evaluator_.evaluations() - screening_evaluations_ >= options_.max_evaluations_per_start) {
      hit_evaluation_limit_ = true;
      return true;
    }
    return false;
  }

  // True when the next evaluation is the last one the budget allows: no solver step can follow it,
  // so nothing would read its gradient.
  bool NextIsLastEvaluation() const {
    return evaluator_.evaluations() - screening_evaluations_ + 1 >=
           options_.max_evaluations_per_start;
  }
  // The budget's last evaluation, value only: the gradient handed back is zero, and the start
  // counts as ended by its evaluation limit (a solver that takes the zero gradient for convergence
  // must not make it look converged).
  double LastValue(const Eigen::Ref<const Eigen::VectorXd>& x, double* grad) {
    hit_evaluation_limit_ = true;
    if (grad) std::fill(grad, grad + x.size(), 0.0);
    return ValueAndGradient(x, nullptr);
  }

  // Objective at x and, when grad is not null, its analytic or finite-difference gradient.
  double ValueAndGradient(const Eigen::Ref<const Eigen::VectorXd>& x, double* grad) {
    const Eigen::Index n = x.size();
    const bool analytic = grad && options_.gradient == GradientMode::kAnalytic;
    const double value = evaluator_.Evaluate(x, analytic ? &gradient_ : nullptr);
    Record(x, value);
    if (!grad) return value;
    if (!analytic) {
      probe_ = x;
      gradient_.resize(n);
      for (Eigen::Index i = 0; i < n; ++i) {
        // Forward differences with scipy's default step, stepping back inside the upper bound.
        const double h = (x[i] + 1e-8 <= upper_[i]) ? 1e-8 : -1e-8;
        probe_[i] = x[i] + h;
        gradient_[i] = (evaluator_.Evaluate(probe_, nullptr) - value) / h;
        probe_[i] = x[i];
      }
    }
    Eigen::Map<Eigen::VectorXd>(grad, n) = gradient_;
    return value;
  }

  StartResult Result(int start_index, StartStatus solver_status, double seconds,
                     std::string message) const {
    StartResult r;
    r.start_index = start_index;
    r.status = stopped_by_deadline_    ? StartStatus::kDeadline
               : hit_evaluation_limit_ ? StartStatus::kEvaluationLimit
                                       : solver_status;
    if (best_x.size() == 0) r.status = StartStatus::kFailed;
    r.value = best_value;
    r.x = best_x;
    r.new_features = best_new_features;
    r.evaluations = evaluator_.evaluations();
    r.seconds = seconds;
    r.message = std::move(message);
    return r;
  }

  // Scores the start's candidate points by value and returns the best one (the first on ties).
  // Pooled (options.pool_screening, where x holds no scenario): every choice of NumNew options
  // out of all the candidates' simulated options is scored too, from the same rollouts.
  Eigen::VectorXd Screen(const QueryProblem& problem, std::uint64_t seed, int start_index,
                         int candidates) {
    Eigen::VectorXd best = StartingPoint(problem, seed, start_index);
    if (candidates <= 1) return best;
    const bool pooled =
        options_.pool_screening && problem.ScenarioVariables() == 0 && problem.NumNew() >= 2;
    const int num_new = problem.NumNew();
    std::vector<Eigen::VectorXd> pool_controls;  // one entry per simulated option
    Eigen::MatrixXd pool_features(pooled ? candidates * num_new : 0, problem.domain->FeatureDim());
    auto add_to_pool = [&](const Eigen::VectorXd& x) {
      if (!pooled) return;
      const auto features = evaluator_.options().bottomRows(num_new);
      for (int j = 0; j < num_new; ++j) {
        pool_features.row(static_cast<Eigen::Index>(pool_controls.size())) = features.row(j);
        pool_controls.push_back(problem.ControlsOf(x, j));
      }
    };
    double best_value = ValueAndGradient(best, nullptr);
    add_to_pool(best);
    for (int c = 1; c < candidates; ++c) {
      if ((stop_ && stop_->load(std::memory_order_relaxed)) || SteadyNow() > deadline_) break;
      Eigen::VectorXd x = StartingPoint(problem, seed, start_index, c);
      const double value = ValueAndGradient(x, nullptr);
      add_to_pool(x);
      if (value > best_value) {
        best_value = value;
        best = std::move(x);
      }
    }
    screening_evaluations_ = evaluator_.evaluations();
    if (pooled) ScreenPool(problem, pool_controls, pool_features, &best);
    return best;
  }

  const Eigen::VectorXd& lower() const { return lower_; }
  const Eigen::VectorXd& upper() const { return upper_; }

 private:
  // Every choice of NumNew pool options in lexicographic order (at most kMaxPoolChoices), scored
  // on the features already simulated; the best beats *best only when it beats every point
  // evaluated so far, and is then recorded as an evaluated point with its own features.
  static constexpr long kMaxPoolChoices = 20000;
  void ScreenPool(const QueryProblem& problem, const std::vector<Eigen::VectorXd>& controls,
                  const Eigen::MatrixXd& features, Eigen::VectorXd* best) {
    const int num_new = problem.NumNew();
    const int size = static_cast<int>(controls.size());
    if (size < num_new) return;
    std::vector<int> choice(static_cast<size_t>(num_new));
    for (int j = 0; j < num_new; ++j) choice[static_cast<size_t>(j)] = j;
    Eigen::MatrixXd chosen(num_new, features.cols()), best_chosen;
    std::vector<int> best_choice;
    double best_pool_value = best_value;
    for (long scored = 0; scored < kMaxPoolChoices; ++scored) {
      if ((stop_ && stop_->load(std::memory_order_relaxed)) || SteadyNow() > deadline_) break;
      for (int j = 0; j < num_new; ++j)
        chosen.row(j) = features.row(choice[static_cast<size_t>(j)]);
      const double value = evaluator_.Score(chosen);
      if (std::isfinite(value) && value > best_pool_value) {
        best_pool_value = value;
        best_choice = choice;
        best_chosen = chosen;
      }
      // The next choice: the last index that can still move up moves, those after it follow.
      int j = num_new - 1;
      while (j >= 0 && choice[static_cast<size_t>(j)] == size - num_new + j) --j;
      if (j < 0) break;
      ++choice[static_cast<size_t>(j)];
      for (int k = j + 1; k < num_new; ++k)
        choice[static_cast<size_t>(k)] = choice[static_cast<size_t>(k - 1)] + 1;
    }
    if (best_choice.empty()) return;
    Eigen::VectorXd x(problem.NumVariables());
    const Eigen::Index c = problem.domain->ControlDim();
    for (int j = 0; j < num_new; ++j)
      x.segment(j * c, c) = controls[static_cast<size_t>(best_choice[static_cast<size_t>(j)])];
    best_value = best_pool_value;
    best_x = x;
    best_new_features = best_chosen;
    *best = std::move(x);
  }

  void Record(const Eigen::Ref<const Eigen::VectorXd>& x, double value) {
    if (std::isfinite(value) && value > best_value) {
      best_value = value;
      best_x = x;
      best_new_features = evaluator_.options().bottomRows(evaluator_.options().rows() - num_fixed_);
    }
  }

  QueryEvaluator evaluator_;
  const QueryOptimizerOptions& options_;
  double deadline_;
  const std::atomic<bool>* stop_;
  int num_fixed_;
  int screening_evaluations_ = 0;
  Eigen::VectorXd lower_, upper_, gradient_, probe_;
  bool stopped_by_deadline_ = false;
  bool hit_evaluation_limit_ = false;
  // The best point evaluated so far: whatever the solver does, this is the start's answer.
  double best_value = -std::numeric_limits<double>::infinity();
  Eigen::VectorXd best_x;
  Eigen::MatrixXd best_new_features;
};

double NloptObjective(unsigned n, const double* x, double* grad, void* data) {
  auto* ctx = static_cast<StartContext*>(data);
  if (ctx->ShouldStop()) throw nlopt::forced_stop();
  const Eigen::Map<const Eigen::VectorXd> point(x, n);
  // A gradient costs a Jacobian per new option (dozens of rollouts on Lander and Fetch); the one at
  // the budget's last point would only be thrown away, since the next call stops the solver.
  if (grad && ctx->NextIsLastEvaluation()) return ctx->LastValue(point, grad);
  return ctx->ValueAndGradient(point, grad);
}

nlopt::algorithm NloptAlgorithm(LocalOptimizer optimizer) {
  switch (optimizer) {
    case LocalOptimizer::kNloptSlsqp:
      return nlopt::LD_SLSQP;
    case LocalOptimizer::kNloptMma:
      return nlopt::LD_MMA;
    case LocalOptimizer::kNloptBobyqa:
      return nlopt::LN_BOBYQA;
    case LocalOptimizer::kNloptSbplx:
      return nlopt::LN_SBPLX;
    case LocalOptimizer::kNloptCobyla:
      return nlopt::LN_COBYLA;
    default:
      return nlopt::LD_LBFGS;
  }
}

StartStatus RunNlopt(StartContext& ctx, const QueryOptimizerOptions& options, Eigen::VectorXd x0,
                     std::string* message) {
  const auto n = static_cast<unsigned>(x0.size());
  nlopt::opt opt(NloptAlgorithm(options.optimizer), n);
  opt.set_lower_bounds(std::vector<double>(ctx.lower().data(), ctx.lower().data() + n));
  opt.set_upper_bounds(std::vector<double>(ctx.upper().data(), ctx.upper().data() + n));
  opt.set_max_objective(NloptObjective, &ctx);
  // One more than the budget so that our own counter, not NLopt's, ends the start.
  opt.set_maxeval(options.max_evaluations_per_start + 1);
  opt.set_xtol_rel(options.relative_tolerance);
  opt.set_ftol_rel(options.relative_tolerance);
  if (IsDerivativeFree(options.optimizer) && options.initial_step > 0.0) {
    std::vector<double> step(n);
    for (unsigned i = 0; i < n; ++i)
      step[i] = options.initial_step * (ctx.upper()[i] - ctx.lower()[i]);
    opt.set_initial_step(step);
  }
  std::vector<double> x(x0.data(), x0.data() + n);
  double value = 0.0;
  try {
    const nlopt::result result = opt.optimize(x, value);
    *message = "nlopt result " + std::to_string(static_cast<int>(result));
    return result == nlopt::MAXEVAL_REACHED ? StartStatus::kEvaluationLimit
                                            : StartStatus::kConverged;
  } catch (const nlopt::forced_stop&) {
    *message = "stopped";
    return StartStatus::kConverged;  // Result() turns this into the deadline or evaluation status
  } catch (const nlopt::roundoff_limited&) {
    *message = "nlopt: roundoff limited";
    return StartStatus::kConverged;
  } catch (const std::exception& e) {
    *message = std::string("nlopt: ") + e.what();
    return StartStatus::kFailed;
  }
}

}  // namespace

Eigen::MatrixXd ThinSamples(const Eigen::MatrixXd& samples, int count) {
  const Eigen::Index rows = samples.rows();
  if (count <= 0 || count >= rows) return samples;
  Eigen::MatrixXd thinned(count, samples.cols());
  for (Eigen::Index i = 0; i < count; ++i) thinned.row(i) = samples.row(i * rows / count);
  return thinned;
}

namespace {

// `problem` with its objective on `count` rows evenly thinned from its samples.
class ThinnedProblem {
 public:
  ThinnedProblem(const QueryProblem& problem, int count)
      : samples_(ThinSamples(problem.objective->samples(), count)),
        objective_(problem.objective->kind(), problem.objective->model(), problem.objective->beta(),
                   problem.objective->num_options(), &samples_),
        problem_(problem) {
    problem_.objective = &objective_;
  }
  ThinnedProblem(const ThinnedProblem&) = delete;
  ThinnedProblem& operator=(const ThinnedProblem&) = delete;
  const QueryProblem& problem() const { return problem_; }

 private:
  const Eigen::MatrixXd samples_;
  const QueryObjective objective_;
  QueryProblem problem_;
};

// One local search: from `from` when given, else from the best of the start's screened points.
StartResult RunLocalSearch(const QueryProblem& problem, const QueryOptimizerOptions& options,
                           int start_index, double deadline, const std::atomic<bool>* stop,
                           const Eigen::VectorXd* from = nullptr) {
  const double t0 = SteadyNow();
  StartContext ctx(problem, options, deadline, stop);
  const Eigen::VectorXd x0 =
      from ? *from : ctx.Screen(problem, options.seed, start_index, options.start_candidates);
  std::string message;
  StartStatus status;
  if (options.max_evaluations_per_start == 0) {
    // Screening only: no solver (an NLopt run would simulate its initial point once more).
    message = "screening only";
    status = StartStatus::kEvaluationLimit;
  } else if (options.optimizer == LocalOptimizer::kIpopt) {
    IpoptCallbacks callbacks;
    callbacks.should_stop = [&ctx]() { return ctx.ShouldStop(); };
    callbacks.value_and_gradient = [&ctx](const Eigen::Ref<const Eigen::VectorXd>& x,
                                          double* grad) { return ctx.ValueAndGradient(x, grad); };
    status =
        MaximizeWithIpopt(callbacks, ctx.lower(), ctx.upper(), x0,
                          options.max_evaluations_per_start, options.relative_tolerance, &message)
            ? StartStatus::kConverged
            : StartStatus::kFailed;
  } else {
    status = RunNlopt(ctx, options, x0, &message);
  }
  // A start whose solver never evaluated (stopped at once) still reports its initial point.
  StartResult result = ctx.Result(start_index, status, SteadyNow() - t0, message);
  if (result.x.size() == 0 && !(stop && stop->load())) {
    ctx.ValueAndGradient(x0, nullptr);
    result = ctx.Result(start_index,
                        options.max_evaluations_per_start == 0 ? StartStatus::kEvaluationLimit
                                                               : StartStatus::kDeadline,
                        SteadyNow() - t0, message);
  }
  return result;
}

// A start on `problem`'s samples, coarse to fine when options.coarse_samples asks for it.
StartResult RunStartOn(const QueryProblem& problem, const QueryOptimizerOptions& options,
                       int start_index, double deadline, const std::atomic<bool>* stop) {
  const Eigen::MatrixXd& set = problem.objective->samples();
  if (options.coarse_samples <= 0 || options.coarse_samples >= set.rows())
    return RunLocalSearch(problem, options, start_index, deadline, stop);
  const double t0 = SteadyNow();
  // Thinned from the set this start searches, so that a worker (which is sent the search set)
  // and the coordinator (which thins it from the whole posterior) search on the same rows.
  const ThinnedProblem coarse(problem, options.coarse_samples);
  StartResult first = RunLocalSearch(coarse.problem(), options, start_index, deadline, stop);
  const bool cut_short = first.status == StartStatus::kDeadline || (stop && stop->load());
  StartResult result;
  if (first.x.size() > 0 && !cut_short) {
    QueryOptimizerOptions refine = options;
    refine.max_evaluations_per_start = options.refine_evaluations;
    result = RunLocalSearch(problem, refine, start_index, deadline, stop, &first.x);
    result.evaluations += first.evaluations;
  }
  if (result.x.size() == 0) {
    // Not refined: its value was taken on the coarse set, and every candidate is compared on the
    // search set's scale.
    result = std::move(first);
    if (result.x.size() > 0) result.value = QueryEvaluator(problem).Score(result.new_features);
  }
  result.seconds = SteadyNow() - t0;
  return result;
}

}  // namespace

StartResult RunStart(const QueryProblem& problem, const QueryOptimizerOptions& options,
                     int start_index, double deadline, const std::atomic<bool>* stop) {
  const Eigen::MatrixXd& samples = problem.objective->samples();
  if (options.search_samples <= 0 || options.search_samples >= samples.rows()) {
    return RunStartOn(problem, options, start_index, deadline, stop);
  }
  const double t0 = SteadyNow();
  const ThinnedProblem search(problem, options.search_samples);
  StartResult result = RunStartOn(search.problem(), options, start_index, deadline, stop);
  if (result.x.size() > 0) {
    // One consistent score: the full sample set, on the features the search already simulated.
    QueryEvaluator evaluator(problem);
    result.value = evaluator.Score(result.new_features);
  }
  result.seconds = SteadyNow() - t0;
  return result;
}

QueryOptimizerSummary OptimizeQuery(const QueryProblem& problem,
                                    const QueryOptimizerOptions& options) {
  std::string why;
  if (!problem.IsValid(&why)) throw std::invalid_argument("query problem: " + why);
  if (!options.IsValid(&why)) throw std::invalid_argument("optimizer options: " + why);
  const double t0 = SteadyNow();
  const double deadline = t0 + options.deadline_seconds;
  QueryOptimizerSummary summary;
  summary.starts_requested = options.num_starts;
  std::vector<StartResult> results(static_cast<size_t>(options.num_starts));
  std::vector<char> done(results.size(), 0);
  ParallelFor(options.threads, options.num_starts, [&](int k, int) {
    if (SteadyNow() > deadline) return;
    results[static_cast<size_t>(k)] = RunStart(problem, options, k, deadline);
    done[static_cast<size_t>(k)] = 1;
  });

  for (size_t k = 0; k < results.size(); ++k) {
    if (!done[k]) continue;
    StartResult& r = results[k];
    ++summary.starts_done;
    summary.evaluations += r.evaluations;
    summary.deadline_hit |= r.status == StartStatus::kDeadline;
    if (r.x.size() > 0 && (summary.best.x.size() == 0 || r.value > summary.best.value))
      summary.best = r;
    summary.starts.push_back(std::move(r));
  }
  summary.deadline_hit |= summary.starts_done < summary.starts_requested;
  summary.seconds = SteadyNow() - t0;
  return summary;
}

}  // namespace dempref

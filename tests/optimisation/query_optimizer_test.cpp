#include "optimisation/query_optimizer.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "domains/driver/driver_domain.hpp"
#include "learning/posterior.hpp"
#include "learning/sampler.hpp"

namespace dempref {
namespace {

// Samples of a posterior with a demonstration term, so queries have something to discriminate.
Eigen::MatrixXd DemoSamples(int n) {
  PosteriorModel model(4);
  model.AddDemonstration(Eigen::Vector4d(40, -10, 45, -40));
  SamplerOptions options;
  options.num_samples = n;
  options.seed = 7;
  return SamplePosterior(model, options);
}

struct Fixture {
  DriverDomain domain{DriverOptions{}};
  Eigen::MatrixXd samples = DemoSamples(2000);
  QueryObjective objective{ObjectiveKind::kVolumeRemoval, AnswerModel::kRanking, 5.0, 3, &samples};
  QueryProblem problem;
  Fixture() {
    problem.domain = &domain;
    problem.objective = &objective;
    problem.fixed_options = Eigen::RowVector4d(9.0, -3.0, 9.5, -6.0);
  }
};

TEST(QueryOptimizer, GradientOfTheQueryObjectiveMatchesCentralDifferences) {
  Fixture f;
  QueryEvaluator evaluator(f.problem);
  for (int start = 0; start < 3; ++start) {
    const Eigen::VectorXd x = StartingPoint(f.problem, 1, start);
    Eigen::VectorXd grad;
    evaluator.Evaluate(x, &grad);
    ASSERT_EQ(grad.size(), f.problem.NumVariables());
    const double h = 1e-6;
    for (Eigen::Index i = 0; i < x.size(); ++i) {
      Eigen::VectorXd p = x, m = x;
      p[i] += h;
      m[i] -= h;
      const double num =
          (evaluator.Evaluate(p, nullptr) - evaluator.Evaluate(m, nullptr)) / (2 * h);
      EXPECT_NEAR(num, grad[i], 1e-5 + 1e-4 * std::abs(num)) << "variable " << i;
    }
  }
}

TEST(QueryOptimizer, StartsImproveOnTheirStartingPoint) {
  Fixture f;
  QueryOptimizerOptions options;
  options.num_starts = 3;
  options.seed = 4;
  const QueryOptimizerSummary s = OptimizeQuery(f.problem, options);
  ASSERT_EQ(s.starts_done, 3);
  QueryEvaluator evaluator(f.problem);
  for (const auto& r : s.starts) {
    const double initial = evaluator.Evaluate(StartingPoint(f.problem, 4, r.start_index), nullptr);
    EXPECT_GE(r.value, initial) << "start " << r.start_index;
    EXPECT_LE(r.evaluations, options.max_evaluations_per_start);
  }
  EXPECT_GT(s.best.value, 0.0);
  EXPECT_EQ(s.best.new_features.rows(), 2);
  // The bounds hold.
  Eigen::VectorXd lo, hi;
  f.problem.Bounds(&lo, &hi);
  EXPECT_TRUE(((s.best.x.array() >= lo.array()) && (s.best.x.array() <= hi.array())).all());
}

TEST(QueryOptimizer, SameSeedSameResultOnAnyNumberOfThreads) {
  Fixture f;
  QueryOptimizerOptions options;
  options.num_starts = 4;
  options.seed = 9;
  const QueryOptimizerSummary one = OptimizeQuery(f.problem, options);
  options.threads = 2;
  const QueryOptimizerSummary two = OptimizeQuery(f.problem, options);
  EXPECT_EQ(one.best.start_index, two.best.start_index);
  EXPECT_EQ(one.best.x, two.best.x);
  EXPECT_EQ(one.best.value, two.best.value);
  // A single start run on its own gives the same candidate as inside a multi-start run.
  const StartResult alone =
      RunStart(f.problem, options, one.best.start_index, std::numeric_limits<double>::infinity());
  EXPECT_EQ(alone.x, one.best.x);
}

TEST(QueryOptimizer, EveryLocalOptimizerImprovesTheObjective) {
  Fixture f;
  QueryEvaluator evaluator(f.problem);
  const double initial = evaluator.Evaluate(StartingPoint(f.problem, 2, 0), nullptr);
  for (auto algorithm : {LocalOptimizer::kNloptLbfgs, LocalOptimizer::kNloptSlsqp,
                         LocalOptimizer::kNloptMma, LocalOptimizer::kIpopt}) {
    QueryOptimizerOptions options;
    options.optimizer = algorithm;
    options.seed = 2;
    options.num_starts = 1;
    options.max_evaluations_per_start = 60;
    const QueryOptimizerSummary s = OptimizeQuery(f.problem, options);
    EXPECT_GT(s.best.value, initial + 1e-3) << ToString(algorithm);
  }
}

// Debian's Ipopt uses sequential MUMPS, which crashes when two solves factorise at once.
TEST(QueryOptimizer, IpoptStartsRunSafelyOnSeveralThreads) {
  Fixture f;
  QueryOptimizerOptions options;
  options.optimizer = LocalOptimizer::kIpopt;
  options.num_starts = 6;
  options.max_evaluations_per_start = 25;
  options.seed = 8;
  const QueryOptimizerSummary one = OptimizeQuery(f.problem, options);
  options.threads = 3;
  const QueryOptimizerSummary three = OptimizeQuery(f.problem, options);
  EXPECT_EQ(three.starts_done, 6);
  EXPECT_EQ(one.best.x, three.best.x);
  EXPECT_EQ(one.best.value, three.best.value);
}

TEST(QueryOptimizer, ThinnedSearchIsScoredOnTheFullSampleSet) {
  Fixture f;
  QueryOptimizerOptions options;
  options.seed = 5;
  options.search_samples = 500;  // of 2000
  const StartResult r = RunStart(f.problem, options, 0, std::numeric_limits<double>::infinity());
  QueryEvaluator full(f.problem);
  EXPECT_EQ(r.value, full.Evaluate(r.x, nullptr));
  EXPECT_GT(r.value, full.Evaluate(StartingPoint(f.problem, 5, 0), nullptr));
  const Eigen::MatrixXd thinned = ThinSamples(f.samples, 500);
  ASSERT_EQ(thinned.rows(), 500);
  EXPECT_EQ(thinned.row(1), f.samples.row(4));
  EXPECT_EQ(ThinSamples(f.samples, 0).rows(), 2000);
}

// Coarse to fine: the start searches on a thinned set, then refines on the search set; its value
// is the search set's, refining never ends below the coarse optimum, and a worker (sent the
// search set) computes the same start bit for bit.
TEST(QueryOptimizer, CoarseToFineStartsEndOnTheSearchSetWhereverTheyRun) {
  Fixture f;
  QueryOptimizerOptions options;
  options.seed = 5;
  options.search_samples = 1000;  // of 2000
  options.coarse_samples = 200;
  options.refine_evaluations = 15;
  const double forever = std::numeric_limits<double>::infinity();
  const StartResult r = RunStart(f.problem, options, 0, forever);
  ASSERT_EQ(r.x.size(), f.problem.NumVariables());

  const Eigen::MatrixXd search_set = ThinSamples(f.samples, 1000);
  const QueryObjective search(f.objective.kind(), f.objective.model(), f.objective.beta(),
                              f.objective.num_options(), &search_set);
  QueryProblem on_worker = f.problem;
  on_worker.objective = &search;
  QueryEvaluator on_search_set(on_worker);
  EXPECT_EQ(r.value, QueryEvaluator(f.problem).Evaluate(r.x, nullptr));  // scored on all samples
  EXPECT_LE(r.evaluations, options.max_evaluations_per_start + options.refine_evaluations);

  QueryOptimizerOptions sent = options;
  sent.search_samples = 0;  // what the request tells a worker: search on all of the set sent
  const StartResult there = RunStart(on_worker, sent, 0, forever);
  EXPECT_EQ(there.x, r.x);
  EXPECT_EQ(there.value, on_search_set.Evaluate(r.x, nullptr));  // the worker's own scale

  QueryOptimizerOptions barely = options;
  barely.refine_evaluations = 1;  // the coarse optimum itself, as the refinement's first point
  const StartResult coarse = RunStart(f.problem, barely, 0, forever);
  EXPECT_NE(coarse.x, r.x);
  EXPECT_GE(on_search_set.Evaluate(r.x, nullptr), on_search_set.Evaluate(coarse.x, nullptr));
  QueryOptimizerOptions plain = options;
  plain.coarse_samples = 0;
  EXPECT_NE(RunStart(f.problem, plain, 0, forever).evaluations, r.evaluations);
}

TEST(QueryOptimizer, ScreeningStartsFromTheBestOfTheirCandidates) {
  Fixture f;
  QueryOptimizerOptions options;
  options.num_starts = 1;
  options.seed = 3;
  options.max_evaluations_per_start = 1;  // the solver gets one evaluation: the screened point
  options.start_candidates = 8;
  const StartResult r = RunStart(f.problem, options, 0, std::numeric_limits<double>::infinity());
  QueryEvaluator evaluator(f.problem);
  double best = -1e300;
  for (int c = 0; c < 8; ++c)
    best = std::max(best, evaluator.Evaluate(StartingPoint(f.problem, 3, 0, c), nullptr));
  EXPECT_GE(r.value, best);
  // Screening evaluations do not eat the solver's budget.
  EXPECT_GE(r.evaluations, 8);
  EXPECT_LE(r.evaluations, 8 + 2);
}

// The Driver domain, counting the Jacobians it is asked for.
class JacobianCountingDomain : public Domain {
 public:
  std::string Name() const override { return inner_.Name(); }
  int FeatureDim() const override { return inner_.FeatureDim(); }
  std::vector<std::string> FeatureNames() const override { return inner_.FeatureNames(); }
  int ScenarioDim() const override { return inner_.ScenarioDim(); }
  int ControlDim() const override { return inner_.ControlDim(); }
  int StateDim() const override { return inner_.StateDim(); }
  void ScenarioBounds(VecRef lower, VecRef upper) const override {
    inner_.ScenarioBounds(lower, upper);
  }
  void ControlBounds(VecRef lower, VecRef upper) const override {
    inner_.ControlBounds(lower, upper);
  }
  Eigen::VectorXd DefaultScenario() const override { return inner_.DefaultScenario(); }
  std::unique_ptr<DomainWorkspace> MakeWorkspace() const override { return inner_.MakeWorkspace(); }
  void Features(DomainWorkspace& ws, const ConstVecRef& scenario, const ConstVecRef& controls,
                VecRef features) const override {
    ++rollouts;
    inner_.Features(ws, scenario, controls, features);
  }
  Trajectory Rollout(DomainWorkspace& ws, const ConstVecRef& scenario,
                     const ConstVecRef& controls) const override {
    return inner_.Rollout(ws, scenario, controls);
  }
  nlohmann::json ViewerJson(const Trajectory& t) const override { return inner_.ViewerJson(t); }
  nlohmann::json Options() const override { return inner_.Options(); }

  mutable int jacobians = 0;
  mutable int rollouts = 0;  // features without Jacobians

 private:
  void DoFeaturesAndJacobians(DomainWorkspace& ws, const ConstVecRef& scenario,
                              const ConstVecRef& controls, VecRef features, MatRef d_scenario,
                              MatRef d_controls) const override {
    ++jacobians;
    inner_.FeaturesAndJacobians(ws, scenario, controls, features, d_scenario, d_controls);
  }

  DriverDomain inner_{DriverOptions{}};
};

// Pooled screening: the start's candidates' options, simulated once each, make every query of
// NumNew of them; the start keeps the best, with its own options' features and their score, and
// no solver runs (max_evaluations_per_start 0) to simulate it again.
TEST(QueryOptimizer, PooledScreeningScoresEveryChoiceOfTheCandidatesOptions) {
  Fixture f;
  JacobianCountingDomain counting;
  f.problem.domain = &counting;
  f.problem.optimize_scenario = false;  // no scenario in x: any candidates' options combine
  ASSERT_EQ(f.problem.ScenarioVariables(), 0);
  ASSERT_EQ(f.problem.NumNew(), 2);
  const double forever = std::numeric_limits<double>::infinity();
  QueryOptimizerOptions plain;
  plain.seed = 3;
  plain.max_evaluations_per_start = 0;
  plain.start_candidates = 6;
  QueryOptimizerOptions options = plain;
  options.pool_screening = true;
  counting.rollouts = 0;
  const StartResult pooled = RunStart(f.problem, options, 0, forever);
  EXPECT_EQ(counting.rollouts, 6 * 2) << "one rollout per candidate option, none again";
  EXPECT_EQ(counting.jacobians, 0);
  EXPECT_EQ(pooled.status, StartStatus::kEvaluationLimit);
  EXPECT_EQ(pooled.evaluations, 6);

  // By brute force: the 12 options, every pair.
  QueryEvaluator evaluator(f.problem);
  const int control_dim = counting.ControlDim();
  std::vector<Eigen::VectorXd> controls;
  Eigen::MatrixXd features(12, counting.FeatureDim());
  for (int c = 0; c < 6; ++c) {
    const Eigen::VectorXd x = StartingPoint(f.problem, 3, 0, c);
    const Eigen::MatrixXd simulated = evaluator.NewFeatures(x);
    for (int j = 0; j < 2; ++j) {
      features.row(static_cast<Eigen::Index>(controls.size())) = simulated.row(j);
      controls.push_back(f.problem.ControlsOf(x, j));
    }
  }
  double best = -std::numeric_limits<double>::infinity();
  Eigen::VectorXd best_x(2 * control_dim);
  for (int a = 0; a < 12; ++a) {
    for (int b = a + 1; b < 12; ++b) {
      Eigen::MatrixXd pair(2, features.cols());
      pair << features.row(a), features.row(b);
      const double value = evaluator.Score(pair);
      if (value > best) {
        best = value;
        best_x << controls[static_cast<size_t>(a)], controls[static_cast<size_t>(b)];
      }
    }
  }
  EXPECT_EQ(pooled.value, best);
  EXPECT_EQ(pooled.x, best_x);
  EXPECT_EQ(evaluator.NewFeatures(pooled.x), pooled.new_features);
  EXPECT_EQ(evaluator.Score(pooled.new_features), pooled.value);

  // The plain screening of the same candidates scores 6 of those 66 queries.
  const StartResult screened = RunStart(f.problem, plain, 0, forever);
  EXPECT_GT(pooled.value, screened.value);
  // Where x holds the scenario, each candidate's options belong to it: no pooling.
  f.problem.optimize_scenario = true;
  ASSERT_GT(f.problem.ScenarioVariables(), 0);
  EXPECT_EQ(RunStart(f.problem, options, 0, forever).x, RunStart(f.problem, plain, 0, forever).x);
}

TEST(QueryOptimizer, TheBudgetsLastEvaluationComputesNoGradient) {
  Fixture f;
  JacobianCountingDomain counting;
  f.problem.domain = &counting;
  const int new_options = f.problem.NumNew();
  for (int budget : {1, 2, 5}) {
    QueryOptimizerOptions options;
    options.num_starts = 1;
    options.seed = 5;
    options.max_evaluations_per_start = budget;
    options.start_candidates = 4;
    counting.jacobians = 0;
    const StartResult r = RunStart(f.problem, options, 0, std::numeric_limits<double>::infinity());
    ASSERT_EQ(r.evaluations, 4 + budget) << "budget " << budget;
    // Every solver evaluation but the last needs a gradient: one Jacobian per new option.
    EXPECT_EQ(counting.jacobians, (budget - 1) * new_options) << "budget " << budget;
    EXPECT_EQ(r.status, StartStatus::kEvaluationLimit) << "budget " << budget;
    EXPECT_TRUE(std::isfinite(r.value));
  }
}

// The derivative-free local search: from the best screened candidate, values only (no Jacobian is
// ever asked for), within its budget, better than the screened point, and the same start on any
// number of threads and on its own.
TEST(QueryOptimizer, DerivativeFreeSearchImprovesOnTheScreenedPointWithoutJacobians) {
  Fixture f;
  JacobianCountingDomain counting;
  f.problem.domain = &counting;
  for (auto algorithm :
       {LocalOptimizer::kNloptBobyqa, LocalOptimizer::kNloptSbplx, LocalOptimizer::kNloptCobyla}) {
    for (double step : {0.0, 0.1}) {
      QueryOptimizerOptions options;
      options.optimizer = algorithm;
      options.initial_step = step;
      options.num_starts = 2;
      options.start_candidates = 4;
      options.max_evaluations_per_start = 80;
      options.seed = 4;
      const std::string what = ToString(algorithm) + " step " + std::to_string(step);
      counting.jacobians = 0;
      const QueryOptimizerSummary one = OptimizeQuery(f.problem, options);
      EXPECT_EQ(counting.jacobians, 0) << what;
      EXPECT_TRUE(IsDerivativeFree(algorithm)) << what;
      ASSERT_EQ(one.starts.size(), 2u) << what;
      QueryEvaluator evaluator(f.problem);
      for (const StartResult& r : one.starts) {
        double screened = -1e300;
        for (int c = 0; c < 4; ++c) {
          screened = std::max(
              screened, evaluator.Evaluate(StartingPoint(f.problem, 4, r.start_index, c), nullptr));
        }
        EXPECT_GT(r.value, screened + 1e-4) << what << " start " << r.start_index;
        EXPECT_LE(r.evaluations, 4 + 80) << what;
        EXPECT_GT(r.evaluations, 4 + 10) << what;
      }
      options.threads = 2;
      const QueryOptimizerSummary two = OptimizeQuery(f.problem, options);
      EXPECT_EQ(one.best.start_index, two.best.start_index) << what;
      EXPECT_EQ(one.best.x, two.best.x) << what;
      EXPECT_EQ(one.best.value, two.best.value) << what;
      const StartResult alone = RunStart(f.problem, options, one.best.start_index,
                                         std::numeric_limits<double>::infinity());
      EXPECT_EQ(alone.x, one.best.x) << what;
    }
  }
}

// The searches Lander's and Fetch's configs ship (budgets cut for the test; Fetch on a 25-step
// horizon): the same query from the same seed on 1 and 2 threads and start by start on its own,
// within the budget (screening plus the solver's evaluations).
TEST(QueryOptimizer, ShippedSearchesOnLanderAndFetchAreDeterministic) {
  struct Case {
    std::string domain;
    nlohmann::json domain_options;
    LocalOptimizer optimizer;
  };
  for (const Case& c : {Case{"lander", {}, LocalOptimizer::kNloptCobyla},
                        Case{"fetch", {{"steps", 25}}, LocalOptimizer::kNloptSbplx}}) {
    const std::unique_ptr<Domain> domain = MakeDomain(c.domain, c.domain_options);
    Eigen::MatrixXd samples =
        DemoSamples(1000).leftCols(domain->FeatureDim()).rowwise().normalized();
    const QueryObjective objective(ObjectiveKind::kInformationGain, AnswerModel::kRanking, 5.0, 3,
                                   &samples);
    QueryProblem problem;
    problem.domain = domain.get();
    problem.objective = &objective;
    auto ws = domain->MakeWorkspace();
    problem.fixed_options =
        domain->Rollout(*ws, domain->DefaultScenario(), Eigen::VectorXd::Zero(domain->ControlDim()))
            .features.transpose();
    QueryOptimizerOptions options;
    options.optimizer = c.optimizer;
    options.num_starts = 2;
    options.start_candidates = 2;
    options.max_evaluations_per_start = 6;
    options.search_samples = 500;
    options.seed = 21;
    const QueryOptimizerSummary one = OptimizeQuery(problem, options);
    options.threads = 2;
    const QueryOptimizerSummary two = OptimizeQuery(problem, options);
    ASSERT_EQ(one.starts.size(), 2u) << c.domain;
    ASSERT_EQ(two.starts.size(), 2u) << c.domain;
    QueryEvaluator evaluator(problem);
    for (size_t k = 0; k < 2; ++k) {
      EXPECT_EQ(one.starts[k].x, two.starts[k].x) << c.domain << " start " << k;
      EXPECT_EQ(one.starts[k].value, two.starts[k].value) << c.domain << " start " << k;
      const StartResult alone =
          RunStart(problem, options, static_cast<int>(k), std::numeric_limits<double>::infinity());
      EXPECT_EQ(alone.x, one.starts[k].x) << c.domain << " start " << k;
      EXPECT_LE(alone.evaluations, 2 + 6) << c.domain;
    }
    EXPECT_EQ(one.best.x, two.best.x) << c.domain;
  }
}

// initial_step is the derivative-free solvers' first step: a different step is a different search
// (so the option reaches NLopt), and the gradient solvers ignore it.
TEST(QueryOptimizer, InitialStepSetsTheDerivativeFreeFirstStepOnly) {
  Fixture f;
  QueryOptimizerOptions options;
  options.optimizer = LocalOptimizer::kNloptSbplx;
  options.num_starts = 1;
  options.max_evaluations_per_start = 30;
  options.seed = 6;
  options.initial_step = 0.02;
  const StartResult small =
      RunStart(f.problem, options, 0, std::numeric_limits<double>::infinity());
  options.initial_step = 0.3;
  const StartResult large =
      RunStart(f.problem, options, 0, std::numeric_limits<double>::infinity());
  EXPECT_NE(small.x, large.x);
  options.optimizer = LocalOptimizer::kNloptLbfgs;
  const StartResult lbfgs_large =
      RunStart(f.problem, options, 0, std::numeric_limits<double>::infinity());
  options.initial_step = 0.0;
  const StartResult lbfgs_none =
      RunStart(f.problem, options, 0, std::numeric_limits<double>::infinity());
  EXPECT_EQ(lbfgs_large.x, lbfgs_none.x);
}

TEST(QueryOptimizer, FiniteDifferenceBaselineCountsItsEvaluations) {
  Fixture f;
  QueryOptimizerOptions options;
  options.gradient = GradientMode::kFiniteDifferenceObjective;
  options.num_starts = 1;
  options.max_evaluations_per_start = 500;
  options.seed = 2;
  const QueryOptimizerSummary s = OptimizeQuery(f.problem, options);
  // Each gradient costs NumVariables extra objective evaluations.
  EXPECT_GE(s.evaluations, f.problem.NumVariables() + 1);
  QueryEvaluator evaluator(f.problem);
  EXPECT_GT(s.best.value, evaluator.Evaluate(StartingPoint(f.problem, 2, 0), nullptr));
}

TEST(QueryOptimizer, AnExpiredDeadlineStillReturnsACandidateOrNone) {
  Fixture f;
  QueryOptimizerOptions options;
  options.num_starts = 50;
  // Past before a start's first evaluation ends (at 50 ms, 50 quick starts could all finish on a
  // fast machine): the verdict does not depend on the machine's speed.
  options.deadline_seconds = 1e-6;
  const QueryOptimizerSummary s = OptimizeQuery(f.problem, options);
  EXPECT_TRUE(s.deadline_hit);
  EXPECT_LT(s.starts_done, 50);
  for (const StartResult& r : s.starts) {
    EXPECT_EQ(r.status, StartStatus::kDeadline);
    EXPECT_EQ(r.x.size(), f.problem.NumVariables());  // its initial point, evaluated
    EXPECT_TRUE(std::isfinite(r.value));
  }
}

TEST(QueryOptimizer, InvalidProblemsAndOptionsAreErrors) {
  Fixture f;
  f.problem.fixed_options = Eigen::MatrixXd::Zero(3, 4);  // no room for a new option
  EXPECT_THROW(OptimizeQuery(f.problem, {}), std::invalid_argument);
  EXPECT_THROW(QueryOptimizerOptions::FromJson({{"num_startz", 3}}), std::invalid_argument);
  EXPECT_THROW(QueryOptimizerOptions::FromJson({{"optimizer", "newton"}}), std::invalid_argument);
  EXPECT_THROW(QueryOptimizerOptions::FromJson({{"num_starts", 0}}), std::invalid_argument);
}

std::string OptionsError(const nlohmann::json& json) {
  try {
    QueryOptimizerOptions::FromJson(json, "request.json.optimizer");
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "(accepted)";
}

TEST(QueryOptimizer, OptionErrorsNameThePathAndTheValueAsWritten) {
  EXPECT_EQ(OptionsError({{"num_startz", 3}}),
            "request.json.optimizer: unknown key \"num_startz\", did you mean \"num_starts\"? "
            "(valid keys: optimizer, "
            "gradient, num_starts, max_evaluations_per_start, start_candidates, pool_screening, "
            "search_samples, coarse_samples, refine_evaluations, relative_tolerance, initial_step, "
            "deadline_seconds, threads, seed)");
  EXPECT_EQ(OptionsError({{"optimizer", "newton"}}),
            "request.json.optimizer.optimizer must be one of \"lbfgs\", \"slsqp\", \"mma\", "
            "\"ipopt\", \"bobyqa\", \"sbplx\", \"cobyla\", got \"newton\"");
  EXPECT_EQ(OptionsError({{"initial_step", 1.5}}),
            "request.json.optimizer.initial_step must be a number in [0, 1], got 1.5");
  EXPECT_EQ(OptionsError({{"initial_step", -0.1}}),
            "request.json.optimizer.initial_step must be a number in [0, 1], got -0.1");
  EXPECT_NE(OptionsError({{"initial_stepp", 0.1}})
                .find("unknown key \"initial_stepp\", did you mean \"initial_step\"?"),
            std::string::npos);
  EXPECT_EQ(OptionsError({{"num_starts", 1e12}}),
            "request.json.optimizer.num_starts must be an integer in [1, 1000000], got 1e12");
  EXPECT_EQ(OptionsError({{"max_evaluations_per_start", true}}),
            "request.json.optimizer.max_evaluations_per_start must be an integer in [0, "
            "100000000], got true");
  EXPECT_EQ(OptionsError({{"refine_evaluations", 0}}),
            "request.json.optimizer.refine_evaluations must be an integer in [1, 100000000], got "
            "0");
  EXPECT_EQ(OptionsError({{"deadline_seconds", 0}}),
            "request.json.optimizer.deadline_seconds must be a number > 0, got 0");
  EXPECT_EQ(OptionsError({{"gradient", "numeric"}}),
            "request.json.optimizer.gradient must be one of \"analytic\", \"finite_difference\", "
            "got \"numeric\"");
  QueryOptimizerOptions o;
  o.threads = 0;
  std::string why;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_EQ(why, "threads must be an integer in [1, 1024], got 0");
}

TEST(QueryOptimizer, OptionsRoundTripThroughJson) {
  QueryOptimizerOptions o;
  o.optimizer = LocalOptimizer::kIpopt;
  o.gradient = GradientMode::kFiniteDifferenceObjective;
  o.num_starts = 9;
  o.start_candidates = 4;
  o.search_samples = 0;
  o.relative_tolerance = 1e-7;
  o.initial_step = 0.25;
  o.coarse_samples = 800;
  o.refine_evaluations = 12;
  o.deadline_seconds = 3.0;
  o.threads = 2;
  o.seed = 12345678901234ULL;
  const nlohmann::json json = o.ToJson();
  EXPECT_EQ(json.at("optimizer"), "ipopt");
  EXPECT_EQ(json.at("gradient"), "finite_difference");
  EXPECT_EQ(json.at("initial_step"), 0.25);
  EXPECT_EQ(json.at("coarse_samples"), 800);
  EXPECT_EQ(json.at("refine_evaluations"), 12);
  EXPECT_EQ(QueryOptimizerOptions::FromJson(json).ToJson(), json);
  o.optimizer = LocalOptimizer::kNloptSbplx;
  EXPECT_EQ(o.ToJson().at("optimizer"), "sbplx");
  EXPECT_EQ(QueryOptimizerOptions::FromJson(o.ToJson()).optimizer, LocalOptimizer::kNloptSbplx);
  EXPECT_FALSE(
      QueryOptimizerOptions{}.ToJson().contains("deadline_seconds"));  // infinite: no deadline
  EXPECT_TRUE(std::isinf(
      QueryOptimizerOptions::FromJson(QueryOptimizerOptions{}.ToJson()).deadline_seconds));
}

}  // namespace
}  // namespace dempref

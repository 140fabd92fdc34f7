#pragma once
// A small Driver query problem shared by the worker and coordinator tests: random unit-vector
// samples, information gain over 3-option rankings, one fixed (incumbent) option.

#include <Eigen/Core>
#include <memory>
#include <random>

#include "bus/bus.hpp"
#include "domains/domain.hpp"
#include "learning/query_objective.hpp"
#include "optimisation/query_optimizer.hpp"

namespace dempref::testing {

// An in-process bus (memq://) whose handler exceptions reach the test.
inline bus::BusOptions Memq() {
  bus::BusOptions o;
  o.url = "memq://";
  o.rethrow_handler_exceptions = true;
  return o;
}

inline Eigen::MatrixXd UnitSamples(int rows, int dim, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  Eigen::MatrixXd m(rows, dim);
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < dim; ++c) m(r, c) = normal(rng);
    m.row(r).normalize();
  }
  return m;
}

// Owns everything a QueryProblem points to.
struct DriverProblem {
  std::unique_ptr<Domain> domain = MakeDomain("driver");
  Eigen::MatrixXd samples = UnitSamples(2000, 4, 7);
  std::unique_ptr<QueryObjective> objective = std::make_unique<QueryObjective>(
      ObjectiveKind::kInformationGain, AnswerModel::kRanking, 5.0, 3, &samples);
  QueryProblem problem;
  QueryOptimizerOptions options;

  DriverProblem() {
    problem.domain = domain.get();
    problem.objective = objective.get();
    auto ws = domain->MakeWorkspace();
    const Trajectory incumbent = domain->Rollout(*ws, domain->DefaultScenario(),
                                                 Eigen::VectorXd::Zero(domain->ControlDim()));
    problem.fixed_options = incumbent.features.transpose();
    options.num_starts = 4;
    options.max_evaluations_per_start = 25;
    options.search_samples = 500;  // the workers get a thinned set; the coordinator scores on all
    options.seed = 11;
  }
};

}  // namespace dempref::testing

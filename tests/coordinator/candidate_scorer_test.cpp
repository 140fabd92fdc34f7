// The coordinator's check of the workers' candidates, on the shared Driver problem: no bus.

#include "coordinator/candidate_scorer.hpp"

#include <gtest/gtest.h>

#include <limits>
#include <vector>

#include "../service/service_fixtures.hpp"

namespace dempref {
namespace {

using testing::DriverProblem;

constexpr double kTolerance = 1e-6;

// Every start of the problem as an honest worker reports it: RunStart's result, with the value it
// found on the search set as the reported objective.
struct Reported {
  std::vector<StartResult> results;
  std::vector<double> objectives;
};

Reported RunAll(const DriverProblem& p, const Eigen::MatrixXd& search) {
  QueryProblem on_search = p.problem;
  const QueryObjective& full = *p.problem.objective;
  QueryObjective objective(full.kind(), full.model(), full.beta(), full.num_options(), &search);
  on_search.objective = &objective;
  QueryOptimizerOptions options = p.options;
  options.search_samples = 0;
  Reported r;
  for (int k = 0; k < p.options.num_starts; ++k) {
    r.results.push_back(RunStart(on_search, options, k, std::numeric_limits<double>::infinity()));
    r.objectives.push_back(r.results.back().value);
  }
  return r;
}

TEST(CandidateScorer, ScoresHonestCandidatesOnTheFullSetHighestReportedFirst) {
  DriverProblem p;
  const Eigen::MatrixXd search = ThinSamples(p.samples, p.options.search_samples);
  Reported reported = RunAll(p, search);
  CandidateScorer scorer(p.problem, search, kTolerance);
  for (int k = 0; k < p.options.num_starts; ++k)
    scorer.Add({k, reported.objectives[static_cast<std::size_t>(k)], "w"});
  std::vector<StartResult> results = reported.results;
  std::vector<int> order;
  int simulated = 0;
  while (!scorer.empty()) {
    const std::vector<CandidateScore> round = scorer.ScoreRound(2, &results);
    ASSERT_LE(round.size(), 2U);
    for (const CandidateScore& s : round) {
      EXPECT_TRUE(s.error.empty()) << s.error;
      EXPECT_FALSE(s.objective_mismatch);
      EXPECT_FALSE(s.features_mismatch);
      simulated += s.simulated ? 1 : 0;
      order.push_back(s.candidate.start);
    }
  }
  // Highest reported objective first.
  for (std::size_t i = 1; i < order.size(); ++i) {
    EXPECT_GE(reported.objectives[static_cast<std::size_t>(order[i - 1])],
              reported.objectives[static_cast<std::size_t>(order[i])]);
  }
  // The full-set score of each, what the coordinator's own evaluator gives.
  QueryEvaluator evaluator(p.problem);
  double best = -std::numeric_limits<double>::infinity();
  for (const StartResult& r : results) {
    EXPECT_DOUBLE_EQ(r.value, evaluator.Score(r.new_features));
    best = std::max(best, r.value);
  }
  EXPECT_EQ(scorer.best_simulated(), best);
  EXPECT_GE(simulated, 1);
  EXPECT_LE(simulated, p.options.num_starts);
}

TEST(CandidateScorer, AFlatteringCandidateIsSimulatedAndCountsWithItsTrueFeatures) {
  DriverProblem p;
  const Eigen::MatrixXd search = ThinSamples(p.samples, p.options.search_samples);
  Reported reported = RunAll(p, search);
  std::vector<StartResult> results = reported.results;
  const Eigen::MatrixXd honest = results[0].new_features;
  results[0].new_features *= 10.0;
  CandidateScorer scorer(p.problem, search, kTolerance);
  scorer.Add({0, reported.objectives[0], "liar"});
  const std::vector<CandidateScore> round = scorer.ScoreRound(4, &results);
  ASSERT_EQ(round.size(), 1U);
  EXPECT_TRUE(round[0].simulated);
  EXPECT_TRUE(round[0].features_mismatch);
  EXPECT_TRUE(round[0].objective_mismatch);  // what it reported is not what its features score
  EXPECT_EQ(results[0].new_features, honest);
  QueryEvaluator evaluator(p.problem);
  EXPECT_DOUBLE_EQ(results[0].value, evaluator.Score(honest));
}

TEST(CandidateScorer, ACandidateBelowTheTrustedBestIsNotSimulated) {
  DriverProblem p;
  const Eigen::MatrixXd search = ThinSamples(p.samples, p.options.search_samples);
  Reported reported = RunAll(p, search);
  std::vector<StartResult> results = reported.results;
  CandidateScorer scorer(p.problem, search, kTolerance);
  // The best start, run here: trusted, it sets the bar.
  QueryEvaluator evaluator(p.problem);
  int best = 0;
  for (int k = 1; k < p.options.num_starts; ++k) {
    if (evaluator.Score(results[static_cast<std::size_t>(k)].new_features) >
        evaluator.Score(results[static_cast<std::size_t>(best)].new_features))
      best = k;
  }
  StartResult trusted = results[static_cast<std::size_t>(best)];
  scorer.ScoreTrusted(&trusted);
  EXPECT_EQ(scorer.best_simulated(), trusted.value);
  const int other = best == 0 ? 1 : 0;
  scorer.Add({other, reported.objectives[static_cast<std::size_t>(other)], "w"});
  const std::vector<CandidateScore> round = scorer.ScoreRound(1, &results);
  ASSERT_EQ(round.size(), 1U);
  EXPECT_FALSE(round[0].simulated);
  EXPECT_LT(round[0].value, trusted.value);
}

TEST(CandidateScorer, WithoutASearchSetTheFullSetIsTheWorkersOne) {
  DriverProblem p;
  Reported reported = RunAll(p, p.samples);
  std::vector<StartResult> results = reported.results;
  CandidateScorer scorer(p.problem, p.samples, kTolerance);
  scorer.Add({2, reported.objectives[2], "w"});
  const std::vector<CandidateScore> round = scorer.ScoreRound(1, &results);
  ASSERT_EQ(round.size(), 1U);
  EXPECT_EQ(round[0].search_value, round[0].value);
  EXPECT_FALSE(round[0].objective_mismatch);
  EXPECT_TRUE(scorer.ScoreRound(1, &results).empty());  // nothing left
}

// What SIMULATED workers send (docs/scaling.md): one candidate under several start indices. Each is
// scored; the tie makes every one a possible winner, and the rollout of an x already simulated is
// reused, with the same features and the same value.
TEST(CandidateScorer, AnIdenticalCandidateIsScoredAgainButRolledOutOnce) {
  DriverProblem p;
  const Eigen::MatrixXd search = ThinSamples(p.samples, p.options.search_samples);
  const Reported reported = RunAll(p, search);
  CandidateScorer scorer(p.problem, search, kTolerance);
  std::vector<StartResult> results(3, reported.results[0]);
  for (int k = 0; k < 3; ++k) {
    results[static_cast<std::size_t>(k)].start_index = k;
    scorer.Add({k, reported.objectives[0], "w"});
  }
  int reused = 0, simulated = 0;
  while (!scorer.empty()) {
    for (const CandidateScore& s : scorer.ScoreRound(1, &results)) {
      EXPECT_TRUE(s.error.empty()) << s.error;
      EXPECT_FALSE(s.features_mismatch);
      simulated += s.simulated ? 1 : 0;
      reused += s.rollout_reused ? 1 : 0;
    }
  }
  EXPECT_EQ(simulated, 3);
  EXPECT_EQ(reused, 2);
  for (const StartResult& r : results) {
    EXPECT_EQ(r.value, results[0].value);
    EXPECT_EQ(r.new_features, reported.results[0].new_features);
  }
}

}  // namespace
}  // namespace dempref

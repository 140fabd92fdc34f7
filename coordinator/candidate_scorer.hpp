#pragma once
// The coordinator's check of the workers' candidates for one query request. Every candidate is
// scored here with the coordinator's own objective on the full sample set (the workers only hold
// the thinned search set); one whose score could be the best so far is also simulated here (its
// x), so the query never rests on a worker's word: an honest worker's features are the
// coordinator's bit for bit, a flattering one only loses its start. It also catches a worker whose
// objective (on the search set) or features differ from the coordinator's (another build, or a
// lie). Candidates are scored in rounds, one per thread, highest reported objective first, so that
// once the best is simulated the others fall below it and need no rollout.

#include <Eigen/Core>
#include <cstddef>
#include <deque>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "coordinator/cpu_accounting.hpp"
#include "learning/query_objective.hpp"
#include "optimisation/query_optimizer.hpp"

namespace dempref {

// A worker's candidate waiting to be scored (its result, with the worker's features, is already
// recorded by start index).
struct UnscoredCandidate {
  int start = -1;
  double reported_objective = 0.0;  // the worker's objective, on the search set
  std::string worker;
};

// What scoring one candidate found.
struct CandidateScore {
  UnscoredCandidate candidate;
  double value = 0.0;         // full-set score (of the simulated features when simulated)
  double search_value = 0.0;  // score of the reported features on the search set
  bool simulated = false;
  // Simulated, but its x was bit for bit one already simulated for this request: that rollout's
  // features were used (the same x rolls out the same, by the determinism contract).
  bool rollout_reused = false;
  bool objective_mismatch = false;  // search_value beyond the tolerance from the reported one
  bool features_mismatch = false;   // simulated features beyond the tolerance from the reported
  std::string error;                // not empty: unscorable (the start now counts as failed)
};

class CandidateScorer {
 public:
  // problem (and what it points to) and search_samples (the set the workers search on; with as
  // many rows as the problem's samples it is the full set) must outlive the scorer.
  // objective_tolerance: relative, see DistributedQueryGeneratorOptions. cpu (may be null, else
  // outlives the scorer): scoring and rollouts are accounted there, on the threads that do them.
  CandidateScorer(const QueryProblem& problem, const Eigen::MatrixXd& search_samples,
                  double objective_tolerance, CpuAccount* cpu = nullptr);
  CandidateScorer(const CandidateScorer&) = delete;
  CandidateScorer& operator=(const CandidateScorer&) = delete;

  void Add(UnscoredCandidate candidate) { unscored_.push_back(std::move(candidate)); }
  bool empty() const { return unscored_.empty(); }

  // Scores min(lanes, queued) candidates, highest reported objective first, on as many threads
  // (common/parallel_for.hpp). Writes each one's value, and its features when simulated, into
  // (*results)[start]; an unscorable one becomes a failed start without a point.
  std::vector<CandidateScore> ScoreRound(int lanes, std::vector<StartResult>* results);
  // Scores a start run in this process: its features were simulated here, so they are trusted
  // and raise the bar the workers' candidates must reach to be simulated.
  void ScoreTrusted(StartResult* result);

  // The best full-set score among the candidates simulated here (or run here).
  double best_simulated() const;

 private:
  // One thread's evaluators: the full set, and the search set when that is another one.
  struct Lane {
    std::unique_ptr<QueryEvaluator> full;
    std::unique_ptr<QueryEvaluator> search;
  };
  Lane MakeLane() const;
  // Thread-safe: touches only the candidate's own result and best_simulated_ (under its mutex).
  CandidateScore ScoreOne(const UnscoredCandidate& candidate, StartResult& result, Lane& lane);
  // What ScoreOne() found, applied to the result on the calling thread.
  static void Apply(const CandidateScore& score, StartResult& result);

  const QueryProblem& problem_;
  const double objective_tolerance_;
  CpuAccount* const cpu_;
  std::unique_ptr<QueryObjective> search_objective_;  // null when the search set is the full set
  QueryProblem search_problem_;
  std::vector<Lane> lanes_;  // lanes_[0] always exists
  std::deque<UnscoredCandidate> unscored_;
  // The features simulated here per x (its bytes): identical candidates (SIMULATED workers
  // replay one; a real session has none) are rolled out once. Under best_mutex_.
  std::map<std::string, Eigen::MatrixXd> rolled_out_;
  mutable std::mutex best_mutex_;
  double best_simulated_ = -std::numeric_limits<double>::infinity();
};

}  // namespace dempref

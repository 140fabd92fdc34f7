#include "coordinator/candidate_scorer.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "common/parallel_for.hpp"

namespace dempref {
namespace {

// Relative difference, with an absolute floor of 1 (objectives are O(1)).
double RelativeDifference(double a, double b) {
  return std::abs(a - b) / std::max(1.0, std::abs(b));
}

}  // namespace

CandidateScorer::CandidateScorer(const QueryProblem& problem, const Eigen::MatrixXd& search_samples,
                                 double objective_tolerance, CpuAccount* cpu)
    : problem_(problem), objective_tolerance_(objective_tolerance), cpu_(cpu) {
  // The workers search on the set sent (the thinned one) and report their objective on it.
  if (search_samples.rows() != problem.objective->samples().rows()) {
    const QueryObjective& full = *problem.objective;
    search_objective_ = std::make_unique<QueryObjective>(full.kind(), full.model(), full.beta(),
                                                         full.num_options(), &search_samples);
    search_problem_ = problem;
    search_problem_.objective = search_objective_.get();
  }
  lanes_.push_back(MakeLane());
}

CandidateScorer::Lane CandidateScorer::MakeLane() const {
  Lane lane;
  lane.full = std::make_unique<QueryEvaluator>(problem_);
  if (search_objective_) lane.search = std::make_unique<QueryEvaluator>(search_problem_);
  return lane;
}

double CandidateScorer::best_simulated() const {
  std::lock_guard<std::mutex> lock(best_mutex_);
  return best_simulated_;
}

std::vector<CandidateScore> CandidateScorer::ScoreRound(int lanes,
                                                        std::vector<StartResult>* results) {
  if (lanes <= 0 || unscored_.empty()) return {};
  // Highest reported objective first: once the best is simulated, the others' full-set scores
  // fall below it and need no rollout (a worker's word only sets this order).
  std::stable_sort(unscored_.begin(), unscored_.end(),
                   [](const UnscoredCandidate& a, const UnscoredCandidate& b) {
                     return a.reported_objective > b.reported_objective;
                   });
  const auto n = std::min<std::size_t>(static_cast<std::size_t>(lanes), unscored_.size());
  const std::vector<UnscoredCandidate> round(unscored_.begin(), unscored_.begin() + n);
  unscored_.erase(unscored_.begin(), unscored_.begin() + n);
  while (lanes_.size() < n) lanes_.push_back(MakeLane());
  std::vector<CandidateScore> scores(n);
  ParallelFor(static_cast<int>(n), static_cast<int>(n), [&](int i, int lane) {
    const UnscoredCandidate& c = round[static_cast<std::size_t>(i)];
    scores[static_cast<std::size_t>(i)] = ScoreOne(c, (*results)[static_cast<std::size_t>(c.start)],
                                                   lanes_[static_cast<std::size_t>(lane)]);
  });
  for (const CandidateScore& s : scores)
    Apply(s, (*results)[static_cast<std::size_t>(s.candidate.start)]);
  return scores;
}

CandidateScore CandidateScorer::ScoreOne(const UnscoredCandidate& c, StartResult& result,
                                         Lane& lane) {
  // Its features as reported, then, when that score could beat the best checked so far, its x
  // simulated here too.
  const CpuAccount::Scope scoring(cpu_, CpuActivity::kScoring);
  CandidateScore out;
  out.candidate = c;
  Eigen::MatrixXd& features = result.new_features;
  try {
    out.value = lane.full->Score(features);
    // The worker's objective is its score on the search set.
    out.search_value = lane.search ? lane.search->Score(features) : out.value;
    // A different objective from the worker's means another objective or build (counted; it does
    // not change what the candidate is worth).
    out.objective_mismatch =
        RelativeDifference(c.reported_objective, out.search_value) > objective_tolerance_;
    bool could_win;
    {
      std::lock_guard<std::mutex> lock(best_mutex_);
      could_win = !(out.value < best_simulated_);
    }
    if (could_win) {
      out.simulated = true;
      const std::string key(reinterpret_cast<const char*>(result.x.data()),
                            sizeof(double) * static_cast<std::size_t>(result.x.size()));
      Eigen::MatrixXd simulated;
      {
        std::lock_guard<std::mutex> lock(best_mutex_);
        if (const auto it = rolled_out_.find(key); it != rolled_out_.end()) {
          simulated = it->second;
          out.rollout_reused = true;
        }
      }
      if (!out.rollout_reused) {
        {
          const CpuAccount::Scope rollout(cpu_, CpuActivity::kRollouts);
          simulated = lane.full->NewFeatures(result.x);
        }
        std::lock_guard<std::mutex> lock(best_mutex_);
        rolled_out_.emplace(key, simulated);
      }
      if (simulated != features) {
        const double scale = std::max(1.0, simulated.cwiseAbs().maxCoeff());
        out.features_mismatch =
            (simulated - features).cwiseAbs().maxCoeff() > objective_tolerance_ * scale;
        features = simulated;
        out.value = lane.full->Score(features);
      }
      if (std::isfinite(out.value)) {
        std::lock_guard<std::mutex> lock(best_mutex_);
        best_simulated_ = std::max(best_simulated_, out.value);
      }
    }
    if (!std::isfinite(out.value)) throw std::runtime_error("the full-set score is not finite");
  } catch (const std::exception& e) {
    out.error = e.what();
    out.objective_mismatch = false;
  }
  return out;
}

void CandidateScorer::Apply(const CandidateScore& score, StartResult& result) {
  if (score.error.empty()) {
    result.value = score.value;
    return;
  }
  // Starts are deterministic: another run of this one would not score either.
  result.status = StartStatus::kFailed;
  result.message = "unscorable: " + score.error;
  result.x.resize(0);
  result.new_features.resize(0, 0);
  result.value = -std::numeric_limits<double>::infinity();
}

void CandidateScorer::ScoreTrusted(StartResult* result) {
  if (result->x.size() == 0) return;
  const CpuAccount::Scope scoring(cpu_, CpuActivity::kScoring);
  // One objective for every candidate: the score the workers' candidates get.
  QueryEvaluator& evaluator = *lanes_.front().full;
  result->value = evaluator.Score(result->new_features);
  result->new_features = evaluator.options().bottomRows(problem_.NumNew());
  if (std::isfinite(result->value)) {
    std::lock_guard<std::mutex> lock(best_mutex_);
    best_simulated_ = std::max(best_simulated_, result->value);
  }
}

}  // namespace dempref

#pragma once
// The speculative next query (docs/design.md, "Speculation"): while the person looks at query k,
// the coordinator computes, for the most probable answers first (SpeculationPlan), the posterior
// update and query k+1 that each answer would give, with the workers (speculative requests). When
// the answer comes, its prepared branch goes to the Session (Session::set_branch_source), which
// shows its next query at once; the other answers' work is cancelled. Every branch is made by
// Session::Branch / PrepareNext from exactly the inputs the cold path would use, so the queries and
// posteriors are the same as without speculation.
//
// Threads: single-threaded, on the thread that pumps the bus. Work() runs inside the answer
// source's wait (LcmAnswerSource::set_idle_work); OnAnswer() runs in the answer handler, which
// fires while Work() pumps the bus; CheckCancel() runs in the generator's poll hook and, with
// Hooks::pump, in the sampler's poll.

#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "coordinator/distributed_query_generator.hpp"
#include "coordinator/speculation_plan.hpp"
#include "session/session.hpp"

namespace dempref {

// Thrown by Speculator::CheckCancel() out of the generator when the work in progress is moot.
struct SpeculationCancelled : std::runtime_error {
  SpeculationCancelled() : std::runtime_error("speculation cancelled: another answer came") {}
};

struct SpeculatorOptions {
  // Answers speculated on per query at most, most probable first (0 = none); the default covers
  // every answer of a 3-option ranking (3! = 6).
  int budget = 6;
  // Posterior samples the answers' probabilities are averaged over (evenly thinned), >= 1.
  int probability_samples = 2000;
  bool IsValid(std::string* why) const;
};

// The speculative requests of a DistributedQueryGenerator as a QueryGenerator.
class SpeculativeQueryGenerator : public QueryGenerator {
 public:
  explicit SpeculativeQueryGenerator(DistributedQueryGenerator* generator)
      : generator_(generator) {}
  QueryOptimizerSummary Generate(const QueryProblem& problem, const QueryOptimizerOptions& options,
                                 int posterior_version) override {
    return generator_->GenerateSpeculative(problem, options, posterior_version);
  }

 private:
  DistributedQueryGenerator* generator_;
};

// P(answer) for every answer of AllAnswers(model, n), averaged over (at most max_samples evenly
// spaced) rows of samples; features: one option per row.
std::vector<double> AnswerProbabilitiesUnder(const Eigen::MatrixXd& samples,
                                             const Eigen::MatrixXd& features, AnswerModel model,
                                             double beta, int max_samples);

class Speculator {
 public:
  struct Hooks {
    // Forgets the generator's request after SpeculationCancelled left it (AbandonRequest).
    std::function<void()> abandon;
    // Sends a branch's samples as the live set of posterior version v (PublishLiveSamples), when
    // its next query is shown without a Generate(); may be empty.
    std::function<void(const Eigen::MatrixXd& samples, int version)> publish_live;
    std::function<double()> clock;  // steady seconds; empty = SteadyNow()
    // Handles what the bus holds without waiting, so that an answer is seen while a branch's
    // posterior is sampled (and a moot update stops); may be empty.
    std::function<void()> pump;
  };
  // session and generator must outlive the speculator. Throws std::invalid_argument for invalid
  // options.
  Speculator(Session* session, QueryGenerator* generator, SpeculatorOptions options, Hooks hooks);

  // A query is out (the answer source's on_ask): plans its branches. Also ends the latency of the
  // previous answer (answer -> next query shown).
  void OnAsk(const ShownQuery& query);
  // An answer to the query being asked was accepted (journaled). Never throws.
  void OnAnswer(int query_index, const Answer& answer);
  // One step of the plan (a posterior update or a next query); false when nothing is left.
  // SpeculationCancelled is handled here; other exceptions (a signal) leave it.
  bool Work();
  // The generator's poll hook: throws SpeculationCancelled when the work in progress is moot.
  void CheckCancel() const;
  // The Session's branch source: the branch computed for `answer` (null when none), counted as a
  // hit, partial or miss.
  std::unique_ptr<SessionBranch> Take(const Answer& answer);

  // {"budget", "hits", "partials", "misses", "cancelled", "queries_shown_prepared",
  // "per_query": [{"query_index",
  // "outcome", "branches", "branches_ready", "answer_probability",
  // "answer_to_next_query_seconds"}]}.
  nlohmann::json StatsJson() const;
  int hits() const { return hits_; }
  // The outcome of the last answer taken ("hit", "partial", "miss"); empty before the first.
  std::string LastOutcome() const {
    return per_query_.empty() ? std::string() : per_query_.back().at("outcome").get<std::string>();
  }

 private:
  double Now() const;

  Session* session_;
  QueryGenerator* generator_;
  const SpeculatorOptions options_;
  Hooks hooks_;
  SpeculationPlan plan_;
  std::vector<std::unique_ptr<SessionBranch>> branches_;  // by plan branch
  int current_ = -1;                                      // the branch being worked on
  int hits_ = 0, partials_ = 0, misses_ = 0, cancelled_ = 0;
  int shown_prepared_ = 0;  // next queries shown as a speculation made them (no live request)
  nlohmann::json per_query_ = nlohmann::json::array();
  double last_answer_at_ = -1.0;  // the answer whose next query is not shown yet
};

}  // namespace dempref

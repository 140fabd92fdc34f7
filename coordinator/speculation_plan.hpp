#pragma once
// Which answers to speculate on while the person looks at a query, in which order, and what an
// answer does to that work: logic without a bus, a session or a clock of its own (`now` is passed
// in), so its tests are deterministic. The Speculator (speculator.hpp) does the work it names.
//
// For the query being asked, every answer the model allows is a branch; the `budget` most probable
// under the current posterior are kept, most probable first. Each kept branch takes two steps: its
// posterior update (kSampled once done), then its next query (kReady). The work goes branch by
// branch in that order: a less probable answer waits for its turn. Once the answer comes, Next()
// names nothing more, the other branches are moot (their work in progress is to be cancelled) and
// the answer's own branch says how ready its next query was: kHit (ready), kPartial (its work had
// begun; what is done is kept and the rest continues as the live query), kMiss (not begun, or not
// in the budget: the cold path).

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "learning/answer_model.hpp"

namespace dempref {

enum class SpeculationOutcome { kHit, kPartial, kMiss };
// "hit", "partial", "miss".
const char* ToString(SpeculationOutcome outcome);

class SpeculationPlan {
 public:
  enum class Stage {
    kWaiting,    // nothing done yet
    kSampling,   // its posterior update is running
    kSampled,    // its posterior update is done
    kQuerying,   // its next query is being optimised
    kReady,      // its next query is ready
    kCancelled,  // given up (moot, or its work failed)
  };
  struct Branch {
    Answer answer;
    double probability = 0.0;
    Stage stage = Stage::kWaiting;
    double ready_at = -1.0;  // `now` of Ready(); -1 = not ready
  };
  // One step of work: the branch and whether it is its posterior update (else its next query).
  struct Work {
    int branch = -1;
    bool sample = true;
  };

  // A new query is out at `now`: answers[i] has probabilities[i] under the current posterior (the
  // same length). Keeps the `budget` (>= 0) most probable, most probable first; equal ones keep
  // their order in `answers`. `with_queries`: whether a next query follows (false for the last).
  // Throws std::invalid_argument when the lengths differ or budget < 0.
  void Begin(int query_index, const std::vector<Answer>& answers,
             const std::vector<double>& probabilities, int budget, bool with_queries, double now);
  // What to do next; nullopt when nothing is left (every branch done, or the answer is known).
  std::optional<Work> Next() const;
  // The work Next() named has begun / is done / was given up (moot, or it failed).
  void Started(const Work& work);
  void Done(const Work& work, double now);
  void Cancelled(int branch);
  // The answer came at `now`: how ready its next query was. From now on Next() is empty and the
  // other branches are moot. A second call returns the first one's outcome.
  SpeculationOutcome Answered(const Answer& answer, double now);
  // Whether the answer is known and is not this branch's: its work is wasted.
  bool IsMoot(int branch) const;
  // The branch of `answer`; -1 when it is not in the plan.
  int Find(const Answer& answer) const;

  int query_index() const { return query_index_; }
  bool answered() const { return answered_.has_value(); }
  std::optional<SpeculationOutcome> outcome() const { return outcome_; }
  double begun_at() const { return begun_at_; }
  double answered_at() const { return answered_at_; }
  const std::vector<Branch>& branches() const { return branches_; }

 private:
  int query_index_ = -1;
  bool with_queries_ = true;
  std::vector<Branch> branches_;
  std::optional<Answer> answered_;
  std::optional<SpeculationOutcome> outcome_;
  double begun_at_ = 0.0;
  double answered_at_ = -1.0;
};

}  // namespace dempref

#include "coordinator/speculation_plan.hpp"

#include <algorithm>
#include <numeric>
#include <stdexcept>

namespace dempref {

const char* ToString(SpeculationOutcome outcome) {
  switch (outcome) {
    case SpeculationOutcome::kHit:
      return "hit";
    case SpeculationOutcome::kPartial:
      return "partial";
    case SpeculationOutcome::kMiss:
      return "miss";
  }
  return "?";
}

void SpeculationPlan::Begin(int query_index, const std::vector<Answer>& answers,
                            const std::vector<double>& probabilities, int budget, bool with_queries,
                            double now) {
  if (answers.size() != probabilities.size()) {
    throw std::invalid_argument("speculation plan: " + std::to_string(answers.size()) +
                                " answers but " + std::to_string(probabilities.size()) +
                                " probabilities");
  }
  if (budget < 0) throw std::invalid_argument("speculation plan: budget < 0");
  std::vector<std::size_t> order(answers.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return probabilities[a] > probabilities[b];
  });
  order.resize(std::min(order.size(), static_cast<std::size_t>(budget)));
  query_index_ = query_index;
  with_queries_ = with_queries;
  branches_.clear();
  for (std::size_t i : order) branches_.push_back(Branch{answers[i], probabilities[i]});
  answered_.reset();
  outcome_.reset();
  begun_at_ = now;
  answered_at_ = -1.0;
}

std::optional<SpeculationPlan::Work> SpeculationPlan::Next() const {
  if (answered_) return std::nullopt;
  for (std::size_t i = 0; i < branches_.size(); ++i) {
    const Stage stage = branches_[i].stage;
    const int b = static_cast<int>(i);
    if (stage == Stage::kWaiting) return Work{b, true};
    if (stage == Stage::kSampled && with_queries_) return Work{b, false};
    // A branch in progress is someone's current work; ready or cancelled ones are done with.
    if (stage == Stage::kSampling || stage == Stage::kQuerying) return std::nullopt;
  }
  return std::nullopt;
}

void SpeculationPlan::Started(const Work& work) {
  Branch& b = branches_.at(static_cast<std::size_t>(work.branch));
  b.stage = work.sample ? Stage::kSampling : Stage::kQuerying;
}

void SpeculationPlan::Done(const Work& work, double now) {
  Branch& b = branches_.at(static_cast<std::size_t>(work.branch));
  if (work.sample && with_queries_) {
    b.stage = Stage::kSampled;
  } else {
    b.stage = Stage::kReady;
    b.ready_at = now;
  }
}

void SpeculationPlan::Cancelled(int branch) {
  branches_.at(static_cast<std::size_t>(branch)).stage = Stage::kCancelled;
}

SpeculationOutcome SpeculationPlan::Answered(const Answer& answer, double now) {
  if (outcome_) return *outcome_;
  answered_ = answer;
  answered_at_ = now;
  const int b = Find(answer);
  SpeculationOutcome outcome = SpeculationOutcome::kMiss;
  if (b >= 0) {
    switch (branches_[static_cast<std::size_t>(b)].stage) {
      case Stage::kReady:
        outcome = SpeculationOutcome::kHit;
        break;
      case Stage::kSampling:
      case Stage::kSampled:
      case Stage::kQuerying:
        outcome = SpeculationOutcome::kPartial;
        break;
      case Stage::kWaiting:
      case Stage::kCancelled:
        outcome = SpeculationOutcome::kMiss;
        break;
    }
  }
  outcome_ = outcome;
  return outcome;
}

bool SpeculationPlan::IsMoot(int branch) const {
  if (!answered_) return false;
  return branches_.at(static_cast<std::size_t>(branch)).answer != *answered_;
}

int SpeculationPlan::Find(const Answer& answer) const {
  for (std::size_t i = 0; i < branches_.size(); ++i)
    if (branches_[i].answer == answer) return static_cast<int>(i);
  return -1;
}

}  // namespace dempref

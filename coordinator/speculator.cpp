#include "coordinator/speculator.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>

#include "service/service_common.hpp"

namespace dempref {

bool SpeculatorOptions::IsValid(std::string* why) const {
  if (budget < 0) {
    if (why) *why = "budget must be >= 0";
    return false;
  }
  if (probability_samples < 1) {
    if (why) *why = "probability_samples must be >= 1";
    return false;
  }
  return true;
}

std::vector<double> AnswerProbabilitiesUnder(const Eigen::MatrixXd& samples,
                                             const Eigen::MatrixXd& features, AnswerModel model,
                                             double beta, int max_samples) {
  const int n = static_cast<int>(features.rows());
  const std::size_t num_answers = AllAnswers(model, n).size();
  std::vector<double> sum(num_answers, 0.0);
  if (samples.rows() == 0) return sum;
  const Eigen::Index step = std::max<Eigen::Index>(1, samples.rows() / std::max(1, max_samples));
  int used = 0;
  for (Eigen::Index r = 0; r < samples.rows(); r += step) {
    const Eigen::VectorXd rewards = features * samples.row(r).transpose();
    const Eigen::VectorXd p = AnswerProbabilities(model, beta, rewards);
    for (std::size_t a = 0; a < num_answers; ++a) sum[a] += p[static_cast<Eigen::Index>(a)];
    ++used;
  }
  for (double& s : sum) s /= used;
  return sum;
}

Speculator::Speculator(Session* session, QueryGenerator* generator, SpeculatorOptions options,
                       Hooks hooks)
    : session_(session), generator_(generator), options_(options), hooks_(std::move(hooks)) {
  std::string why;
  if (!session_ || !generator_)
    throw std::invalid_argument("speculator: needs a session and a generator");
  if (!options_.IsValid(&why)) throw std::invalid_argument("speculator options: " + why);
}

double Speculator::Now() const { return hooks_.clock ? hooks_.clock() : SteadyNow(); }

void Speculator::OnAsk(const ShownQuery& query) {
  const double now = Now();
  if (last_answer_at_ >= 0.0 && !per_query_.empty()) {
    per_query_.back()["answer_to_next_query_seconds"] = now - last_answer_at_;
  }
  last_answer_at_ = -1.0;
  branches_.clear();
  const SessionOptions& o = session_->options();
  const std::vector<Answer> answers = AllAnswers(o.answer_model, o.num_options);
  const std::vector<double> p =
      AnswerProbabilitiesUnder(session_->samples(), query.features, o.answer_model, o.beta_pref,
                               options_.probability_samples);
  plan_.Begin(query.query_index, answers, p, options_.budget, query.query_index < o.num_queries,
              now);
  branches_.resize(plan_.branches().size());
}

void Speculator::OnAnswer(int query_index, const Answer& answer) {
  if (query_index != plan_.query_index()) return;
  last_answer_at_ = Now();
  plan_.Answered(answer, last_answer_at_);
}

void Speculator::CheckCancel() const {
  if (current_ >= 0 && plan_.IsMoot(current_)) throw SpeculationCancelled();
}

bool Speculator::Work() {
  const std::optional<SpeculationPlan::Work> work = plan_.Next();
  if (!work) return false;
  const int b = work->branch;
  const auto i = static_cast<std::size_t>(b);
  plan_.Started(*work);
  current_ = b;
  const Answer& answer = plan_.branches()[i].answer;
  // The log names each stage (tests answer on these lines).
  if (!work->sample) {
    spdlog::info("coordinator: speculation for query {}: answer {} optimising", plan_.query_index(),
                 FormatAnswer(answer));
  }
  try {
    if (work->sample) {
      branches_[i] = session_->Branch(answer, [this] {
        if (hooks_.pump) hooks_.pump();
        CheckCancel();
      });
    } else {
      session_->PrepareNext(branches_[i].get(), generator_);
    }
  } catch (const SpeculationCancelled&) {
    current_ = -1;
    if (hooks_.abandon) hooks_.abandon();
    plan_.Cancelled(b);
    branches_[i].reset();
    ++cancelled_;
    return true;
  } catch (...) {
    current_ = -1;
    if (hooks_.abandon) hooks_.abandon();
    throw;
  }
  current_ = -1;
  if (plan_.IsMoot(b)) {
    // Done, but the answer came meanwhile and is another one.
    plan_.Cancelled(b);
    branches_[i].reset();
    ++cancelled_;
  } else {
    plan_.Done(*work, Now());
    const bool ready = plan_.branches()[i].stage == SpeculationPlan::Stage::kReady;
    spdlog::info("coordinator: speculation for query {}: answer {} {}", plan_.query_index(),
                 FormatAnswer(answer), ready ? "ready" : "sampled");
  }
  return true;
}

std::unique_ptr<SessionBranch> Speculator::Take(const Answer& answer) {
  if (!plan_.answered()) OnAnswer(plan_.query_index(), answer);  // an answer source without hook
  const SpeculationOutcome outcome = *plan_.outcome();
  const int b = plan_.Find(answer);
  int ready = 0;
  for (const auto& branch : plan_.branches())
    ready += branch.stage == SpeculationPlan::Stage::kReady ? 1 : 0;
  per_query_.push_back({{"query_index", plan_.query_index()},
                        {"outcome", ToString(outcome)},
                        {"branches", plan_.branches().size()},
                        {"branches_ready", ready},
                        {"answer_probability",
                         b >= 0 ? plan_.branches()[static_cast<std::size_t>(b)].probability : 0.0},
                        {"answer_to_next_query_seconds", nullptr}});
  switch (outcome) {
    case SpeculationOutcome::kHit:
      ++hits_;
      break;
    case SpeculationOutcome::kPartial:
      ++partials_;
      break;
    case SpeculationOutcome::kMiss:
      ++misses_;
      break;
  }
  spdlog::info("coordinator: query {} answered: next query {}", plan_.query_index(),
               ToString(outcome));
  std::unique_ptr<SessionBranch> branch;
  if (b >= 0) branch = std::move(branches_[static_cast<std::size_t>(b)]);
  branches_.clear();
  if (branch && branch->next) ++shown_prepared_;
  if (branch && branch->next && hooks_.publish_live) {
    // The cold path would have sent this set before optimising the query shown next.
    hooks_.publish_live(branch->samples, branch->record.iteration);
  }
  return branch;
}

nlohmann::json Speculator::StatsJson() const {
  return {{"budget", options_.budget}, {"hits", hits_},
          {"partials", partials_},     {"misses", misses_},
          {"cancelled", cancelled_},   {"queries_shown_prepared", shown_prepared_},
          {"per_query", per_query_}};
}

}  // namespace dempref

// The speculator on a real session, without a bus: an answer that comes while a branch's posterior
// is being sampled stops that update at the sampler's next poll when it is another answer (so the
// live query never waits for moot work), and lets it finish when it is the branch's own; either
// way the session is the one the cold path makes.

#include "coordinator/speculator.hpp"

#include <gtest/gtest.h>

#include <algorithm>

#include "session/session.hpp"

namespace dempref {
namespace {

SessionOptions SmallSession() {
  SessionOptions o;
  o.num_queries = 2;
  o.num_demonstrations = 1;
  o.sampler.num_samples = 20000;
  o.sampler.burn_in = 480;  // 20,480 iterations: 20 sampler polls of 1,024
  o.optimizer.num_starts = 2;
  o.optimizer.max_evaluations_per_start = 20;
  o.seed = 3;
  return o;
}

// The person: on every query, lets the speculator start its first branch (the most probable
// answer's update) and answers while that update runs, from inside the bus pump the sampler polls,
// as the coordinator's answer handler does. `own` answers the answer that branch is for; otherwise
// the least probable answer.
class AnswerDuringTheFirstUpdate : public AnswerSource {
 public:
  AnswerDuringTheFirstUpdate(bool own, Session* session) : own_(own), session_(session) {}
  void set_speculator(Speculator* s) { speculator_ = s; }

  Answer Ask(const ShownQuery& q) override {
    speculator_->OnAsk(q);
    const SessionOptions& o = session_->options();
    const std::vector<Answer> answers = AllAnswers(o.answer_model, o.num_options);
    const std::vector<double> p = AnswerProbabilitiesUnder(session_->samples(), q.features,
                                                           o.answer_model, o.beta_pref, 2000);
    const auto pick =
        own_ ? std::max_element(p.begin(), p.end()) : std::min_element(p.begin(), p.end());
    answer_ = answers[static_cast<std::size_t>(pick - p.begin())];
    query_index_ = q.query_index;
    pumps_this_query = 0;
    EXPECT_TRUE(speculator_->Work());
    pumps.push_back(pumps_this_query);
    return answer_;
  }
  // Speculator::Hooks::pump: the first pump of a query brings the answer.
  void Pump() {
    if (pumps_this_query++ == 0) speculator_->OnAnswer(query_index_, answer_);
  }

  std::vector<int> pumps;  // per query: pumps during the first branch's update
  int pumps_this_query = 0;

 private:
  bool own_;
  Session* session_;
  Speculator* speculator_ = nullptr;
  Answer answer_;
  int query_index_ = 0;
};

struct Outcome {
  std::vector<IterationRecord> records;
  std::vector<int> pumps;
  nlohmann::json stats;
  int abandoned = 0;
};

Outcome RunWithAnswersDuringTheFirstUpdate(bool own) {
  const SessionOptions o = SmallSession();
  InProcessQueryGenerator generator;
  Outcome out;
  Session* session_ptr = nullptr;
  std::unique_ptr<AnswerDuringTheFirstUpdate> person;
  std::unique_ptr<Session> session;
  // The person needs the session (for the probabilities) and the session the person.
  struct Deferred : AnswerSource {
    AnswerSource* inner = nullptr;
    Answer Ask(const ShownQuery& q) override { return inner->Ask(q); }
  } deferred;
  session = std::make_unique<Session>(o, &generator, &deferred);
  session_ptr = session.get();
  person = std::make_unique<AnswerDuringTheFirstUpdate>(own, session_ptr);
  deferred.inner = person.get();
  Speculator::Hooks hooks;
  hooks.pump = [&person] { person->Pump(); };
  hooks.abandon = [&out] { ++out.abandoned; };
  Speculator speculator(session_ptr, &generator, SpeculatorOptions(), std::move(hooks));
  person->set_speculator(&speculator);
  session->set_branch_source([&speculator](const Answer& a) { return speculator.Take(a); });
  session->Run();
  out.records = session->records();
  out.pumps = person->pumps;
  out.stats = speculator.StatsJson();
  return out;
}

// The same answers without speculation.
std::vector<IterationRecord> ColdRecords(const std::vector<IterationRecord>& warm) {
  struct Replay : AnswerSource {
    std::vector<Answer> answers;
    std::size_t next = 0;
    Answer Ask(const ShownQuery&) override { return answers.at(next++); }
  } replay;
  for (std::size_t i = 1; i < warm.size(); ++i) replay.answers.push_back(warm[i].answer);
  InProcessQueryGenerator generator;
  Session cold(SmallSession(), &generator, &replay);
  cold.Run();
  return cold.records();
}

void ExpectSameRecords(const std::vector<IterationRecord>& a,
                       const std::vector<IterationRecord>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].m, b[i].m) << "iteration " << i;
    EXPECT_EQ(a[i].mean, b[i].mean) << "iteration " << i;
    EXPECT_EQ(a[i].objective, b[i].objective) << "iteration " << i;
  }
}

TEST(Speculator, AnotherAnswerStopsTheUpdateInProgressAtTheNextPoll) {
  const Outcome out = RunWithAnswersDuringTheFirstUpdate(/*own=*/false);
  ASSERT_EQ(out.pumps.size(), 2u);
  // The answer came at the first poll, and the update ended there: not 20 polls later.
  EXPECT_EQ(out.pumps[0], 1);
  EXPECT_EQ(out.pumps[1], 1);
  EXPECT_EQ(out.stats.at("cancelled"), 2);
  EXPECT_EQ(out.stats.at("misses"), 2);
  EXPECT_EQ(out.abandoned, 2);  // the generator is told to forget its request each time
  ExpectSameRecords(out.records, ColdRecords(out.records));
}

TEST(Speculator, ItsOwnAnswerLetsTheUpdateFinishAndTheBranchIsTaken) {
  const Outcome out = RunWithAnswersDuringTheFirstUpdate(/*own=*/true);
  ASSERT_EQ(out.pumps.size(), 2u);
  EXPECT_EQ(out.pumps[0], 20);  // every poll of the 20,480 iterations
  EXPECT_EQ(out.pumps[1], 20);
  EXPECT_EQ(out.stats.at("cancelled"), 0);
  EXPECT_EQ(out.stats.at("partials"), 2);  // sampled, its next query not made yet
  EXPECT_EQ(out.abandoned, 0);
  ExpectSameRecords(out.records, ColdRecords(out.records));
}

}  // namespace
}  // namespace dempref

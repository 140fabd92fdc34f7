// Session::Branch / PrepareNext, the pieces the coordinator's speculation is made of: a session
// that takes, after each answer, the branch prepared for it while the person was answering shows
// exactly the queries and learns exactly the posteriors of the session that does not.

#include <gtest/gtest.h>

#include "recording_answers.hpp"
#include "session/session.hpp"

namespace dempref {
namespace {

SessionOptions SmallSession(int demonstrations, AnswerModel model, int options) {
  SessionOptions o;
  o.num_queries = 3;
  o.num_demonstrations = demonstrations;
  o.answer_model = model;
  o.num_options = options;
  o.sampler.num_samples = 1000;
  o.sampler.burn_in = 300;
  o.optimizer.num_starts = 2;
  o.optimizer.max_evaluations_per_start = 20;
  o.seed = 5;
  return o;
}

// The person of RecordingAnswers who, before answering, has the session branch on every answer
// the model allows (and prepare the next query for `prepare` of them), as the speculator does.
class SpeculatingPerson : public AnswerSource {
 public:
  SpeculatingPerson(const SessionOptions& o, bool prepare) : inner_(o), prepare_(prepare) {}
  void set_session(Session* s) { session_ = s; }
  Answer Ask(const ShownQuery& q) override {
    branches_.clear();
    const SessionOptions& o = session_->options();
    for (const Answer& a : AllAnswers(o.answer_model, o.num_options)) {
      branches_.push_back(session_->Branch(a));
      if (prepare_) session_->PrepareNext(branches_.back().get(), &generator_);
    }
    return inner_.Ask(q);
  }
  std::unique_ptr<SessionBranch> Take(const Answer& a) {
    for (auto& b : branches_) {
      if (b && b->answer == a) {
        ++taken;
        return std::move(b);
      }
    }
    return nullptr;
  }
  const testing::RecordingAnswers& recorded() const { return inner_; }
  int taken = 0;

 private:
  testing::RecordingAnswers inner_;
  bool prepare_;
  Session* session_ = nullptr;
  InProcessQueryGenerator generator_;
  std::vector<std::unique_ptr<SessionBranch>> branches_;
};

void ExpectSameSession(const SessionOptions& o, bool prepare) {
  InProcessQueryGenerator generator;
  testing::RecordingAnswers cold_person(o);
  Session cold(o, &generator, &cold_person);
  cold.Run();

  SpeculatingPerson person(o, prepare);
  Session warm(o, &generator, &person);
  person.set_session(&warm);
  warm.set_branch_source([&person](const Answer& a) { return person.Take(a); });
  warm.Run();

  EXPECT_EQ(person.taken, o.num_queries);
  const auto& shown = person.recorded().shown;
  ASSERT_EQ(shown.size(), cold_person.shown.size());
  for (std::size_t i = 0; i < shown.size(); ++i) {
    EXPECT_EQ(shown[i].features, cold_person.shown[i].features) << "query " << i + 1;
    EXPECT_EQ(person.recorded().answers[i], cold_person.answers[i]) << "query " << i + 1;
  }
  ASSERT_EQ(warm.records().size(), cold.records().size());
  for (std::size_t i = 0; i < cold.records().size(); ++i) {
    EXPECT_EQ(warm.records()[i].m, cold.records()[i].m) << "iteration " << i;
    EXPECT_EQ(warm.records()[i].mean, cold.records()[i].mean) << "iteration " << i;
  }
  EXPECT_EQ(warm.samples(), cold.samples());
  ASSERT_EQ(warm.incumbents().size(), cold.incumbents().size());
  for (std::size_t i = 0; i < cold.incumbents().size(); ++i)
    EXPECT_EQ(warm.incumbents()[i].features, cold.incumbents()[i].features);
}

TEST(SessionSpeculation, PreparedNextQueriesGiveTheSameSessionAsTheColdPath) {
  // Two stored options: which slot each query draws matters.
  ExpectSameSession(SmallSession(2, AnswerModel::kRanking, 3), /*prepare=*/true);
}

TEST(SessionSpeculation, BranchesWithoutTheirQueryGiveTheSameSessionToo) {
  ExpectSameSession(SmallSession(1, AnswerModel::kRanking, 3), /*prepare=*/false);
}

TEST(SessionSpeculation, WithoutDemonstrationsTheFirstPickBecomesTheIncumbentInABranchToo) {
  // No stored option at first: the first query draws no IC slot, the next ones do.
  ExpectSameSession(SmallSession(0, AnswerModel::kPickBest, 3), /*prepare=*/true);
}

TEST(SessionSpeculation, WeakAnswersAreBranchesLikeAnyOther) {
  ExpectSameSession(SmallSession(1, AnswerModel::kPickBestWeak, 3), /*prepare=*/true);
}

TEST(SessionSpeculation, BranchNeedsAQueryBeingAskedAndAnAnswerThatFits) {
  const SessionOptions o = SmallSession(1, AnswerModel::kRanking, 3);
  InProcessQueryGenerator generator;
  testing::RecordingAnswers person(o);
  Session session(o, &generator, &person);
  session.Start();
  EXPECT_THROW(session.Branch({0, 1, 2}), std::logic_error);
  class Checking : public AnswerSource {
   public:
    Session* session = nullptr;
    Answer Ask(const ShownQuery&) override {
      EXPECT_THROW(session->Branch({0, 1}), std::invalid_argument);
      EXPECT_THROW(session->Branch({0, 0, 1}), std::invalid_argument);
      return {2, 1, 0};
    }
  } checking;
  checking.session = &session;
  Session asked(o, &generator, &checking);
  checking.session = &asked;
  asked.Start();
  asked.Step();
}

}  // namespace
}  // namespace dempref

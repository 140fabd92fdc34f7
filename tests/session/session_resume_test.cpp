// Session::Resume: a session stopped at any named point of any query (as if killed there: the
// crash hook throws and the session object is dropped, the journal stays as written) and resumed
// from its journal ends exactly as the same session run without a crash: the same queries,
// answers, m, posterior means and final samples. The random streams (a noisy person's, the IC
// draws) and the IC incumbents are what must be rebuilt for that.

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <iterator>

#include "../error_of.hpp"
#include "session/session.hpp"
#include "session/session_journal.hpp"

namespace dempref {
namespace {

using testing::ErrorOf;

struct SimulatedCrash {};

SessionOptions SmallSession(int demonstrations, AnswerModel model) {
  SessionOptions o;
  o.num_queries = 4;
  o.num_demonstrations = demonstrations;
  o.answer_model = model;
  o.human = "noisy";  // its random stream must go on where it was
  o.human_beta = 2.0;
  o.sampler.num_samples = 1000;
  o.sampler.burn_in = 300;
  o.optimizer.num_starts = 2;
  o.optimizer.max_evaluations_per_start = 20;
  o.seed = 11;
  return o;
}

// Remembers every query shown, answering as the session's simulated person.
class Person : public AnswerSource {
 public:
  explicit Person(const SessionOptions& o)
      : inner_(MakeSimulatedAnswerSource(
            o, o.w_true.size() > 0 ? o.w_true : DefaultTrueWeight(o.domain))) {}
  Answer Ask(const ShownQuery& q) override {
    shown.push_back(q.features);
    return inner_->Ask(q);
  }
  void Replay(const ShownQuery& q, const Answer& a) override { inner_->Replay(q, a); }
  std::vector<Eigen::MatrixXd> shown;

 private:
  std::unique_ptr<AnswerSource> inner_;
};

struct Outcome {
  std::vector<IterationRecord> records;
  std::vector<Eigen::MatrixXd> shown;  // every query shown, a re-shown one included
  Eigen::MatrixXd samples;
};

class SessionResumeTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = (std::filesystem::temp_directory_path() /
            ("dempref-resume-" + std::to_string(::getpid()) + "-" +
             ::testing::UnitTest::GetInstance()->current_test_info()->name()))
               .string();
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  // Runs the session, crashing at (point, query) when given, then resumes it from the journal
  // (as often as it crashes) until it is finished.
  Outcome Run(SessionOptions o, const std::string& name,
              const std::vector<std::pair<std::string, int>>& crashes = {}) {
    o.journal_path = dir_ + "/" + name + ".journal";
    Outcome out;
    InProcessQueryGenerator generator;
    std::size_t next_crash = 0;
    auto hook = [&](const char* point, int query) {
      if (next_crash < crashes.size() && crashes[next_crash].first == point &&
          crashes[next_crash].second == query) {
        ++next_crash;
        throw SimulatedCrash{};
      }
    };
    bool started = false;
    for (;;) {
      Person person(o);
      std::optional<SessionJournal> journal;
      if (started) journal = ReadSessionJournal(o.journal_path);
      Session session(journal ? journal->options : o, &generator, &person);
      session.set_crash_hook(hook);
      try {
        if (journal) {
          session.Resume(*journal);
        } else {
          started = true;
          session.Start();
        }
        while (!session.Finished()) session.Step();
      } catch (const SimulatedCrash&) {
        out.shown.insert(out.shown.end(), person.shown.begin(), person.shown.end());
        continue;
      }
      out.shown.insert(out.shown.end(), person.shown.begin(), person.shown.end());
      out.records = session.records();
      out.samples = session.samples();
      EXPECT_EQ(next_crash, crashes.size()) << "a crash point was never reached";
      return out;
    }
  }

  static void ExpectSame(const Outcome& got, const Outcome& want, const std::string& what) {
    ASSERT_EQ(got.records.size(), want.records.size()) << what;
    for (std::size_t i = 0; i < want.records.size(); ++i) {
      const IterationRecord& g = got.records[i];
      const IterationRecord& w = want.records[i];
      EXPECT_EQ(g.iteration, w.iteration) << what;
      EXPECT_EQ(g.m, w.m) << what << ", iteration " << i;  // exactly, not nearly
      EXPECT_EQ(g.mean, w.mean) << what << ", iteration " << i;
      EXPECT_EQ(g.variance, w.variance) << what << ", iteration " << i;
      EXPECT_EQ(g.answer, w.answer) << what << ", iteration " << i;
      EXPECT_EQ(g.objective, w.objective) << what << ", iteration " << i;
    }
    EXPECT_EQ(got.samples, want.samples) << what;
  }

  std::string dir_;
};

const std::vector<std::string> kPoints = {"query_journaled", "answer_torn", "answer_journaled",
                                          "answered", "posterior_journaled"};

TEST_F(SessionResumeTest, ACrashAtAnyPointOfAnyQueryResumesToTheUncrashedSession) {
  const SessionOptions o = SmallSession(1, AnswerModel::kRanking);
  const Outcome want = Run(o, "reference");
  ASSERT_EQ(want.records.size(), 5u);
  for (const std::string& point : kPoints) {
    for (int query : {1, 3}) {
      const std::string name = point + "-" + std::to_string(query);
      const Outcome got = Run(o, name, {{point, query}});
      ExpectSame(got, want, "crash at " + name);
      // The person saw the query they had in front of them again, and nothing else twice.
      const bool reshown = point == "answer_torn";  // shown, answered, the answer not journaled
      EXPECT_EQ(got.shown.size(), want.shown.size() + (reshown ? 1u : 0u)) << name;
      if (reshown) {
        EXPECT_EQ(got.shown[static_cast<std::size_t>(query) - 1],
                  got.shown[static_cast<std::size_t>(query)])
            << name;
      }
    }
  }
}

TEST_F(SessionResumeTest, WithoutDemonstrationsTheFirstPickBecomesTheIncumbentAgain) {
  // No demonstration: IC's stored trajectory is the first pick, which only the journal holds.
  const SessionOptions o = SmallSession(0, AnswerModel::kPickBest);
  const Outcome want = Run(o, "reference");
  ExpectSame(Run(o, "after-first", {{"posterior_journaled", 1}}), want, "after the first pick");
  ExpectSame(Run(o, "torn-second", {{"answer_torn", 2}}), want, "torn second answer");
}

// The torn answer's query is shown again from the journal (not optimised again), and its answer
// crashes again once it is given.
TEST_F(SessionResumeTest, CrashingAgainWhileResumedStillEndsTheSame) {
  const SessionOptions o = SmallSession(1, AnswerModel::kRanking);
  const Outcome want = Run(o, "reference");
  ExpectSame(Run(o, "twice",
                 {{"answer_journaled", 1},
                  {"answer_torn", 2},
                  {"answered", 2},
                  {"posterior_journaled", 4}}),
             want, "four crashes");
}

TEST_F(SessionResumeTest, AFinishedJournalResumesFinishedAndTheJournalRecordsEveryPart) {
  SessionOptions o = SmallSession(1, AnswerModel::kRanking);
  const Outcome want = Run(o, "done");
  const SessionJournal journal = ReadSessionJournal(dir_ + "/done.journal");
  EXPECT_EQ(journal.answers(), 4);
  EXPECT_EQ(journal.demonstrations.size(), 1u);
  EXPECT_EQ(journal.posteriors.size(), 5u);
  EXPECT_EQ(journal.posteriors.at(4).m, want.records.back().m);
  ASSERT_EQ(journal.queries.size(), 4u);
  EXPECT_EQ(journal.queries[2].shown.features, want.shown[2]);
  EXPECT_EQ(*journal.queries[2].answer, want.records[3].answer);
  InProcessQueryGenerator generator;
  Person person(journal.options);
  Session session(journal.options, &generator, &person);
  session.Resume(journal);
  EXPECT_TRUE(session.Finished());
  EXPECT_EQ(session.records().back().m, want.records.back().m);
  EXPECT_TRUE(person.shown.empty());
}

TEST_F(SessionResumeTest, AJournalOfAnotherPersonOrOtherOptionsIsRefused) {
  SessionOptions o = SmallSession(1, AnswerModel::kRanking);
  Run(o, "mine");
  const SessionJournal journal = ReadSessionJournal(dir_ + "/mine.journal");
  InProcessQueryGenerator generator;
  SessionOptions other = journal.options;
  other.num_queries = 9;
  Person person(other);
  Session session(other, &generator, &person);
  EXPECT_NE(ErrorOf([&] { session.Resume(journal); }).find("options other than the journal's"),
            std::string::npos);
  // A person who ranks the other way round would have answered otherwise: the replay says so.
  SessionOptions contrary = journal.options;
  contrary.human = "optimal";
  contrary.w_true = -DefaultTrueWeight(contrary.domain);
  Person stranger(contrary);
  Session resumed(journal.options, &generator, &stranger);
  const std::string error = ErrorOf([&] { resumed.Resume(journal); });
  EXPECT_NE(error.find("the journal says"), std::string::npos) << error;
}

TEST_F(SessionResumeTest, StartRefusesToOverwriteAnExistingJournal) {
  SessionOptions o = SmallSession(1, AnswerModel::kRanking);
  Run(o, "kept");
  const std::string path = dir_ + "/kept.journal";
  const auto size = std::filesystem::file_size(path);
  o.journal_path = path;
  InProcessQueryGenerator generator;
  Person person(o);
  Session session(o, &generator, &person);
  EXPECT_NE(ErrorOf([&] { session.Start(); }).find("a journal exists already"), std::string::npos);
  EXPECT_EQ(std::filesystem::file_size(path), size);
}

}  // namespace
}  // namespace dempref

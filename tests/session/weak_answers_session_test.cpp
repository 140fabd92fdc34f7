// In-process sessions with "about the same" answers (docs/weak_answers.md): a simulated person who
// cannot tell close options apart, iterated correction keeping its stored trajectory on a tie, and
// a tie refused where the session's answer model does not allow it.

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "../error_of.hpp"
#include "recording_answers.hpp"
#include "session/session.hpp"

namespace dempref {
namespace {

using testing::ErrorOf;

SessionOptions WeakDriverSession(double threshold, std::uint64_t seed) {
  SessionOptions o;
  o.num_queries = 4;
  o.num_options = 2;
  o.answer_model = AnswerModel::kPickBestWeak;
  o.human_same_threshold = threshold;
  o.sampler.num_samples = 3000;
  o.optimizer.num_starts = 2;
  o.optimizer.max_evaluations_per_start = 40;
  o.seed = seed;
  return o;
}

using testing::RecordingAnswers;

// Always answers `answer`.
class FixedAnswers : public AnswerSource {
 public:
  explicit FixedAnswers(Answer answer) : answer_(std::move(answer)) {}
  Answer Ask(const ShownQuery&) override { return answer_; }

 private:
  Answer answer_;
};

TEST(WeakAnswersSession, ThePersonSaysAboutTheSameExactlyWhenTheRewardsAreClose) {
  int ties = 0, picks = 0;
  for (double threshold : {0.5, 2.0, 8.0}) {
    const SessionOptions o = WeakDriverSession(threshold, 1);
    InProcessQueryGenerator generator;
    RecordingAnswers answers(o);
    Session session(o, &generator, &answers);
    session.Run();
    const Eigen::VectorXd w = DefaultTrueWeight(o.domain);
    ASSERT_EQ(answers.shown.size(), 4u);
    for (std::size_t q = 0; q < answers.shown.size(); ++q) {
      const Eigen::VectorXd rewards = answers.shown[q].features * w;
      const bool close = rewards.maxCoeff() - rewards.minCoeff() < threshold;
      Eigen::Index best = 0;
      rewards.maxCoeff(&best);
      EXPECT_EQ(answers.answers[q], close ? Answer{kAboutTheSame} : Answer{static_cast<int>(best)})
          << "threshold " << threshold << " query " << q;
      (close ? ties : picks) += 1;
      // Every answer, ties included, is a term of the posterior and a record.
      EXPECT_EQ(session.posterior().queries[q].answer, answers.answers[q]);
      EXPECT_EQ(session.records()[q + 1].answer, answers.answers[q]);
    }
  }
  // The thresholds span Driver's reward gaps: both kinds of answer occur.
  EXPECT_GT(ties, 0);
  EXPECT_GT(picks, 0);
}

TEST(WeakAnswersSession, OnATieIteratedCorrectionKeepsTheStoredTrajectory) {
  // Every query looks the same to this person.
  const SessionOptions o = WeakDriverSession(1e9, 2);
  InProcessQueryGenerator generator;
  RecordingAnswers answers(o);
  Session session(o, &generator, &answers);
  session.Start();
  ASSERT_EQ(session.incumbents().size(), 1u);
  const Trajectory stored = session.incumbents()[0];
  for (int q = 0; q < o.num_queries; ++q) {
    session.Step();
    EXPECT_EQ(answers.answers.back(), Answer{kAboutTheSame});
    EXPECT_EQ(answers.shown.back().features.row(0).transpose(), stored.features);
    EXPECT_EQ(session.incumbents()[0].features, stored.features);
  }
  ASSERT_EQ(session.posterior().queries.size(), 4u);
  for (const AnsweredQuery& q : session.posterior().queries) {
    EXPECT_EQ(q.answer, Answer{kAboutTheSame});
    EXPECT_EQ(q.model, AnswerModel::kPickBestWeak);
  }
}

TEST(WeakAnswersSession, SameSeedSameSessionAndTheCsvSaysSame) {
  const auto dir =
      std::filesystem::temp_directory_path() / ("dempref_weak_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  auto run = [&](const std::string& csv) {
    SessionOptions o = WeakDriverSession(1e9, 3);
    o.num_queries = 2;
    o.csv_path = csv;
    InProcessQueryGenerator generator;
    auto person = MakeSimulatedAnswerSource(o, DefaultTrueWeight(o.domain));
    Session session(o, &generator, person.get());
    session.Run();
    return session.records();
  };
  const auto a = run((dir / "a.csv").string());
  const auto b = run("");
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].m, b[i].m);
    EXPECT_EQ(a[i].answer, b[i].answer);
  }
  std::ifstream in(dir / "a.csv");
  std::string header, first, line;
  std::getline(in, header);
  std::getline(in, first);
  std::getline(in, line);
  EXPECT_EQ(line.substr(line.rfind(',') + 1), "same") << line;
  std::filesystem::remove_all(dir);
}

TEST(WeakAnswersSession, ATieIsRefusedWhereTheAnswerModelDoesNotAllowIt) {
  SessionOptions o = WeakDriverSession(0.0, 4);
  o.answer_model = AnswerModel::kPickBest;
  InProcessQueryGenerator generator;
  FixedAnswers tie({kAboutTheSame});
  Session session(o, &generator, &tie);
  session.Start();
  const std::string error = ErrorOf([&] { session.Step(); });
  EXPECT_NE(error.find("\"about the same\""), std::string::npos) << error;
  EXPECT_NE(error.find("pick_best model"), std::string::npos) << error;
  EXPECT_TRUE(session.posterior().queries.empty());
}

TEST(WeakAnswersSession, TheThresholdIsReadStrictly) {
  nlohmann::json json = {{"answer_model", "approx_pair_weak"},
                         {"num_options", 2},
                         {"objective", "volume_removal"},
                         {"human_same_threshold", 1.5}};
  const SessionOptions o = SessionOptions::FromJson(json);
  EXPECT_EQ(o.answer_model, AnswerModel::kApproxPairWeak);
  EXPECT_EQ(o.human_same_threshold, 1.5);
  EXPECT_EQ(SessionOptions::FromJson(o.ToJson()).human_same_threshold, 1.5);
  json["human_same_threshold"] = -1;
  EXPECT_NE(
      ErrorOf([&] { SessionOptions::FromJson(json); }).find("session.human_same_threshold must be"),
      std::string::npos)
      << ErrorOf([&] { SessionOptions::FromJson(json); });
  json["human_same_threshold"] = "close";
  EXPECT_NE(ErrorOf([&] { SessionOptions::FromJson(json); }).find("human_same_threshold"),
            std::string::npos);
  json["human_same_threshold"] = 0.5;
  json["num_options"] = 3;
  EXPECT_NE(ErrorOf([&] {
              SessionOptions::FromJson(json);
            }).find("approx_pair_weak answer model needs num_options = 2, got 3"),
            std::string::npos)
      << ErrorOf([&] { SessionOptions::FromJson(json); });
  json = {{"answer_model", "pick_best_strong"}};
  EXPECT_NE(ErrorOf([&] { SessionOptions::FromJson(json); }).find("pick_best_weak"),
            std::string::npos)
      << ErrorOf([&] { SessionOptions::FromJson(json); });
}

}  // namespace
}  // namespace dempref

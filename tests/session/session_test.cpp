#include "session/session.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "domains/trajectory_io.hpp"

namespace dempref {
namespace {

SessionOptions SmallDriverSession(std::uint64_t seed) {
  SessionOptions o;
  o.num_queries = 3;
  o.sampler.num_samples = 3000;
  o.optimizer.num_starts = 2;
  o.optimizer.max_evaluations_per_start = 40;
  o.seed = seed;
  return o;
}

// Remembers every query it was shown, answers like the optimal person.
class RecordingAnswers : public AnswerSource {
 public:
  explicit RecordingAnswers(const SessionOptions& o) : inner_(MakeSimulatedAnswerSource(o, DefaultTrueWeight(o.domain))) {}
  Answer Ask(const ShownQuery& q) override {
    shown.push_back(q);
    answers.push_back(inner_->Ask(q));
    return answers.back();
  }
  std::vector<ShownQuery> shown;
  std::vector<Answer> answers;

 private:
  std::unique_ptr<AnswerSource> inner_;
};

TEST(Session, IteratedCorrectionShowsTheStoredTrajectoryAndReplacesItByThePick) {
  const SessionOptions o = SmallDriverSession(1);
  InProcessQueryGenerator generator;
  RecordingAnswers answers(o);
  Session session(o, &generator, &answers);
  session.Start();
  ASSERT_EQ(session.incumbents().size(), 1u);
  for (int q = 0; q < o.num_queries; ++q) {
    const Eigen::VectorXd stored = session.incumbents()[0].features;
    session.Step();
    const ShownQuery& shown = answers.shown.back();
    ASSERT_EQ(shown.options.size(), 3u);
    // Option 0 is the stored trajectory; afterwards the stored one is the person's top choice.
    EXPECT_EQ(shown.features.row(0).transpose(), stored);
    const int pick = answers.answers.back().front();
    EXPECT_EQ(session.incumbents()[0].features, shown.options[static_cast<size_t>(pick)].features);
    EXPECT_EQ(session.incumbents()[0].controls, shown.options[static_cast<size_t>(pick)].controls);
  }
  EXPECT_EQ(session.posterior().queries.size(), 3u);
}

TEST(Session, WithoutIterationCorrectionEveryOptionIsNew) {
  SessionOptions o = SmallDriverSession(2);
  o.iterated_correction = false;
  o.num_options = 2;
  o.answer_model = AnswerModel::kPickBest;
  InProcessQueryGenerator generator;
  RecordingAnswers answers(o);
  Session session(o, &generator, &answers);
  session.Run();
  EXPECT_TRUE(session.incumbents().empty());
  EXPECT_EQ(answers.shown.size(), 3u);
  for (const auto& a : answers.answers) EXPECT_EQ(a.size(), 1u);
}

TEST(Session, SameSeedSameResult) {
  auto run = [](std::uint64_t seed) {
    SessionOptions o = SmallDriverSession(seed);
    o.optimizer.threads = 2;
    InProcessQueryGenerator generator;
    auto human = MakeSimulatedAnswerSource(o, DefaultTrueWeight(o.domain));
    Session session(o, &generator, human.get());
    session.Run();
    return session.records();
  };
  const auto a = run(5), b = run(5), c = run(6);
  ASSERT_EQ(a.size(), 4u);
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].m, b[i].m);
    EXPECT_EQ(a[i].mean, b[i].mean);
    EXPECT_EQ(a[i].answer, b[i].answer);
    EXPECT_EQ(a[i].objective, b[i].objective);
  }
  EXPECT_NE(a.back().m, c.back().m);
}

TEST(Session, WritesTheCsvAndJournalsEveryAnswer) {
  const auto dir = std::filesystem::temp_directory_path() / ("dempref_session_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  SessionOptions o = SmallDriverSession(3);
  o.csv_path = (dir / "session.csv").string();
  o.answers_path = (dir / "answers.jsonl").string();
  InProcessQueryGenerator generator;
  auto human = MakeSimulatedAnswerSource(o, DefaultTrueWeight(o.domain));
  Session session(o, &generator, human.get());
  session.Run();
  std::ifstream csv(o.csv_path);
  std::string line;
  int lines = 0;
  while (std::getline(csv, line)) ++lines;
  EXPECT_EQ(lines, 1 + 1 + o.num_queries);  // header, iteration 0, one per query
  std::ifstream journal(o.answers_path);
  int answers = 0;
  while (std::getline(journal, line)) {
    const auto j = nlohmann::json::parse(line);
    EXPECT_EQ(j["answer"].size(), 3u);
    EXPECT_EQ(j["options"].size(), 3u);
    ++answers;
  }
  EXPECT_EQ(answers, o.num_queries);
  std::filesystem::remove_all(dir);
}

TEST(Session, LoadsDemonstrationsFromAFile) {
  const auto path = std::filesystem::temp_directory_path() / ("dempref_demos_" + std::to_string(::getpid()) + ".json");
  DriverOptions demo_options = DriverOptions::Demonstration();
  const auto demo_domain = MakeDomain("driver", demo_options.ToJson());
  auto ws = demo_domain->MakeWorkspace();
  const Trajectory d = demo_domain->Rollout(*ws, demo_domain->DefaultScenario(), Eigen::VectorXd::Zero(100));
  SaveDemonstrations(path.string(), {"driver", demo_options.ToJson(), {d}});
  SessionOptions o = SmallDriverSession(4);
  o.demonstrations_path = path.string();
  o.num_queries = 0;
  InProcessQueryGenerator generator;
  auto human = MakeSimulatedAnswerSource(o, DefaultTrueWeight(o.domain));
  Session session(o, &generator, human.get());
  session.Start();
  ASSERT_EQ(session.demonstrations().size(), 1u);
  EXPECT_EQ(session.demonstrations()[0].features, d.features);
  EXPECT_EQ(session.posterior().demo_feature_sum, d.features);

  // A file with the wrong number of controls is an error naming the demonstration.
  Trajectory bad = d;
  bad.controls.conservativeResize(7);
  SaveDemonstrations(path.string(), {"driver", demo_options.ToJson(), {bad}});
  Session broken(o, &generator, human.get());
  try {
    broken.Start();
    FAIL() << "bad demonstration accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("demonstrations[0]"), std::string::npos) << e.what();
  }
  std::filesystem::remove(path);
}

TEST(Session, BadOptionsAreErrorsThatNameTheKey) {
  try {
    SessionOptions::FromJson({{"num_querys", 3}});
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("num_querys"), std::string::npos);
  }
  EXPECT_THROW(SessionOptions::FromJson({{"num_options", 1}}), std::invalid_argument);
  EXPECT_THROW(SessionOptions::FromJson({{"answer_model", "approx_pair"}, {"num_options", 3}}), std::invalid_argument);
  EXPECT_THROW(SessionOptions::FromJson({{"domain", 3}}), std::invalid_argument);
  SessionOptions o;
  o.domain = "submarine";
  InProcessQueryGenerator generator;
  auto human = MakeSimulatedAnswerSource(o, Eigen::Vector4d(1, 0, 0, 0));
  EXPECT_THROW(Session(o, &generator, human.get()), std::invalid_argument);
}

}  // namespace
}  // namespace dempref

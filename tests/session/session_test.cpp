#include "session/session.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "domains/trajectory_io.hpp"
#include "recording_answers.hpp"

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

using testing::RecordingAnswers;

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
  const auto dir =
      std::filesystem::temp_directory_path() / ("dempref_session_" + std::to_string(::getpid()));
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
  const auto path = std::filesystem::temp_directory_path() /
                    ("dempref_demos_" + std::to_string(::getpid()) + ".json");
  DriverOptions demo_options = DriverOptions::Demonstration();
  const auto demo_domain = MakeDomain("driver", demo_options.ToJson());
  auto ws = demo_domain->MakeWorkspace();
  const Trajectory d =
      demo_domain->Rollout(*ws, demo_domain->DefaultScenario(), Eigen::VectorXd::Zero(100));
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

std::string FromJsonError(const nlohmann::json& json) {
  try {
    SessionOptions::FromJson(json);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "(accepted)";
}

TEST(Session, BadOptionsAreErrorsThatNameTheKey) {
  EXPECT_EQ(
      FromJsonError({{"num_querys", 3}})
          .rfind("session: unknown key \"num_querys\", did you mean \"num_queries\"? (valid keys: "
                 "domain, "
                 "domain_options, w_true, num_demonstrations, demonstrations_path, num_queries, ",
                 0),
      0U);
  EXPECT_EQ(FromJsonError({{"num_options", 1}}),
            "session.num_options must be an integer in [2, 7], got 1");
  EXPECT_EQ(FromJsonError({{"answer_model", "approx_pair"}, {"num_options", 3}}),
            "session: the approx_pair answer model needs num_options = 2, got 3");
  EXPECT_EQ(FromJsonError({{"domain", 3}}), "session.domain must be a string, got 3");
  EXPECT_EQ(FromJsonError({{"human", "tired"}}),
            "session.human must be one of \"optimal\", \"noisy\", got \"tired\"");
  EXPECT_EQ(FromJsonError({{"beta_pref", 0}}), "session.beta_pref must be a number > 0, got 0");
  EXPECT_EQ(FromJsonError({{"w_true", {0, 0, 0, 0}}}),
            "session.w_true must not be empty or all zero");
  EXPECT_EQ(FromJsonError({{"demonstration_starts", 0}}),
            "session.demonstration_starts must be an integer in [1, 100000], got 0");
  SessionOptions o;
  o.domain = "submarine";
  InProcessQueryGenerator generator;
  auto human = MakeSimulatedAnswerSource(o, Eigen::Vector4d(1, 0, 0, 0));
  EXPECT_THROW(Session(o, &generator, human.get()), std::invalid_argument);
}

TEST(Session, IntegerOptionsAreRangeCheckedAsWrittenBeforeNarrowing) {
  EXPECT_EQ(FromJsonError({{"sampler", {{"num_samples", 1e12}}}}),
            "session.sampler.num_samples must be an integer in [1, 10000000], got 1e12");
  // 2^32 + 5000 would narrow to a plausible 5000.
  EXPECT_EQ(FromJsonError({{"sampler", {{"num_samples", 4294972296LL}}}}),
            "session.sampler.num_samples must be an integer in [1, 10000000], got 4294972296");
  EXPECT_EQ(FromJsonError({{"num_queries", 2.5}}),
            "session.num_queries must be an integer in [0, 1000000], got 2.5");
  EXPECT_EQ(FromJsonError({{"seed", -1}}),
            "session.seed must be an integer in [0, 18446744073709551615], got -1");
  EXPECT_EQ(FromJsonError({{"optimizer", {{"threads", 1e12}}}}),
            "session.optimizer.threads must be an integer in [1, 1024], got 1e12");
  EXPECT_EQ(SessionOptions::FromJson({{"sampler", {{"num_samples", 2e3}}}}).sampler.num_samples,
            2000);
}

TEST(Session, NestedUnknownKeysAndSeedsTheSessionSetsAreRefused) {
  EXPECT_EQ(FromJsonError({{"sampler", {{"num_samples", 10}, {"bogus", 1}}}}),
            "session.sampler: unknown key \"bogus\" (valid keys: num_samples, burn_in)");
  // The session seed sets the sampler's and every query's optimiser seed: a seed there would be
  // ignored.
  EXPECT_NE(
      FromJsonError({{"sampler", {{"seed", 1}}}}).find("session.sampler: unknown key \"seed\""),
      std::string::npos);
  EXPECT_NE(
      FromJsonError({{"optimizer", {{"seed", 1}}}}).find("session.optimizer: unknown key \"seed\""),
      std::string::npos);
  EXPECT_EQ(
      FromJsonError({{"domain_options", {{"stepz", 3}}}}),
      "session.domain_options: unknown key \"stepz\", did you mean \"steps\"? (valid keys: steps, "
      "store_initial_state, dt, friction)");
  EXPECT_EQ(FromJsonError({{"domain", "lander"}, {"domain_options", {{"steps", 0}}}}),
            "session.domain_options.steps must be an integer in [1, 1000], got 0");
}

TEST(Session, AnUnknownDomainIsReportedFirstWithTheKnownOnes) {
  const std::string expected =
      "session.domain: unknown domain \"nope\" (known: driver, lander, fetch)";
  EXPECT_EQ(FromJsonError({{"domain", "nope"}}), expected);
  EXPECT_EQ(
      FromJsonError(
          {{"domain", "nope"}, {"sampler", {{"num_samples", 0}}}, {"domain_options", {{"x", 1}}}}),
      expected);
  SessionOptions o;
  o.domain = "nope";
  o.sampler.num_samples = 0;
  std::string why;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_EQ(why, "domain: unknown domain \"nope\" (known: driver, lander, fetch)");
}

TEST(Session, OptionsRoundTripThroughJson) {
  SessionOptions o;
  o.domain = "lander";
  o.domain_options = {{"steps", 100}};
  o.w_true = Eigen::Vector4d(1, 2, 3, 4);
  o.num_demonstrations = 2;
  o.num_queries = 7;
  o.num_options = 2;
  o.answer_model = AnswerModel::kApproxPair;
  o.objective = ObjectiveKind::kVolumeRemoval;
  o.iterated_correction = false;
  o.beta_demo = 0.2;
  o.human = "noisy";
  o.sampler.num_samples = 1234;
  o.optimizer.num_starts = 5;
  o.optimizer.deadline_seconds = 2.5;
  o.demonstrations.num_starts = 3;
  o.seed = 18446744073709551615ULL;
  o.csv_path = "a.csv";
  const nlohmann::json json = o.ToJson();
  EXPECT_EQ(SessionOptions::FromJson(json).ToJson(), json);
  EXPECT_EQ(json.at("w_true"), nlohmann::json({1.0, 2.0, 3.0, 4.0}));
  EXPECT_EQ(json.at("optimizer").at("deadline_seconds"), 2.5);
  EXPECT_FALSE(SessionOptions{}.ToJson().contains("w_true"));
  EXPECT_FALSE(SessionOptions{}.ToJson().at("optimizer").contains("deadline_seconds"));
  EXPECT_EQ(SessionOptions::FromJson(SessionOptions{}.ToJson()).ToJson(),
            SessionOptions{}.ToJson());
}

TEST(Session, TheDefaultObjectiveIsInformationGain) {
  EXPECT_EQ(SessionOptions{}.objective, ObjectiveKind::kInformationGain);
  EXPECT_EQ(SessionOptions::FromJson(nlohmann::json::object()).objective,
            ObjectiveKind::kInformationGain);
}

TEST(Session, TheShippedConfigsLoad) {
  int sessions = 0;
  for (const auto& entry :
       std::filesystem::directory_iterator(std::string(DEMPREF_SOURCE_DIR) + "/configs")) {
    if (entry.path().extension() != ".json") continue;
    const nlohmann::json json = ReadJsonFile(entry.path().string());
    if (json.contains(
            "demonstrations")) {  // a demonstrations file (configs/fetch_demonstration.json)
      EXPECT_NO_THROW(LoadDemonstrations(entry.path().string())) << entry.path();
      continue;
    }
    // The simulated workers' start times (configs/start_times.json): start_time_distribution_test.
    if (json.contains("domains")) continue;
    SCOPED_TRACE(entry.path().string());
    const SessionOptions o = SessionOptions::FromJson(json);
    // DOMAIN.json, or DOMAIN_VARIANT.json (configs/driver_ranking5.json).
    const std::string stem = entry.path().stem().string();
    EXPECT_EQ(o.domain, stem.substr(0, stem.find('_')));
    EXPECT_EQ(SessionOptions::FromJson(o.ToJson()).ToJson(), o.ToJson());
    ++sessions;
  }
  EXPECT_EQ(sessions, 4);
}

}  // namespace
}  // namespace dempref

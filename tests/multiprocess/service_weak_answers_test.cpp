// A distributed session with "about the same" answers: coordinator, a worker and dempref-human
// --same-threshold over real LCM in a private network namespace give exactly the in-process
// session's answers and m per query (docs/weak_answers.md).

#include "service_fixture.hpp"

namespace dempref::testing {
namespace {

TEST(WeakAnswersService, ADistributedSessionWithTiesEqualsTheInProcessOne) {
  DEMPREF_REQUIRE_NETNS();
  const std::string dir = TempDir("weak");
  const DirCleanup cleanup(dir);
  // Threshold chosen so that this seed's 4 queries get both ties and picks (asserted below).
  const std::string threshold = "1";
  auto config = SessionConfig(4, 5000, 4);
  config["answer_model"] = "pick_best_weak";
  config["num_options"] = 2;
  config["human_same_threshold"] = std::stod(threshold);
  const std::string config_path = WriteConfig(dir, config);
  Process worker({kWorker, "--id", "w1", "--threads", "1", "--url", kUdpm}, dir + "/w1.log");
  Process human(
      {kHuman, "--url", kUdpm, "--same-threshold", threshold, "--stats", dir + "/human.json"},
      dir + "/human.log");
  Process coordinator({kCoordinator, "-c", config_path, "--url", kUdpm, "--wait-workers", "1",
                       "--result", dir + "/coordinator.json"},
                      dir + "/coordinator.log");
  ASSERT_EQ(coordinator.WaitFor(120.0), 0) << ReadText(dir + "/coordinator.log");
  EXPECT_EQ(human.WaitFor(20.0), 0) << ReadText(dir + "/human.log");
  EXPECT_EQ(worker.Stop(), 0);
  const auto result = ReadJson(dir + "/coordinator.json");
  EXPECT_TRUE(result.at("completed").get<bool>()) << result.value("error", "");
  ExpectSameAsReference(result, config);

  // The same session in this process: the same answers, ties included.
  const SessionOptions options = SessionOptions::FromJson(config);
  InProcessQueryGenerator generator;
  auto person = MakeSimulatedAnswerSource(options, DefaultTrueWeight(options.domain));
  Session session(options, &generator, person.get());
  session.Run();
  const auto& records = result.at("records");
  ASSERT_EQ(records.size(), session.records().size());
  int ties = 0, picks = 0;
  for (std::size_t i = 1; i < records.size(); ++i) {
    const Answer answer = records[i].at("answer").get<Answer>();
    EXPECT_EQ(answer, session.records()[i].answer) << "query " << i;
    (answer == Answer{kAboutTheSame} ? ties : picks) += 1;
  }
  EXPECT_GT(ties, 0);
  EXPECT_GT(picks, 0);
  EXPECT_EQ(ReadJson(dir + "/human.json").at("answers_acknowledged").get<int>(), 4);
}

TEST(WeakAnswersService, TheTerminalOffersAboutTheSame) {
  DEMPREF_REQUIRE_NETNS();
  const std::string dir = TempDir("weak_terminal");
  const DirCleanup cleanup(dir);
  auto config = SessionConfig(3, 5000, 4);
  config["answer_model"] = "pick_best_weak";
  config["num_options"] = 2;
  const std::string config_path = WriteConfig(dir, config);
  // Two invalid lines among the three answers: "same", option 2, "same".
  WriteText(dir + "/input.txt", "s 1\ns\n9\n2\n=\n");
  Process worker({kWorker, "--id", "w1", "--threads", "1", "--url", kUdpm}, dir + "/w1.log");
  Process terminal({kTerminal, "--url", kUdpm, "--stats", dir + "/terminal.json"},
                   dir + "/terminal.log", dir + "/input.txt", dir + "/terminal.out");
  Process coordinator({kCoordinator, "-c", config_path, "--url", kUdpm, "--wait-workers", "1",
                       "--result", dir + "/coordinator.json"},
                      dir + "/coordinator.log");
  ASSERT_EQ(coordinator.WaitFor(120.0), 0) << ReadText(dir + "/coordinator.log");
  EXPECT_EQ(terminal.WaitFor(20.0), 0) << ReadText(dir + "/terminal.log");
  EXPECT_EQ(worker.Stop(), 0);
  const auto result = ReadJson(dir + "/coordinator.json");
  EXPECT_TRUE(result.at("completed").get<bool>());
  const auto& records = result.at("records");
  ASSERT_EQ(records.size(), 4U);
  EXPECT_EQ(records[1].at("answer"), nlohmann::json({kAboutTheSame}));
  EXPECT_EQ(records[2].at("answer"), nlohmann::json({1}));
  EXPECT_EQ(records[3].at("answer"), nlohmann::json({kAboutTheSame}));
  const auto stats = ReadJson(dir + "/terminal.json");
  EXPECT_EQ(stats.at("invalid_inputs").get<int>(), 2);
  EXPECT_EQ(stats.at("answers_acknowledged").get<int>(), 3);
  const std::string shown = ReadText(dir + "/terminal.out");
  EXPECT_NE(shown.find("(1..2, or s if they are about the same)"), std::string::npos) << shown;
  EXPECT_NE(shown.find("Not a valid answer: \"about the same\" is an answer on its own"),
            std::string::npos)
      << shown;
}

}  // namespace
}  // namespace dempref::testing

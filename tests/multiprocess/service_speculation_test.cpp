// The speculative next query over real processes: a coordinator and two workers over LCM, and a
// person played by this test (the optimal person of the in-process reference) who answers each
// query at a moment the coordinator's log names: once the next query for that answer is ready
// (a hit), or as soon as its optimisation has begun (half done: the speculation goes on as the live
// query). Either way the queries, answers and posteriors must be exactly the in-process session's.

#include <cstdio>
#include <map>
#include <memory>
#include <optional>

#include "bus/bus.hpp"
#include "bus/ids.hpp"
#include "bus/messages.hpp"
#include "domains/trajectory_io.hpp"
#include "service_fixture.hpp"

namespace dempref::testing {
namespace {

// The in-process session of `config`: its records and the answers file (one JSON line per answer:
// the query's features and the answer).
struct Reference {
  std::vector<IterationRecord> records;
  std::vector<nlohmann::json> answers;
};

std::vector<nlohmann::json> JsonLines(const std::string& path) {
  std::vector<nlohmann::json> lines;
  std::istringstream in(ReadText(path));
  for (std::string line; std::getline(in, line);)
    if (!line.empty()) lines.push_back(nlohmann::json::parse(line));
  return lines;
}

Reference RunReference(const nlohmann::json& config, const std::string& dir) {
  SessionOptions options = SessionOptions::FromJson(config);
  options.answers_path = dir + "/reference-answers.jsonl";
  InProcessQueryGenerator generator;
  auto person = MakeSimulatedAnswerSource(options, DefaultTrueWeight(options.domain));
  Session session(options, &generator, person.get());
  session.Run();
  return {session.records(), JsonLines(options.answers_path)};
}

enum class AnswerWhen { kNextQueryReady, kNextQueryHalfDone };

// Plays the optimal person of `config` on the bus until `coordinator` exits: each query is answered
// once the coordinator's log says that answer's speculation reached the stage `when` names.
void PlayThePerson(const nlohmann::json& config, AnswerWhen when, const std::string& log,
                   Process* coordinator) {
  const SessionOptions options = SessionOptions::FromJson(config);
  auto person = MakeSimulatedAnswerSource(options, DefaultTrueWeight(options.domain));
  bus::BusOptions bus_options;
  bus_options.url = kUdpm;
  bus_options.key = std::make_shared<const bus::AuthKey>(bus::AuthKey::ReadFile(TestKeyFile()));
  bus::Bus bus(bus_options);
  std::optional<dempref_lcm::query_t> open;
  std::map<int64_t, Answer> answers;  // by query id, once decided
  std::map<int64_t, bool> acknowledged;
  bus.Subscribe<dempref_lcm::query_t>([&](const dempref_lcm::query_t& q) {
    if (answers.count(q.query_id) == 0) open = q;
  });
  bus.Subscribe<dempref_lcm::answer_ack_t>([&](const dempref_lcm::answer_ack_t& a) {
    if (a.interface_id == "test-person" && a.accepted) acknowledged[a.query_id] = true;
  });
  double last_sent = 0.0;
  std::optional<dempref_lcm::answer_t> sending;
  while (coordinator->Running()) {
    bus.HandleFor(20);
    if (open && answers.count(open->query_id) == 0) {
      ShownQuery shown;
      shown.query_index = static_cast<int>(open->query_id);
      shown.model = AnswerModelFromString(open->answer_model);
      shown.features =
          Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
              open->features.data(), open->num_options, open->feature_dim);
      const Answer answer = person->Ask(shown);
      // The last query has no next one: its speculation ends with the posterior update.
      const bool last = open->query_id == options.num_queries;
      const std::string stage =
          when == AnswerWhen::kNextQueryReady || last ? "ready" : "optimising";
      const std::string event = "speculation for query " + std::to_string(open->query_id) +
                                ": answer " + FormatAnswer(answer) + " " + stage;
      if (ReadText(log).find(event) == std::string::npos) continue;
      answers[open->query_id] = answer;
      dempref_lcm::answer_t m{};
      m.session_id = open->session_id;
      m.query_id = open->query_id;
      m.interface_id = "test-person";
      m.answer_model = open->answer_model;
      m.num_options = open->num_options;
      m.answer_indices.assign(answer.begin(), answer.end());
      m.num_answers = static_cast<int32_t>(m.answer_indices.size());
      sending = m;
      last_sent = 0.0;
      open.reset();
    }
    // Sent until acknowledged, as an interface does.
    if (sending && !acknowledged[sending->query_id] && Now() - last_sent > 0.5) {
      sending->utime = bus::NowUtime();
      bus.Publish(*sending);
      last_sent = Now();
    }
  }
}

void RunAndCompare(AnswerWhen when, const std::string& name) {
  const std::string dir = TempDir(name);
  const DirCleanup cleanup(dir);
  const auto config = SessionConfig(3, 5000, 4);
  const std::string config_path = WriteConfig(dir, config);
  const Reference reference = RunReference(config, dir);
  // Slow starts (a delay before each) make a speculative query take long enough to be answered
  // in the middle of it.
  const std::vector<std::string> delay = when == AnswerWhen::kNextQueryHalfDone
                                             ? std::vector<std::string>{"--start-delay", "1.0"}
                                             : std::vector<std::string>{};
  auto worker = [&](const std::string& id) {
    std::vector<std::string> a = {
        kWorker, "--id", id, "--threads", "1", "--url", kUdpm, "--stats", dir + "/" + id + ".json"};
    a.insert(a.end(), delay.begin(), delay.end());
    return a;
  };
  Process w1(worker("w1"), dir + "/w1.log");
  Process w2(worker("w2"), dir + "/w2.log");
  const std::string log = dir + "/coordinator.log";
  Process coordinator(
      {kCoordinator, "-c", config_path, "--url", kUdpm, "--result", dir + "/coordinator.json",
       "--answers", dir + "/answers.jsonl", "--wait-workers", "2", "--linger", "0.5"},
      log);
  PlayThePerson(config, when, log, &coordinator);
  ASSERT_EQ(coordinator.WaitFor(5.0), 0) << ReadText(log);
  EXPECT_EQ(w1.Stop(), 0);
  EXPECT_EQ(w2.Stop(), 0);

  const auto result = ReadJson(dir + "/coordinator.json");
  ExpectCompleted(result, 3);
  // The same queries (features), answers and posteriors as the session without speculation.
  const std::vector<nlohmann::json> answers = JsonLines(dir + "/answers.jsonl");
  ASSERT_EQ(answers.size(), reference.answers.size());
  for (std::size_t i = 0; i < answers.size(); ++i) {
    EXPECT_EQ(answers[i].at("options"), reference.answers[i].at("options")) << "query " << i + 1;
    EXPECT_EQ(answers[i].at("answer"), reference.answers[i].at("answer")) << "query " << i + 1;
  }
  const auto& records = result.at("records");
  ASSERT_EQ(records.size(), reference.records.size());
  for (std::size_t i = 0; i < records.size(); ++i)
    EXPECT_EQ(records[i].at("m").get<double>(), reference.records[i].m) << "iteration " << i;
  EXPECT_EQ(records.back().at("mean"), VectorToJson(reference.records.back().mean));

  // What the speculation reports: every answer found its next query ready, or half done.
  const auto& speculation = result.at("speculation");
  const auto& per_query = speculation.at("per_query");
  ASSERT_EQ(per_query.size(), 3U) << speculation.dump();
  for (std::size_t i = 0; i < per_query.size(); ++i) {
    const bool last = i + 1 == per_query.size();
    const std::string want = when == AnswerWhen::kNextQueryReady || last ? "hit" : "partial";
    EXPECT_EQ(per_query[i].at("outcome"), want) << speculation.dump();
  }
  EXPECT_EQ(speculation.at("hits").get<int>(), when == AnswerWhen::kNextQueryReady ? 3 : 1);
  // A hit shows its prepared query: no live request was needed for it.
  if (when == AnswerWhen::kNextQueryReady) {
    EXPECT_EQ(speculation.at("queries_shown_prepared").get<int>(), 2);
    EXPECT_EQ(result.at("generator").at("per_query").size(), 1U);  // query 1 only
  }
}

TEST(ServiceSpeculation, AnswersWhoseNextQueryIsReadyGiveTheInProcessSession) {
  DEMPREF_REQUIRE_NETNS();
  RunAndCompare(AnswerWhen::kNextQueryReady, "spec-ready");
}

TEST(ServiceSpeculation, AnAnswerWhileItsNextQueryIsHalfDoneGivesTheSameQuery) {
  DEMPREF_REQUIRE_NETNS();
  RunAndCompare(AnswerWhen::kNextQueryHalfDone, "spec-half");
}

}  // namespace
}  // namespace dempref::testing

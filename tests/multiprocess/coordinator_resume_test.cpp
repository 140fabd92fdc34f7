// The crash-safe coordinator with real processes over real LCM in a private network namespace:
// sessions whose coordinator is killed with SIGKILL at seeded random moments (at named points
// inside it, --test-crash-at, and from outside on events in its log: a request sent, a query
// computed, an answer stored) and started again with --resume. Every resumed session must end
// with exactly the m per query of the same session run without a crash (the in-process
// reference), every answer the person saw acknowledged must be in the journal and the result,
// and the workers and the person must follow the resumed session without a restart.

#include <map>
#include <random>
#include <regex>

#include "service_fixture.hpp"
#include "session/session_journal.hpp"

namespace dempref::testing {
namespace {

struct Crash {
  std::string hook;      // --test-crash-at POINT:QUERY, or empty
  std::string event;     // else: the coordinator log line after which the test signals it
  int signal = SIGKILL;  // SIGTERM: stopped on purpose (it says "stopped"), not crashed
  std::string Describe() const {
    if (!hook.empty()) return hook;
    return std::string(signal == SIGKILL ? "SIGKILL" : "SIGTERM") + " after \"" + event + "\"";
  }
};

// Answers the person saw acknowledged, by query id, from dempref-human's log.
std::map<int, std::string> AcknowledgedAnswers(const std::string& log) {
  std::map<int, std::string> answered, acknowledged;
  const std::regex answer_line(R"(query (\d+) answered ([0-9 ]+))");
  const std::regex ack_line(R"(query (\d+) acknowledged)");
  std::istringstream in(log);
  for (std::string line; std::getline(in, line);) {
    std::smatch m;
    if (std::regex_search(line, m, answer_line)) answered[std::stoi(m[1])] = m[2];
    if (std::regex_search(line, m, ack_line)) {
      const int q = std::stoi(m[1]);
      acknowledged[q] = answered.count(q) ? answered[q] : "?";
    }
  }
  return acknowledged;
}

std::string AnswerText(const nlohmann::json& answer) {
  std::string s;
  for (const auto& i : answer) s += (s.empty() ? "" : " ") + std::to_string(i.get<int>());
  return s;
}

class CoordinatorResume : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = TempDir("resume");
    w1_ = std::make_unique<Process>(WorkerArgs("w1"), dir_ + "/w1.log");
    w2_ = std::make_unique<Process>(WorkerArgs("w2"), dir_ + "/w2.log");
  }
  void TearDown() override {
    EXPECT_EQ(w1_->Stop(), 0);
    EXPECT_EQ(w2_->Stop(), 0);
    if (!HasFailure()) {
      std::error_code ignored;
      std::filesystem::remove_all(dir_, ignored);
    }
  }

  std::vector<std::string> WorkerArgs(const std::string& id) const {
    return {kWorker,     "--id",    id,
            "--threads", "1",       "--url",
            kUdpm,       "--stats", dir_ + "/" + id + ".json"};
  }

  // One session: run, crash as told, resume, compare. `name` names its files.
  void CrashAndResume(const std::string& name, const nlohmann::json& config, const Crash& crash,
                      const std::vector<double>& reference) {
    SCOPED_TRACE(name + ": " + crash.Describe());
    const std::string base = dir_ + "/" + name;
    const std::string config_path = base + ".json";
    WriteText(config_path, config.dump());
    const std::string journal = base + ".journal";
    auto human = std::make_unique<Process>(
        std::vector<std::string>{kHuman, "--url", kUdpm, "--stats", base + "-human.json"},
        base + "-human.log");
    std::vector<std::string> args = {
        kCoordinator, "-c",       config_path,      "--url",    kUdpm, "--journal",
        journal,      "--result", base + "-a.json", "--linger", "0.5", "--wait-workers",
        "2"};
    if (!crash.hook.empty()) {
      args.push_back("--test-crash-at");
      args.push_back(crash.hook);
    }
    {
      Process a(args, base + "-a.log");
      if (crash.hook.empty()) {
        ASSERT_TRUE(WaitForText(base + "-a.log", crash.event, 90.0)) << ReadText(base + "-a.log");
        a.Signal(crash.signal);
      }
      const auto status = a.WaitFor(90.0);
      ASSERT_TRUE(status.has_value()) << ReadText(base + "-a.log");
      // A kill that came after the last query is a finished session: resuming it is a no-op.
      const int killed = crash.signal == SIGKILL ? 128 + SIGKILL : 130;
      ASSERT_TRUE(*status == killed || (crash.hook.empty() && *status == 0))
          << *status << "\n"
          << ReadText(base + "-a.log");
    }
    const std::map<int, std::string> acked_before =
        AcknowledgedAnswers(ReadText(base + "-human.log"));
    if (crash.signal != SIGKILL) {
      // A stopped session told the person it is over: that interface has left, another one
      // serves the session resumed under its new id.
      EXPECT_EQ(human->WaitFor(30.0), 0) << ReadText(base + "-human.log");
      human = std::make_unique<Process>(
          std::vector<std::string>{kHuman, "--url", kUdpm, "--stats", base + "-human2.json"},
          base + "-human2.log");
    }
    const SessionJournal crashed = ReadSessionJournal(journal);
    for (const auto& [query, answer] : acked_before) {
      // Acknowledged means journaled: it is in the journal the crash left, as given.
      ASSERT_LE(query, static_cast<int>(crashed.queries.size())) << "query " << query;
      const auto& q = crashed.queries[static_cast<std::size_t>(query) - 1];
      ASSERT_TRUE(q.answer.has_value()) << "acknowledged answer to query " << query << " lost";
      EXPECT_EQ(FormatAnswer(*q.answer), answer) << "query " << query;
    }

    const bool open = !crashed.queries.empty() && !crashed.queries.back().answer;
    std::printf("%s: %s: crashed with %d answer(s) journaled, %zu acknowledged%s%s\n", name.c_str(),
                crash.Describe().c_str(), crashed.answers(), acked_before.size(),
                open ? ", a query open" : "", crashed.torn.empty() ? "" : ", a torn record");
    std::fflush(stdout);
    // --wait-workers: a resumed run is ready in a fraction of a second, before a heartbeat.
    Process b({kCoordinator, "--resume", journal, "--url", kUdpm, "--result", base + "-b.json",
               "--wait-workers", "2"},
              base + "-b.log");
    ASSERT_EQ(b.WaitFor(120.0), 0) << ReadText(base + "-a.log") << ReadText(base + "-b.log");
    // After a crash the same person process followed the resumed session (no restart).
    EXPECT_EQ(human->WaitFor(30.0), 0) << ReadText(base + "-human.log");

    const auto result = ReadJson(base + "-b.json");
    ExpectCompleted(result, config.at("num_queries").get<int>());
    const auto& records = result.at("records");
    ASSERT_EQ(records.size(), reference.size());
    for (std::size_t i = 0; i < reference.size(); ++i)
      EXPECT_EQ(records[i].at("m").get<double>(), reference[i]) << "iteration " << i;
    // A crashed session went on under its id: the person and the workers followed it as they
    // were. A stopped one had said it was over: it goes on under a new id.
    EXPECT_EQ(
        result.at("session_id").get<int64_t>() == crashed.meta.at("session_id").get<int64_t>(),
        !crashed.stopped);
    EXPECT_EQ(crashed.stopped, crash.signal != SIGKILL && crashed.answers() < 4);
    EXPECT_EQ(result.at("resumed").at("answers").get<int>(), crashed.answers());
    // Every answer the person saw acknowledged, in either run, is the one the session learned.
    for (const std::string log : {"-human.log", "-human2.log"}) {
      for (const auto& [query, answer] : AcknowledgedAnswers(ReadText(base + log)))
        EXPECT_EQ(AnswerText(records.at(static_cast<std::size_t>(query)).at("answer")), answer);
    }
    // The queries the crash left to do were optimised by the two workers, not in-process (a
    // query shown before the crash is shown again as journaled, not optimised again).
    // A query a speculation prepared is shown without a live request of its own.
    const auto& per_query = result.at("generator").at("per_query");
    const auto shown_prepared =
        result.at("speculation").at("queries_shown_prepared").get<std::size_t>();
    EXPECT_EQ(
        per_query.size() + shown_prepared,
        static_cast<std::size_t>(config.at("num_queries").get<int>()) - crashed.queries.size())
        << per_query.dump();
    for (const auto& q : per_query) EXPECT_EQ(q.at("starts_in_process").get<int>(), 0) << q.dump();
    // The journal now holds the whole session, once.
    const SessionJournal done = ReadSessionJournal(journal);
    EXPECT_EQ(done.answers(), config.at("num_queries").get<int>());
    EXPECT_EQ(done.resumes, 1);
    EXPECT_TRUE(done.torn.empty());
  }

  std::string dir_;
  std::unique_ptr<Process> w1_, w2_;
};

nlohmann::json Config(int seed) { return SessionConfig(4, 3000, 4, 40, seed); }

TEST_F(CoordinatorResume, KilledAtEveryNamedPointOfARandomQueryItResumesToTheUncrashedSession) {
  DEMPREF_REQUIRE_NETNS();
  std::mt19937 rng(20261215);
  const std::vector<std::string> points = {"query_journaled", "answer_torn", "answer_journaled",
                                           "answered", "posterior_journaled"};
  std::map<int, std::vector<double>> reference;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const int seed = 3 + static_cast<int>(i % 2);
    if (!reference.count(seed)) reference[seed] = ReferenceM(Config(seed));
    const int query = 1 + static_cast<int>(rng() % 4);
    CrashAndResume("hook" + std::to_string(i), Config(seed),
                   {points[i] + ":" + std::to_string(query), ""}, reference[seed]);
  }
}

TEST_F(CoordinatorResume, KilledOnRandomEventsInItsLogItResumesToTheUncrashedSession) {
  DEMPREF_REQUIRE_NETNS();
  std::mt19937 rng(7);
  std::map<int, std::vector<double>> reference;
  for (int i = 0; i < 6; ++i) {
    const int seed = 3 + i % 2;
    if (!reference.count(seed)) reference[seed] = ReferenceM(Config(seed));
    const int query = 1 + static_cast<int>(rng() % 4);  // query k is request k - 1
    const std::vector<std::string> events = {
        "request " + std::to_string(query - 1) + " (posterior version",  // workers searching
        "request " + std::to_string(query - 1) + " done",                // about to be shown
        "coordinator: query " + std::to_string(query) + " answered",     // stored, ack going out
    };
    CrashAndResume("event" + std::to_string(i), Config(seed), {"", events[rng() % events.size()]},
                   reference[seed]);
  }
}

TEST_F(CoordinatorResume, StoppedWithSigtermItResumesUnderANewSessionIdToTheSameSession) {
  DEMPREF_REQUIRE_NETNS();
  const std::vector<double> reference = ReferenceM(Config(3));
  CrashAndResume("term-answered", Config(3), {"", "coordinator: query 2 answered", SIGTERM},
                 reference);
  CrashAndResume("term-searching", Config(3), {"", "request 2 (posterior version", SIGTERM},
                 reference);
}

}  // namespace
}  // namespace dempref::testing

// Whole sessions of real processes (dempref-coordinator, dempref-worker, dempref-human,
// dempref-terminal, dempref-inject) talking real LCM inside a private network namespace: each test
// program re-executes itself under scripts/netns/private-net.sh, and ctest runs every test as its
// own process, so every test gets a namespace of its own.

#include <cstdio>
#include <lcm/lcm-cpp.hpp>
#include <map>
#include <memory>
#include <optional>
#include <set>

#include "bus/bus.hpp"
#include "bus/messages.hpp"
#include "bus/validation.hpp"
#include "service_fixture.hpp"

namespace dempref::testing {
namespace {

std::vector<std::string> WorkerArgs(const std::string& dir, const std::string& id,
                                    std::vector<std::string> extra = {}) {
  std::vector<std::string> a = {
      kWorker, "--id", id, "--threads", "1", "--url", kUdpm, "--stats", dir + "/" + id + ".json"};
  a.insert(a.end(), extra.begin(), extra.end());
  return a;
}

std::vector<std::string> HumanArgs(const std::string& dir, std::vector<std::string> extra = {}) {
  std::vector<std::string> a = {kHuman, "--url", kUdpm, "--stats", dir + "/human.json"};
  a.insert(a.end(), extra.begin(), extra.end());
  return a;
}

std::vector<std::string> CoordinatorArgs(const std::string& dir, const std::string& config,
                                         const std::string& name,
                                         std::vector<std::string> extra = {}) {
  std::vector<std::string> a = {
      kCoordinator, "-c", config, "--url", kUdpm, "--result", dir + "/" + name + ".json"};
  a.insert(a.end(), extra.begin(), extra.end());
  return a;
}

int64_t WorkerStarts(const nlohmann::json& result, const std::string& id) {
  const auto& by = result.at("generator").at("starts_by_worker");
  return by.contains(id) ? by[id].get<int64_t>() : 0;
}

TEST(ServiceSession, LauncherRunsAFullSimulatedSessionOnTwoWorkers) {
  DEMPREF_REQUIRE_NETNS();
  const std::string dir = TempDir("launch");
  const DirCleanup cleanup(dir);
  const auto config = SessionConfig(4, 5000, 4);
  const std::string config_path = WriteConfig(dir, config);
  // The cold path (--no-speculate): every start of every query counted exactly.
  Process launcher({kSource + "/scripts/launch.sh", "--build", kBuild, "--workers", "2", "--out",
                    dir, "--", "-c", config_path, "--no-speculate"},
                   dir + "/launch.log");
  ASSERT_EQ(launcher.WaitFor(150.0), 0)
      << ReadText(dir + "/launch.log") << ReadText(dir + "/coordinator.log");
  const auto result = ReadJson(dir + "/coordinator.json");
  ExpectCompleted(result, 4);
  ExpectSameAsReference(result, config);
  const auto& generator = result.at("generator");
  for (const auto& q : generator.at("per_query")) {
    EXPECT_EQ(q.at("starts_in_process").get<int>(), 0);
    EXPECT_EQ(q.at("starts_done").get<int>(), 4);
  }
  EXPECT_GT(WorkerStarts(result, "worker-1"), 0);
  EXPECT_GT(WorkerStarts(result, "worker-2"), 0);
  // The launcher stopped the workers by pid, and they left cleanly (their stats are written on
  // exit).
  const auto w1 = ReadJson(dir + "/worker-1.json");
  const auto w2 = ReadJson(dir + "/worker-2.json");
  EXPECT_EQ(w1.at("starts_done").get<int>() + w2.at("starts_done").get<int>(), 16);
  EXPECT_EQ(ReadJson(dir + "/human.json").at("answers_acknowledged").get<int>(), 4);
}

TEST(ServiceSession, AKilledWorkerCostsOnlyItsStartsAndARestartedOneRejoins) {
  DEMPREF_REQUIRE_NETNS();
  const std::string dir = TempDir("kill");
  const DirCleanup cleanup(dir);
  const auto config = SessionConfig(4, 5000, 6);
  const std::string config_path = WriteConfig(dir, config);
  // w1 never finishes a start (it waits an hour before each, until a newer request stops it), so
  // it holds one when it is killed whatever the machine's speed; what it held in query 0 goes
  // back overdue.
  auto w1 =
      std::make_unique<Process>(WorkerArgs(dir, "w1", {"--start-delay", "3600"}), dir + "/w1.log");
  Process w2(WorkerArgs(dir, "w2"), dir + "/w2.log");
  Process human(HumanArgs(dir), dir + "/human.log");
  Process coordinator(
      CoordinatorArgs(dir, config_path, "coordinator", {"--wait-workers", "2", "--no-speculate"}),
      dir + "/coordinator.log");
  ASSERT_TRUE(WaitForText(dir + "/w1.log", "request 1 start", 90.0))
      << ReadText(dir + "/coordinator.log");
  w1->Signal(SIGKILL);
  EXPECT_EQ(w1->WaitFor(5.0), 128 + SIGKILL);
  Process w1b(WorkerArgs(dir, "w1b"), dir + "/w1b.log");
  ASSERT_EQ(coordinator.WaitFor(120.0), 0) << ReadText(dir + "/coordinator.log");
  const auto result = ReadJson(dir + "/coordinator.json");
  ExpectCompleted(result, 4);
  ExpectSameAsReference(result, config);
  // Query 1's start held by w1 came back: lost with w1 or, if this test was slower to kill it
  // than the grant timeout, overdue before that.
  const auto& query = result.at("generator").at("per_query").at(1);
  const auto& reasons = query.at("regrant_reasons");
  EXPECT_GE(reasons.value("worker_lost", 0) + reasons.value("overdue", 0), 1) << query.dump();
  EXPECT_EQ(query.at("starts_done").get<int>(), 6);
  EXPECT_GT(WorkerStarts(result, "w1b"), 0) << result.at("generator").dump();
  EXPECT_EQ(w2.Stop(), 0);
  EXPECT_EQ(w1b.Stop(), 0);
  EXPECT_EQ(human.WaitFor(10.0), 0);
  EXPECT_GT(ReadJson(dir + "/w1b.json").at("starts_done").get<int>(), 0);
}

// The share each worker pulls depends on the machine's load; that a faster one pulls more is
// tested on an injected clock (DistributedQueryGenerator.AFastWorkerPullsMoreStartsThanASlowOne).
// Here: a worker 10x slower than the other changes nothing of the result, and every start is done.
TEST(ServiceSession, AWorkerTenTimesSlowerChangesNothingOfTheResult) {
  DEMPREF_REQUIRE_NETNS();
  const std::string dir = TempDir("pull");
  const DirCleanup cleanup(dir);
  const auto config = SessionConfig(3, 5000, 8, 30);
  const std::string config_path = WriteConfig(dir, config);
  Process fast(WorkerArgs(dir, "fast"), dir + "/fast.log");
  Process slow(WorkerArgs(dir, "slow", {"--slowdown", "10"}), dir + "/slow.log");
  Process human(HumanArgs(dir), dir + "/human.log");
  Process coordinator(CoordinatorArgs(dir, config_path, "coordinator", {"--wait-workers", "2"}),
                      dir + "/coordinator.log");
  ASSERT_EQ(coordinator.WaitFor(120.0), 0) << ReadText(dir + "/coordinator.log");
  const auto result = ReadJson(dir + "/coordinator.json");
  ExpectCompleted(result, 3);
  ExpectSameAsReference(result, config);
  for (const auto& q : result.at("generator").at("per_query")) {
    EXPECT_EQ(q.at("starts_done").get<int>(), 8) << q.dump();
    EXPECT_EQ(q.at("starts_in_process").get<int>(), 0) << q.dump();
  }
  EXPECT_EQ(WorkerStarts(result, "fast") + WorkerStarts(result, "slow"), 3 * 8)
      << result.at("generator").dump();
  EXPECT_EQ(fast.Stop(), 0);
  EXPECT_EQ(slow.Stop(), 0);
  EXPECT_EQ(human.WaitFor(10.0), 0);
}

// hub_args: tcp-hub.sh's choice of hub ("--java": LCM's TCPService; "--hub PATH": dempref-hub).
void RunSessionOverTcpq(const std::string& hub_args, const std::string& port) {
  const std::string dir = TempDir("tcpq");
  const DirCleanup cleanup(dir);
  FILE* hub_out = popen(
      (kSource + "/scripts/netns/tcp-hub.sh " + hub_args + " --log " + dir + "/hub.log " + port)
          .c_str(),
      "r");
  ASSERT_NE(hub_out, nullptr);
  char buffer[64] = {0};
  const bool got_pid = std::fgets(buffer, sizeof buffer, hub_out) != nullptr;
  pclose(hub_out);
  ASSERT_TRUE(got_pid) << ReadText(dir + "/hub.log");
  const pid_t hub = static_cast<pid_t>(std::atol(buffer));
  ASSERT_GT(hub, 0);
  const std::string url = "tcpq://127.0.0.1:" + port;
  const auto config = SessionConfig(3, 5000, 4);
  const std::string config_path = WriteConfig(dir, config);
  {
    auto with_url = [&](std::vector<std::string> a) {
      for (auto& s : a) {
        if (s == kUdpm) s = url;
      }
      return a;
    };
    Process w1(with_url(WorkerArgs(dir, "w1")), dir + "/w1.log");
    Process w2(with_url(WorkerArgs(dir, "w2")), dir + "/w2.log");
    Process human(with_url(HumanArgs(dir)), dir + "/human.log");
    Process coordinator(
        with_url(CoordinatorArgs(dir, config_path, "coordinator", {"--wait-workers", "2"})),
        dir + "/coordinator.log");
    EXPECT_EQ(coordinator.WaitFor(120.0), 0) << ReadText(dir + "/coordinator.log");
    EXPECT_EQ(w1.Stop(), 0);
    EXPECT_EQ(w2.Stop(), 0);
    EXPECT_EQ(human.WaitFor(10.0), 0);
  }
  kill(hub, SIGTERM);
  const auto result = ReadJson(dir + "/coordinator.json");
  ExpectCompleted(result, 3);
  ExpectSameAsReference(result, config);
  EXPECT_GT(WorkerStarts(result, "w1"), 0);
  EXPECT_GT(WorkerStarts(result, "w2"), 0);
}

TEST(ServiceSession, ASessionOverTcpqThroughTheTcpServiceHub) {
  DEMPREF_REQUIRE_NETNS();
  RunSessionOverTcpq("--java", "7741");
}

TEST(ServiceSession, ASessionOverTcpqThroughDemprefHub) {
  DEMPREF_REQUIRE_NETNS();
  RunSessionOverTcpq("--hub " + kBuild + "/hub/dempref-hub", "7742");
}

// Waits (events, not time) until the person holds the last query, tells the injectors to finish
// (a few more rounds of everything), waits for them to exit and then lets the person answer.
void HoldTheLastAnswerUntilTheyAreDone(const std::string& dir,
                                       const std::vector<Process*>& injectors) {
  ASSERT_TRUE(WaitForText(dir + "/human.log", "query 5 held", 150.0))
      << ReadText(dir + "/human.log") << ReadText(dir + "/coordinator.log");
  WriteText(dir + "/finish", "");
  for (Process* p : injectors) {
    EXPECT_EQ(p->WaitFor(60.0), std::optional<int>(0)) << p->name();
  }
  WriteText(dir + "/release", "");
}

TEST(ServiceSession, GarbageOnEveryChannelIsDroppedCountedAndNothingCrashes) {
  DEMPREF_REQUIRE_NETNS();
  const std::string dir = TempDir("garbage");
  const DirCleanup cleanup(dir);
  const auto config = SessionConfig(5, 5000, 4);
  const std::string config_path = WriteConfig(dir, config);
  Process w1(WorkerArgs(dir, "w1"), dir + "/w1.log");
  Process w2(WorkerArgs(dir, "w2"), dir + "/w2.log");
  // The person holds the last answer until the injector has sent everything a few times more, so
  // the session is still open, whatever the machine's speed, when the garbage reaches every
  // receiver (each hears it before the last answer, on its one socket).
  Process human(HumanArgs(dir, {"--think", "0.1", "--hold", "5", "--release", dir + "/release"}),
                dir + "/human.log");
  Process inject({kInject, "--url", kUdpm, "--rate", "300", "--seed", "5", "--stats",
                  dir + "/inject.json", "--finish-file", dir + "/finish"},
                 dir + "/inject.log");
  Process coordinator(CoordinatorArgs(dir, config_path, "coordinator", {"--wait-workers", "2"}),
                      dir + "/coordinator.log");
  ASSERT_NO_FATAL_FAILURE(HoldTheLastAnswerUntilTheyAreDone(dir, {&inject}));
  ASSERT_EQ(coordinator.WaitFor(150.0), 0) << ReadText(dir + "/coordinator.log");
  EXPECT_EQ(w1.Stop(), 0) << ReadText(dir + "/w1.log");
  EXPECT_EQ(w2.Stop(), 0);
  EXPECT_EQ(human.WaitFor(20.0), 0) << ReadText(dir + "/human.log");
  const auto result = ReadJson(dir + "/coordinator.json");
  ExpectCompleted(result, 5);
  // The garbage changed nothing: the same queries, answers and posterior as in-process.
  ExpectSameAsReference(result, config);
  EXPECT_GT(ReadJson(dir + "/inject.json").at("total").get<int>(), 200);

  const std::string p = "DEMPREF_";
  for (const char* channel : {bus::kAnswerChannel, bus::kCandidateChannel, bus::kWorkRequestChannel,
                              bus::kWorkerHeartbeatChannel, bus::kSampleResendChannel}) {
    EXPECT_GT(BusCount(result, p + channel, "decode_failures"), 0) << "coordinator " << channel;
    EXPECT_GT(BusCount(result, p + channel, "invalid"), 0) << "coordinator " << channel;
  }
  EXPECT_GT(BusDrop(result, p + bus::kCandidateChannel, "other_session"), 0);
  EXPECT_GT(BusDrop(result, p + bus::kCandidateChannel, "stale_request") +
                BusDrop(result, p + bus::kCandidateChannel, "stale_version"),
            0);
  EXPECT_GT(BusDrop(result, p + bus::kAnswerChannel, "other_session"), 0);
  EXPECT_GT(BusDrop(result, p + bus::kAnswerChannel, "unknown_query"), 0);
  EXPECT_GT(BusDrop(result, p + bus::kWorkRequestChannel, "unknown_worker"), 0);
  // The injector holds the key, but its byte-identical replays are caught by the replay windows.
  EXPECT_GT(BusDrop(result, p + bus::kAnswerChannel, "replay"), 0);
  EXPECT_GT(BusDrop(result, p + bus::kCandidateChannel, "replay"), 0);
  EXPECT_EQ(result.at("answers").at("answers_accepted").get<int>(), 5);
  for (const std::string w : {"w1", "w2"}) {
    const auto stats = ReadJson(dir + "/" + w + ".json");
    for (const char* channel : {bus::kQueryRequestChannel, bus::kWorkGrantChannel,
                                bus::kSampleChunkChannel, bus::kSessionStatusChannel}) {
      EXPECT_GT(BusCount(stats, p + channel, "decode_failures"), 0) << w << " " << channel;
      EXPECT_GT(BusCount(stats, p + channel, "invalid"), 0) << w << " " << channel;
    }
    EXPECT_GT(BusDrop(stats, p + bus::kQueryRequestChannel, "other_session"), 0) << w;
    EXPECT_GT(BusDrop(stats, p + bus::kSampleChunkChannel, "other_session"), 0) << w;
  }
  const auto human_stats = ReadJson(dir + "/human.json");
  for (const char* channel :
       {bus::kQueryChannel, bus::kAnswerAckChannel, bus::kSessionStatusChannel}) {
    EXPECT_GT(BusCount(human_stats, p + channel, "decode_failures"), 0) << "human " << channel;
    EXPECT_GT(BusCount(human_stats, p + channel, "invalid"), 0) << "human " << channel;
  }
  EXPECT_GT(BusDrop(human_stats, p + bus::kQueryChannel, "other_session"), 0);
}

// Forgeries of the live session on every channel (the next request, the open query's answer, a
// "done" status, a better candidate, ...), from a process with the wrong key and one without a
// key, plus byte-identical replays of real messages: not one reaches a handler (each channel's
// authenticated senders are exactly the real ones), each is counted by reason, and the session
// gives the in-process result. A worker with the wrong key is never used.
TEST(ServiceSession, ForgeriesAndReplaysOnEveryChannelAreRefusedAndTheResultIsUnchanged) {
  DEMPREF_REQUIRE_NETNS();
  const std::string dir = TempDir("forge");
  const DirCleanup cleanup(dir);
  const auto config = SessionConfig(5, 5000, 4);
  const std::string config_path = WriteConfig(dir, config);
  const std::string wrong_key = dir + "/wrong.key";
  bus::AuthKey::WriteNewFile(wrong_key);
  // The intruder worker's own wrong key (with the forger's it would believe the forger).
  const std::string intruder_key = dir + "/intruder.key";
  bus::AuthKey::WriteNewFile(intruder_key);
  Process w1(WorkerArgs(dir, "w1"), dir + "/w1.log");
  Process w2(WorkerArgs(dir, "w2"), dir + "/w2.log");
  Process intruder(WorkerArgs(dir, "intruder", {"--key-file", intruder_key}),
                   dir + "/intruder.log");
  // A person who thinks a while (forged answers to the open query come first) and holds the last
  // answer until both forgers are done.
  Process human(HumanArgs(dir, {"--think", "0.3", "--hold", "5", "--release", dir + "/release"}),
                dir + "/human.log");
  const std::vector<std::string> forge = {kInject,  "--forge", "--url",         kUdpm,
                                          "--rate", "200",     "--finish-file", dir + "/finish"};
  auto with = [&](std::vector<std::string> extra) {
    std::vector<std::string> args = forge;
    args.insert(args.end(), extra.begin(), extra.end());
    return args;
  };
  Process wrong(with({"--key-file", wrong_key, "--seed", "5", "--stats", dir + "/wrong.json"}),
                dir + "/wrong.log");
  Process unkeyed(with({"--insecure", "--seed", "6", "--stats", dir + "/unkeyed.json"}),
                  dir + "/unkeyed.log");
  Process coordinator(CoordinatorArgs(dir, config_path, "coordinator", {"--wait-workers", "2"}),
                      dir + "/coordinator.log");
  ASSERT_NO_FATAL_FAILURE(HoldTheLastAnswerUntilTheyAreDone(dir, {&wrong, &unkeyed}));
  ASSERT_EQ(coordinator.WaitFor(150.0), 0) << ReadText(dir + "/coordinator.log");
  EXPECT_EQ(w1.Stop(), 0) << ReadText(dir + "/w1.log");
  EXPECT_EQ(w2.Stop(), 0) << ReadText(dir + "/w2.log");
  EXPECT_EQ(intruder.Stop(), 0) << ReadText(dir + "/intruder.log");
  EXPECT_EQ(human.WaitFor(20.0), 0) << ReadText(dir + "/human.log");
  const auto result = ReadJson(dir + "/coordinator.json");
  ExpectCompleted(result, 5);
  ExpectSameAsReference(result, config);
  EXPECT_EQ(result.at("answers").at("answers_accepted").get<int>(), 5);
  EXPECT_EQ(WorkerStarts(result, "intruder"), 0) << result.at("generator").dump();

  const std::string p = "DEMPREF_";
  for (const std::string forger : {"wrong", "unkeyed"}) {
    const auto sent = ReadJson(dir + "/" + forger + ".json").at("sent");
    for (const char* channel :
         {bus::kWorkerHeartbeatChannel, bus::kSampleChunkChannel, bus::kSampleResendChannel,
          bus::kQueryRequestChannel, bus::kWorkRequestChannel, bus::kWorkGrantChannel,
          bus::kCandidateChannel, bus::kQueryChannel, bus::kAnswerChannel, bus::kAnswerAckChannel,
          bus::kSessionStatusChannel, bus::kSpeculativeSampleChunkChannel,
          bus::kSpeculativeSampleResendChannel}) {
      EXPECT_GT(sent.value(channel, nlohmann::json::object()).value("forged", 0), 0)
          << forger << " " << channel;
    }
  }
  // Per receiver: the channels it listens to and how many real senders each has.
  auto expect_refused = [&](const nlohmann::json& stats, const std::string& who,
                            const std::map<std::string, int>& senders) {
    for (const auto& [channel, count] : senders) {
      EXPECT_GT(BusDrop(stats, p + channel, "bad_mac"), 0) << who << " " << channel;
      EXPECT_GT(BusDrop(stats, p + channel, "unsigned"), 0) << who << " " << channel;
      EXPECT_GT(BusDrop(stats, p + channel, "replay"), 0) << who << " " << channel;
      EXPECT_EQ(BusCount(stats, p + channel, "authenticated_senders"), count)
          << who << " " << channel;
    }
  };
  expect_refused(result, "coordinator",
                 {{bus::kAnswerChannel, 1},
                  {bus::kCandidateChannel, 2},
                  {bus::kWorkRequestChannel, 2},
                  {bus::kWorkerHeartbeatChannel, 2}});
  for (const std::string w : {"w1", "w2"}) {
    expect_refused(ReadJson(dir + "/" + w + ".json"), w,
                   {{bus::kQueryRequestChannel, 1},
                    {bus::kWorkGrantChannel, 1},
                    {bus::kSampleChunkChannel, 1},
                    {bus::kSpeculativeSampleChunkChannel, 1},
                    {bus::kSessionStatusChannel, 1}});
  }
  expect_refused(
      ReadJson(dir + "/human.json"), "human",
      {{bus::kQueryChannel, 1}, {bus::kAnswerAckChannel, 1}, {bus::kSessionStatusChannel, 1}});
  // The intruder heard the session but believed none of it.
  const auto intruder_stats = ReadJson(dir + "/intruder.json");
  EXPECT_GT(BusDrop(intruder_stats, p + bus::kQueryRequestChannel, "bad_mac"), 0);
  EXPECT_EQ(BusCount(intruder_stats, p + bus::kQueryRequestChannel, "handled"), 0);
  EXPECT_EQ(intruder_stats.at("starts_done").get<int>(), 0);
}

// Decodes one logged message as the type its channel carries and validates it.
bool ValidOnChannel(const std::string& channel, const lcm::LogEvent& e, int64_t* session) {
  auto check = [&](auto msg) {
    if (msg.decode(e.data, 0, e.datalen) != e.datalen) return false;
    std::string why;
    if (!bus::IsValid(msg, &why)) return false;
    *session = msg.session_id;
    return true;
  };
  using namespace dempref_lcm;
  if (channel == bus::kWorkerHeartbeatChannel) return check(worker_heartbeat_t{});
  if (channel == bus::kSampleChunkChannel) return check(sample_chunk_t{});
  if (channel == bus::kSampleResendChannel) return check(sample_resend_t{});
  if (channel == bus::kQueryRequestChannel) return check(query_request_t{});
  if (channel == bus::kWorkRequestChannel) return check(work_request_t{});
  if (channel == bus::kWorkGrantChannel) return check(work_grant_t{});
  if (channel == bus::kCandidateChannel) return check(candidate_t{});
  if (channel == bus::kQueryChannel) return check(query_t{});
  if (channel == bus::kAnswerChannel) return check(answer_t{});
  if (channel == bus::kAnswerAckChannel) return check(answer_ack_t{});
  if (channel == bus::kSessionStatusChannel) return check(session_status_t{});
  if (channel == bus::kSpeculativeSampleChunkChannel) return check(sample_chunk_t{});
  if (channel == bus::kSpeculativeSampleResendChannel) return check(sample_resend_t{});
  return false;
}

TEST(ServiceSession, LauncherRecordsEveryChannelOfTheSessionWithLcmLogger) {
  DEMPREF_REQUIRE_NETNS();
  const std::string dir = TempDir("record");
  const DirCleanup cleanup(dir);
  const auto config = SessionConfig(3, 5000, 4);
  const std::string config_path = WriteConfig(dir, config);
  const std::string log = dir + "/session.lcm";
  // Chunk loss makes the workers ask for resends, so SAMPLE_RESEND carries traffic too.
  Process launcher(
      {kSource + "/scripts/launch.sh", "--build", kBuild, "--workers", "2", "--out", dir, "--log",
       log, "--worker-args", "--chunk-loss 0.3 --seed 4", "--", "-c", config_path},
      dir + "/launch.log");
  ASSERT_EQ(launcher.WaitFor(150.0), 0)
      << ReadText(dir + "/launch.log") << ReadText(dir + "/coordinator.log");
  const auto result = ReadJson(dir + "/coordinator.json");
  ExpectCompleted(result, 3);
  const int64_t session = result.at("session_id").get<int64_t>();

  lcm::LogFile file(log, "r");
  ASSERT_TRUE(file.good()) << log;
  // The launcher used the test's key (DEMPREF_KEY_FILE): every logged message carries its MAC.
  const auto key = std::make_shared<const bus::AuthKey>(bus::AuthKey::ReadFile(TestKeyFile()));
  const bus::MessageAuthenticator auth(*key);
  std::map<std::string, int> valid, total, authentic;
  std::set<int64_t> sessions;
  for (const lcm::LogEvent* e = file.readNextEvent(); e != nullptr; e = file.readNextEvent()) {
    if (e->channel == "LCM_SELF_TEST") continue;  // LCM's own udpm start-up probe
    ASSERT_EQ(e->channel.rfind("DEMPREF_", 0), 0U) << e->channel;
    const std::string name = e->channel.substr(8);
    ++total[name];
    if (auth.Verify(e->channel, static_cast<const uint8_t*>(e->data), e->datalen) ==
        bus::AuthVerdict::kAuthentic)
      ++authentic[name];
    int64_t s = 0;
    if (ValidOnChannel(name, *e, &s)) {
      ++valid[name];
      if (s != 0) sessions.insert(s);
    }
  }
  for (const char* channel :
       {bus::kWorkerHeartbeatChannel, bus::kSampleChunkChannel, bus::kSampleResendChannel,
        bus::kQueryRequestChannel, bus::kWorkRequestChannel, bus::kWorkGrantChannel,
        bus::kCandidateChannel, bus::kQueryChannel, bus::kAnswerChannel, bus::kAnswerAckChannel,
        bus::kSessionStatusChannel}) {
    EXPECT_GT(valid[channel], 0) << channel << " (" << total[channel] << " events in the log)";
    EXPECT_EQ(valid[channel], total[channel]) << channel;
    EXPECT_EQ(authentic[channel], total[channel]) << channel;
  }
  // The speculative sets' channels carry traffic only when a speculation got that far.
  for (const char* channel :
       {bus::kSpeculativeSampleChunkChannel, bus::kSpeculativeSampleResendChannel}) {
    EXPECT_EQ(valid[channel], total[channel]) << channel;
    EXPECT_EQ(authentic[channel], total[channel]) << channel;
  }
  EXPECT_EQ(sessions, std::set<int64_t>{session});
  EXPECT_EQ(valid[bus::kAnswerChannel],
            valid[bus::kAnswerAckChannel]);  // every answer acknowledged

  // The documented replay: lcm-logplayer publishes the log again; a subscriber sees the session.
  if (kLogPlayer.empty())
    GTEST_SKIP() << "lcm-logplayer not found (liblcm-bin): replay not checked";
  bus::BusOptions options;
  options.url = kUdpm;
  options.key = key;  // a replayed log verifies: its messages are new to this listener
  bus::Bus listener(options);
  std::set<int64_t> queries_seen;
  int answers_seen = 0;
  listener.Subscribe<dempref_lcm::query_t>(
      [&](const dempref_lcm::query_t& q) { queries_seen.insert(q.query_id); });
  listener.Subscribe<dempref_lcm::answer_t>([&](const dempref_lcm::answer_t&) { ++answers_seen; });
  Process player({kLogPlayer, "--speed=4", "--lcm-url=" + kUdpm, log}, dir + "/player.log");
  const double end = Now() + 60.0;
  while (player.Running() && Now() < end) listener.HandleFor(50);
  listener.HandleFor(200);
  EXPECT_EQ(player.WaitFor(1.0), 0) << ReadText(dir + "/player.log");
  EXPECT_EQ(queries_seen, (std::set<int64_t>{1, 2, 3}));
  EXPECT_EQ(answers_seen, valid[bus::kAnswerChannel]);
}

TEST(ServiceSession, TheTerminalInterfaceValidatesWhatThePersonTypes) {
  DEMPREF_REQUIRE_NETNS();
  const std::string dir = TempDir("terminal");
  const DirCleanup cleanup(dir);
  const auto config = SessionConfig(3, 5000, 4);
  const std::string config_path = WriteConfig(dir, config);
  // Four invalid lines among the three real answers (1-based, best first).
  WriteText(dir + "/input.txt", "abc\n1 1 2\n9 2 1\n1 2 3\n3\n2,1,3\n3 2 1\n");
  Process worker(WorkerArgs(dir, "w1"), dir + "/w1.log");
  Process terminal({kTerminal, "--url", kUdpm, "--stats", dir + "/terminal.json"},
                   dir + "/terminal.log", dir + "/input.txt", dir + "/terminal.out");
  Process coordinator(CoordinatorArgs(dir, config_path, "coordinator", {"--wait-workers", "1"}),
                      dir + "/coordinator.log");
  ASSERT_EQ(coordinator.WaitFor(120.0), 0) << ReadText(dir + "/coordinator.log");
  EXPECT_EQ(terminal.WaitFor(20.0), 0) << ReadText(dir + "/terminal.log");
  EXPECT_EQ(worker.Stop(), 0);
  const auto result = ReadJson(dir + "/coordinator.json");
  EXPECT_TRUE(result.at("completed").get<bool>());
  const auto& records = result.at("records");
  ASSERT_EQ(records.size(), 4U);
  EXPECT_EQ(records[1].at("answer"), nlohmann::json({0, 1, 2}));
  EXPECT_EQ(records[2].at("answer"), nlohmann::json({1, 0, 2}));
  EXPECT_EQ(records[3].at("answer"), nlohmann::json({2, 1, 0}));
  const auto stats = ReadJson(dir + "/terminal.json");
  EXPECT_EQ(stats.at("invalid_inputs").get<int>(), 4);
  EXPECT_EQ(stats.at("answers_acknowledged").get<int>(), 3);
  const std::string shown = ReadText(dir + "/terminal.out");
  EXPECT_NE(shown.find("Not a valid answer: option 1 is named twice"), std::string::npos) << shown;
  EXPECT_NE(shown.find("collision"), std::string::npos);  // the features table names the features
  EXPECT_NE(shown.find("  +----"), std::string::npos);    // the sketch's frame
  EXPECT_NE(shown.find("The session is finished"), std::string::npos);
}

TEST(ServiceSession, ARestartedCoordinatorIsANewSessionAndRefusesTheOldOnesAnswers) {
  DEMPREF_REQUIRE_NETNS();
  const std::string dir = TempDir("restart");
  const DirCleanup cleanup(dir);
  const std::string first = WriteConfig(dir, SessionConfig(3, 5000, 4));
  // Kill the first run while the person is thinking about its second query: the moment that
  // query is on the bus (the person thinks 3 s before answering; no guess of how long it takes).
  bus::BusOptions listen;
  listen.url = kUdpm;
  bus::Bus bus(listen);
  bool second_query_sent = false;
  bus.Subscribe<dempref_lcm::query_t>(
      [&](const dempref_lcm::query_t& q) { second_query_sent |= q.query_id == 1; });
  Process worker(WorkerArgs(dir, "w1"), dir + "/w1.log");
  Process human(HumanArgs(dir, {"--think", "3.0"}), dir + "/human.log");
  auto a = std::make_unique<Process>(CoordinatorArgs(dir, first, "a", {"--wait-workers", "1"}),
                                     dir + "/a.log");
  for (const double end = Now() + 90.0; !second_query_sent && Now() < end;) bus.HandleOnce(100);
  ASSERT_TRUE(second_query_sent) << ReadText(dir + "/a.log");
  a->Signal(SIGKILL);
  a->WaitFor(5.0);
  const auto config = SessionConfig(2, 5000, 4, 40, 8);
  const std::string second = dir + "/second.json";
  WriteText(second, config.dump());
  Process b(CoordinatorArgs(dir, second, "b"), dir + "/b.log");
  ASSERT_EQ(b.WaitFor(120.0), 0) << ReadText(dir + "/b.log");
  const auto result = ReadJson(dir + "/b.json");
  ExpectCompleted(result, 2);
  ExpectSameAsReference(result, config);
  // The person's answer to the dead run's query kept coming; the new run never used it.
  EXPECT_GE(result.at("answers").at("answers_other_session").get<int>(), 1)
      << result.at("answers").dump();
  EXPECT_EQ(result.at("answers").at("answers_accepted").get<int>(), 2);
  EXPECT_EQ(human.WaitFor(20.0), 0);
  EXPECT_EQ(worker.Stop(), 0);
  EXPECT_GE(ReadJson(dir + "/w1.json").at("sessions_adopted").get<int>(), 2);
}

TEST(ServiceSession, WithoutWorkersTheCoordinatorOptimisesInProcessAndSaysSo) {
  DEMPREF_REQUIRE_NETNS();
  const std::string dir = TempDir("noworker");
  const DirCleanup cleanup(dir);
  const auto config = SessionConfig(2, 5000, 4);
  const std::string config_path = WriteConfig(dir, config);
  Process human(HumanArgs(dir), dir + "/human.log");
  Process coordinator(CoordinatorArgs(dir, config_path, "coordinator"), dir + "/coordinator.log");
  ASSERT_EQ(coordinator.WaitFor(120.0), 0) << ReadText(dir + "/coordinator.log");
  EXPECT_EQ(human.WaitFor(20.0), 0);
  const auto result = ReadJson(dir + "/coordinator.json");
  ExpectCompleted(result, 2);
  ExpectSameAsReference(result, config);
  EXPECT_EQ(result.at("generator").at("queries_all_in_process").get<int>(), 2);
  EXPECT_NE(ReadText(dir + "/coordinator.log").find("no worker: optimising in-process"),
            std::string::npos);
}

}  // namespace
}  // namespace dempref::testing

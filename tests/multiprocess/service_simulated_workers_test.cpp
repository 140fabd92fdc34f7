// SIMULATED workers (dempref-worker --simulate-start-seconds, docs/scaling.md) in a real session:
// a coordinator and three simulated workers over udpm in a private namespace complete every query
// with every start done by the workers, the coordinator's result carries its CPU time by activity
// and its bus traffic per query, and a worker given a bad start-times file refuses to start.

#include "bus/messages.hpp"
#include "service_fixture.hpp"

namespace dempref::testing {
namespace {

TEST(SimulatedWorkers, ASessionOnThreeSimulatedWorkersCompletesEveryQuery) {
  DEMPREF_REQUIRE_NETNS();
  const std::string dir = TempDir("simulated");
  const DirCleanup cleanup(dir);
  const int queries = 3, starts = 9;
  const std::string config_path = WriteConfig(dir, SessionConfig(queries, 5000, starts));
  std::vector<std::unique_ptr<Process>> workers;
  for (const char* id : {"w1", "w2", "w3"}) {
    workers.push_back(std::make_unique<Process>(
        std::vector<std::string>{kWorker, "--id", id, "--threads", "1", "--url", kUdpm,
                                 "--simulate-start-seconds", "driver", "--seed",
                                 std::string(id).substr(1), "--stats", dir + "/" + id + ".json"},
        dir + "/" + id + ".log"));
  }
  Process coordinator({kCoordinator, "-c", config_path, "--url", kUdpm, "--wait-workers", "3",
                       "--interface", "simulated", "--result", dir + "/coordinator.json"},
                      dir + "/coordinator.log");
  ASSERT_EQ(coordinator.WaitFor(150.0), 0) << ReadText(dir + "/coordinator.log");
  for (auto& w : workers) EXPECT_EQ(w->Stop(), 0);
  const auto result = ReadJson(dir + "/coordinator.json");
  ExpectCompleted(result, queries);
  const auto& generator = result.at("generator");
  // Full channel names: the services' default prefix.
  auto channel = [](const char* name) { return std::string("DEMPREF_") + name; };
  const std::string candidates = channel(bus::kCandidateChannel);
  for (const auto& q : generator.at("per_query")) {
    EXPECT_EQ(q.at("starts_done").get<int>(), starts) << q.dump();
    EXPECT_EQ(q.at("starts_in_process").get<int>(), 0) << q.dump();
    // Every candidate was scored on the full set and the best simulated, on thread CPU clocks.
    const auto& cpu = q.at("cpu_seconds");
    EXPECT_GT(cpu.at("scoring").get<double>(), 0.0) << cpu.dump();
    EXPECT_GT(cpu.at("rollouts").get<double>(), 0.0) << cpu.dump();
    EXPECT_GT(cpu.at("grants").get<double>(), 0.0) << cpu.dump();
    EXPECT_GT(cpu.at("sample_sets").get<double>(), 0.0) << cpu.dump();
    EXPECT_LE(cpu.at("total").get<double>(), q.at("process_cpu_seconds").get<double>() + 1e-3);
    // At least one candidate per start came in; grants and the request went out.
    const auto& channels = q.at("traffic").at("channels");
    EXPECT_GE(channels.at(candidates).at("received").get<int>(), starts) << channels.dump();
    EXPECT_GT(channels.at(candidates).at("received_bytes").get<int>(), 0);
    EXPECT_GE(channels.at(channel(bus::kWorkGrantChannel)).at("sent").get<int>(), 3)
        << channels.dump();
    EXPECT_GE(channels.at(channel(bus::kQueryRequestChannel)).at("sent").get<int>(), 1);
    EXPECT_GT(q.at("start_seconds").get<double>(), 0.0);
  }
  EXPECT_GT(generator.at("cpu_seconds").at("total").get<double>(), 0.0);
  int64_t simulated = 0;
  for (const char* id : {"w1", "w2", "w3"}) {
    const auto stats = ReadJson(dir + "/" + std::string(id) + ".json");
    const auto& simulation = stats.at("simulation");
    EXPECT_TRUE(simulation.at("SIMULATION").get<bool>());
    // One real start per worker that got any, in the whole session.
    EXPECT_LE(simulation.at("real_starts").get<int>(), 1) << id;
    simulated += simulation.at("simulated_starts").get<int64_t>();
    EXPECT_NE(ReadText(dir + "/" + std::string(id) + ".log").find("SIMULATION"), std::string::npos);
  }
  EXPECT_GE(simulated, queries * starts - 3);
}

TEST(SimulatedWorkers, AWorkerWithABadStartTimesFileRefusesToStartAndSaysWhy) {
  const std::string dir = TempDir("simulated-bad");
  const DirCleanup cleanup(dir);
  WriteText(dir + "/times.json",
            R"({"format": "dempref-start-times-1", "measured": {}, "domains": {"driver":
                {"clock": "thread_cpu", "seconds": [0.1, "slow"]}}})");
  Process worker(
      {kWorker, "--url", "memq://", "--simulate-start-seconds", dir + "/times.json:driver"},
      dir + "/w.log");
  const auto status = worker.WaitFor(30.0);
  ASSERT_TRUE(status.has_value());
  EXPECT_NE(*status, 0);
  const std::string log = ReadText(dir + "/w.log");
  EXPECT_NE(log.find(dir + "/times.json: domains.driver.seconds[1] must be a number"),
            std::string::npos)
      << log;
}

}  // namespace
}  // namespace dempref::testing

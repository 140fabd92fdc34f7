// A session across three simulated hosts (scripts/netns/three-hosts.sh: three network namespaces
// joined by veth links and a bridge): the coordinator and the simulated person on host 1, a worker
// on each of hosts 2 and 3, over udpm with ttl=1, as on a LAN. The test program re-executes itself
// under three-hosts.sh and starts each process on its host through $DEMPREF_ON_HOST.

#include <cstdlib>

#include "service_fixture.hpp"

namespace dempref::testing {
namespace {

const std::string kLanUrl = "udpm://239.255.76.67:7667?ttl=1&recv_buf_size=4194304";

std::vector<std::string> OnHost(int host, std::vector<std::string> argv) {
  const char* on_host = std::getenv("DEMPREF_ON_HOST");
  std::vector<std::string> a = {on_host ? on_host : "", std::to_string(host)};
  a.insert(a.end(), argv.begin(), argv.end());
  return a;
}

TEST(ServiceThreeHosts, ASessionAcrossThreeHostsOnABridge) {
  if (std::getenv("DEMPREF_ON_HOST") == nullptr) {
    GTEST_SKIP() << "not inside scripts/netns/three-hosts.sh (ip netns needs root)";
  }
  const std::string dir = TempDir("three-hosts");
  const DirCleanup cleanup(dir);
  const auto config = SessionConfig(3, 5000, 4);
  const std::string config_path = WriteConfig(dir, config);
  Process w2(OnHost(2, {kWorker, "--id", "w-host2", "--host", "host2", "--threads", "1", "--url",
                        kLanUrl, "--stats", dir + "/w2.json"}),
             dir + "/w2.log");
  Process w3(OnHost(3, {kWorker, "--id", "w-host3", "--host", "host3", "--threads", "1", "--url",
                        kLanUrl, "--stats", dir + "/w3.json"}),
             dir + "/w3.log");
  Process human(OnHost(1, {kHuman, "--url", kLanUrl, "--stats", dir + "/human.json"}),
                dir + "/human.log");
  Process coordinator(OnHost(1, {kCoordinator, "-c", config_path, "--url", kLanUrl,
                                 "--wait-workers", "2", "--result", dir + "/coordinator.json"}),
                      dir + "/coordinator.log");
  ASSERT_EQ(coordinator.WaitFor(120.0), 0) << ReadText(dir + "/coordinator.log");
  EXPECT_EQ(human.WaitFor(20.0), 0);
  EXPECT_EQ(w2.Stop(), 0);
  EXPECT_EQ(w3.Stop(), 0);
  const auto result = ReadJson(dir + "/coordinator.json");
  ExpectCompleted(result, 3);
  ExpectSameAsReference(result, config);
  const auto& generator = result.at("generator");
  EXPECT_GT(generator.at("starts_by_worker").value("w-host2", 0), 0) << generator.dump();
  EXPECT_GT(generator.at("starts_by_worker").value("w-host3", 0), 0);
  EXPECT_EQ(generator.at("workers").at("w-host2").at("host"), "host2");
  EXPECT_EQ(generator.at("workers").at("w-host3").at("host"), "host3");
  for (const auto& q : generator.at("per_query"))
    EXPECT_EQ(q.at("starts_in_process").get<int>(), 0);
}

}  // namespace
}  // namespace dempref::testing

int main(int argc, char** argv) {
  // ip netns add mounts under /run/netns: real root only; elsewhere the test skips itself.
  if (geteuid() == 0) {
    dempref::testing::ReexecInNamespace(argc, argv,
                                        dempref::testing::kSource + "/scripts/netns/three-hosts.sh",
                                        "DEMPREF_SERVICE_TEST_REEXECED");
  }
  ::testing::InitGoogleTest(&argc, argv);
  return RUN_ALL_TESTS();
}

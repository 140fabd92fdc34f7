// Bus over udpm (multicast) between separate LCM instances. The test re-executes itself under
// scripts/netns/private-net.sh, so the multicast traffic exists only in its own network namespace;
// where namespaces cannot be made the tests are skipped.

#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "../netns_reexec.hpp"
#include "bus/bus.hpp"
#include "bus/net_policy.hpp"
#include "bus/sample_set.hpp"
#include "valid_messages.hpp"

namespace dempref::bus {
namespace {

using testing::kSession;

constexpr char kUrl[] = "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304";

BusOptions Udpm(std::string prefix = "DEMPREF") {
  BusOptions options;
  options.url = kUrl;
  options.channel_prefix = std::move(prefix);
  return options;
}

Eigen::MatrixXd RandomSamples(int rows, int cols, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::MatrixXd m(rows, cols);
  for (int i = 0; i < m.size(); ++i) m.data()[i] = n(rng);
  return m;
}

#define REQUIRE_PRIVATE_NETNS()                                      \
  if (!InPrivateNetns())                                             \
  GTEST_SKIP() << "not inside a private network namespace (unshare " \
                  "unavailable?): udpm is not allowed here"

TEST(BusUdpm, A16MegabyteMessageCrossesBetweenInstances) {
  REQUIRE_PRIVATE_NETNS();
  Bus a(Udpm());
  Bus b(Udpm());
  const std::vector<double> values = RowMajorValues(RandomSamples(50000, 4, 1));
  // One 1.6 MB chunk: LCM fragments it into ~25 datagrams.
  const auto big = MakeSampleChunks(kSession, 0, 50000, 4, values, 200000);
  ASSERT_EQ(big.size(), 1U);
  int got = 0;
  b.Subscribe<dempref_lcm::sample_chunk_t>("BIG", [&](const dempref_lcm::sample_chunk_t& c) {
    EXPECT_EQ(c.values, values);
    ++got;
  });
  for (int attempt = 0; attempt < 20 && got == 0; ++attempt) {
    a.Publish("BIG", big[0]);
    b.HandleFor(250);
  }
  EXPECT_GE(got, 1);
  EXPECT_EQ(b.Counters("BIG").invalid, 0);
  EXPECT_EQ(b.Counters("BIG").decode_failures, 0);
}

TEST(BusUdpm, SampleSetTransferWithResends) {
  REQUIRE_PRIVATE_NETNS();
  Bus coordinator(Udpm());
  Bus worker(Udpm());
  SampleSetSenderOptions options;
  options.min_resend_interval_ms = 0;
  SampleSetSender sender(&coordinator, kSession, options);
  SampleSetReceiver receiver(&worker);
  const Eigen::MatrixXd samples = RandomSamples(50000, 4, 2);
  sender.SetSamples(3, samples);
  // The worker learns of version 3 the way it would from a query_request_t, before any chunk.
  receiver.Expect(kSession, 3);
  for (int round = 0; round < 100 && !receiver.complete(); ++round) {
    worker.HandleFor(20);
    if (!receiver.complete()) receiver.RequestMissing("udpm-worker");
    coordinator.HandleFor(20);
  }
  ASSERT_TRUE(receiver.complete());
  const Eigen::MatrixXd& got = receiver.complete_set()->samples;
  ASSERT_EQ(got.rows(), samples.rows());
  EXPECT_EQ(std::memcmp(got.data(), samples.data(), sizeof(double) * samples.size()), 0);
  EXPECT_GT(sender.stats().resend_requests, 0);
}

TEST(BusUdpm, ChannelPrefixesSeparateSessionsOnOneBus) {
  REQUIRE_PRIVATE_NETNS();
  Bus session1(Udpm("S1"));
  Bus session2(Udpm("S2"));
  Bus monitor1(Udpm("S1"));
  int in_session2 = 0;
  int in_monitor1 = 0;
  session2.Subscribe<dempref_lcm::query_t>([&](const dempref_lcm::query_t&) { ++in_session2; });
  monitor1.Subscribe<dempref_lcm::query_t>([&](const dempref_lcm::query_t&) { ++in_monitor1; });
  for (int attempt = 0; attempt < 20 && in_monitor1 == 0; ++attempt) {
    session1.Publish(testing::ValidQuery());
    monitor1.HandleFor(100);
  }
  session2.HandleFor(100);
  EXPECT_GE(in_monitor1, 1);
  EXPECT_EQ(in_session2, 0);
}

TEST(BusUdpm, GarbageFromTheNetworkIsCounted) {
  REQUIRE_PRIVATE_NETNS();
  Bus sender(Udpm());
  Bus receiver(Udpm());
  int delivered = 0;
  receiver.Subscribe<dempref_lcm::answer_t>([&](const dempref_lcm::answer_t&) { ++delivered; });
  const char junk[] = "definitely not an answer_t";
  for (int attempt = 0; attempt < 20 && receiver.Counters(kAnswerChannel).decode_failures == 0;
       ++attempt) {
    sender.PublishRaw(kAnswerChannel, junk, sizeof junk);
    receiver.HandleFor(100);
  }
  EXPECT_GE(receiver.Counters(kAnswerChannel).decode_failures, 1);
  EXPECT_EQ(delivered, 0);
}

}  // namespace
}  // namespace dempref::bus

int main(int argc, char** argv) {
  // Re-run inside a fresh namespace unless already there; outside one the tests skip themselves.
  dempref::testing::ReexecInNamespace(
      argc, argv, std::string(DEMPREF_SOURCE_DIR) + "/scripts/netns/private-net.sh",
      "DEMPREF_UDPM_TEST_REEXECED");
  ::testing::InitGoogleTest(&argc, argv);
  return RUN_ALL_TESTS();
}

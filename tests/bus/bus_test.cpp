// Bus over memq:// (in-process): typed publish/subscribe, channel naming, length fixing, and the
// failure paths (garbage, invalid messages, handler exceptions) that must be counted, not crash.

#include "bus/bus.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "bus/net_policy.hpp"
#include "valid_messages.hpp"

namespace dempref::bus {
namespace {

using namespace dempref::bus::testing;

BusOptions Memq(std::string prefix = "DEMPREF") {
  BusOptions options;
  options.url = "memq://";
  options.channel_prefix = std::move(prefix);
  return options;
}

template <class T>
std::vector<uint8_t> EncodeAsIs(const T& msg) {
  std::vector<uint8_t> bytes(static_cast<std::size_t>(msg.getEncodedSize()));
  EXPECT_EQ(msg.encode(bytes.data(), 0, static_cast<int>(bytes.size())),
            static_cast<int>(bytes.size()));
  return bytes;
}

TEST(Bus, ChannelNamesArePrefixUnderscoreName) {
  Bus bus(Memq("SESSION_A"));
  EXPECT_EQ(bus.Channel("QUERY_REQUEST"), "SESSION_A_QUERY_REQUEST");
  Bus bare(Memq(""));
  EXPECT_EQ(bare.Channel("QUERY"), "QUERY");
  EXPECT_THROW(bus.Channel(""), std::invalid_argument);
  EXPECT_THROW(bus.Channel("QUERY.*"), std::invalid_argument);
  EXPECT_THROW(bus.Channel("A-B"), std::invalid_argument);
  EXPECT_THROW(Bus(Memq("BAD PREFIX")), std::invalid_argument);
}

TEST(Bus, TypedRoundTripOnDefaultAndNamedChannels) {
  Bus bus(Memq());
  std::vector<dempref_lcm::query_request_t> got;
  std::vector<std::string> channels;
  bus.Subscribe<dempref_lcm::query_request_t>(
      [&](const dempref_lcm::query_request_t& m, const MessageInfo& info) {
        got.push_back(m);
        channels.push_back(info.channel);
        EXPECT_GT(info.size_bytes, 0);
      });
  int answers = 0;
  bus.Subscribe<dempref_lcm::answer_t>("MY_ANSWERS", [&](const dempref_lcm::answer_t& m) {
    EXPECT_EQ(m.answer_indices, (std::vector<int32_t>{2, 0, 1}));
    ++answers;
  });
  bus.Publish(ValidQueryRequest());
  bus.Publish("MY_ANSWERS", ValidAnswer());
  EXPECT_EQ(bus.HandleFor(0), 2);
  ASSERT_EQ(got.size(), 1U);
  EXPECT_EQ(got[0].fixed_features, ValidQueryRequest().fixed_features);
  EXPECT_EQ(got[0].domain_options_json, ValidQueryRequest().domain_options_json);
  EXPECT_EQ(channels[0], "DEMPREF_QUERY_REQUEST");
  EXPECT_EQ(answers, 1);
  EXPECT_EQ(bus.Counters(kQueryRequestChannel).published, 1);
  EXPECT_EQ(bus.Counters(kQueryRequestChannel).handled, 1);
}

TEST(Bus, PublishSetsLengthFieldsFromTheVectors) {
  Bus bus(Memq());
  std::vector<dempref_lcm::candidate_t> got;
  bus.Subscribe<dempref_lcm::candidate_t>(
      [&](const dempref_lcm::candidate_t& m) { got.push_back(m); });
  auto too_small = ValidCandidate();
  too_small.x_dim = 0;               // would drop x
  too_small.num_feature_values = 1;  // would cut features
  bus.Publish(too_small);
  auto too_large = ValidCandidate();
  too_large.x_dim = 100000;  // would read far past x
  bus.Publish(too_large);
  bus.HandleFor(0);
  ASSERT_EQ(got.size(), 2U);
  for (const auto& m : got) {
    EXPECT_EQ(m.x, ValidCandidate().x);
    EXPECT_EQ(m.x_dim, 3);
    EXPECT_EQ(m.features, ValidCandidate().features);
  }
}

TEST(Bus, PublishRefusesInvalidMessagesNamingTheField) {
  Bus bus(Memq());
  auto m = ValidCandidate();
  m.features[2] = std::numeric_limits<double>::quiet_NaN();
  try {
    bus.Publish(m);
    FAIL() << "published a NaN";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("candidate_t.features"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("DEMPREF_CANDIDATE"), std::string::npos) << e.what();
  }
  EXPECT_EQ(bus.Counters(kCandidateChannel).published, 0);
}

TEST(Bus, GarbageIsCountedNeverDelivered) {
  Bus bus(Memq());
  int delivered = 0;
  bus.Subscribe<dempref_lcm::query_request_t>(
      [&](const dempref_lcm::query_request_t&) { ++delivered; });
  std::mt19937 rng(3);
  int sent = 0;
  // Random bytes of many lengths, including empty.
  for (int n : {0, 1, 7, 8, 9, 64, 1000, 70000}) {
    std::vector<uint8_t> junk(static_cast<std::size_t>(n));
    for (auto& b : junk) b = static_cast<uint8_t>(rng());
    bus.PublishRaw(kQueryRequestChannel, junk.data(), n);
    ++sent;
  }
  // Another type on this channel (wrong fingerprint).
  const auto other = EncodeAsIs(ValidAnswer());
  bus.PublishRaw(kQueryRequestChannel, other.data(), static_cast<int>(other.size()));
  ++sent;
  // The right type, truncated, then with trailing bytes.
  auto right = ValidQueryRequest();
  auto bytes = EncodeAsIs(right);
  bus.PublishRaw(kQueryRequestChannel, bytes.data(), static_cast<int>(bytes.size()) - 3);
  ++sent;
  bytes.push_back(0);
  bus.PublishRaw(kQueryRequestChannel, bytes.data(), static_cast<int>(bytes.size()));
  ++sent;
  // The right fingerprint with a hostile length field: fixed_features "holds" 2^31-1 doubles.
  auto hostile = EncodeAsIs(right);
  // Fields before fixed_features: hash 8, 5 x int64 (40), 2 x int32 (8), 4 strings, beta 8,
  // 4 x int32 (16). The strings: "driver", "{\"horizon\": 10}", "ranking", "volume_removal".
  const std::size_t strings = (4 + 7) + (4 + 16) + (4 + 8) + (4 + 15);
  const std::size_t at = 8 + 40 + 8 + strings + 8 + 12;
  ASSERT_EQ(hostile[at + 3], 4);  // num_fixed_feature_values, big-endian 4
  hostile[at] = 0x7f;
  hostile[at + 1] = hostile[at + 2] = hostile[at + 3] = 0xff;
  bus.PublishRaw(kQueryRequestChannel, hostile.data(), static_cast<int>(hostile.size()));
  ++sent;

  EXPECT_EQ(bus.HandleFor(0), sent);
  EXPECT_EQ(delivered, 0);
  const ChannelCounters c = bus.Counters(kQueryRequestChannel);
  EXPECT_EQ(c.received, sent);
  EXPECT_EQ(c.decode_failures, sent);
  EXPECT_EQ(c.drops.at("decode"), sent);
  EXPECT_EQ(c.handled, 0);
  EXPECT_NE(c.last_problem.find("query_request_t"), std::string::npos) << c.last_problem;

  // The bus still works afterwards.
  bus.Publish(right);
  bus.HandleFor(0);
  EXPECT_EQ(delivered, 1);
}

TEST(Bus, DecodableButInvalidMessagesAreCountedWithTheReason) {
  Bus bus(Memq());
  int delivered = 0;
  bus.Subscribe<dempref_lcm::answer_t>([&](const dempref_lcm::answer_t&) { ++delivered; });
  auto bad = ValidAnswer();
  bad.answer_indices = {0, 0, 1};  // not a ranking
  const auto bytes = EncodeAsIs(bad);
  bus.PublishRaw(kAnswerChannel, bytes.data(), static_cast<int>(bytes.size()));
  bus.HandleFor(0);
  EXPECT_EQ(delivered, 0);
  const ChannelCounters c = bus.Counters(kAnswerChannel);
  EXPECT_EQ(c.invalid, 1);
  EXPECT_EQ(c.drops.at("invalid"), 1);
  EXPECT_NE(c.last_problem.find("answer_indices"), std::string::npos) << c.last_problem;
}

TEST(Bus, ValidationCanBeTurnedOff) {
  BusOptions options = Memq();
  options.validate = false;
  Bus bus(options);
  int delivered = 0;
  bus.Subscribe<dempref_lcm::answer_t>([&](const dempref_lcm::answer_t&) { ++delivered; });
  auto bad = ValidAnswer();
  bad.answer_indices = {0, 0, 1};
  bus.Publish(bad);
  bus.HandleFor(0);
  EXPECT_EQ(delivered, 1);
}

TEST(Bus, HandlerExceptionIsCaughtAndRethrownAfterHandle) {
  Bus bus(Memq());
  int calls = 0;
  bus.Subscribe<dempref_lcm::answer_ack_t>([&](const dempref_lcm::answer_ack_t& m) {
    ++calls;
    if (m.query_id == 13) throw std::runtime_error("unlucky query 13");
  });
  auto ack = ValidAnswerAck();
  ack.query_id = 13;
  bus.Publish(ack);
  ack.query_id = 14;
  bus.Publish(ack);
  try {
    bus.HandleFor(0);
    FAIL() << "the handler's exception was swallowed";
  } catch (const std::runtime_error& e) {
    EXPECT_STREQ(e.what(), "unlucky query 13");
  }
  EXPECT_EQ(calls, 1);             // re-raised right after the handle() that ran it
  EXPECT_EQ(bus.HandleFor(0), 1);  // the next message is still there
  EXPECT_EQ(calls, 2);
  const ChannelCounters c = bus.Counters(kAnswerAckChannel);
  EXPECT_EQ(c.handler_exceptions, 1);
  EXPECT_NE(c.last_problem.find("unlucky"), std::string::npos);
}

TEST(Bus, HandlerExceptionIsOnlyCountedWhenNotRethrowing) {
  BusOptions options = Memq();
  options.rethrow_handler_exceptions = false;
  Bus bus(options);
  bus.Subscribe<dempref_lcm::answer_ack_t>([](const dempref_lcm::answer_ack_t&) { throw 42; });
  bus.Publish(ValidAnswerAck());
  bus.Publish(ValidAnswerAck());
  EXPECT_NO_THROW(EXPECT_EQ(bus.HandleFor(0), 2));
  EXPECT_EQ(bus.Counters(kAnswerAckChannel).handler_exceptions, 2);
  EXPECT_NE(bus.Counters(kAnswerAckChannel).last_problem.find("unknown exception"),
            std::string::npos);
}

TEST(Bus, UnsubscribeStopsDeliveryEvenFromInsideTheHandler) {
  Bus bus(Memq());
  int a = 0;
  int b = 0;
  Bus::SubscriptionId id_b = 0;
  const Bus::SubscriptionId id_a =
      bus.Subscribe<dempref_lcm::query_t>([&](const dempref_lcm::query_t&) { ++a; });
  id_b = bus.Subscribe<dempref_lcm::query_t>([&](const dempref_lcm::query_t&) {
    ++b;
    bus.Unsubscribe(id_b);  // deferred until the handler returns
  });
  bus.Publish(ValidQuery());
  bus.Publish(ValidQuery());
  bus.HandleFor(0);
  EXPECT_EQ(a, 2);
  EXPECT_EQ(b, 1);
  bus.Unsubscribe(id_a);
  bus.Publish(ValidQuery());
  bus.HandleFor(0);
  EXPECT_EQ(a, 2);
  EXPECT_THROW(bus.Unsubscribe(id_a), std::invalid_argument);
}

TEST(Bus, SubscribingFromAHandlerIsRefused) {
  Bus bus(Memq());
  bus.Subscribe<dempref_lcm::query_t>([&](const dempref_lcm::query_t&) {
    bus.Subscribe<dempref_lcm::query_t>([](const dempref_lcm::query_t&) {});
  });
  bus.Publish(ValidQuery());
  EXPECT_THROW(bus.HandleFor(0), std::logic_error);
}

TEST(Bus, HandleForWaitsAndHandleOnceTakesOne) {
  Bus bus(Memq());
  int n = 0;
  bus.Subscribe<dempref_lcm::query_t>([&](const dempref_lcm::query_t&) { ++n; });
  EXPECT_EQ(bus.HandleOnce(0), 0);
  EXPECT_EQ(bus.HandleFor(5), 0);
  for (int i = 0; i < 3; ++i) bus.Publish(ValidQuery());
  EXPECT_EQ(bus.HandleOnce(0), 1);
  EXPECT_EQ(bus.HandleFor(20), 2);
  EXPECT_EQ(n, 3);
  EXPECT_THROW(bus.HandleFor(-1), std::invalid_argument);
  EXPECT_GE(bus.fileno(), 0);
}

TEST(Bus, PublishFromManyThreads) {
  Bus bus(Memq());
  std::atomic<int> n{0};
  bus.Subscribe<dempref_lcm::work_request_t>([&](const dempref_lcm::work_request_t&) { ++n; });
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&bus, t] {
      auto m = ValidWorkRequest();
      for (int i = 0; i < 50; ++i) {
        m.request_seq = t * 1000 + i;
        bus.Publish(m);
      }
    });
  }
  for (auto& t : threads) t.join();
  bus.HandleFor(0);
  EXPECT_EQ(n.load(), 200);
  EXPECT_EQ(bus.Counters(kWorkRequestChannel).published, 200);
}

TEST(Bus, CountDropRecordsOwnerReasons) {
  Bus bus(Memq());
  bus.CountDrop(kCandidateChannel, "stale_request", "request 3 < 5");
  bus.CountDrop(kCandidateChannel, "stale_request");
  const ChannelCounters c = bus.Counters(kCandidateChannel);
  EXPECT_EQ(c.drops.at("stale_request"), 2);
  EXPECT_EQ(c.last_problem, "stale_request: request 3 < 5");
  EXPECT_EQ(bus.AllCounters().count("DEMPREF_CANDIDATE"), 1U);
}

TEST(NetPolicy, UdpmOnlyInsideAPrivateNamespaceTcpqOnlyOnLoopback) {
  // Outside a namespace made by scripts/netns (DEMPREF_NETNS not ours), udpm is refused.
  const char* saved = std::getenv("DEMPREF_NETNS");
  const std::string saved_value = saved ? saved : "";
  setenv("DEMPREF_NETNS", "net:[1]", 1);
  std::string why;
  EXPECT_FALSE(UrlAllowed("udpm://239.255.76.67:7667?ttl=0", &why));
  EXPECT_NE(why.find("private network namespace"), std::string::npos) << why;
  BusOptions udpm;
  udpm.url = "udpm://239.255.76.67:7667?ttl=0";
  EXPECT_THROW(Bus{udpm}, std::invalid_argument);
  EXPECT_TRUE(UrlAllowed("tcpq://127.0.0.1:7700", nullptr));
  EXPECT_TRUE(UrlAllowed("tcpq://localhost:7700", nullptr));
  EXPECT_FALSE(UrlAllowed("tcpq://10.0.0.1:7700", nullptr));
  EXPECT_FALSE(UrlAllowed("tcpq://127.0.0.1.evil.example:7700", nullptr));
  EXPECT_TRUE(UrlAllowed("memq://", nullptr));
  EXPECT_FALSE(UrlAllowed("udp://1.2.3.4", nullptr));
  // No URL and no $LCM_DEFAULT_URL means LCM's udpm default, which is checked too.
  const char* saved_url = std::getenv("LCM_DEFAULT_URL");
  const std::string saved_url_value = saved_url ? saved_url : "";
  unsetenv("LCM_DEFAULT_URL");
  EXPECT_EQ(EffectiveLcmUrl(""), kLcmDefaultUrl);
  EXPECT_THROW(Bus{BusOptions{}}, std::invalid_argument);
  setenv("LCM_DEFAULT_URL", "memq://", 1);
  EXPECT_NO_THROW(Bus{BusOptions{}});
  if (saved_url)
    setenv("LCM_DEFAULT_URL", saved_url_value.c_str(), 1);
  else
    unsetenv("LCM_DEFAULT_URL");
  if (saved)
    setenv("DEMPREF_NETNS", saved_value.c_str(), 1);
  else
    unsetenv("DEMPREF_NETNS");
}

}  // namespace
}  // namespace dempref::bus

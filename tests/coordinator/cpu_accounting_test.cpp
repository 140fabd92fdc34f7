// The coordinator's CPU accounting on an injected clock: nested scopes are exclusive, a snapshot
// difference is what ran in between, threads add up, a bus dispatch goes to its channel's
// activity; and the bus traffic counters per channel.

#include "coordinator/cpu_accounting.hpp"

#include <gtest/gtest.h>

#include <thread>

#include "../service/service_fixtures.hpp"
#include "bus/messages.hpp"

namespace dempref {
namespace {

// A clock the test moves by hand (one per thread: each thread has its own CPU time).
thread_local double fake_now = 0.0;
double FakeClock() { return fake_now; }

TEST(CpuAccount, NestedScopesCountOnlyTheirOwnTime) {
  fake_now = 0.0;
  CpuAccount account(FakeClock);
  {
    const CpuAccount::Scope outer(&account, CpuActivity::kOther);
    fake_now += 1.0;
    {
      const CpuAccount::Scope inner(&account, CpuActivity::kScoring);
      fake_now += 2.0;
      {
        const CpuAccount::Scope rollout(&account, CpuActivity::kRollouts);
        fake_now += 0.5;
      }
    }
    fake_now += 3.0;
  }
  const CpuTimes t = account.Snapshot();
  EXPECT_DOUBLE_EQ(t[CpuActivity::kOther], 4.0);
  EXPECT_DOUBLE_EQ(t[CpuActivity::kScoring], 2.0);
  EXPECT_DOUBLE_EQ(t[CpuActivity::kRollouts], 0.5);
  EXPECT_DOUBLE_EQ(t[CpuActivity::kGrants], 0.0);
  EXPECT_DOUBLE_EQ(t.total(), 6.5);
  const nlohmann::json json = t.Json();
  EXPECT_DOUBLE_EQ(json.at("other").get<double>(), 4.0);
  EXPECT_DOUBLE_EQ(json.at("total").get<double>(), 6.5);
  EXPECT_EQ(json.size(), static_cast<std::size_t>(kNumCpuActivities + 1));
}

TEST(CpuAccount, ASnapshotDifferenceIsWhatRanInBetweenAndANullAccountMeasuresNothing) {
  fake_now = 10.0;
  CpuAccount account(FakeClock);
  {
    const CpuAccount::Scope s(&account, CpuActivity::kGrants);
    fake_now += 1.0;
  }
  const CpuTimes before = account.Snapshot();
  {
    const CpuAccount::Scope s(&account, CpuActivity::kGrants);
    fake_now += 0.25;
  }
  {
    const CpuAccount::Scope none(nullptr, CpuActivity::kGrants);
    fake_now += 100.0;
  }
  const CpuTimes between = account.Snapshot() - before;
  EXPECT_DOUBLE_EQ(between[CpuActivity::kGrants], 0.25);
  EXPECT_DOUBLE_EQ(between.total(), 0.25);
  // An End() without its Begin() changes nothing.
  EXPECT_FALSE(account.End());
  EXPECT_DOUBLE_EQ(account.Snapshot().total(), 1.25);
}

TEST(CpuAccount, ScopesOnSeveralThreadsAddUp) {
  CpuAccount account(FakeClock);
  std::vector<std::thread> threads;
  for (int i = 0; i < 4; ++i) {
    threads.emplace_back([&account] {
      fake_now = 0.0;
      for (int k = 0; k < 100; ++k) {
        const CpuAccount::Scope s(&account, CpuActivity::kScoring);
        fake_now += 0.01;
      }
    });
  }
  for (auto& t : threads) t.join();
  EXPECT_NEAR(account.Snapshot()[CpuActivity::kScoring], 4.0, 1e-6);
}

TEST(CpuAccount, TheRealThreadClockMovesOnlyWithWork) {
  const double a = ThreadCpuSeconds();
  volatile double sink = 0.0;
  for (int i = 0; i < 2000000; ++i) sink = sink + 1e-9 * i;
  EXPECT_GT(ThreadCpuSeconds(), a);
  EXPECT_GE(ProcessCpuSeconds(), ThreadCpuSeconds() - 1e-3);
}

TEST(ChannelCpuObserver, EachDispatchGoesToItsChannelsActivity) {
  fake_now = 0.0;
  bus::BusOptions options = testing::Memq();
  options.channel_prefix = "T";
  options.validate = false;  // only the channels matter here
  bus::Bus bus(options);
  CpuAccount account(FakeClock);
  const ChannelCpuObserver observer(&bus, &account,
                                    {{bus::kWorkRequestChannel, CpuActivity::kGrants},
                                     {bus::kWorkerHeartbeatChannel, CpuActivity::kHeartbeats}});
  EXPECT_EQ(observer.ActivityOf("T_WORK_REQUEST"), CpuActivity::kGrants);
  EXPECT_EQ(observer.ActivityOf("T_ANSWER"), CpuActivity::kOther);
  bus.Subscribe<dempref_lcm::work_request_t>(
      [](const dempref_lcm::work_request_t&) { fake_now += 2.0; });
  bus.Subscribe<dempref_lcm::worker_heartbeat_t>(
      [](const dempref_lcm::worker_heartbeat_t&) { fake_now += 0.5; });
  bus.Subscribe<dempref_lcm::answer_ack_t>([](const dempref_lcm::answer_ack_t&) { fake_now += 7; });
  dempref_lcm::work_request_t request{};
  request.session_id = 1;
  request.request_id = 0;
  request.worker_id = "w";
  request.max_starts = 1;
  bus.Publish(request);
  dempref_lcm::worker_heartbeat_t beat{};
  beat.worker_id = "w";
  beat.host = "h";
  beat.pid = 1;
  beat.threads = 1;
  beat.request_id = -1;
  beat.posterior_version = -1;
  bus.Publish(beat);
  dempref_lcm::answer_ack_t ack{};
  ack.session_id = 1;
  bus.Publish(ack);
  bus.HandleFor(0);
  const CpuTimes t = account.Snapshot();
  EXPECT_DOUBLE_EQ(t[CpuActivity::kGrants], 2.0);
  EXPECT_DOUBLE_EQ(t[CpuActivity::kHeartbeats], 0.5);
  EXPECT_DOUBLE_EQ(t[CpuActivity::kOther], 7.0);
}

TEST(BusTraffic, CountsMessagesAndBytesPerChannelBetweenTwoSnapshots) {
  bus::BusOptions options = testing::Memq();
  options.validate = false;
  bus::Bus bus(options);
  bus.Subscribe<dempref_lcm::answer_ack_t>([](const dempref_lcm::answer_ack_t&) {});
  dempref_lcm::answer_ack_t ack{};
  ack.session_id = 1;
  bus.Publish(ack);
  bus.HandleFor(0);
  const BusTraffic before = TrafficOf(bus);
  bus.Publish(ack);
  bus.Publish(ack);
  bus.HandleFor(0);
  const BusTraffic between = TrafficBetween(before, TrafficOf(bus));
  ASSERT_EQ(between.size(), 1U);
  const ChannelTraffic& t = between.at(bus.Channel(bus::kAnswerAckChannel));
  const int64_t size = ack.getEncodedSize();
  EXPECT_EQ(t.sent, 2);
  EXPECT_EQ(t.received, 2);
  EXPECT_EQ(t.sent_bytes, 2 * size);
  EXPECT_EQ(t.received_bytes, 2 * size);
  const nlohmann::json json = TrafficJson(between);
  EXPECT_EQ(json.at("total").at("sent_bytes").get<int64_t>(), 2 * size);
  EXPECT_EQ(
      json.at("channels").at(bus.Channel(bus::kAnswerAckChannel)).at("received").get<int64_t>(), 2);
}

}  // namespace
}  // namespace dempref

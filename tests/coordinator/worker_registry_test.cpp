// The coordinator's registry of workers, on made-up heartbeats and times: no bus, no clock.

#include "coordinator/worker_registry.hpp"

#include <gtest/gtest.h>

#include <string>

namespace dempref {
namespace {

constexpr int64_t kSession = 0x7777;
constexpr double kTimeout = 1.5;

dempref_lcm::worker_heartbeat_t Beat(const std::string& id, int64_t session_id = 0,
                                     const std::string& host = "elsewhere") {
  dempref_lcm::worker_heartbeat_t h{};
  h.worker_id = id;
  h.session_id = session_id;
  h.host = host;
  h.threads = 1;
  h.request_id = -1;
  return h;
}

WorkerRegistry Registry(std::size_t max_workers_tracked = 16) {
  return WorkerRegistry(kSession, "here", kTimeout, max_workers_tracked);
}

TEST(WorkerRegistry, AWorkerIsAvailableUntilItsHeartbeatsStopForTheTimeout) {
  WorkerRegistry registry = Registry();
  EXPECT_FALSE(registry.IsAvailable("a", 0.0));
  EXPECT_TRUE(registry.OnHeartbeat(Beat("a"), 10.0).joined);
  EXPECT_FALSE(registry.OnHeartbeat(Beat("a"), 10.5).joined);
  EXPECT_TRUE(registry.IsAvailable("a", 10.5 + kTimeout));  // exactly the timeout: still there
  EXPECT_FALSE(registry.IsAvailable("a", 10.5 + kTimeout + 1e-9));
  EXPECT_EQ(registry.NumAvailable(11.0), 1);
  EXPECT_EQ(registry.NumAvailable(20.0), 0);
  // Lost is not forgotten: a heartbeat brings it back, as the same worker.
  EXPECT_FALSE(registry.OnHeartbeat(Beat("a"), 30.0).joined);
  EXPECT_TRUE(registry.IsAvailable("a", 30.0));
  EXPECT_EQ(registry.Find("a")->first_heard, 10.0);
  EXPECT_EQ(registry.Find("a")->last_heard, 30.0);
}

TEST(WorkerRegistry, AWorkerOfAnotherSessionIsNotAvailable) {
  WorkerRegistry registry = Registry();
  registry.OnHeartbeat(Beat("ours", kSession), 0.0);
  registry.OnHeartbeat(Beat("free", 0), 0.0);
  registry.OnHeartbeat(Beat("theirs", kSession + 1), 0.0);
  EXPECT_TRUE(registry.IsAvailable("ours", 0.1));
  EXPECT_TRUE(registry.IsAvailable("free", 0.1));
  EXPECT_FALSE(registry.IsAvailable("theirs", 0.1));
  EXPECT_EQ(registry.NumAvailable(0.1), 2);
  // A worker taken by another session is lost to this one at once.
  registry.OnHeartbeat(Beat("ours", kSession + 1), 0.2);
  EXPECT_FALSE(registry.IsAvailable("ours", 0.2));
}

TEST(WorkerRegistry, OnlyWorkersThatCouldServeUsCountAsHeard) {
  WorkerRegistry registry = Registry();
  EXPECT_FALSE(registry.HeardAvailableWithin(3.0, 0.0));
  registry.OnHeartbeat(Beat("theirs", kSession + 1), 1.0);
  EXPECT_FALSE(registry.HeardAvailableWithin(3.0, 1.0));
  registry.OnHeartbeat(Beat("free"), 2.0);
  EXPECT_TRUE(registry.HeardAvailableWithin(3.0, 5.0));
  EXPECT_FALSE(registry.HeardAvailableWithin(3.0, 5.1));
}

TEST(WorkerRegistry, SaysWhatAWorkerRuns) {
  WorkerRegistry registry = Registry();
  EXPECT_FALSE(registry.SaysItRuns("a", 3));  // unknown
  auto beat = Beat("a", kSession);
  beat.request_id = 3;
  beat.starts_in_progress = 2;
  registry.OnHeartbeat(beat, 0.0);
  EXPECT_TRUE(registry.SaysItRuns("a", 3));
  EXPECT_FALSE(registry.SaysItRuns("a", 4));  // another request
  beat.starts_in_progress = 0;
  registry.OnHeartbeat(beat, 0.1);
  EXPECT_FALSE(registry.SaysItRuns("a", 3));  // idle
  beat.starts_in_progress = 1;
  beat.session_id = kSession + 1;
  registry.OnHeartbeat(beat, 0.2);
  EXPECT_FALSE(registry.SaysItRuns("a", 3));  // another session's request 3
}

TEST(WorkerRegistry, CountsTheHoldersOnThisHost) {
  WorkerRegistry registry = Registry();
  registry.OnHeartbeat(Beat("local", 0, "here"), 0.0);
  registry.OnHeartbeat(Beat("remote", 0, "elsewhere"), 0.0);
  EXPECT_EQ(registry.CountOnThisHost({}), 0);
  EXPECT_EQ(registry.CountOnThisHost({"local", "local", "remote", "unknown", ""}), 2);
}

TEST(WorkerRegistry, ClassifiesWorkRequestSequenceNumbers) {
  WorkerRegistry registry = Registry();
  registry.OnHeartbeat(Beat("a", kSession), 0.0);
  using V = WorkerRegistry::SeqVerdict;
  EXPECT_EQ(registry.CheckSeq("a", 0, 5), V::kNew);
  dempref_lcm::work_grant_t grant{};
  grant.worker_id = "a";
  grant.request_id = 5;
  grant.request_seq = 4;
  registry.RecordGrant("a", grant);
  EXPECT_EQ(registry.Find("a")->last_seq, 4);
  EXPECT_EQ(registry.CheckSeq("a", 4, 5), V::kRepeat);  // our grant got lost: resend it
  EXPECT_EQ(registry.CheckSeq("a", 4, 6), V::kStale);   // the same seq on a newer request
  EXPECT_EQ(registry.CheckSeq("a", 3, 5), V::kStale);
  EXPECT_EQ(registry.CheckSeq("a", 5, 5), V::kNew);
  registry.RecordGrant("nobody", grant);  // unknown: ignored
  EXPECT_EQ(registry.Find("nobody"), nullptr);
}

TEST(WorkerRegistry, AWorkRequestOrCandidateOfAKnownWorkerIsAsGoodAsAHeartbeat) {
  WorkerRegistry registry = Registry();
  registry.OnHeartbeat(Beat("a", kSession), 0.0);
  // Its heartbeats lost on the way, but it talks: it stays available.
  registry.OnMessageFrom("a", 1.0);
  EXPECT_TRUE(registry.IsAvailable("a", 1.0 + kTimeout));
  EXPECT_FALSE(registry.IsAvailable("a", 1.0 + kTimeout + 1e-9));
  EXPECT_TRUE(registry.HeardAvailableWithin(3.0, 4.0));
  registry.OnMessageFrom("a", 0.5);  // a late message does not set the clock back
  EXPECT_EQ(registry.Find("a")->last_heard, 1.0);
  // Only a heartbeat makes a worker known, and one of another session stays lost to us.
  registry.OnMessageFrom("stranger", 1.0);
  EXPECT_EQ(registry.Find("stranger"), nullptr);
  registry.OnHeartbeat(Beat("theirs", kSession + 1), 0.0);
  registry.OnMessageFrom("theirs", 1.0);
  EXPECT_FALSE(registry.IsAvailable("theirs", 1.0));
  EXPECT_EQ(registry.Find("theirs")->last_heard, 0.0);
}

TEST(WorkerRegistry, ARestartedWorkerWithTheSameIdStartsItsSequenceAgain) {
  WorkerRegistry registry = Registry();
  auto beat = Beat("w", kSession);
  beat.pid = 100;
  registry.OnHeartbeat(beat, 0.0);
  dempref_lcm::work_grant_t grant{};
  grant.worker_id = "w";
  grant.request_id = 5;
  grant.request_seq = 40;
  registry.RecordGrant("w", grant);
  using V = WorkerRegistry::SeqVerdict;
  EXPECT_EQ(registry.CheckSeq("w", 0, 5), V::kStale);
  EXPECT_FALSE(registry.OnHeartbeat(beat, 0.5).restarted);  // the same process
  // kill -9 and started again under the same --id: a new pid, its seq from 0.
  beat.pid = 101;
  const WorkerRegistry::HeartbeatResult again = registry.OnHeartbeat(beat, 1.0);
  EXPECT_TRUE(again.restarted);
  EXPECT_FALSE(again.joined);
  EXPECT_EQ(registry.CheckSeq("w", 0, 5), V::kNew);
  EXPECT_FALSE(registry.Find("w")->last_grant.has_value());
  EXPECT_EQ(registry.Find("w")->first_heard, 1.0);
  // The same id on another host is another process too.
  beat.host = "other";
  EXPECT_TRUE(registry.OnHeartbeat(beat, 1.5).restarted);
}

TEST(WorkerRegistry, ForgetsTheStalestBeyondItsCapacity) {
  WorkerRegistry registry = Registry(/*max_workers_tracked=*/2);
  registry.OnHeartbeat(Beat("a"), 0.0);
  registry.OnHeartbeat(Beat("b"), 1.0);
  registry.OnHeartbeat(Beat("a"), 2.0);  // b is now the stalest
  const WorkerRegistry::HeartbeatResult c = registry.OnHeartbeat(Beat("c"), 3.0);
  EXPECT_TRUE(c.joined);
  EXPECT_EQ(c.forgotten, "b");
  EXPECT_EQ(registry.workers().size(), 2U);
  EXPECT_EQ(registry.Find("b"), nullptr);
  EXPECT_TRUE(registry.OnHeartbeat(Beat("a"), 3.5).forgotten.empty());  // known: room needed
  EXPECT_EQ(registry.OnHeartbeat(Beat("d"), 4.0).forgotten, "c");
}

}  // namespace
}  // namespace dempref

// The pool of starts of one query request and its grants, on made-up times: no bus, no clock.

#include "coordinator/start_scheduler.hpp"

#include <gtest/gtest.h>

#include <set>
#include <string>

namespace dempref {
namespace {

using Starts = std::vector<int>;

// Availability as the registry would say it: every worker but the named ones.
StartScheduler::WorkerPredicate AllBut(std::set<std::string> gone = {}) {
  return [gone](const std::string& id) { return gone.count(id) == 0; };
}
StartScheduler::WorkerPredicate Only(std::set<std::string> lost) {
  return [lost](const std::string& id) { return lost.count(id) != 0; };
}
const StartScheduler::WorkerPredicate kNobodyLost = Only({});

std::vector<std::string> Reasons(const std::vector<StartScheduler::GivenBack>& back) {
  std::vector<std::string> reasons;
  for (const auto& b : back) reasons.push_back(std::to_string(b.start) + ":" + b.reason);
  return reasons;
}

TEST(StartScheduler, GrantsFromTheFrontOfThePoolUntilItIsEmpty) {
  StartScheduler s;
  s.Begin(5, 0.0);
  const auto a = s.GrantTo("a", 2, 0.1, AllBut());
  EXPECT_EQ(a.starts, (Starts{0, 1}));
  EXPECT_EQ(a.starts_remaining, 3);
  const auto b = s.GrantTo("b", 4, 0.2, AllBut());
  EXPECT_EQ(b.starts, (Starts{2, 3, 4}));
  EXPECT_EQ(b.starts_remaining, 0);
  const auto c = s.GrantTo("c", 1, 0.3, AllBut());
  EXPECT_TRUE(c.starts.empty());
  EXPECT_EQ(s.HolderOf(3), "b");
  EXPECT_EQ(s.HolderOf(0), "a");
  EXPECT_EQ(s.Holders().size(), 5U);
  EXPECT_TRUE(s.WasGranted(4));
  EXPECT_FALSE(s.IsDone(4));
}

TEST(StartScheduler, DoneStartsLeaveThePoolAndTheirHolders) {
  StartScheduler s;
  s.Begin(3, 0.0);
  s.GrantTo("a", 1, 0.0, AllBut());
  EXPECT_TRUE(s.MarkDone(0, 1.0));
  EXPECT_FALSE(s.MarkDone(0, 1.1));  // a duplicate
  EXPECT_FALSE(s.HolderOf(0).has_value());
  EXPECT_TRUE(s.MarkDone(2, 1.2));  // never granted (ran in-process): leaves the pool
  EXPECT_EQ(s.pool(), (std::deque<int>{1}));
  EXPECT_EQ(s.NotDone(), (Starts{1}));
  EXPECT_EQ(s.done_count(), 2);
  EXPECT_FALSE(s.AllDone());
  EXPECT_FALSE(s.MarkDone(7, 1.3));  // out of range
  EXPECT_FALSE(s.MarkDone(-1, 1.3));
  EXPECT_TRUE(s.MarkDone(1, 1.4));
  EXPECT_TRUE(s.AllDone());
}

TEST(StartScheduler, StartsOfALostWorkerGoBackToTheFrontOfThePool) {
  StartScheduler s;
  s.Begin(4, 0.0);
  s.GrantTo("a", 2, 0.0, AllBut());
  s.GrantTo("b", 1, 0.0, AllBut());
  EXPECT_TRUE(s.Reap(1.0, kNobodyLost).empty());
  const auto back = s.Reap(1.0, Only({"a"}));
  EXPECT_EQ(Reasons(back), (std::vector<std::string>{"0:worker_lost", "1:worker_lost"}));
  EXPECT_EQ(back.front().holder, "a");
  // Each goes to the front: the pool is now 1, 0, 3.
  EXPECT_EQ(s.pool(), (std::deque<int>{1, 0, 3}));
  EXPECT_EQ(s.GrantTo("b", 2, 1.1, AllBut()).starts, (Starts{1, 0}));
  // A candidate the lost worker sends after all still counts once.
  EXPECT_TRUE(s.MarkDone(0, 1.2));
  EXPECT_TRUE(s.Reap(1.3, Only({"a"})).empty());
}

TEST(StartScheduler, AGrantHeldPastTheTimeoutIsOverdue) {
  StartSchedulerOptions o;
  o.grant_timeout_seconds = 2.0;
  StartScheduler s(o);
  s.Begin(2, 0.0);
  s.GrantTo("a", 1, 0.0, AllBut());
  s.GrantTo("b", 1, 1.0, AllBut());
  EXPECT_TRUE(s.Reap(2.0, kNobodyLost).empty());  // exactly the timeout: not yet
  EXPECT_EQ(Reasons(s.Reap(2.5, kNobodyLost)), (std::vector<std::string>{"0:overdue"}));
  EXPECT_EQ(Reasons(s.Reap(3.5, kNobodyLost)), (std::vector<std::string>{"1:overdue"}));
}

TEST(StartScheduler, TheAutomaticGrantTimeoutFollowsTheLongestStart) {
  StartScheduler s;
  EXPECT_EQ(s.GrantTimeout(), StartScheduler::kMinAutomaticGrantTimeout);
  s.NoteStartSeconds(0.5);
  EXPECT_EQ(s.GrantTimeout(), 5.0);  // 4 x 0.5 is less than the 5 s floor
  s.NoteStartSeconds(2.0);
  EXPECT_EQ(s.GrantTimeout(), 8.0);
  s.NoteStartSeconds(1.0);  // the longest counts
  EXPECT_EQ(s.GrantTimeout(), 8.0);
  // Over the whole session: a new request keeps it.
  s.Begin(1, 10.0);
  s.GrantTo("a", 1, 10.0, AllBut());
  EXPECT_TRUE(s.Reap(18.0, kNobodyLost).empty());
  EXPECT_EQ(Reasons(s.Reap(18.1, kNobodyLost)), (std::vector<std::string>{"0:overdue"}));
  // A fixed timeout overrides it.
  StartSchedulerOptions o;
  o.grant_timeout_seconds = 1.0;
  StartScheduler fixed(o);
  fixed.NoteStartSeconds(100.0);
  EXPECT_EQ(fixed.GrantTimeout(), 1.0);
}

TEST(StartScheduler, GrantsAWorkerDoesNotShowGoBackAfterNotHeldSeconds) {
  StartSchedulerOptions o;
  o.not_held_seconds = 1.0;
  StartScheduler s(o);
  s.Begin(3, 0.0);
  s.GrantTo("a", 2, 0.0, AllBut());
  s.GrantTo("b", 1, 0.5, AllBut());
  // A heartbeat sent before the grant arrived says nothing yet.
  EXPECT_TRUE(s.TakeBackNotHeld("a", 1.0).empty());
  const auto back = s.TakeBackNotHeld("a", 1.2);
  EXPECT_EQ(Reasons(back), (std::vector<std::string>{"0:not_held", "1:not_held"}));
  EXPECT_EQ(s.HolderOf(2), "b");  // only the worker that does not show them
  EXPECT_EQ(s.pool(), (std::deque<int>{1, 0}));
}

TEST(StartScheduler, StartsAWorkerSaysItSentGoBackAtOnceWhenTheirResultNeverCame) {
  StartScheduler s;
  s.Begin(5, 0.0);
  s.GrantTo("a", 3, 0.0, AllBut(), /*request_seq=*/7);  // starts 0, 1, 2
  s.GrantTo("b", 1, 0.0, AllBut(), 4);                  // start 3
  s.MarkDone(1, 0.1);
  // a sent 0, 1 and 2 (and names 3, which is b's, and 9, which is no start): 1 came, 0 and 2
  // were lost on the way. No time has to pass.
  const auto back = s.TakeBackSent("a", {0, 1, 2, 3, 9}, 7);
  EXPECT_EQ(Reasons(back), (std::vector<std::string>{"0:result_lost", "2:result_lost"}));
  EXPECT_EQ(s.HolderOf(3), "b");
  EXPECT_EQ(s.pool(), (std::deque<int>{2, 0, 4}));
}

TEST(StartScheduler, AStartGrantedAgainByAGrantStillOnItsWayIsLeftAlone) {
  StartScheduler s;
  s.Begin(2, 0.0);
  s.GrantTo("a", 1, 0.0, AllBut(), 1);  // start 0
  ASSERT_EQ(Reasons(s.TakeBackSent("a", {0}, 1)), (std::vector<std::string>{"0:result_lost"}));
  s.GrantTo("a", 1, 0.1, AllBut(), 2);  // start 0 again, answering a's next work request
  // A heartbeat a sent before that grant reached it still names start 0 under grant 1: the
  // result a sends again on grant 2 is still to come.
  EXPECT_TRUE(s.TakeBackSent("a", {0}, 1).empty());
  EXPECT_EQ(s.HolderOf(0), "a");
  // Once a has seen grant 2 and still names start 0, the second send was lost too.
  EXPECT_EQ(Reasons(s.TakeBackSent("a", {0}, 2)), (std::vector<std::string>{"0:result_lost"}));
}

TEST(StartScheduler, AStartGoesBackAsResultLostOnlyAFewTimes) {
  StartScheduler s;
  s.Begin(1, 0.0);
  int64_t seq = 0;
  for (int k = 0; k < StartScheduler::kMaxResultLostTakeBacks; ++k) {
    s.GrantTo("a", 1, 0.0, AllBut(), ++seq);
    EXPECT_EQ(s.TakeBackSent("a", {0}, seq).size(), 1U) << "take-back " << k;
  }
  // A result the coordinator keeps dropping would come round again at once: from here on, the
  // start waits for the not_held rule.
  s.GrantTo("a", 1, 0.0, AllBut(), ++seq);
  EXPECT_TRUE(s.TakeBackSent("a", {0}, seq).empty());
  EXPECT_EQ(s.HolderOf(0), "a");
  // A new request counts afresh.
  s.Begin(1, 1.0);
  s.GrantTo("a", 1, 1.0, AllBut(), ++seq);
  EXPECT_EQ(s.TakeBackSent("a", {0}, seq).size(), 1U);
}

TEST(StartScheduler, ARejectedStartGoesBackOnlyFromItsHolder) {
  StartScheduler s;
  s.Begin(2, 0.0);
  s.GrantTo("a", 1, 0.0, AllBut());
  EXPECT_FALSE(s.TakeBackRejected(0, "b").has_value());  // not b's to refuse
  EXPECT_FALSE(s.TakeBackRejected(1, "a").has_value());  // not granted
  const auto back = s.TakeBackRejected(0, "a");
  ASSERT_TRUE(back.has_value());
  EXPECT_STREQ(back->reason, StartScheduler::kRejected);
  EXPECT_EQ(s.pool(), (std::deque<int>{0, 1}));
}

TEST(StartScheduler, StartsOfAForgottenWorkerAreLostAtTheNextReap) {
  StartScheduler s;
  s.Begin(2, 0.0);
  s.GrantTo("a", 2, 0.0, AllBut());
  s.ForgetHolder("a");
  EXPECT_EQ(s.HolderOf(0), "");
  // The registry knows no worker "": lost.
  const auto back = s.Reap(0.1, [](const std::string& id) { return id.empty(); });
  ASSERT_EQ(back.size(), 2U);
  EXPECT_EQ(back[0].holder, "");
}

TEST(StartScheduler, MaxWorkersShutsOutNewWorkersWhileTheOthersAreAvailable) {
  StartScheduler s;
  s.set_max_workers(1);
  s.Begin(4, 0.0);
  EXPECT_EQ(s.GrantTo("a", 1, 0.0, AllBut()).starts, (Starts{0}));
  const auto b = s.GrantTo("b", 1, 0.0, AllBut());
  EXPECT_TRUE(b.starts.empty());
  EXPECT_EQ(b.starts_remaining, 0);  // told none are left, so it does not ask again at once
  EXPECT_EQ(s.GrantTo("a", 1, 0.1, AllBut()).starts, (Starts{1}));  // a grantee keeps pulling
  // A lost grantee frees its place.
  EXPECT_EQ(s.GrantTo("b", 1, 0.2, AllBut({"a"})).starts, (Starts{2}));
  s.set_max_workers(0);
  EXPECT_EQ(s.GrantTo("c", 1, 0.3, AllBut()).starts, (Starts{3}));
  EXPECT_EQ(s.max_workers(), 0);
  s.set_max_workers(-3);
  EXPECT_EQ(s.max_workers(), 0);
}

TEST(StartScheduler, AClosedRequestGrantsNothing) {
  StartScheduler s;
  s.Begin(2, 0.0);
  s.Close();
  const auto a = s.GrantTo("a", 2, 0.0, AllBut());
  EXPECT_TRUE(a.starts.empty());
  EXPECT_EQ(a.starts_remaining, 0);
  s.Begin(2, 1.0);  // the next request opens again
  EXPECT_FALSE(s.closed());
  EXPECT_EQ(s.GrantTo("a", 2, 1.0, AllBut()).starts, (Starts{0, 1}));
}

TEST(StartScheduler, StallsWhenStartsWaitAndNothingMoves) {
  StartSchedulerOptions o;
  o.stall_seconds = 5.0;
  StartScheduler s(o);
  s.Begin(3, 0.0);
  EXPECT_FALSE(s.Stalled(5.0));
  EXPECT_TRUE(s.Stalled(5.1));
  s.GrantTo("a", 1, 5.2, AllBut());  // a grant is progress, and a start is held
  EXPECT_FALSE(s.Stalled(20.0));
  s.MarkDone(0, 21.0);  // done is progress; nothing held now
  EXPECT_FALSE(s.Stalled(26.0));
  EXPECT_TRUE(s.Stalled(26.1));
  EXPECT_NEAR(s.SecondsSinceProgress(26.1), 5.1, 1e-12);
  s.MarkDone(1, 27.0);
  s.MarkDone(2, 27.0);
  EXPECT_FALSE(s.Stalled(100.0));  // nothing waits
}

TEST(StartScheduler, BeginForgetsThePreviousRequest) {
  StartScheduler s;
  s.Begin(2, 0.0);
  s.GrantTo("a", 2, 0.0, AllBut());
  s.MarkDone(0, 0.5);
  s.Begin(3, 1.0);
  EXPECT_EQ(s.total_starts(), 3);
  EXPECT_EQ(s.done_count(), 0);
  EXPECT_TRUE(s.Holders().empty());
  EXPECT_FALSE(s.WasGranted(1));
  EXPECT_EQ(s.pool(), (std::deque<int>{0, 1, 2}));
}

}  // namespace
}  // namespace dempref

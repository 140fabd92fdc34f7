// Which session a worker or an interface follows.

#include "service/session_tracker.hpp"

#include <gtest/gtest.h>

namespace dempref {
namespace {

using V = SessionTracker::Verdict;

TEST(SessionTracker, AdoptsTheFirstSessionAndKeepsItWhileItIsHeard) {
  SessionTracker t(3.0);
  EXPECT_EQ(t.Offer(0, 0.0), V::kOther);  // 0 is no session
  EXPECT_EQ(t.Offer(7, 0.0), V::kAdopted);
  EXPECT_EQ(t.Offer(7, 1.0), V::kCurrent);
  EXPECT_EQ(t.Offer(8, 2.0), V::kOther);
  EXPECT_EQ(t.Offer(7, 3.5), V::kCurrent);
  EXPECT_EQ(t.Offer(8, 6.0), V::kOther);  // 2.5 s of silence is not enough
  EXPECT_TRUE(t.IsCurrent(7));
  EXPECT_FALSE(t.IsCurrent(8));
  EXPECT_EQ(t.current(), 7);
}

TEST(SessionTracker, ReplacesASilentSession) {
  SessionTracker t(3.0);
  EXPECT_EQ(t.Offer(7, 0.0), V::kAdopted);
  EXPECT_EQ(t.Offer(8, 3.1), V::kAdopted);
  EXPECT_EQ(t.current(), 8);
  EXPECT_EQ(t.Offer(7, 3.2), V::kOther);
  EXPECT_EQ(t.adoptions(), 2);
}

TEST(SessionTracker, AnEndedSessionIsLeftAtOnceAndNeverTakenBack) {
  SessionTracker t(3.0);
  EXPECT_EQ(t.Offer(7, 0.0), V::kAdopted);
  t.End(8);  // not ours: nothing happens
  EXPECT_EQ(t.current(), 7);
  t.End(7);
  EXPECT_EQ(t.current(), 0);
  EXPECT_FALSE(t.IsCurrent(7));
  EXPECT_EQ(t.Offer(7, 0.1), V::kEnded);  // its last "done" messages
  EXPECT_EQ(t.Offer(9, 0.2), V::kAdopted);
  EXPECT_EQ(t.Offer(7, 9.0), V::kEnded);
}

}  // namespace
}  // namespace dempref

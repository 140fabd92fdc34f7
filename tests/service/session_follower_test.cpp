// How a worker or an interface follows one session: what it adopts, resets, drops and leaves, on
// an injected clock (no bus, no sleeping).

#include "service/session_follower.hpp"

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "bus/messages.hpp"

namespace dempref {
namespace {

// Records what the follower asked its owner to do.
struct Owner {
  std::vector<int64_t> adopted;
  std::vector<std::pair<int64_t, std::string>> ended;
  std::vector<std::pair<std::string, std::string>> drops;  // (channel, detail)

  SessionFollowerHooks Hooks() {
    return {[this](int64_t id) { adopted.push_back(id); },
            [this](int64_t id, const std::string& state) { ended.emplace_back(id, state); },
            [this](std::string_view channel, const std::string& detail) {
              drops.emplace_back(std::string(channel), detail);
            }};
  }
};

dempref_lcm::session_status_t Status(int64_t session_id, const std::string& state) {
  dempref_lcm::session_status_t m{};
  m.session_id = session_id;
  m.state = state;
  return m;
}

TEST(SessionFollower, AdoptsTheFirstSessionOnceAndDropsOthersWithAReason) {
  Owner owner;
  SessionFollower f("worker w1", 3.0, owner.Hooks());
  EXPECT_EQ(f.current(), 0);
  EXPECT_TRUE(f.Offer(0x7, 0.0, bus::kQueryRequestChannel, "request"));
  EXPECT_TRUE(f.Offer(0x7, 1.0, bus::kQueryRequestChannel, "request"));
  EXPECT_EQ(owner.adopted, std::vector<int64_t>{0x7});
  EXPECT_EQ(f.current(), 0x7);

  EXPECT_FALSE(f.Offer(0x8, 2.0, bus::kQueryRequestChannel, "request"));
  ASSERT_EQ(owner.drops.size(), 1u);
  EXPECT_EQ(owner.drops[0].first, bus::kQueryRequestChannel);
  EXPECT_EQ(owner.drops[0].second,
            "request of session 0000000000000008 while serving 0000000000000007");
  EXPECT_EQ(owner.adopted.size(), 1u);  // a stray message never resets the owner
}

TEST(SessionFollower, MessagesThatCannotStartASessionAreCheckedAgainstTheCurrentOne) {
  Owner owner;
  SessionFollower f("interface i1", 3.0, owner.Hooks());
  EXPECT_FALSE(f.Accept(0x7, bus::kAnswerAckChannel, "ack"));  // nothing served yet
  ASSERT_EQ(owner.drops.size(), 1u);
  EXPECT_EQ(owner.drops[0].second, "ack of session 0000000000000007 while serving none");
  EXPECT_TRUE(owner.adopted.empty());  // Accept never adopts

  EXPECT_TRUE(f.Offer(0x7, 0.0, bus::kQueryChannel, "query"));
  EXPECT_TRUE(f.Accept(0x7, bus::kAnswerAckChannel, "ack"));
  EXPECT_FALSE(f.Accept(0x9, bus::kSampleChunkChannel, "chunk"));
  EXPECT_EQ(owner.drops.back().first, bus::kSampleChunkChannel);
  EXPECT_EQ(owner.drops.size(), 2u);
}

TEST(SessionFollower, ASilentSessionIsReplacedAndTheOwnerReset) {
  Owner owner;
  SessionFollower f("worker w1", 3.0, owner.Hooks());
  EXPECT_TRUE(f.Offer(0x7, 0.0, bus::kQueryRequestChannel, "request"));
  EXPECT_FALSE(f.Offer(0x8, 2.9, bus::kQueryRequestChannel, "request"));  // 7 still live
  EXPECT_TRUE(f.OfferStatus(Status(0x7, "generating"), 3.0));             // heard again
  EXPECT_FALSE(f.Offer(0x8, 5.9, bus::kQueryRequestChannel, "request"));
  EXPECT_TRUE(f.Offer(0x8, 6.1, bus::kQueryRequestChannel, "request"));  // 3.1 s of silence
  EXPECT_EQ(owner.adopted, (std::vector<int64_t>{0x7, 0x8}));
  EXPECT_EQ(f.adoptions(), 2);
  EXPECT_FALSE(f.Accept(0x7, bus::kWorkGrantChannel, "grant"));
  EXPECT_TRUE(owner.ended.empty());
}

TEST(SessionFollower, ASessionThatIsDoneIsLeftOnceAndItsLastMessagesIgnoredQuietly) {
  Owner owner;
  SessionFollower f("interface i1", 3.0, owner.Hooks());
  EXPECT_TRUE(f.OfferStatus(Status(0x7, "waiting_for_answer"), 0.0));
  EXPECT_TRUE(f.OfferStatus(Status(0x7, "done"), 0.5));
  ASSERT_EQ(owner.ended.size(), 1u);
  EXPECT_EQ(owner.ended[0], (std::pair<int64_t, std::string>{0x7, "done"}));
  EXPECT_EQ(f.sessions_ended(), 1);
  EXPECT_EQ(f.current(), 0);

  // Its repeated final statuses and late queries: no second end, no drop counted, no adoption.
  const std::size_t drops = owner.drops.size();
  EXPECT_FALSE(f.OfferStatus(Status(0x7, "done"), 0.6));
  EXPECT_FALSE(f.Offer(0x7, 0.7, bus::kQueryChannel, "query"));
  EXPECT_EQ(owner.ended.size(), 1u);
  EXPECT_EQ(owner.drops.size(), drops);
  EXPECT_EQ(owner.adopted.size(), 1u);

  // The next session is adopted at once (no timeout to wait), and "stopped" ends it too.
  EXPECT_TRUE(f.Offer(0x9, 0.8, bus::kQueryChannel, "query"));
  EXPECT_EQ(owner.adopted, (std::vector<int64_t>{0x7, 0x9}));
  EXPECT_TRUE(f.OfferStatus(Status(0x9, "stopped"), 0.9));
  EXPECT_EQ(f.sessions_ended(), 2);
  EXPECT_EQ(owner.ended.back(), (std::pair<int64_t, std::string>{0x9, "stopped"}));
}

TEST(SessionFollower, AStatusOfAnotherSessionIsDroppedOnTheStatusChannel) {
  Owner owner;
  SessionFollower f("worker w1", 3.0, owner.Hooks());
  EXPECT_TRUE(f.OfferStatus(Status(0x7, "generating"), 0.0));
  EXPECT_FALSE(f.OfferStatus(Status(0x8, "done"), 1.0));  // not ours: it cannot end ours
  ASSERT_EQ(owner.drops.size(), 1u);
  EXPECT_EQ(owner.drops[0].first, bus::kSessionStatusChannel);
  EXPECT_EQ(owner.drops[0].second,
            "status of session 0000000000000008 while serving 0000000000000007");
  EXPECT_TRUE(owner.ended.empty());
  EXPECT_EQ(f.current(), 0x7);
}

TEST(SessionFollower, WorksWithoutHooks) {
  SessionFollower f("worker w1", 3.0, {});
  EXPECT_TRUE(f.Offer(0x7, 0.0, bus::kQueryRequestChannel, "request"));
  EXPECT_FALSE(f.Offer(0x8, 0.0, bus::kQueryRequestChannel, "request"));
  EXPECT_TRUE(f.OfferStatus(Status(0x7, "done"), 0.0));
  EXPECT_EQ(f.sessions_ended(), 1);
}

}  // namespace
}  // namespace dempref

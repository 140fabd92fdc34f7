// LcmAnswerSource over memq://: the test plays the interface from the poll hook.

#include "coordinator/lcm_answer_source.hpp"

#include <gtest/gtest.h>

#include "../error_of.hpp"
#include "bus/ids.hpp"
#include "optimisation/query_optimizer.hpp"

namespace dempref {
namespace {

using namespace dempref_lcm;

constexpr int64_t kSession = 0x4242;

ShownQuery MakeShown(int index) {
  auto domain = MakeDomain("driver");
  auto ws = domain->MakeWorkspace();
  ShownQuery q;
  q.query_index = index;
  q.posterior_version = index - 1;
  q.model = AnswerModel::kRanking;
  for (int i = 0; i < 3; ++i) {
    Eigen::VectorXd controls = Eigen::VectorXd::Constant(domain->ControlDim(), 0.2 * i);
    q.options.push_back(domain->Rollout(*ws, domain->DefaultScenario(), controls));
  }
  q.features.resize(3, domain->FeatureDim());
  for (int i = 0; i < 3; ++i)
    q.features.row(i) = q.options[static_cast<std::size_t>(i)].features.transpose();
  return q;
}

answer_t AnswerTo(const query_t& q, std::vector<int32_t> indices,
                  const std::string& iface = "iface") {
  answer_t a{};
  a.utime = bus::NowUtime();
  a.session_id = q.session_id;
  a.query_id = q.query_id;
  a.interface_id = iface;
  a.answer_model = q.answer_model;
  a.num_options = q.num_options;
  a.answer_indices = std::move(indices);
  return a;
}

TEST(LcmAnswerSource, PublishesTheQueryAcknowledgesEveryAnswerAndReturnsTheFirstValidOne) {
  bus::BusOptions o;
  o.url = "memq://";
  bus::Bus bus(o);
  LcmAnswerSource source(&bus, kSession, "driver", nlohmann::json::object());
  std::vector<query_t> queries;
  std::vector<answer_ack_t> acks;
  bus.Subscribe<query_t>([&](const query_t& q) { queries.push_back(q); });
  bus.Subscribe<answer_ack_t>([&](const answer_ack_t& a) { acks.push_back(a); });
  bool answered = false;
  source.set_poll_hook([&] {
    if (queries.empty() || answered) return;
    const query_t& q = queries.front();
    answered = true;
    answer_t other = AnswerTo(q, {0, 1, 2});
    other.session_id = kSession + 1;
    bus.Publish(other);  // another session: no ack
    answer_t unknown = AnswerTo(q, {0, 1, 2});
    unknown.query_id = 99;
    bus.Publish(unknown);  // refused
    answer_t model = AnswerTo(q, {1});
    model.answer_model = "pick_best";
    bus.Publish(model);                                       // refused: wrong model
    bus.Publish(AnswerTo(q, {2, 0, 1}));                      // stored
    bus.Publish(AnswerTo(q, {1, 0, 2}, "second-interface"));  // already stored
  });
  const Answer answer = source.Ask(MakeShown(1));
  EXPECT_EQ(answer, (Answer{2, 0, 1}));
  ASSERT_EQ(queries.size(), 1U);
  const query_t& q = queries.front();
  EXPECT_EQ(q.query_id, 1);
  EXPECT_EQ(q.answer_model, "ranking");
  EXPECT_EQ(q.num_options, 3);
  const auto display = nlohmann::json::parse(q.trajectories_json);
  EXPECT_EQ(display["options"].size(), 3U);
  EXPECT_TRUE(display["options"][0].contains("viewer"));
  EXPECT_EQ(display["feature_names"].size(), 4U);
  bus.HandleFor(0);  // the answers after the valid one
  ASSERT_EQ(acks.size(), 4U);
  EXPECT_FALSE(acks[0].accepted);  // unknown query
  EXPECT_FALSE(acks[1].accepted);  // wrong model
  EXPECT_TRUE(acks[2].accepted);
  EXPECT_TRUE(acks[3].accepted);
  EXPECT_EQ(acks[3].interface_id, "second-interface");
  EXPECT_EQ(source.stats().answers_accepted, 1);
  EXPECT_EQ(source.stats().answers_other_session, 1);
  EXPECT_EQ(source.stats().answers_refused, 2);
  EXPECT_EQ(source.stats().answers_duplicate, 1);
  // A resend of the stored answer, later, is acknowledged again.
  bus.Publish(AnswerTo(q, {2, 0, 1}));
  bus.HandleFor(0);
  ASSERT_EQ(acks.size(), 5U);
  EXPECT_TRUE(acks.back().accepted);
  EXPECT_THROW(source.Ask(MakeShown(1)), std::logic_error);
}

// The journal hook (on_accept) runs before the acknowledgement: when it fails, the answer is
// neither stored nor acknowledged (the interface resends it) and the failure leaves Ask(); an
// answer restored from a journal is acknowledged as already stored.
TEST(LcmAnswerSource, AnAnswerIsAcknowledgedOnlyOnceTheJournalHookTookIt) {
  bus::BusOptions o;
  o.url = "memq://";
  bus::Bus bus(o);
  LcmAnswerSource source(&bus, kSession, "driver", nlohmann::json::object());
  std::vector<query_t> queries;
  std::vector<answer_ack_t> acks;
  std::vector<std::pair<int64_t, Answer>> journaled;
  bus.Subscribe<query_t>([&](const query_t& q) { queries.push_back(q); });
  bus.Subscribe<answer_ack_t>([&](const answer_ack_t& a) { acks.push_back(a); });
  bool disk_full = true;
  source.set_on_accept([&](int64_t query_id, const Answer& a) {
    EXPECT_TRUE(acks.empty() || acks.back().query_id != query_id || !acks.back().accepted);
    if (disk_full) throw std::runtime_error("journal write failed: no space left");
    journaled.emplace_back(query_id, a);
  });
  source.RestoreAnswered(1, {0, 1, 2});
  bool sent = false;
  source.set_poll_hook([&] {
    if (queries.empty() || sent) return;
    sent = true;
    bus.Publish(AnswerTo(queries.front(), {1, 2, 0}));
  });
  EXPECT_NE(testing::ErrorOf([&] { source.Ask(MakeShown(2)); }).find("no space left"),
            std::string::npos);
  EXPECT_TRUE(acks.empty());  // not acknowledged: the interface goes on resending
  EXPECT_TRUE(journaled.empty());
  // The resend, once the journal can be written: stored, journaled first, then acknowledged.
  disk_full = false;
  bus.Publish(AnswerTo(queries.front(), {1, 2, 0}));
  for (int i = 0; i < 4; ++i) bus.HandleFor(0);  // the answer, then the acknowledgement
  ASSERT_EQ(journaled.size(), 1U);
  EXPECT_EQ(journaled[0].first, 2);
  EXPECT_EQ(journaled[0].second, (Answer{1, 2, 0}));
  ASSERT_EQ(acks.size(), 1U);
  EXPECT_TRUE(acks[0].accepted);
  // A resend of an answer an earlier run journaled: acknowledged as stored, not journaled again.
  answer_t old = AnswerTo(queries.front(), {0, 1, 2});
  old.query_id = 1;
  bus.Publish(old);
  for (int i = 0; i < 4; ++i) bus.HandleFor(0);
  ASSERT_EQ(acks.size(), 2U);
  EXPECT_EQ(acks[1].query_id, 1);
  EXPECT_TRUE(acks[1].accepted);
  EXPECT_EQ(acks[1].message, "already stored");
  EXPECT_EQ(journaled.size(), 1U);
}

TEST(LcmAnswerSource, TimesOutWhenNobodyAnswers) {
  bus::BusOptions o;
  o.url = "memq://";
  bus::Bus bus(o);
  // On a clock that moves 0.125 s per pump step (exact in binary), not on a loaded machine's.
  double now = 100.0;
  LcmAnswerSourceOptions options;
  options.timeout_seconds = 1.0;
  options.republish_seconds = 0.25;
  options.clock = [&] { return now; };
  LcmAnswerSource source(&bus, kSession, "driver", nlohmann::json::object(), options);
  source.set_poll_hook([&] { now += 0.125; });
  int published = 0;
  bus.Subscribe<query_t>([&](const query_t&) { ++published; });
  EXPECT_THROW(source.Ask(MakeShown(1)), std::runtime_error);
  EXPECT_EQ(now, 101.125);  // the first step past the timeout
  bus.HandleFor(0);
  EXPECT_EQ(published, 5);  // at 0, then every 0.25 s up to 1.0
}

}  // namespace
}  // namespace dempref

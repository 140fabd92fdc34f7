// IsValid() accepts the documented ranges and refuses each kind of broken field with a reason that
// names the field.

#include "bus/validation.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "bus/sample_set.hpp"
#include "valid_messages.hpp"

namespace dempref::bus {
namespace {

using namespace dempref::bus::testing;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

// Applies each mutation to a fresh valid message and expects a refusal naming `field`.
template <class T>
void ExpectRefused(const T& valid, const std::string& field,
                   const std::function<void(T&)>& mutate) {
  T m = valid;
  mutate(m);
  std::string why;
  EXPECT_FALSE(IsValid(m, &why)) << "accepted a message with a broken " << field;
  EXPECT_NE(why.find(field), std::string::npos) << "reason '" << why << "' does not name " << field;
}

TEST(Validation, ValidExamplesPass) {
  std::string why;
  EXPECT_TRUE(IsValid(ValidHeartbeat(), &why)) << why;
  EXPECT_TRUE(IsValid(ValidResend(), &why)) << why;
  EXPECT_TRUE(IsValid(ValidQueryRequest(), &why)) << why;
  EXPECT_TRUE(IsValid(ValidWorkRequest(), &why)) << why;
  EXPECT_TRUE(IsValid(ValidWorkGrant(), &why)) << why;
  EXPECT_TRUE(IsValid(ValidCandidate(), &why)) << why;
  EXPECT_TRUE(IsValid(ValidQuery(), &why)) << why;
  EXPECT_TRUE(IsValid(ValidAnswer(), &why)) << why;
  EXPECT_TRUE(IsValid(ValidAnswerAck(), &why)) << why;
  EXPECT_TRUE(IsValid(ValidSessionStatus(), &why)) << why;
  // A null why is allowed.
  EXPECT_TRUE(IsValid(ValidAnswer(), nullptr));
  auto bad = ValidAnswer();
  bad.num_options = 1;
  EXPECT_FALSE(IsValid(bad, nullptr));
}

TEST(Validation, SessionZeroIsRefusedEverywhere) {
  auto zero = [](auto m) {
    m.session_id = 0;
    std::string why;
    EXPECT_FALSE(IsValid(m, &why));
    EXPECT_NE(why.find("session_id"), std::string::npos) << why;
  };
  zero(ValidResend());
  zero(ValidQueryRequest());
  zero(ValidWorkRequest());
  zero(ValidWorkGrant());
  zero(ValidCandidate());
  zero(ValidQuery());
  zero(ValidAnswer());
  zero(ValidAnswerAck());
  zero(ValidSessionStatus());
  // A worker that has not met a coordinator yet says session 0.
  auto beat = ValidHeartbeat();
  beat.session_id = 0;
  EXPECT_TRUE(IsValid(beat, nullptr));
}

TEST(Validation, Heartbeat) {
  const auto v = ValidHeartbeat();
  using T = dempref_lcm::worker_heartbeat_t;
  ExpectRefused<T>(v, "pid", [](T& m) { m.pid = 0; });
  ExpectRefused<T>(v, "threads", [](T& m) { m.threads = 0; });
  ExpectRefused<T>(v, "worker_id", [](T& m) { m.worker_id = ""; });
  ExpectRefused<T>(v, "worker_id", [](T& m) { m.worker_id = "has space"; });
  ExpectRefused<T>(v, "worker_id", [](T& m) { m.worker_id = std::string(200, 'w'); });
  ExpectRefused<T>(v, "domains", [](T& m) { m.domains[1] = "Lander"; });
  ExpectRefused<T>(v, "domains", [](T& m) { m.num_domains = 5; });
  ExpectRefused<T>(v, "chunks_received", [](T& m) { m.chunks_received = 35; });
  ExpectRefused<T>(v, "posterior_version", [](T& m) { m.posterior_version = -2; });
  ExpectRefused<T>(v, "status", [](T& m) { m.status = std::string("a\0b", 3); });
  ExpectRefused<T>(v, "utime", [](T& m) { m.utime = -1; });
  // The results it sent: of the request it runs, at most the latest 64.
  const auto busy = ValidBusyHeartbeat();
  std::string why;
  EXPECT_TRUE(IsValid(busy, &why)) << why;
  ExpectRefused<T>(busy, "num_sent_starts", [](T& m) {
    m.sent_starts.assign(65, 1);
    m.num_sent_starts = 65;
  });
  ExpectRefused<T>(busy, "num_sent_starts", [](T& m) { m.request_id = -1; });  // idle: none
  ExpectRefused<T>(busy, "sent_starts", [](T& m) { m.num_sent_starts = 3; });
  ExpectRefused<T>(busy, "sent_starts", [](T& m) { m.sent_starts[1] = -1; });
  ExpectRefused<T>(busy, "last_grant_seq", [](T& m) { m.last_grant_seq = -2; });
}

TEST(Validation, SanitizeTextReplacesWhatTheRuleForbidsAndCutsVisibly) {
  const std::string hostile =
      std::string("ok \x1b[31m\t\n\r\x7f\xc3\xa9", 14) + std::string(1, '\0');
  EXPECT_EQ(SanitizeText(hostile, 100, TextRule::kMultiline), "ok ?[31m\t\n\r?\xc3\xa9?");
  EXPECT_EQ(SanitizeText(hostile, 100, TextRule::kLine), "ok ?[31m????\xc3\xa9?");
  EXPECT_EQ(SanitizeText(hostile, 100, TextRule::kDisplay), "ok ?[31m???????");
  EXPECT_EQ(SanitizeText("host name:12", 100, TextRule::kId), "host_name:12");
  // A cut text says so, within the limit.
  EXPECT_EQ(SanitizeText("abcdefghij", 8, TextRule::kLine), "abcde...");
  EXPECT_EQ(SanitizeText("abcdefgh", 8, TextRule::kLine), "abcdefgh");
  EXPECT_EQ(SanitizeText("abcdefgh", 2, TextRule::kLine), "ab");
  EXPECT_EQ(SanitizeText("", 8, TextRule::kId), "");
}

TEST(Validation, ASanitisedTextAlwaysPassesItsFieldsCheck) {
  std::mt19937 rng(5);
  const TextRule rules[] = {TextRule::kId, TextRule::kLine, TextRule::kMultiline,
                            TextRule::kDisplay};
  for (int trial = 0; trial < 400; ++trial) {
    std::string text(static_cast<std::size_t>(rng() % 300), '\0');
    for (char& c : text) c = static_cast<char>(rng() % 256);
    for (TextRule rule : rules) {
      const std::string clean = SanitizeText(text, kMaxIdLength, rule);
      std::string why;
      EXPECT_TRUE(IsValidText(clean, 0, kMaxIdLength, rule, &why)) << why;
      EXPECT_LE(clean.size(), static_cast<std::size_t>(kMaxIdLength));
    }
  }
  // And through the message checks themselves.
  auto beat = ValidHeartbeat();
  const std::string garbage(5000, '\x1b');
  beat.worker_id = SanitizeText(garbage, kMaxIdLength, TextRule::kId);
  beat.host = SanitizeText(garbage, kMaxHostLength, TextRule::kLine);
  beat.status = SanitizeText(garbage, kMaxTextLength, TextRule::kMultiline);
  std::string why;
  EXPECT_TRUE(IsValid(beat, &why)) << why;
}

TEST(Validation, IsValidTextSaysWhichByteIsWrongAndWhere) {
  std::string why;
  EXPECT_FALSE(IsValidText("ab\x1b", 0, 10, TextRule::kMultiline, &why));
  EXPECT_EQ(why, "control character 0x1b at byte 2");
  EXPECT_FALSE(IsValidText("a b", 0, 10, TextRule::kId, &why));
  EXPECT_EQ(why, "space 0x20 at byte 1");
  EXPECT_FALSE(IsValidText("\xff", 0, 10, TextRule::kId, &why));
  EXPECT_EQ(why, "non-ASCII byte 0xff at byte 0");
  EXPECT_FALSE(IsValidText("", 1, 10, TextRule::kLine, &why));
  EXPECT_EQ(why, "length 0 is outside [1, 10]");
  EXPECT_TRUE(IsValidText("\xff line", 0, 10, TextRule::kLine, nullptr));
  EXPECT_FALSE(IsValidText("a\nb", 0, 10, TextRule::kLine, nullptr));
  EXPECT_TRUE(IsValidText("a\nb", 0, 10, TextRule::kMultiline, nullptr));
}

TEST(Validation, SampleChunk) {
  std::vector<double> values(2 * 3 * 5);
  for (std::size_t i = 0; i < values.size(); ++i) values[i] = 0.5 * static_cast<double>(i);
  // 30 values in chunks of 7: 5 chunks, the last holding 2.
  const auto chunks = MakeSampleChunks(kSession, 1, 10, 3, values, 7);
  ASSERT_EQ(chunks.size(), 5U);
  for (const auto& c : chunks) {
    std::string why;
    EXPECT_TRUE(IsValid(c, &why)) << why;
  }
  EXPECT_EQ(chunks.back().values.size(), 2U);
  using T = dempref_lcm::sample_chunk_t;
  const T& v = chunks[1];
  ExpectRefused<T>(v, "values", [](T& m) { m.values[3] = kNaN; });
  ExpectRefused<T>(v, "values", [](T& m) { m.values[3] = -kInf; });
  ExpectRefused<T>(v, "values", [](T& m) { m.values.pop_back(); });
  ExpectRefused<T>(v, "values", [](T& m) { m.num_values = 6; });
  ExpectRefused<T>(v, "num_chunks", [](T& m) { m.num_chunks = 4; });
  ExpectRefused<T>(v, "chunk_index", [](T& m) { m.chunk_index = 5; });
  ExpectRefused<T>(v, "chunk_index", [](T& m) { m.chunk_index = -1; });
  ExpectRefused<T>(v, "dim", [](T& m) { m.dim = 0; });
  ExpectRefused<T>(v, "num_samples", [](T& m) { m.num_samples = 0; });
  ExpectRefused<T>(v, "values_per_chunk", [](T& m) { m.values_per_chunk = 0; });
  // Consistent but altered content: only the checksum can tell.
  ExpectRefused<T>(v, "chunk_checksum", [](T& m) { m.values[0] += 1.0; });
  ExpectRefused<T>(v, "chunk_checksum", [](T& m) { m.posterior_version = 2; });
  ExpectRefused<T>(v, "chunk_checksum", [](T& m) { m.set_checksum ^= 1; });
}

TEST(Validation, SampleResend) {
  const auto v = ValidResend();
  using T = dempref_lcm::sample_resend_t;
  ExpectRefused<T>(v, "num_indices", [](T& m) {
    m.chunk_indices.clear();
    m.num_indices = 0;
  });
  ExpectRefused<T>(v, "chunk_indices", [](T& m) { m.chunk_indices[1] = 0; });
  ExpectRefused<T>(v, "chunk_indices", [](T& m) { m.chunk_indices[2] = -3; });
  ExpectRefused<T>(v, "posterior_version", [](T& m) { m.posterior_version = -1; });
  T all = v;
  all.request_all = true;
  all.chunk_indices.clear();
  all.num_indices = 0;
  EXPECT_TRUE(IsValid(all, nullptr));
}

TEST(Validation, QueryRequest) {
  const auto v = ValidQueryRequest();
  using T = dempref_lcm::query_request_t;
  ExpectRefused<T>(v, "beta", [](T& m) { m.beta = 0.0; });
  ExpectRefused<T>(v, "beta", [](T& m) { m.beta = kNaN; });
  ExpectRefused<T>(v, "num_options", [](T& m) { m.num_options = 1; });
  ExpectRefused<T>(v, "num_new_options", [](T& m) { m.num_new_options = 4; });
  ExpectRefused<T>(v, "num_new_options", [](T& m) { m.num_new_options = 0; });
  ExpectRefused<T>(v, "fixed_features", [](T& m) {
    m.fixed_features.push_back(1.0);
    m.num_fixed_feature_values = 5;
  });
  ExpectRefused<T>(v, "fixed_features", [](T& m) { m.fixed_features[2] = kInf; });
  ExpectRefused<T>(v, "fixed_x", [](T& m) { m.fixed_x_dim = 3; });
  ExpectRefused<T>(v, "fixed_x", [](T& m) { m.fixed_x[0] = kNaN; });
  ExpectRefused<T>(v, "sample_dim", [](T& m) { m.sample_dim = 3; });
  ExpectRefused<T>(v, "domain", [](T& m) { m.domain = "../etc"; });
  ExpectRefused<T>(v, "domain_options_json", [](T& m) { m.domain_options_json = "{horizon: 10"; });
  ExpectRefused<T>(v, "optimizer_settings_json", [](T& m) { m.optimizer_settings_json = "[1,"; });
  ExpectRefused<T>(v, "answer_model", [](T& m) { m.answer_model = "approve"; });
  ExpectRefused<T>(v, "objective_kind", [](T& m) { m.objective_kind = ""; });
  ExpectRefused<T>(v, "optimizer", [](T& m) { m.optimizer = "L-BFGS-B"; });
  ExpectRefused<T>(v, "total_starts", [](T& m) { m.total_starts = 0; });
  ExpectRefused<T>(v, "deadline_utime", [](T& m) { m.deadline_utime = -5; });
  ExpectRefused<T>(v, "request_id", [](T& m) { m.request_id = -1; });
  ExpectRefused<T>(v, "speculative", [](T& m) { m.speculative = 2; });
  ExpectRefused<T>(v, "speculative", [](T& m) { m.speculative = -1; });
  T speculative = v;
  speculative.speculative = 1;
  EXPECT_TRUE(IsValid(speculative, nullptr));
  // All options new: no fixed features at all.
  T fresh = v;
  fresh.num_new_options = 3;
  fresh.fixed_features.clear();
  fresh.num_fixed_feature_values = 0;
  fresh.fixed_x.clear();
  fresh.num_fixed_x_values = 0;
  std::string why;
  EXPECT_TRUE(IsValid(fresh, &why)) << why;
}

TEST(Validation, WorkRequestAndGrant) {
  using R = dempref_lcm::work_request_t;
  ExpectRefused<R>(ValidWorkRequest(), "max_starts", [](R& m) { m.max_starts = 0; });
  ExpectRefused<R>(ValidWorkRequest(), "max_starts", [](R& m) { m.max_starts = 5000; });
  ExpectRefused<R>(ValidWorkRequest(), "request_seq", [](R& m) { m.request_seq = -1; });
  using G = dempref_lcm::work_grant_t;
  ExpectRefused<G>(ValidWorkGrant(), "start_indices", [](G& m) { m.start_indices[2] = 4; });
  ExpectRefused<G>(ValidWorkGrant(), "start_indices", [](G& m) { m.start_indices[0] = -1; });
  ExpectRefused<G>(ValidWorkGrant(), "start_indices", [](G& m) { m.num_starts = 2; });
  ExpectRefused<G>(ValidWorkGrant(), "starts_remaining", [](G& m) { m.starts_remaining = -1; });
  G empty = ValidWorkGrant();
  empty.start_indices.clear();
  empty.num_starts = 0;
  empty.starts_remaining = 0;
  EXPECT_TRUE(IsValid(empty, nullptr));
}

TEST(Validation, Candidate) {
  const auto v = ValidCandidate();
  using T = dempref_lcm::candidate_t;
  ExpectRefused<T>(v, "status", [](T& m) { m.status = 9; });
  ExpectRefused<T>(v, "objective", [](T& m) { m.objective = kNaN; });
  ExpectRefused<T>(v, "x", [](T& m) { m.x[1] = kInf; });
  ExpectRefused<T>(v, "x", [](T& m) { m.x_dim = 4; });
  ExpectRefused<T>(v, "x_dim", [](T& m) {
    m.x.clear();
    m.x_dim = 0;
  });
  ExpectRefused<T>(v, "features", [](T& m) {
    m.features.pop_back();
    m.num_feature_values = 7;
  });
  ExpectRefused<T>(v, "features", [](T& m) { m.features[0] = kNaN; });
  ExpectRefused<T>(v, "seconds", [](T& m) { m.seconds = -1.0; });
  ExpectRefused<T>(v, "evaluations", [](T& m) { m.evaluations = -1; });
  ExpectRefused<T>(v, "start_index", [](T& m) { m.start_index = -1; });
  // A failed start may come back empty.
  T failed = v;
  failed.status = T::STATUS_FAILED;
  failed.x.clear();
  failed.x_dim = 0;
  failed.features.clear();
  failed.num_feature_values = 0;
  failed.num_new_options = 0;
  failed.feature_dim = 0;
  failed.objective = 0.0;
  std::string why;
  EXPECT_TRUE(IsValid(failed, &why)) << why;
  EXPECT_TRUE(IsUsableStatus(T::STATUS_DEADLINE));
  EXPECT_FALSE(IsUsableStatus(T::STATUS_REJECTED));
}

TEST(Validation, QueryAnswerAck) {
  using Q = dempref_lcm::query_t;
  ExpectRefused<Q>(ValidQuery(), "features", [](Q& m) { m.num_options = 3; });
  ExpectRefused<Q>(ValidQuery(), "features", [](Q& m) { m.features[5] = kNaN; });
  ExpectRefused<Q>(ValidQuery(), "trajectories_json", [](Q& m) { m.trajectories_json = "[{]"; });
  ExpectRefused<Q>(ValidQuery(), "feature_dim", [](Q& m) { m.feature_dim = 0; });
  using A = dempref_lcm::answer_t;
  ExpectRefused<A>(ValidAnswer(), "answer_indices", [](A& m) { m.answer_indices = {2, 2, 1}; });
  ExpectRefused<A>(ValidAnswer(), "answer_indices", [](A& m) { m.answer_indices = {0, 1, 3}; });
  ExpectRefused<A>(ValidAnswer(), "answer_indices", [](A& m) {
    m.answer_indices = {0, 1};
    m.num_answers = 2;
  });
  ExpectRefused<A>(ValidAnswer(), "answer_indices", [](A& m) { m.answer_model = "pick_best"; });
  ExpectRefused<A>(ValidAnswer(), "interface_id", [](A& m) { m.interface_id = ""; });
  A pick = ValidAnswer();
  pick.answer_model = "pick_best";
  pick.answer_indices = {1};
  pick.num_answers = 1;
  EXPECT_TRUE(IsValid(pick, nullptr));
  using K = dempref_lcm::answer_ack_t;
  ExpectRefused<K>(ValidAnswerAck(), "query_id", [](K& m) { m.query_id = -1; });
  ExpectRefused<K>(ValidAnswerAck(), "message", [](K& m) { m.message = std::string(5000, 'x'); });
}

TEST(Validation, WeakAnswers) {
  using A = dempref_lcm::answer_t;
  A same = ValidAnswer();
  same.num_options = 2;
  same.answer_indices = {bus::kAnswerAboutTheSame};
  same.num_answers = 1;
  for (const char* model : {bus::kAnswerModelPickBestWeak, bus::kAnswerModelApproxPairWeak}) {
    same.answer_model = model;
    std::string why;
    EXPECT_TRUE(IsValid(same, &why)) << model << ": " << why;
  }
  // "About the same" where the model has no such answer is refused by name.
  for (const char* model : {bus::kAnswerModelPickBest, bus::kAnswerModelApproxPair}) {
    A m = same;
    m.answer_model = model;
    std::string why;
    EXPECT_FALSE(IsValid(m, &why)) << model;
    EXPECT_NE(why.find("answer_indices: -1 (\"about the same\") is no answer of"),
              std::string::npos)
        << why;
  }
  ExpectRefused<A>(same, "answer_indices", [](A& m) { m.answer_indices = {-2}; });
  ExpectRefused<A>(same, "answer_indices", [](A& m) {
    m.answer_indices = {bus::kAnswerAboutTheSame, 0};
    m.num_answers = 2;
  });
  ExpectRefused<A>(same, "num_options", [](A& m) {
    m.answer_model = bus::kAnswerModelApproxPairWeak;
    m.num_options = 3;
  });
  ExpectRefused<A>(same, "answer_model", [](A& m) { m.answer_model = "pick_best_maybe"; });
}

TEST(Validation, SessionStatus) {
  using S = dempref_lcm::session_status_t;
  ExpectRefused<S>(ValidSessionStatus(), "m", [](S& m) { m.m = 1.5; });
  ExpectRefused<S>(ValidSessionStatus(), "m", [](S& m) { m.m = kNaN; });
  ExpectRefused<S>(ValidSessionStatus(), "state", [](S& m) { m.state = ""; });
  ExpectRefused<S>(ValidSessionStatus(), "num_queries", [](S& m) { m.num_queries = -2; });
  ExpectRefused<S>(ValidSessionStatus(), "workers_alive", [](S& m) { m.workers_alive = -1; });
  ExpectRefused<S>(ValidSessionStatus(), "posterior_mean", [](S& m) {
    m.posterior_mean = {0.6, kNaN};
    m.num_features = 2;
  });
  ExpectRefused<S>(ValidSessionStatus(), "posterior_mean", [](S& m) {
    m.posterior_mean = {0.6, 0.8};
    m.num_features = 3;
  });
  S with_mean = ValidSessionStatus();
  with_mean.posterior_mean = {0.6, 0.8};
  SetLengths(&with_mean);
  std::string why;
  EXPECT_TRUE(IsValid(with_mean, &why)) << why;
}

TEST(Validation, SetLengthsMakesDeclaredLengthsMatch) {
  auto m = ValidQueryRequest();
  m.num_fixed_feature_values = 999;
  m.num_fixed_x_values = -4;
  SetLengths(&m);
  EXPECT_EQ(m.num_fixed_feature_values, 4);
  EXPECT_EQ(m.num_fixed_x_values, 2);
  auto c = ValidCandidate();
  c.x_dim = 0;
  c.num_feature_values = 0;
  SetLengths(&c);
  EXPECT_EQ(c.x_dim, 3);
  EXPECT_EQ(c.num_feature_values, 8);
}

}  // namespace
}  // namespace dempref::bus

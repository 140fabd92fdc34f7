// Every dempref_lcm message survives encode -> decode with every field intact, type fingerprints
// differ, and the hardened decoders refuse hostile length fields instead of throwing or allocating.

#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "dempref_lcm/answer_ack_t.hpp"
#include "dempref_lcm/answer_t.hpp"
#include "dempref_lcm/candidate_t.hpp"
#include "dempref_lcm/query_request_t.hpp"
#include "dempref_lcm/query_t.hpp"
#include "dempref_lcm/sample_chunk_t.hpp"
#include "dempref_lcm/sample_resend_t.hpp"
#include "dempref_lcm/session_status_t.hpp"
#include "dempref_lcm/work_grant_t.hpp"
#include "dempref_lcm/work_request_t.hpp"
#include "dempref_lcm/worker_heartbeat_t.hpp"

namespace {

using namespace dempref_lcm;

// Random but reproducible field values, distinct enough that a swapped field would show.
class Filler {
 public:
  explicit Filler(unsigned seed) : rng_(seed) {}
  int64_t I64() { return static_cast<int64_t>(rng_()); }
  int32_t I32(int32_t lo = -1000000, int32_t hi = 1000000) {
    return std::uniform_int_distribution<int32_t>(lo, hi)(rng_);
  }
  double D() { return std::uniform_real_distribution<double>(-1e6, 1e6)(rng_); }
  bool B() { return (rng_() & 1U) != 0; }
  std::string S(std::size_t n = 12) {
    std::string s;
    for (std::size_t i = 0; i < n; ++i) s += static_cast<char>('a' + rng_() % 26);
    return s;
  }
  std::vector<double> Ds(std::size_t n) {
    std::vector<double> v(n);
    for (auto& x : v) x = D();
    return v;
  }
  std::vector<int32_t> Is(std::size_t n) {
    std::vector<int32_t> v(n);
    for (auto& x : v) x = I32();
    return v;
  }

 private:
  std::mt19937_64 rng_;
};

template <class T>
std::vector<uint8_t> Encode(const T& msg) {
  std::vector<uint8_t> buffer(static_cast<std::size_t>(msg.getEncodedSize()));
  const int n = msg.encode(buffer.data(), 0, static_cast<int>(buffer.size()));
  EXPECT_EQ(n, static_cast<int>(buffer.size()));
  return buffer;
}

// Decodes, checks the whole buffer was consumed and that re-encoding gives the same bytes (so no
// field was lost or changed), and returns the decoded message for field checks.
template <class T>
T RoundTrip(const T& msg) {
  const std::vector<uint8_t> bytes = Encode(msg);
  T decoded;
  EXPECT_EQ(decoded.decode(bytes.data(), 0, static_cast<int>(bytes.size())),
            static_cast<int>(bytes.size()));
  EXPECT_EQ(Encode(decoded), bytes);
  return decoded;
}

TEST(LcmTypes, WorkerHeartbeatRoundTrips) {
  Filler f(1);
  worker_heartbeat_t m{};
  m.utime = f.I64();
  m.session_id = f.I64();
  m.worker_id = f.S();
  m.host = f.S(30);
  m.pid = f.I32();
  m.threads = f.I32();
  m.domains = {f.S(6), f.S(6), f.S(5)};
  m.num_domains = 3;
  m.posterior_version = f.I64();
  m.sample_set_checksum = f.I64();
  m.samples_complete = true;
  m.chunks_received = f.I32();
  m.num_chunks = f.I32();
  m.request_id = f.I64();
  m.starts_in_progress = f.I32();
  m.starts_done_total = f.I64();
  m.status = "waiting\nfor samples";
  const worker_heartbeat_t d = RoundTrip(m);
  EXPECT_EQ(d.worker_id, m.worker_id);
  EXPECT_EQ(d.domains, m.domains);
  EXPECT_EQ(d.status, m.status);
  EXPECT_EQ(d.starts_done_total, m.starts_done_total);
  EXPECT_TRUE(d.samples_complete);
}

TEST(LcmTypes, SampleChunkRoundTrips) {
  Filler f(2);
  sample_chunk_t m{};
  m.utime = f.I64();
  m.session_id = f.I64();
  m.posterior_version = f.I64();
  m.set_checksum = f.I64();
  m.num_samples = f.I32();
  m.dim = f.I32();
  m.values_per_chunk = f.I32();
  m.num_chunks = f.I32();
  m.chunk_index = f.I32();
  m.chunk_checksum = f.I64();
  m.values = f.Ds(6000);
  m.num_values = 6000;
  const sample_chunk_t d = RoundTrip(m);
  EXPECT_EQ(d.values, m.values);
  EXPECT_EQ(d.set_checksum, m.set_checksum);
  EXPECT_EQ(d.chunk_checksum, m.chunk_checksum);
  // A default chunk must fit one UDP datagram (65507 bytes) with room for LCM's header.
  EXPECT_LT(Encode(m).size(), 60000U);
}

TEST(LcmTypes, SampleResendRoundTrips) {
  Filler f(3);
  sample_resend_t m{};
  m.utime = f.I64();
  m.session_id = f.I64();
  m.posterior_version = f.I64();
  m.worker_id = f.S();
  m.request_all = true;
  m.chunk_indices = f.Is(7);
  m.num_indices = 7;
  const sample_resend_t d = RoundTrip(m);
  EXPECT_EQ(d.chunk_indices, m.chunk_indices);
  EXPECT_TRUE(d.request_all);
}

TEST(LcmTypes, QueryRequestRoundTrips) {
  Filler f(4);
  query_request_t m{};
  m.utime = f.I64();
  m.session_id = f.I64();
  m.request_id = f.I64();
  m.posterior_version = f.I64();
  m.sample_set_checksum = f.I64();
  m.num_samples = f.I32();
  m.sample_dim = f.I32();
  m.domain = "driver";
  m.domain_options_json = R"({"horizon": 10})";
  m.answer_model = "rank";
  m.objective_kind = "volume_removal";
  m.beta = f.D();
  m.num_options = 3;
  m.num_new_options = 2;
  m.feature_dim = 4;
  m.fixed_features = f.Ds(4);
  m.num_fixed_feature_values = 4;
  m.fixed_x_dim = 20;
  m.fixed_x = f.Ds(20);
  m.num_fixed_x_values = 20;
  m.optimizer = "lbfgsb";
  m.optimizer_settings_json = R"({"max_iterations": 100})";
  m.total_starts = f.I32();
  m.deadline_utime = f.I64();
  m.seed = f.I64();
  const query_request_t d = RoundTrip(m);
  EXPECT_EQ(d.fixed_features, m.fixed_features);
  EXPECT_EQ(d.fixed_x, m.fixed_x);
  EXPECT_EQ(d.domain_options_json, m.domain_options_json);
  EXPECT_EQ(d.beta, m.beta);
  EXPECT_EQ(d.seed, m.seed);
}

TEST(LcmTypes, WorkRequestAndGrantRoundTrip) {
  Filler f(5);
  work_request_t r{};
  r.utime = f.I64();
  r.session_id = f.I64();
  r.request_id = f.I64();
  r.worker_id = f.S();
  r.request_seq = f.I64();
  r.max_starts = f.I32();
  const work_request_t dr = RoundTrip(r);
  EXPECT_EQ(dr.request_seq, r.request_seq);
  EXPECT_EQ(dr.max_starts, r.max_starts);

  work_grant_t g{};
  g.utime = f.I64();
  g.session_id = f.I64();
  g.request_id = f.I64();
  g.worker_id = f.S();
  g.request_seq = f.I64();
  g.start_indices = f.Is(16);
  g.num_starts = 16;
  g.starts_remaining = f.I32();
  const work_grant_t dg = RoundTrip(g);
  EXPECT_EQ(dg.start_indices, g.start_indices);
  EXPECT_EQ(dg.starts_remaining, g.starts_remaining);

  // An empty grant ("nothing left") is a valid message too.
  g.start_indices.clear();
  g.num_starts = 0;
  EXPECT_TRUE(RoundTrip(g).start_indices.empty());
}

TEST(LcmTypes, CandidateRoundTrips) {
  Filler f(6);
  candidate_t m{};
  m.utime = f.I64();
  m.session_id = f.I64();
  m.request_id = f.I64();
  m.posterior_version = f.I64();
  m.worker_id = f.S();
  m.start_index = f.I32();
  m.status = candidate_t::STATUS_DEADLINE;
  m.message = f.S(40);
  m.objective = f.D();
  m.x = f.Ds(33);
  m.x_dim = 33;
  m.num_new_options = 2;
  m.feature_dim = 4;
  m.features = f.Ds(8);
  m.num_feature_values = 8;
  m.evaluations = f.I64();
  m.seconds = 1.25;
  const candidate_t d = RoundTrip(m);
  EXPECT_EQ(d.x, m.x);
  EXPECT_EQ(d.features, m.features);
  EXPECT_EQ(d.status, candidate_t::STATUS_DEADLINE);
  EXPECT_EQ(d.objective, m.objective);
  // The status constants are distinct.
  const std::set<int8_t> statuses{candidate_t::STATUS_CONVERGED, candidate_t::STATUS_NOT_CONVERGED,
                                  candidate_t::STATUS_DEADLINE, candidate_t::STATUS_FAILED,
                                  candidate_t::STATUS_REJECTED};
  EXPECT_EQ(statuses.size(), 5U);
}

TEST(LcmTypes, QueryRoundTrips) {
  Filler f(7);
  query_t m{};
  m.utime = f.I64();
  m.session_id = f.I64();
  m.query_id = f.I64();
  m.posterior_version = f.I64();
  m.domain = "lander";
  m.num_options = 3;
  m.feature_dim = 4;
  m.features = f.Ds(12);
  m.num_feature_values = 12;
  m.answer_model = "pick_best";
  m.trajectories_json = R"([{"states": [[0, 1], [2, 3]]}])";
  m.deadline_utime = 0;
  const query_t d = RoundTrip(m);
  EXPECT_EQ(d.features, m.features);
  EXPECT_EQ(d.trajectories_json, m.trajectories_json);
}

TEST(LcmTypes, AnswerAndAckRoundTrip) {
  Filler f(8);
  answer_t a{};
  a.utime = f.I64();
  a.session_id = f.I64();
  a.query_id = f.I64();
  a.interface_id = f.S();
  a.answer_model = "rank";
  a.num_options = 3;
  a.answer_indices = {2, 0, 1};
  a.num_answers = 3;
  const answer_t da = RoundTrip(a);
  EXPECT_EQ(da.answer_indices, a.answer_indices);
  EXPECT_EQ(da.interface_id, a.interface_id);

  answer_ack_t k{};
  k.utime = f.I64();
  k.session_id = f.I64();
  k.query_id = f.I64();
  k.interface_id = f.S();
  k.accepted = true;
  k.message = "stored";
  const answer_ack_t dk = RoundTrip(k);
  EXPECT_TRUE(dk.accepted);
  EXPECT_EQ(dk.message, "stored");
}

TEST(LcmTypes, SessionStatusRoundTrips) {
  Filler f(9);
  session_status_t m{};
  m.utime = f.I64();
  m.session_id = f.I64();
  m.domain = "fetch";
  m.state = "waiting_for_answer";
  m.query_index = f.I32();
  m.num_queries = f.I32();
  m.posterior_version = f.I64();
  m.workers_alive = f.I32();
  m.m_known = true;
  m.m = 0.875;
  m.message = f.S(50);
  const session_status_t d = RoundTrip(m);
  EXPECT_EQ(d.state, m.state);
  EXPECT_EQ(d.m, 0.875);
  EXPECT_TRUE(d.m_known);
}

TEST(LcmTypes, FingerprintsDifferAndForeignTypesFailToDecode) {
  const std::set<int64_t> hashes{
      worker_heartbeat_t::getHash(), sample_chunk_t::getHash(),  sample_resend_t::getHash(),
      query_request_t::getHash(),    work_request_t::getHash(),  work_grant_t::getHash(),
      candidate_t::getHash(),        query_t::getHash(),         answer_t::getHash(),
      answer_ack_t::getHash(),       session_status_t::getHash()};
  EXPECT_EQ(hashes.size(), 11U);

  work_request_t r{};
  r.worker_id = "w";
  const std::vector<uint8_t> bytes = Encode(r);
  work_grant_t g{};
  EXPECT_LT(g.decode(bytes.data(), 0, static_cast<int>(bytes.size())), 0);
}

// ---------------------------------------------------------------------------------------------
// Hardened decoders (lcmtypes/cmake/harden_lcm_header.cmake).

void PutBigEndianInt32(std::vector<uint8_t>& bytes, std::size_t offset, int32_t value) {
  const auto u = static_cast<uint32_t>(value);
  for (int i = 0; i < 4; ++i)
    bytes[offset + static_cast<std::size_t>(i)] = static_cast<uint8_t>(u >> (24 - 8 * i));
}

int32_t GetBigEndianInt32(const std::vector<uint8_t>& bytes, std::size_t offset) {
  uint32_t u = 0;
  for (int i = 0; i < 4; ++i) u = (u << 8) | bytes[offset + static_cast<std::size_t>(i)];
  return static_cast<int32_t>(u);
}

template <class T>
int DecodeBytes(const std::vector<uint8_t>& bytes) {
  T msg;
  return msg.decode(bytes.data(), 0, static_cast<int>(bytes.size()));
}

TEST(LcmTypesHardened, NegativeArrayLengthIsRefusedWithoutThrowing) {
  sample_chunk_t m{};
  m.values = {1.0, 2.0, 3.0};
  m.num_values = 3;
  std::vector<uint8_t> bytes = Encode(m);
  // num_values is the int32 right before the 3 doubles, which the auth fields follow
  // (auth_sender 8, auth_counter 8, auth_mac 32).
  const std::size_t at = bytes.size() - 48 - 3 * 8 - 4;
  ASSERT_EQ(GetBigEndianInt32(bytes, at), 3);
  PutBigEndianInt32(bytes, at, -5);
  // Unguarded, vector::resize(size_t(-5)) throws std::length_error.
  int status = 0;
  EXPECT_NO_THROW(status = DecodeBytes<sample_chunk_t>(bytes));
  EXPECT_LT(status, 0);
}

TEST(LcmTypesHardened, HugeArrayLengthIsRefusedBeforeAllocating) {
  worker_heartbeat_t m{};
  m.worker_id = "w";
  m.host = "";
  m.domains = {"driver"};
  m.num_domains = 1;
  std::vector<uint8_t> bytes = Encode(m);
  // hash 8, utime 8, session_id 8, worker_id 4+2, host 4+1, pid 4, threads 4 -> num_domains at 43.
  const std::size_t at = 43;
  ASSERT_EQ(GetBigEndianInt32(bytes, at), 1);
  PutBigEndianInt32(bytes, at, INT32_MAX);
  // Unguarded, resize() asks for 2^31 std::strings (64 GiB) and throws std::bad_alloc.
  int status = 0;
  EXPECT_NO_THROW(status = DecodeBytes<worker_heartbeat_t>(bytes));
  EXPECT_LT(status, 0);
}

TEST(LcmTypesHardened, ZeroOrNegativeStringLengthIsRefusedWithoutThrowing) {
  answer_ack_t m{};
  m.interface_id = "iface";
  m.message = "ok";
  const std::vector<uint8_t> good = Encode(m);
  // hash 8, utime 8, session_id 8, query_id 8 -> interface_id's length (with its NUL) at 32.
  const std::size_t at = 32;
  ASSERT_EQ(GetBigEndianInt32(good, at), 6);
  for (int32_t bad : {0, -1, INT32_MIN}) {
    std::vector<uint8_t> bytes = good;
    PutBigEndianInt32(bytes, at, bad);
    // Unguarded, std::string::assign(p, size_t(bad - 1)) throws std::length_error.
    int status = 0;
    EXPECT_NO_THROW(status = DecodeBytes<answer_ack_t>(bytes)) << bad;
    EXPECT_LT(status, 0) << bad;
  }
}

TEST(LcmTypesHardened, TruncatedMessagesFailEverywhere) {
  query_request_t m{};
  m.domain = "driver";
  m.fixed_features = {1, 2, 3, 4};
  m.num_fixed_feature_values = 4;
  const std::vector<uint8_t> bytes = Encode(m);
  for (std::size_t n = 0; n < bytes.size(); ++n) {
    const std::vector<uint8_t> cut(bytes.begin(), bytes.begin() + static_cast<std::ptrdiff_t>(n));
    int status = 0;
    EXPECT_NO_THROW(status = DecodeBytes<query_request_t>(cut)) << n;
    EXPECT_LT(status, 0) << "decoded from only " << n << " of " << bytes.size() << " bytes";
  }
}

}  // namespace

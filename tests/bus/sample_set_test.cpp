// Sample-set transfer: exact reassembly through lost, duplicated, reordered and corrupted chunks
// (with resends), version and session rules, and the sender's resend answers.

#include "bus/sample_set.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#include "bus/checksum.hpp"
#include "bus/validation.hpp"
#include "valid_messages.hpp"

namespace dempref::bus {
namespace {

using dempref_lcm::sample_chunk_t;
using dempref_lcm::sample_resend_t;
using testing::kSession;

Eigen::MatrixXd RandomSamples(int rows, int cols, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::MatrixXd m(rows, cols);
  for (int i = 0; i < rows; ++i) {
    for (int j = 0; j < cols; ++j) m(i, j) = n(rng);
  }
  return m;
}

// Bitwise equality: the transfer must not change a single bit.
bool SameBits(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return a.rows() == b.rows() && a.cols() == b.cols() &&
         std::memcmp(a.data(), b.data(), sizeof(double) * static_cast<std::size_t>(a.size())) == 0;
}

BusOptions Memq() {
  BusOptions options;
  options.url = "memq://";
  return options;
}

void FlipBit(sample_chunk_t& chunk, std::mt19937_64& rng) {
  // Mostly values, sometimes a header field: both must be caught by chunk_checksum.
  const int where = static_cast<int>(rng() % 10);
  const int bit = static_cast<int>(rng() % 64);
  if (where < 7 && !chunk.values.empty()) {
    double& v = chunk.values[rng() % chunk.values.size()];
    uint64_t bits;
    std::memcpy(&bits, &v, 8);
    bits ^= uint64_t{1} << bit;
    std::memcpy(&v, &bits, 8);
    // A flipped exponent bit may make Inf/NaN: also refused, by the finiteness check.
  } else if (where == 7) {
    chunk.set_checksum ^= int64_t{1} << bit;
  } else if (where == 8) {
    chunk.posterior_version ^= int64_t{1} << (bit % 8);
  } else {
    chunk.chunk_checksum ^= int64_t{1} << bit;
  }
}

TEST(SampleChunks, SplitIsExactAndEachChunkFitsADatagram) {
  const Eigen::MatrixXd samples = RandomSamples(50000, 4, 1);
  const std::vector<double> values = RowMajorValues(samples);
  ASSERT_EQ(values[4 * 123 + 2], samples(123, 2));  // row-major: sample 123, column 2
  const auto chunks = MakeSampleChunks(kSession, 0, 50000, 4, values);
  ASSERT_EQ(chunks.size(), 34U);  // 200,000 values / 6000
  EXPECT_EQ(chunks.back().values.size(), 2000U);
  const uint64_t set = HashDoubles(values.data(), values.size());
  std::vector<double> joined;
  for (const auto& c : chunks) {
    std::string why;
    EXPECT_TRUE(IsValid(c, &why)) << why;
    EXPECT_EQ(static_cast<uint64_t>(c.set_checksum), set);
    EXPECT_LT(c.getEncodedSize(), 60000);
    joined.insert(joined.end(), c.values.begin(), c.values.end());
  }
  EXPECT_EQ(joined, values);
}

TEST(SampleChunks, BadInputIsRefusedWithAReason) {
  std::vector<double> values(12, 1.0);
  EXPECT_THROW(MakeSampleChunks(kSession, 0, 4, 4, values), std::invalid_argument);
  EXPECT_THROW(MakeSampleChunks(0, 0, 3, 4, values), std::invalid_argument);
  EXPECT_THROW(MakeSampleChunks(kSession, -1, 3, 4, values), std::invalid_argument);
  EXPECT_THROW(MakeSampleChunks(kSession, 0, 3, 4, values, 0), std::invalid_argument);
  values[9] = std::numeric_limits<double>::infinity();
  try {
    MakeSampleChunks(kSession, 0, 3, 4, values);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("sample 2, column 1"), std::string::npos) << e.what();
  }
}

TEST(SampleSetReceiver, ReassemblesInAnyOrder) {
  const Eigen::MatrixXd samples = RandomSamples(1000, 3, 2);
  auto chunks = MakeSampleChunks(kSession, 4, 1000, 3, RowMajorValues(samples), 250);
  std::mt19937_64 rng(5);
  std::shuffle(chunks.begin(), chunks.end(), rng);
  SampleSetReceiver receiver(nullptr);
  int completed = 0;
  receiver.SetOnComplete([&](std::shared_ptr<const SampleSet> set) {
    ++completed;
    EXPECT_EQ(set->posterior_version, 4);
  });
  for (std::size_t i = 0; i < chunks.size(); ++i) {
    const ChunkResult r = receiver.Accept(chunks[i]);
    EXPECT_EQ(r, i + 1 < chunks.size() ? ChunkResult::kAdded : ChunkResult::kCompleted);
    EXPECT_EQ(receiver.complete(), i + 1 == chunks.size());
  }
  ASSERT_TRUE(receiver.complete());
  EXPECT_TRUE(SameBits(receiver.complete_set()->samples, samples));
  EXPECT_EQ(receiver.complete_set()->session_id, kSession);
  EXPECT_EQ(completed, 1);
  EXPECT_EQ(receiver.Accept(chunks[0]), ChunkResult::kDuplicate);
  EXPECT_FALSE(receiver.MakeResendRequest("w").has_value());
}

// A lossy, duplicating, reordering, corrupting channel with resends until complete.
TEST(SampleSetReceiver, SurvivesLossDuplicationReorderingAndCorruption) {
  for (unsigned seed = 1; seed <= 20; ++seed) {
    SCOPED_TRACE(seed);
    std::mt19937_64 rng(seed);
    const Eigen::MatrixXd samples = RandomSamples(5000, 4, seed);
    const auto chunks = MakeSampleChunks(kSession, 7, 5000, 4, RowMajorValues(samples), 600);
    SampleSetReceiver receiver(nullptr);
    receiver.Expect(kSession, 7);
    std::vector<int32_t> to_send;  // empty: the receiver knows nothing yet and asks for all
    int rounds = 0;
    while (!receiver.complete() && rounds < 200) {
      ++rounds;
      const auto request = receiver.MakeResendRequest("worker-1");
      ASSERT_TRUE(request.has_value());
      to_send.clear();
      if (request->request_all) {
        for (std::size_t i = 0; i < chunks.size(); ++i) to_send.push_back(static_cast<int32_t>(i));
      } else {
        to_send = request->chunk_indices;
      }
      std::vector<sample_chunk_t> wire;
      for (int32_t i : to_send) {
        const double p = std::uniform_real_distribution<double>(0, 1)(rng);
        sample_chunk_t c = chunks[static_cast<std::size_t>(i)];
        if (p < 0.3) continue;  // lost
        if (p < 0.45) FlipBit(c, rng);
        wire.push_back(c);
        if (p > 0.8) wire.push_back(chunks[static_cast<std::size_t>(i)]);  // duplicated
      }
      std::shuffle(wire.begin(), wire.end(), rng);
      for (const auto& c : wire) receiver.Accept(c);
    }
    ASSERT_TRUE(receiver.complete()) << "not complete after " << rounds << " rounds";
    EXPECT_TRUE(SameBits(receiver.complete_set()->samples, samples));
    EXPECT_GT(receiver.count(ChunkResult::kInvalid), 0);
    EXPECT_EQ(receiver.count(ChunkResult::kSetChecksumMismatch), 0);
    EXPECT_EQ(receiver.count(ChunkResult::kCompleted), 1);
  }
}

TEST(SampleSetReceiver, ChecksumCatchesEveryFlippedBitOfAValue) {
  const auto chunks =
      MakeSampleChunks(kSession, 1, 100, 4, RowMajorValues(RandomSamples(100, 4, 3)), 400);
  ASSERT_EQ(chunks.size(), 1U);
  for (std::size_t position : {std::size_t{0}, std::size_t{199}, std::size_t{399}}) {
    for (int bit = 0; bit < 64; ++bit) {
      sample_chunk_t c = chunks[0];
      uint64_t bits;
      std::memcpy(&bits, &c.values[position], 8);
      bits ^= uint64_t{1} << bit;
      std::memcpy(&c.values[position], &bits, 8);
      SampleSetReceiver receiver(nullptr);
      EXPECT_EQ(receiver.Accept(c), ChunkResult::kInvalid) << position << ":" << bit;
      EXPECT_FALSE(receiver.complete());
    }
  }
}

TEST(SampleSetReceiver, KeepsOnlyTheNewestVersion) {
  const Eigen::MatrixXd v1 = RandomSamples(100, 4, 11);
  const Eigen::MatrixXd v2 = RandomSamples(120, 4, 12);
  const auto c1 = MakeSampleChunks(kSession, 1, 100, 4, RowMajorValues(v1), 100);
  const auto c2 = MakeSampleChunks(kSession, 2, 120, 4, RowMajorValues(v2), 100);
  SampleSetReceiver receiver(nullptr);
  for (const auto& c : c1) receiver.Accept(c);
  ASSERT_TRUE(receiver.complete());
  const std::shared_ptr<const SampleSet> held = receiver.complete_set();

  EXPECT_EQ(receiver.Accept(c2[1]), ChunkResult::kAdded);
  EXPECT_FALSE(receiver.complete());         // v1 is no longer offered...
  EXPECT_TRUE(SameBits(held->samples, v1));  // ...but whoever holds it keeps it
  EXPECT_EQ(receiver.posterior_version(), 2);
  EXPECT_EQ(receiver.num_chunks(), 5);
  EXPECT_EQ(receiver.MissingChunks(), (std::vector<int32_t>{0, 2, 3, 4}));
  EXPECT_EQ(receiver.Accept(c1[0]), ChunkResult::kStale);
  for (const auto& c : c2) receiver.Accept(c);
  ASSERT_TRUE(receiver.complete());
  EXPECT_TRUE(SameBits(receiver.complete_set()->samples, v2));
  EXPECT_EQ(receiver.count(ChunkResult::kStale), 1);
}

TEST(SampleSetReceiver, SessionsAndConflictsAndSizeLimits) {
  const std::vector<double> values = RowMajorValues(RandomSamples(50, 4, 21));
  const auto mine = MakeSampleChunks(kSession, 1, 50, 4, values, 50);
  const auto theirs = MakeSampleChunks(kSession + 1, 9, 50, 4, values, 50);
  SampleSetReceiver receiver(nullptr);
  EXPECT_EQ(receiver.Accept(mine[0]), ChunkResult::kAdded);  // adopts kSession
  EXPECT_EQ(receiver.session_id(), kSession);
  EXPECT_EQ(receiver.Accept(theirs[0]), ChunkResult::kOtherSession);

  // Same session and version, another set: refused, the first one's chunks are kept.
  std::vector<double> other = values;
  other[0] += 1.0;
  const auto conflicting = MakeSampleChunks(kSession, 1, 50, 4, other, 50);
  EXPECT_EQ(receiver.Accept(conflicting[1]), ChunkResult::kConflict);
  EXPECT_EQ(receiver.chunks_received(), 1);

  // Switching session forgets everything.
  receiver.SetSession(kSession + 1);
  EXPECT_EQ(receiver.posterior_version(), -1);
  EXPECT_EQ(receiver.Accept(mine[1]), ChunkResult::kOtherSession);
  for (const auto& c : theirs) receiver.Accept(c);
  EXPECT_TRUE(receiver.complete());

  SampleSetReceiverOptions small;
  small.max_values = 100;
  SampleSetReceiver limited(nullptr, small);
  EXPECT_EQ(limited.Accept(mine[0]), ChunkResult::kTooLarge);  // 200 values
  EXPECT_EQ(limited.chunks_received(), 0);
}

TEST(SampleSetReceiver, ExpectMakesItAskForEverything) {
  SampleSetReceiver receiver(nullptr);
  EXPECT_FALSE(receiver.MakeResendRequest("w").has_value());  // knows of no set
  receiver.Expect(kSession, 3);
  auto request = receiver.MakeResendRequest("w");
  ASSERT_TRUE(request.has_value());
  EXPECT_TRUE(request->request_all);
  EXPECT_EQ(request->posterior_version, 3);
  EXPECT_EQ(request->session_id, kSession);
  std::string why;
  EXPECT_TRUE(IsValid(*request, &why)) << why;
  receiver.Expect(kSession, 2);  // older: ignored
  EXPECT_EQ(receiver.posterior_version(), 3);
  EXPECT_THROW(receiver.Expect(0, 1), std::invalid_argument);
}

TEST(SampleSetSender, RefusesOldVersionsAndBadSamples) {
  Bus bus(Memq());
  SampleSetSender sender(&bus, kSession);
  EXPECT_EQ(sender.posterior_version(), -1);
  sender.SetSamples(2, RandomSamples(10, 4, 1));
  EXPECT_THROW(sender.SetSamples(2, RandomSamples(10, 4, 1)), std::invalid_argument);
  EXPECT_THROW(sender.SetSamples(1, RandomSamples(10, 4, 1)), std::invalid_argument);
  Eigen::MatrixXd bad = RandomSamples(10, 4, 1);
  bad(3, 1) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(sender.SetSamples(3, bad), std::invalid_argument);
  EXPECT_EQ(sender.posterior_version(), 2);
  EXPECT_THROW(SampleSetSender(&bus, 0), std::invalid_argument);
  EXPECT_THROW(SampleSetSender(nullptr, kSession), std::invalid_argument);
}

TEST(SampleSetSender, AnswersResendRequests) {
  Bus bus(Memq());
  SampleSetSenderOptions options;
  options.values_per_chunk = 100;
  options.min_resend_interval_ms = 0;
  SampleSetSender sender(&bus, kSession, options);
  sender.SetSamples(5, RandomSamples(100, 4, 9));  // 4 chunks
  std::vector<int32_t> seen;
  bus.Subscribe<sample_chunk_t>([&](const sample_chunk_t& c) { seen.push_back(c.chunk_index); });

  sample_resend_t r = testing::ValidResend();
  r.posterior_version = 5;
  r.chunk_indices = {1, 3, 99};  // 99 does not exist: skipped
  EXPECT_EQ(sender.HandleResend(r), 2);
  r.posterior_version = 4;  // the worker is behind: it gets the whole newest set
  EXPECT_EQ(sender.HandleResend(r), 4);
  r.posterior_version = 6;  // from the future: ignored
  EXPECT_EQ(sender.HandleResend(r), 0);
  r.posterior_version = 5;
  r.session_id = kSession + 1;  // another session: ignored
  EXPECT_EQ(sender.HandleResend(r), 0);
  bus.HandleFor(0);
  EXPECT_EQ(seen, (std::vector<int32_t>{1, 3, 0, 1, 2, 3}));
  EXPECT_EQ(sender.stats().resend_requests, 2);
  EXPECT_EQ(sender.stats().resend_requests_ignored, 2);
  EXPECT_EQ(bus.Counters(kSampleResendChannel).drops.at("resend_other_session"), 1);
}

TEST(SampleSetSender, ThrottlesRepeatedResendsOfTheSameChunk) {
  Bus bus(Memq());
  SampleSetSenderOptions options;
  options.values_per_chunk = 100;
  options.min_resend_interval_ms = 60000;  // far longer than this test
  SampleSetSender sender(&bus, kSession, options);
  sender.SetSamples(1, RandomSamples(100, 4, 9));
  EXPECT_EQ(sender.PublishAll(), 4);  // PublishAll is never throttled...
  EXPECT_EQ(sender.PublishAll(), 4);
  sample_resend_t r = testing::ValidResend();
  r.posterior_version = 1;
  r.chunk_indices = {0, 2};
  EXPECT_EQ(sender.HandleResend(r), 0);  // ...resends within the interval are
  EXPECT_EQ(sender.stats().chunks_throttled, 2);
}

// The whole protocol over one memq bus: chunks dropped by a lossy relay, the receiver asks for
// what it misses with sample_resend_t, the sender answers, and a corrupted chunk on the wire is
// caught by the bus's validation.
TEST(SampleSetTransfer, OverABusWithResends) {
  Bus bus(Memq());
  SampleSetSenderOptions sender_options;
  sender_options.min_resend_interval_ms = 0;
  sender_options.chunk_channel = "RAW_CHUNKS";
  SampleSetSender sender(&bus, kSession, sender_options);
  SampleSetReceiver receiver(&bus);  // listens on SAMPLE_CHUNK

  // Relay RAW_CHUNKS -> SAMPLE_CHUNK, losing 40% and corrupting some (sent as raw bytes so the
  // publisher's own validation does not stop them).
  std::mt19937_64 rng(77);
  bus.Subscribe<sample_chunk_t>("RAW_CHUNKS", [&](const sample_chunk_t& c) {
    const double p = std::uniform_real_distribution<double>(0, 1)(rng);
    if (p < 0.4) return;
    sample_chunk_t copy = c;
    if (p < 0.5) {
      copy.values[0] = -copy.values[0] - 1.0;
      std::vector<uint8_t> bytes(static_cast<std::size_t>(copy.getEncodedSize()));
      copy.encode(bytes.data(), 0, static_cast<int>(bytes.size()));
      bus.PublishRaw(kSampleChunkChannel, bytes.data(), static_cast<int>(bytes.size()));
      return;
    }
    bus.Publish(kSampleChunkChannel, copy);
  });

  const Eigen::MatrixXd samples = RandomSamples(50000, 4, 8);
  sender.SetSamples(0, samples);
  sender.PublishAll();
  int requests = 0;
  while (!receiver.complete() && requests < 100) {
    bus.HandleFor(0);
    if (!receiver.complete() && receiver.RequestMissing("worker-9")) ++requests;
  }
  bus.HandleFor(0);
  ASSERT_TRUE(receiver.complete());
  EXPECT_TRUE(SameBits(receiver.complete_set()->samples, samples));
  EXPECT_GT(requests, 0);
  EXPECT_GT(sender.stats().chunks_resent, 0);
  EXPECT_GT(bus.Counters(kSampleChunkChannel).invalid, 0);
  EXPECT_NE(bus.Counters(kSampleChunkChannel).last_problem.find("chunk_checksum"),
            std::string::npos);
}

}  // namespace
}  // namespace dempref::bus

#pragma once
// Sample-set transfer. A posterior sample set (S x F doubles, 1.6 MB for 50,000 x 4) travels as
// sample_chunk_t messages of ~48 kB, each small enough for one UDP datagram, so one lost fragment
// costs one chunk. Each chunk carries its own checksum and the whole set's; receivers reassemble
// per (session_id, posterior_version), keep only the newest version, and ask for missing chunks
// with sample_resend_t. Lost, duplicated, reordered and corrupted chunks are all harmless.

#include <Eigen/Core>
#include <array>
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "bus/bus.hpp"
#include "bus/messages.hpp"

namespace dempref::bus {

// A complete, verified sample set. Immutable once made, so worker threads can share it through a
// shared_ptr while a newer version streams in.
struct SampleSet {
  int64_t session_id = 0;
  int64_t posterior_version = -1;
  uint64_t checksum = 0;    // set_checksum of the row-major values
  Eigen::MatrixXd samples;  // num_samples x dim, one sample w per row
};

// 6000 doubles = 48 kB of values per chunk.
inline constexpr int32_t kDefaultValuesPerChunk = 6000;

// Splits a row-major set into checksummed chunks (what SampleSetSender publishes). Throws
// std::invalid_argument for sizes that do not match or non-finite values (naming the first).
std::vector<dempref_lcm::sample_chunk_t> MakeSampleChunks(
    int64_t session_id, int64_t posterior_version, int32_t num_samples, int32_t dim,
    const std::vector<double>& row_major, int32_t values_per_chunk = kDefaultValuesPerChunk);

// Row-major copy of a matrix (one sample per row), the order chunks carry.
std::vector<double> RowMajorValues(const Eigen::Ref<const Eigen::MatrixXd>& samples);

struct SampleSetSenderOptions {
  // Values per chunk (1..kMaxValuesPerChunk); keep chunks under ~60 kB for one datagram each.
  int32_t values_per_chunk = kDefaultValuesPerChunk;
  // A chunk sent less than this long ago is not sent again for a resend request: workers that all
  // missed the same multicast chunk get one resend, not one each. 0 = resend every time.
  int min_resend_interval_ms = 20;
  // Short channel names on the bus.
  std::string chunk_channel = kSampleChunkChannel;
  std::string resend_channel = kSampleResendChannel;

  bool IsValid(std::string* why) const;
};

// Coordinator side: owns the newest set's chunks, publishes them and answers resend requests.
// Thread-safe: SetSamples/Publish* may run on another thread than the bus pump.
class SampleSetSender {
 public:
  struct Stats {
    int64_t chunks_published = 0;         // all sends, first and resent
    int64_t resend_requests = 0;          // requests of this session answered
    int64_t resend_requests_ignored = 0;  // other session, newer version than held, or no set yet
    int64_t chunks_resent = 0;
    int64_t chunks_throttled = 0;  // skipped by min_resend_interval_ms
  };

  // Subscribes to resend requests on bus, which must outlive the sender. session_id != 0.
  SampleSetSender(Bus* bus, int64_t session_id, SampleSetSenderOptions options = {});
  ~SampleSetSender();
  SampleSetSender(const SampleSetSender&) = delete;
  SampleSetSender& operator=(const SampleSetSender&) = delete;

  // Makes samples (S x F, one sample per row) the set of posterior_version, which must be greater
  // than the previous one; returns its set checksum. Does not publish: call PublishAll().
  uint64_t SetSamples(int64_t posterior_version, const Eigen::Ref<const Eigen::MatrixXd>& samples);
  // The same from row-major values (num_samples * dim of them).
  uint64_t SetSamplesRowMajor(int64_t posterior_version, int32_t num_samples, int32_t dim,
                              const std::vector<double>& row_major);

  // Publishes every chunk of the current set; returns how many were sent.
  int PublishAll();
  // Publishes the listed chunks (indices outside the set are skipped); returns how many were sent.
  int PublishChunks(const std::vector<int32_t>& indices);
  // Answers one resend request: the listed chunks, or all of them when request_all is set or the
  // request is for an older version (the worker is behind and needs the newest set). Returns the
  // number of chunks sent. The bus subscription calls this; it is public for tests.
  int HandleResend(const dempref_lcm::sample_resend_t& request);

  int64_t session_id() const { return session_id_; }
  // -1 before the first SetSamples().
  int64_t posterior_version() const;
  uint64_t checksum() const;
  int32_t num_chunks() const;
  // Copies of the current chunks (tests, or a transport of your own).
  std::vector<dempref_lcm::sample_chunk_t> chunks() const;
  Stats stats() const;

 private:
  using Clock = std::chrono::steady_clock;
  int PublishLocked(const std::vector<int32_t>& indices, bool throttle);

  Bus* bus_;
  const int64_t session_id_;
  const SampleSetSenderOptions options_;
  mutable std::mutex mutex_;
  int64_t version_ = -1;
  uint64_t checksum_ = 0;
  std::vector<dempref_lcm::sample_chunk_t> chunks_;
  std::vector<Clock::time_point> last_sent_;
  Stats stats_;
  Bus::SubscriptionId subscription_ = 0;
};

// What Accept() did with a chunk.
enum class ChunkResult {
  kAdded,                // stored; the set is still incomplete
  kCompleted,            // stored and the set is now complete and verified
  kDuplicate,            // already held
  kStale,                // older version than the newest seen
  kOtherSession,         // another session's chunk
  kInvalid,              // failed IsValid() (bad sizes, NaN, chunk checksum mismatch)
  kConflict,             // same version but another set (checksum or shape differs)
  kTooLarge,             // the set would exceed SampleSetReceiverOptions::max_values
  kSetChecksumMismatch,  // all chunks held but the whole set's checksum failed: starts over
};
inline constexpr int kNumChunkResults = 9;
const char* ToString(ChunkResult result);

struct SampleSetReceiverOptions {
  // Short channel names on the bus.
  std::string chunk_channel = kSampleChunkChannel;
  std::string resend_channel = kSampleResendChannel;
  // Largest set accepted, in doubles (guards memory against a hostile header): 32 Mi = 256 MiB.
  int64_t max_values = int64_t{1} << 25;

  bool IsValid(std::string* why) const;
};

// Worker side: reassembles the newest version's set. Thread-safe: complete_set() and the queries
// may be called from any thread; the bus subscription runs on the bus pump thread.
class SampleSetReceiver {
 public:
  // Subscribes to chunks on bus (which must outlive the receiver). bus may be nullptr: then feed
  // chunks with Accept() and send MakeResendRequest() yourself.
  explicit SampleSetReceiver(Bus* bus, SampleSetReceiverOptions options = {});
  ~SampleSetReceiver();
  SampleSetReceiver(const SampleSetReceiver&) = delete;
  SampleSetReceiver& operator=(const SampleSetReceiver&) = delete;

  // Takes only this session's chunks from now on and forgets any other session's state.
  // 0 = adopt the session of the next chunk (the initial mode).
  void SetSession(int64_t session_id);
  // Announces that posterior_version of session_id exists (from a query_request_t), so that a
  // receiver that got none of its chunks asks for all of them. Older versions are ignored.
  void Expect(int64_t session_id, int64_t posterior_version);
  // Takes one chunk (the bus subscription calls this).
  ChunkResult Accept(const dempref_lcm::sample_chunk_t& chunk);

  // The newest version's set once complete and verified; nullptr until then.
  std::shared_ptr<const SampleSet> complete_set() const;
  bool complete() const;
  int64_t session_id() const;
  // Newest version seen or expected; -1 = none.
  int64_t posterior_version() const;
  // set_checksum of that version; 0 until one of its chunks arrived.
  uint64_t checksum() const;
  // Chunks in that version (0 = none of its chunks arrived yet) and how many are held.
  int32_t num_chunks() const;
  int32_t chunks_received() const;
  // Indices still missing (empty when complete or when the version's shape is not known yet).
  std::vector<int32_t> MissingChunks() const;
  // The sample_resend_t to send, or nullopt when nothing is missing or no version is known.
  std::optional<dempref_lcm::sample_resend_t> MakeResendRequest(const std::string& worker_id) const;
  // Publishes MakeResendRequest() on the bus; returns whether a request went out.
  bool RequestMissing(const std::string& worker_id);
  // Called (on the thread calling Accept, without locks held) with each newly completed set.
  void SetOnComplete(std::function<void(std::shared_ptr<const SampleSet>)> callback);
  // How often Accept() returned result.
  int64_t count(ChunkResult result) const;

 private:
  void ResetLocked(int64_t version);

  Bus* bus_;
  const SampleSetReceiverOptions options_;
  mutable std::mutex mutex_;
  int64_t session_id_ = 0;
  int64_t version_ = -1;
  // Shape of version_, known once one of its chunks arrived.
  bool shape_known_ = false;
  uint64_t set_checksum_ = 0;
  int32_t num_samples_ = 0;
  int32_t dim_ = 0;
  int32_t values_per_chunk_ = 0;
  int32_t num_chunks_ = 0;
  int32_t received_ = 0;
  std::vector<double> buffer_;
  std::vector<bool> have_;
  std::shared_ptr<const SampleSet> complete_;
  std::function<void(std::shared_ptr<const SampleSet>)> on_complete_;
  std::array<int64_t, kNumChunkResults> counts_{};
  Bus::SubscriptionId subscription_ = 0;
};

}  // namespace dempref::bus

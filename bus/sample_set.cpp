#include "bus/sample_set.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "bus/checksum.hpp"
#include "bus/ids.hpp"
#include "bus/validation.hpp"

namespace dempref::bus {
namespace {

using dempref_lcm::sample_chunk_t;
using dempref_lcm::sample_resend_t;
using RowMajorMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

bool ChannelOk(const std::string& name) {
  if (name.empty()) return false;
  return std::all_of(name.begin(), name.end(), [](char c) {
    return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_';
  });
}

}  // namespace

std::vector<sample_chunk_t> MakeSampleChunks(int64_t session_id, int64_t posterior_version,
                                             int32_t num_samples, int32_t dim,
                                             const std::vector<double>& row_major,
                                             int32_t values_per_chunk) {
  const char* where = "MakeSampleChunks";
  if (session_id == 0)
    throw std::invalid_argument(std::string(where) + ": session_id must be non-zero");
  if (posterior_version < 0)
    throw std::invalid_argument(std::string(where) + ": posterior_version must be >= 0");
  if (num_samples < 1 || dim < 1 || dim > kMaxFeatureDim) {
    throw std::invalid_argument(std::string(where) + ": shape " + std::to_string(num_samples) +
                                " x " + std::to_string(dim) + " is not >= 1 x [1, " +
                                std::to_string(kMaxFeatureDim) + "]");
  }
  if (values_per_chunk < 1 || values_per_chunk > kMaxValuesPerChunk) {
    throw std::invalid_argument(std::string(where) + ": values_per_chunk " +
                                std::to_string(values_per_chunk) + " is outside [1, " +
                                std::to_string(kMaxValuesPerChunk) + "]");
  }
  const int64_t total = static_cast<int64_t>(num_samples) * dim;
  if (static_cast<int64_t>(row_major.size()) != total) {
    throw std::invalid_argument(std::string(where) + ": " + std::to_string(row_major.size()) +
                                " values for a " + std::to_string(num_samples) + " x " +
                                std::to_string(dim) + " set");
  }
  for (std::size_t i = 0; i < row_major.size(); ++i) {
    if (!std::isfinite(row_major[i])) {
      throw std::invalid_argument(std::string(where) + ": sample " + std::to_string(i / dim) +
                                  ", column " + std::to_string(i % dim) + " is not finite");
    }
  }
  const int64_t num_chunks = (total + values_per_chunk - 1) / values_per_chunk;
  if (num_chunks > INT32_MAX) throw std::invalid_argument(std::string(where) + ": too many chunks");
  const uint64_t set_checksum = HashDoubles(row_major.data(), row_major.size());

  std::vector<sample_chunk_t> chunks(static_cast<std::size_t>(num_chunks));
  for (int64_t k = 0; k < num_chunks; ++k) {
    sample_chunk_t& c = chunks[static_cast<std::size_t>(k)];
    c.utime = 0;
    c.session_id = session_id;
    c.posterior_version = posterior_version;
    c.set_checksum = static_cast<int64_t>(set_checksum);
    c.num_samples = num_samples;
    c.dim = dim;
    c.values_per_chunk = values_per_chunk;
    c.num_chunks = static_cast<int32_t>(num_chunks);
    c.chunk_index = static_cast<int32_t>(k);
    const int64_t first = k * values_per_chunk;
    const int64_t count = std::min<int64_t>(values_per_chunk, total - first);
    c.values.assign(row_major.begin() + first, row_major.begin() + first + count);
    c.num_values = static_cast<int32_t>(count);
    c.chunk_checksum = static_cast<int64_t>(ChunkChecksum(c));
  }
  return chunks;
}

std::vector<double> RowMajorValues(const Eigen::Ref<const Eigen::MatrixXd>& samples) {
  std::vector<double> values(static_cast<std::size_t>(samples.size()));
  Eigen::Map<RowMajorMatrix>(values.data(), samples.rows(), samples.cols()) = samples;
  return values;
}

// ---------------------------------------------------------------------------------------------
// Sender

bool SampleSetSenderOptions::IsValid(std::string* why) const {
  auto fail = [&](std::string text) {
    if (why != nullptr) *why = std::move(text);
    return false;
  };
  if (values_per_chunk < 1 || values_per_chunk > kMaxValuesPerChunk) {
    return fail("SampleSetSenderOptions.values_per_chunk " + std::to_string(values_per_chunk) +
                " is outside [1, " + std::to_string(kMaxValuesPerChunk) + "]");
  }
  if (min_resend_interval_ms < 0)
    return fail("SampleSetSenderOptions.min_resend_interval_ms must be >= 0");
  if (!ChannelOk(chunk_channel) || !ChannelOk(resend_channel)) {
    return fail("SampleSetSenderOptions: channel names must be letters, digits and '_'");
  }
  return true;
}

SampleSetSender::SampleSetSender(Bus* bus, int64_t session_id, SampleSetSenderOptions options)
    : bus_(bus), session_id_(session_id), options_(std::move(options)) {
  if (bus_ == nullptr) throw std::invalid_argument("SampleSetSender: bus is null");
  if (session_id_ == 0) throw std::invalid_argument("SampleSetSender: session_id must be non-zero");
  std::string why;
  if (!options_.IsValid(&why)) throw std::invalid_argument("SampleSetSender: " + why);
  subscription_ = bus_->Subscribe<sample_resend_t>(
      options_.resend_channel, [this](const sample_resend_t& request) { HandleResend(request); });
}

SampleSetSender::~SampleSetSender() {
  try {
    bus_->Unsubscribe(subscription_);
  } catch (const std::exception& e) {
    spdlog::warn("SampleSetSender: unsubscribe failed: {}", e.what());
  }
}

uint64_t SampleSetSender::SetSamples(int64_t posterior_version,
                                     const Eigen::Ref<const Eigen::MatrixXd>& samples) {
  if (samples.rows() > INT32_MAX || samples.cols() > INT32_MAX) {
    throw std::invalid_argument("SampleSetSender::SetSamples: matrix too large");
  }
  return SetSamplesRowMajor(posterior_version, static_cast<int32_t>(samples.rows()),
                            static_cast<int32_t>(samples.cols()), RowMajorValues(samples));
}

uint64_t SampleSetSender::SetSamplesRowMajor(int64_t posterior_version, int32_t num_samples,
                                             int32_t dim, const std::vector<double>& row_major) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (posterior_version <= version_) {
      throw std::invalid_argument("SampleSetSender::SetSamples: posterior_version " +
                                  std::to_string(posterior_version) + " is not newer than " +
                                  std::to_string(version_));
    }
  }
  // Chunking and hashing happen outside the lock: resends of the old set keep flowing meanwhile.
  std::vector<sample_chunk_t> chunks = MakeSampleChunks(session_id_, posterior_version, num_samples,
                                                        dim, row_major, options_.values_per_chunk);
  std::lock_guard<std::mutex> lock(mutex_);
  if (posterior_version <= version_) {
    throw std::invalid_argument("SampleSetSender::SetSamples: a newer set arrived meanwhile");
  }
  version_ = posterior_version;
  checksum_ = static_cast<uint64_t>(chunks.front().set_checksum);
  chunks_ = std::move(chunks);
  last_sent_.assign(chunks_.size(), Clock::time_point::min());
  return checksum_;
}

int SampleSetSender::PublishLocked(const std::vector<int32_t>& indices, bool throttle) {
  const Clock::time_point now = Clock::now();
  const auto interval = std::chrono::milliseconds(options_.min_resend_interval_ms);
  int sent = 0;
  for (int32_t index : indices) {
    if (index < 0 || index >= static_cast<int32_t>(chunks_.size())) continue;
    const auto i = static_cast<std::size_t>(index);
    if (throttle && last_sent_[i] != Clock::time_point::min() && now - last_sent_[i] < interval) {
      ++stats_.chunks_throttled;
      continue;
    }
    chunks_[i].utime = NowUtime();
    bus_->Publish(options_.chunk_channel, chunks_[i]);
    last_sent_[i] = now;
    ++stats_.chunks_published;
    ++sent;
  }
  return sent;
}

int SampleSetSender::PublishAll() {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<int32_t> all(chunks_.size());
  for (std::size_t i = 0; i < all.size(); ++i) all[i] = static_cast<int32_t>(i);
  return PublishLocked(all, false);
}

int SampleSetSender::PublishChunks(const std::vector<int32_t>& indices) {
  std::lock_guard<std::mutex> lock(mutex_);
  return PublishLocked(indices, false);
}

int SampleSetSender::HandleResend(const sample_resend_t& request) {
  std::lock_guard<std::mutex> lock(mutex_);
  const char* ignored = nullptr;
  if (request.session_id != session_id_) {
    ignored = "resend_other_session";
  } else if (version_ < 0) {
    ignored = "resend_before_any_set";
  } else if (request.posterior_version > version_) {
    ignored = "resend_unknown_version";
  }
  if (ignored != nullptr) {
    ++stats_.resend_requests_ignored;
    bus_->CountDrop(
        options_.resend_channel, ignored,
        request.worker_id + " asked for version " + std::to_string(request.posterior_version));
    return 0;
  }
  ++stats_.resend_requests;
  std::vector<int32_t> indices;
  if (request.request_all || request.posterior_version < version_) {
    indices.resize(chunks_.size());
    for (std::size_t i = 0; i < indices.size(); ++i) indices[i] = static_cast<int32_t>(i);
  } else {
    indices = request.chunk_indices;
  }
  const int sent = PublishLocked(indices, options_.min_resend_interval_ms > 0);
  stats_.chunks_resent += sent;
  return sent;
}

int64_t SampleSetSender::posterior_version() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return version_;
}

uint64_t SampleSetSender::checksum() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return checksum_;
}

int32_t SampleSetSender::num_chunks() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return static_cast<int32_t>(chunks_.size());
}

std::vector<sample_chunk_t> SampleSetSender::chunks() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return chunks_;
}

SampleSetSender::Stats SampleSetSender::stats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return stats_;
}

// ---------------------------------------------------------------------------------------------
// Receiver

const char* ToString(ChunkResult result) {
  switch (result) {
    case ChunkResult::kAdded:
      return "added";
    case ChunkResult::kCompleted:
      return "completed";
    case ChunkResult::kDuplicate:
      return "duplicate";
    case ChunkResult::kStale:
      return "stale_version";
    case ChunkResult::kOtherSession:
      return "other_session";
    case ChunkResult::kInvalid:
      return "invalid";
    case ChunkResult::kConflict:
      return "conflicting_set";
    case ChunkResult::kTooLarge:
      return "too_large";
    case ChunkResult::kSetChecksumMismatch:
      return "set_checksum_mismatch";
  }
  return "unknown";
}

bool SampleSetReceiverOptions::IsValid(std::string* why) const {
  auto fail = [&](std::string text) {
    if (why != nullptr) *why = std::move(text);
    return false;
  };
  if (!ChannelOk(chunk_channel) || !ChannelOk(resend_channel)) {
    return fail("SampleSetReceiverOptions: channel names must be letters, digits and '_'");
  }
  if (max_values < 1) return fail("SampleSetReceiverOptions.max_values must be >= 1");
  return true;
}

SampleSetReceiver::SampleSetReceiver(Bus* bus, SampleSetReceiverOptions options)
    : bus_(bus), options_(std::move(options)) {
  std::string why;
  if (!options_.IsValid(&why)) throw std::invalid_argument("SampleSetReceiver: " + why);
  if (bus_ != nullptr) {
    subscription_ = bus_->Subscribe<sample_chunk_t>(
        options_.chunk_channel, [this](const sample_chunk_t& chunk) {
          const ChunkResult result = Accept(chunk);
          if (result != ChunkResult::kAdded && result != ChunkResult::kCompleted) {
            bus_->CountDrop(options_.chunk_channel, ToString(result),
                            "chunk " + std::to_string(chunk.chunk_index) + " of version " +
                                std::to_string(chunk.posterior_version));
          }
        });
  }
}

SampleSetReceiver::~SampleSetReceiver() {
  if (bus_ == nullptr) return;
  try {
    bus_->Unsubscribe(subscription_);
  } catch (const std::exception& e) {
    spdlog::warn("SampleSetReceiver: unsubscribe failed: {}", e.what());
  }
}

void SampleSetReceiver::ResetLocked(int64_t version) {
  version_ = version;
  shape_known_ = false;
  set_checksum_ = 0;
  num_samples_ = dim_ = values_per_chunk_ = num_chunks_ = received_ = 0;
  buffer_ = {};
  have_ = {};
  complete_.reset();
}

void SampleSetReceiver::SetSession(int64_t session_id) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (session_id == session_id_) return;
  session_id_ = session_id;
  ResetLocked(-1);
}

void SampleSetReceiver::Expect(int64_t session_id, int64_t posterior_version) {
  if (session_id == 0 || posterior_version < 0) {
    throw std::invalid_argument("SampleSetReceiver::Expect: session " + std::to_string(session_id) +
                                ", version " + std::to_string(posterior_version) + " is not a set");
  }
  std::lock_guard<std::mutex> lock(mutex_);
  if (session_id != session_id_) {
    session_id_ = session_id;
    ResetLocked(-1);
  }
  if (posterior_version > version_) ResetLocked(posterior_version);
}

ChunkResult SampleSetReceiver::Accept(const sample_chunk_t& chunk) {
  std::shared_ptr<const SampleSet> finished;
  std::function<void(std::shared_ptr<const SampleSet>)> callback;
  ChunkResult result;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    result = [&]() {
      std::string why;
      if (!IsValid(chunk, &why)) return ChunkResult::kInvalid;
      if (session_id_ == 0) {
        session_id_ = chunk.session_id;
        ResetLocked(-1);
      }
      if (chunk.session_id != session_id_) return ChunkResult::kOtherSession;
      if (chunk.posterior_version < version_) return ChunkResult::kStale;
      if (chunk.posterior_version > version_) ResetLocked(chunk.posterior_version);

      if (!shape_known_) {
        const int64_t total = static_cast<int64_t>(chunk.num_samples) * chunk.dim;
        if (total > options_.max_values) return ChunkResult::kTooLarge;
        shape_known_ = true;
        set_checksum_ = static_cast<uint64_t>(chunk.set_checksum);
        num_samples_ = chunk.num_samples;
        dim_ = chunk.dim;
        values_per_chunk_ = chunk.values_per_chunk;
        num_chunks_ = chunk.num_chunks;
        received_ = 0;
        buffer_.assign(static_cast<std::size_t>(total), 0.0);
        have_.assign(static_cast<std::size_t>(num_chunks_), false);
      } else if (static_cast<uint64_t>(chunk.set_checksum) != set_checksum_ ||
                 chunk.num_samples != num_samples_ || chunk.dim != dim_ ||
                 chunk.values_per_chunk != values_per_chunk_) {
        // IsValid() tied num_chunks to the shape, so the shape and checksum cover it.
        return ChunkResult::kConflict;
      }
      const auto index = static_cast<std::size_t>(chunk.chunk_index);
      if (complete_ || have_[index]) return ChunkResult::kDuplicate;
      std::copy(chunk.values.begin(), chunk.values.end(),
                buffer_.begin() + static_cast<std::ptrdiff_t>(index) * values_per_chunk_);
      have_[index] = true;
      ++received_;
      if (received_ < num_chunks_) return ChunkResult::kAdded;

      if (HashDoubles(buffer_.data(), buffer_.size()) != set_checksum_) {
        // Only a chunk-checksum collision or a sender bug gets here; start the version over.
        spdlog::warn(
            "SampleSetReceiver: version {} reassembled with a wrong set checksum; asking again",
            version_);
        have_.assign(have_.size(), false);
        received_ = 0;
        return ChunkResult::kSetChecksumMismatch;
      }
      auto set = std::make_shared<SampleSet>();
      set->session_id = session_id_;
      set->posterior_version = version_;
      set->checksum = set_checksum_;
      set->samples = Eigen::Map<const RowMajorMatrix>(buffer_.data(), num_samples_, dim_);
      buffer_ = {};
      complete_ = set;
      finished = complete_;
      callback = on_complete_;
      return ChunkResult::kCompleted;
    }();
    ++counts_[static_cast<std::size_t>(result)];
  }
  if (finished && callback) callback(finished);
  return result;
}

std::shared_ptr<const SampleSet> SampleSetReceiver::complete_set() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return complete_;
}

bool SampleSetReceiver::complete() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return complete_ != nullptr;
}

int64_t SampleSetReceiver::session_id() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return session_id_;
}

int64_t SampleSetReceiver::posterior_version() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return version_;
}

uint64_t SampleSetReceiver::checksum() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return set_checksum_;
}

int32_t SampleSetReceiver::num_chunks() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return num_chunks_;
}

int32_t SampleSetReceiver::chunks_received() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return received_;
}

std::vector<int32_t> SampleSetReceiver::MissingChunks() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<int32_t> missing;
  if (!shape_known_ || complete_) return missing;
  for (std::size_t i = 0; i < have_.size(); ++i) {
    if (!have_[i]) missing.push_back(static_cast<int32_t>(i));
  }
  return missing;
}

std::optional<sample_resend_t> SampleSetReceiver::MakeResendRequest(
    const std::string& worker_id) const {
  std::lock_guard<std::mutex> lock(mutex_);
  if (session_id_ == 0 || version_ < 0 || complete_) return std::nullopt;
  sample_resend_t request{};
  request.utime = NowUtime();
  request.session_id = session_id_;
  request.posterior_version = version_;
  request.worker_id = worker_id;
  request.request_all = !shape_known_;
  if (shape_known_) {
    for (std::size_t i = 0; i < have_.size() && request.chunk_indices.size() < kMaxResendIndices;
         ++i) {
      if (!have_[i]) request.chunk_indices.push_back(static_cast<int32_t>(i));
    }
  }
  request.num_indices = static_cast<int32_t>(request.chunk_indices.size());
  return request;
}

bool SampleSetReceiver::RequestMissing(const std::string& worker_id) {
  if (bus_ == nullptr) throw std::logic_error("SampleSetReceiver::RequestMissing: no bus");
  std::optional<sample_resend_t> request = MakeResendRequest(worker_id);
  if (!request) return false;
  bus_->Publish(options_.resend_channel, std::move(*request));
  return true;
}

void SampleSetReceiver::SetOnComplete(
    std::function<void(std::shared_ptr<const SampleSet>)> callback) {
  std::lock_guard<std::mutex> lock(mutex_);
  on_complete_ = std::move(callback);
}

int64_t SampleSetReceiver::count(ChunkResult result) const {
  std::lock_guard<std::mutex> lock(mutex_);
  return counts_[static_cast<std::size_t>(result)];
}

}  // namespace dempref::bus

// dempref-inject: publishes hostile and malformed traffic on every channel of a session, for the
// robustness tests: random bytes, messages of the wrong type, truncated encodings and trailing
// bytes, NaN values, sizes that contradict the declared dimensions, well-formed messages of other
// sessions, messages of the real session with stale or unknown request ids, versions and query ids,
// and replays of real messages it overheard (duplicates). All of it is signed with its key, so it
// reaches the decoders and validators (what a key holder's bug could send). It never forges what
// a receiver could not tell from the real thing (an answer to the open query, a "done" status of
// the real session) - except with --forge: then it sends exactly such plausible messages of the
// live session on every channel (signed with a wrong key, or unsigned with --insecure) and
// byte-identical replays of real messages, which only the MAC and the replay windows can stop.

#include <spdlog/spdlog.h>

#include <CLI/CLI.hpp>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <random>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "bus/bus.hpp"
#include "bus/ids.hpp"
#include "bus/sample_set.hpp"
#include "service/service_common.hpp"
#include "service/service_flags.hpp"

namespace dempref {
namespace {

using namespace dempref_lcm;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr char kInjectedMark[] = R"({"injected": true})";

// The channels, in the order the injector takes turns on them.
enum class Channel {
  kWorkerHeartbeat,
  kSampleChunk,
  kSampleResend,
  kQueryRequest,
  kWorkRequest,
  kWorkGrant,
  kCandidate,
  kQuery,
  kAnswer,
  kAnswerAck,
  kSessionStatus,
  kSpeculativeSampleChunk,  // the speculative next query's sample sets (their own numbering)
  kSpeculativeSampleResend,
};
constexpr int kNumChannels = static_cast<int>(Channel::kSpeculativeSampleResend) + 1;

bool IsSpeculative(Channel c) {
  return c == Channel::kSpeculativeSampleChunk || c == Channel::kSpeculativeSampleResend;
}

// The kinds of hostile traffic, in the order the injector cycles through them (the --stats keys).
enum class Category {
  kRandomBytes,
  kWrongType,
  kTruncated,
  kNan,
  kWrongSizes,
  kOtherSession,
  kStale,
  kReplay,
  kForged,  // --forge only: plausible messages of the live session
};
constexpr int kNumCategories = static_cast<int>(Category::kReplay) + 1;

const char* ChannelName(Channel c) {
  switch (c) {
    case Channel::kWorkerHeartbeat:
      return bus::kWorkerHeartbeatChannel;
    case Channel::kSampleChunk:
      return bus::kSampleChunkChannel;
    case Channel::kSampleResend:
      return bus::kSampleResendChannel;
    case Channel::kQueryRequest:
      return bus::kQueryRequestChannel;
    case Channel::kWorkRequest:
      return bus::kWorkRequestChannel;
    case Channel::kWorkGrant:
      return bus::kWorkGrantChannel;
    case Channel::kCandidate:
      return bus::kCandidateChannel;
    case Channel::kQuery:
      return bus::kQueryChannel;
    case Channel::kAnswer:
      return bus::kAnswerChannel;
    case Channel::kAnswerAck:
      return bus::kAnswerAckChannel;
    case Channel::kSessionStatus:
      return bus::kSessionStatusChannel;
    case Channel::kSpeculativeSampleChunk:
      return bus::kSpeculativeSampleChunkChannel;
    case Channel::kSpeculativeSampleResend:
      return bus::kSpeculativeSampleResendChannel;
  }
  return "?";
}

const char* CategoryName(Category category) {
  switch (category) {
    case Category::kRandomBytes:
      return "random_bytes";
    case Category::kWrongType:
      return "wrong_type";
    case Category::kTruncated:
      return "truncated";
    case Category::kNan:
      return "nan";
    case Category::kWrongSizes:
      return "wrong_sizes";
    case Category::kOtherSession:
      return "other_session";
    case Category::kStale:
      return "stale";
    case Category::kReplay:
      return "replay";
    case Category::kForged:
      return "forged";
  }
  return "?";
}

template <class T>
std::vector<uint8_t> Encode(T msg) {
  if constexpr (bus::internal::HasSetLengths<T>::value) bus::SetLengths(&msg);
  std::vector<uint8_t> bytes(static_cast<std::size_t>(msg.getEncodedSize()));
  msg.encode(bytes.data(), 0, static_cast<int>(bytes.size()));
  return bytes;
}

class Injector {
 public:
  // Listens on `listen` and sends on `send` (the same bus, or for --forge an unkeyed listener
  // beside a sender with the wrong key or none); what `send` sent itself is never learnt from.
  Injector(bus::Bus* listen, bus::Bus* send, uint64_t seed)
      : bus_(send), own_sender_(send->sender_id()), rng_(seed) {
    listen->Subscribe<session_status_t>([this](const session_status_t& m) {
      if (Own(m)) return;
      if (fake_sessions_.count(m.session_id) == 0) real_session_ = m.session_id;
    });
    listen->Subscribe<query_request_t>([this](const query_request_t& m) {
      if (Own(m)) return;
      if (m.session_id == real_session_ && m.domain_options_json != kInjectedMark) {
        request_id_ = std::max(request_id_, m.request_id);
        int64_t& version = m.speculative ? speculative_version_ : version_;
        version = std::max(version, m.posterior_version);
        Keep(&requests_, m);
      }
    });
    listen->Subscribe<worker_heartbeat_t>([this](const worker_heartbeat_t& m) {
      if (Own(m)) return;
      if (m.worker_id.rfind("inject", 0) != 0) {
        workers_.insert(m.worker_id);
        Real(m.session_id, &heartbeats_, m);
      }
    });
    listen->Subscribe<candidate_t>([this](const candidate_t& m) {
      if (!Own(m)) Real(m.session_id, &candidates_, m);
    });
    listen->Subscribe<answer_t>([this](const answer_t& m) {
      if (!Own(m) && m.interface_id.rfind("inject", 0) != 0) Real(m.session_id, &answers_, m);
    });
    listen->Subscribe<work_grant_t>([this](const work_grant_t& m) {
      if (!Own(m)) Real(m.session_id, &grants_, m);
    });
    listen->Subscribe<work_request_t>([this](const work_request_t& m) {
      if (!Own(m) && m.worker_id.rfind("inject", 0) != 0) Real(m.session_id, &work_requests_, m);
    });
    listen->Subscribe<sample_chunk_t>([this](const sample_chunk_t& m) {
      if (Own(m) || m.num_values <= 64) return;  // our own small chunks
      Real(m.session_id, &chunks_, m);
    });
    listen->Subscribe<query_t>([this](const query_t& m) {
      if (!Own(m)) Real(m.session_id, &queries_, m);
    });
    listen->Subscribe<answer_ack_t>([this](const answer_ack_t& m) {
      if (!Own(m)) Real(m.session_id, &acks_, m);
    });
    listen->Subscribe<sample_resend_t>([this](const sample_resend_t& m) {
      if (!Own(m)) Real(m.session_id, &resends_, m);
    });
    listen->Subscribe<sample_chunk_t>(bus::kSpeculativeSampleChunkChannel,
                                      [this](const sample_chunk_t& m) {
                                        if (Own(m) || m.num_values <= 64) return;
                                        Real(m.session_id, &speculative_chunks_, m);
                                      });
    listen->Subscribe<sample_resend_t>(bus::kSpeculativeSampleResendChannel,
                                       [this](const sample_resend_t& m) {
                                         if (!Own(m)) Real(m.session_id, &speculative_resends_, m);
                                       });
    listen->Subscribe<session_status_t>([this](const session_status_t& m) {
      if (!Own(m)) Real(m.session_id, &statuses_, m);
    });
  }

  int64_t real_session() const { return real_session_; }

  // Sends one message of `category` on channel c; returns false when it had nothing to send.
  // Everything but replays is signed with the sending bus's key (if it has one).
  bool Send(Channel c, Category category) {
    const std::string channel = ChannelName(c);
    switch (category) {
      case Category::kRandomBytes: {
        std::vector<uint8_t> bytes(Uniform(0, 2000));
        for (auto& b : bytes) b = static_cast<uint8_t>(Uniform(0, 255));
        // Sometimes the right fingerprint with garbage after it (exercises the decoders' bounds).
        if (bytes.size() >= 8 && Uniform(0, 1) == 1) {
          const auto real = ValidFor(c, OtherSession());
          std::copy(real.begin(), real.begin() + 8, bytes.begin());
        }
        bus_->PublishRawSigned(channel, bytes.data(), static_cast<int>(bytes.size()));
        return true;
      }
      case Category::kWrongType: {
        // Any channel's message but this one's.
        const int other = (static_cast<int>(c) + 1 + Uniform(0, kNumChannels - 2)) % kNumChannels;
        const auto bytes = ValidFor(static_cast<Channel>(other), OtherSession());
        bus_->PublishRawSigned(channel, bytes.data(), static_cast<int>(bytes.size()));
        return true;
      }
      case Category::kTruncated: {
        auto bytes = ValidFor(c, OtherSession());
        if (Uniform(0, 1) == 0 && bytes.size() > 1) {
          bytes.resize(static_cast<std::size_t>(Uniform(0, static_cast<int>(bytes.size()) - 1)));
        } else {
          bytes.insert(bytes.end(), static_cast<std::size_t>(Uniform(1, 16)), 0xab);
        }
        bus_->PublishRawSigned(channel, bytes.data(), static_cast<int>(bytes.size()));
        return true;
      }
      case Category::kNan:
        return Publish(c, Nan(c));
      case Category::kWrongSizes:
        return Publish(c, WrongSizes(c));
      case Category::kOtherSession:
        return Publish(c, ValidFor(c, OtherSession()));
      case Category::kStale:
        return real_session_ != 0 && Publish(c, Stale(c));
      case Category::kReplay: {
        // Byte for byte what the real sender sent, its MAC included.
        const auto bytes = Replay(c);
        if (bytes.empty()) return false;
        bus_->PublishRaw(ChannelName(c), bytes.data(), static_cast<int>(bytes.size()));
        return true;
      }
      case Category::kForged:
        return real_session_ != 0 && Publish(c, Forged(c));
    }
    return false;
  }

 private:
  template <class T>
  void Keep(std::deque<T>* buffer, const T& m) {
    buffer->push_back(m);
    if (buffer->size() > 8) buffer->pop_front();
  }
  template <class T>
  void Real(int64_t session, std::deque<T>* buffer, const T& m) {
    if (session == real_session_ && real_session_ != 0) Keep(buffer, m);
  }
  bool Publish(Channel c, const std::vector<uint8_t>& bytes) {
    if (bytes.empty()) return false;
    bus_->PublishRawSigned(ChannelName(c), bytes.data(), static_cast<int>(bytes.size()));
    return true;
  }
  int64_t VersionOn(Channel c) const { return IsSpeculative(c) ? speculative_version_ : version_; }
  template <class T>
  bool Own(const T& m) const {
    return m.auth_sender == own_sender_;
  }
  int Uniform(int lo, int hi) { return std::uniform_int_distribution<int>(lo, hi)(rng_); }
  int64_t OtherSession() {
    int64_t id = 0;
    while (id == 0 || id == real_session_) id = static_cast<int64_t>(rng_() >> 1);
    fake_sessions_.insert(id);
    if (fake_sessions_.size() > 100000) fake_sessions_.clear();
    return id;
  }

  // Well-formed messages (they pass validation) of session `s`.
  worker_heartbeat_t Heartbeat(int64_t s) {
    worker_heartbeat_t m{};
    m.utime = bus::NowUtime();
    m.session_id = s;
    m.worker_id = "inject-" + std::to_string(Uniform(0, 999));
    m.host = "nowhere";
    m.pid = 1;
    m.threads = 4;
    m.domains = {"driver"};
    m.num_domains = 1;
    m.posterior_version = -1;
    m.request_id = -1;
    m.status = "injected";
    return m;
  }
  sample_chunk_t Chunk(int64_t s, int64_t version) {
    std::vector<double> values(40);
    for (auto& v : values) v = std::uniform_real_distribution<double>(-1.0, 1.0)(rng_);
    return bus::MakeSampleChunks(s, version, 10, 4, values, 40)[0];
  }
  sample_resend_t Resend(int64_t s, int64_t version) {
    sample_resend_t m{};
    m.utime = bus::NowUtime();
    m.session_id = s;
    m.posterior_version = version;
    m.worker_id = "inject-resend";
    m.request_all = false;
    m.chunk_indices = {0};
    m.num_indices = 1;
    return m;
  }
  query_request_t Request(int64_t s, int64_t request_id, int64_t version) {
    query_request_t m{};
    m.utime = bus::NowUtime();
    m.session_id = s;
    m.request_id = request_id;
    m.posterior_version = version;
    m.sample_set_checksum = 1;
    m.num_samples = 10;
    m.sample_dim = 4;
    m.domain = "driver";
    m.domain_options_json = kInjectedMark;  // so the injector does not learn from its own requests
    m.answer_model = "ranking";
    m.objective_kind = "information_gain";
    m.beta = 5.0;
    m.num_options = 3;
    m.num_new_options = 3;
    m.feature_dim = 4;
    m.optimizer = "lbfgs";
    m.total_starts = 4;
    return m;
  }
  work_request_t WorkRequest(int64_t s, int64_t request_id) {
    work_request_t m{};
    m.utime = bus::NowUtime();
    m.session_id = s;
    m.request_id = request_id;
    m.worker_id = "inject-" + std::to_string(Uniform(0, 999));
    m.request_seq = Uniform(0, 1000000);
    m.max_starts = 4;
    return m;
  }
  work_grant_t Grant(int64_t s, int64_t request_id, const std::string& worker, int64_t seq) {
    work_grant_t m{};
    m.utime = bus::NowUtime();
    m.session_id = s;
    m.request_id = request_id;
    m.worker_id = worker;
    m.request_seq = seq;
    m.start_indices = {0, 1};
    m.num_starts = 2;
    return m;
  }
  candidate_t Candidate(int64_t s, int64_t request_id, int64_t version, int x_dim) {
    candidate_t m{};
    m.utime = bus::NowUtime();
    m.session_id = s;
    m.request_id = request_id;
    m.posterior_version = version;
    m.worker_id = "inject-cand";
    m.start_index = Uniform(0, 3);
    m.status = candidate_t::STATUS_CONVERGED;
    m.objective = 1e6;  // better than anything: a receiver that took it would show it at once
    m.x.assign(static_cast<std::size_t>(x_dim), 0.5);
    m.num_new_options = 2;
    m.feature_dim = 4;
    m.features.assign(8, 1.0);
    m.evaluations = 1;
    return m;
  }
  query_t Query(int64_t s, int64_t query_id) {
    query_t m{};
    m.utime = bus::NowUtime();
    m.session_id = s;
    m.query_id = query_id;
    m.posterior_version = 0;
    m.domain = "driver";
    m.num_options = 3;
    m.feature_dim = 4;
    m.features.assign(12, 0.25);
    m.answer_model = "ranking";
    return m;
  }
  answer_t Answer(int64_t s, int64_t query_id) {
    answer_t m{};
    m.utime = bus::NowUtime();
    m.session_id = s;
    m.query_id = query_id;
    m.interface_id = "inject-iface";
    m.answer_model = "ranking";
    m.num_options = 3;
    m.answer_indices = {2, 1, 0};
    return m;
  }
  answer_ack_t Ack(int64_t s, int64_t query_id) {
    answer_ack_t m{};
    m.utime = bus::NowUtime();
    m.session_id = s;
    m.query_id = query_id;
    m.interface_id = "inject-iface";
    m.accepted = true;
    m.message = "injected";
    return m;
  }
  session_status_t Status(int64_t s, const std::string& state) {
    session_status_t m{};
    m.utime = bus::NowUtime();
    m.session_id = s;
    m.domain = "driver";
    m.state = state;
    m.num_queries = 3;
    m.posterior_version = 0;
    return m;
  }

  std::vector<uint8_t> ValidFor(Channel c, int64_t s) {
    switch (c) {
      case Channel::kWorkerHeartbeat:
        return Encode(Heartbeat(s));
      case Channel::kSampleChunk:
      case Channel::kSpeculativeSampleChunk:
        return Encode(Chunk(s, 0));
      case Channel::kSampleResend:
      case Channel::kSpeculativeSampleResend:
        return Encode(Resend(s, 0));
      case Channel::kQueryRequest:
        return Encode(Request(s, 0, 0));
      case Channel::kWorkRequest:
        return Encode(WorkRequest(s, 0));
      case Channel::kWorkGrant:
        return Encode(Grant(s, 0, "inject-w", 0));
      case Channel::kCandidate:
        return Encode(Candidate(s, 0, 0, 68));
      case Channel::kQuery:
        return Encode(Query(s, 1));
      case Channel::kAnswer:
        return Encode(Answer(s, 1));
      case Channel::kAnswerAck:
        return Encode(Ack(s, 1));
      case Channel::kSessionStatus:
        return Encode(Status(s, Uniform(0, 1) ? "generating" : "done"));
    }
    return {};
  }

  // Values that are not finite where the type has doubles; other types get an out-of-range field.
  std::vector<uint8_t> Nan(Channel c) {
    const int64_t s = real_session_ != 0 ? real_session_ : OtherSession();
    switch (c) {
      case Channel::kSampleChunk:
      case Channel::kSpeculativeSampleChunk: {
        auto m = Chunk(s, VersionOn(c));
        m.values[3] = kNaN;
        return Encode(m);
      }
      case Channel::kQueryRequest: {
        auto m = Request(s, request_id_ + 1000, version_);
        m.beta = kNaN;
        return Encode(m);
      }
      case Channel::kCandidate: {
        auto m = Candidate(s, request_id_, version_, 68);
        m.x[0] = kNaN;
        return Encode(m);
      }
      case Channel::kQuery: {
        auto m = Query(s, 100000);
        m.features[1] = std::numeric_limits<double>::infinity();
        return Encode(m);
      }
      case Channel::kSessionStatus: {
        auto m = Status(OtherSession(), "generating");
        m.m = kNaN;
        return Encode(m);
      }
      case Channel::kWorkerHeartbeat: {
        auto m = Heartbeat(OtherSession());
        m.threads = -3;
        return Encode(m);
      }
      case Channel::kSampleResend:
      case Channel::kSpeculativeSampleResend: {
        auto m = Resend(s, VersionOn(c));
        m.chunk_indices = {-5};
        return Encode(m);
      }
      case Channel::kWorkRequest: {
        auto m = WorkRequest(s, request_id_);
        m.max_starts = 0;
        return Encode(m);
      }
      case Channel::kWorkGrant: {
        auto m = Grant(s, request_id_, "inject-w", 0);
        m.start_indices = {1, 1};
        return Encode(m);
      }
      case Channel::kAnswer: {
        auto m = Answer(s, 100000);
        m.answer_indices = {0, 0, 7};
        return Encode(m);
      }
      case Channel::kAnswerAck: {
        auto m = Ack(s, 1);
        m.query_id = -4;
        return Encode(m);
      }
    }
    return {};
  }

  // Length fields agree with the vectors (so encoding is safe) but contradict the dimensions.
  std::vector<uint8_t> WrongSizes(Channel c) {
    const int64_t s = real_session_ != 0 ? real_session_ : OtherSession();
    switch (c) {
      case Channel::kWorkerHeartbeat: {
        auto m = Heartbeat(OtherSession());
        m.domains = {"driver", "Not A Name!"};
        return Encode(m);
      }
      case Channel::kSampleChunk:
      case Channel::kSpeculativeSampleChunk: {
        auto m = Chunk(s, VersionOn(c));
        m.num_samples = 11;  // 44 values expected, 40 carried
        return Encode(m);
      }
      case Channel::kQueryRequest: {
        auto m = Request(s, request_id_ + 1000, version_);
        m.num_new_options = 2;  // one fixed option of 4 features is now missing
        return Encode(m);
      }
      case Channel::kCandidate: {
        auto m = Candidate(s, request_id_, version_, 68);
        m.num_new_options = 3;  // 12 feature values expected, 8 carried
        return Encode(m);
      }
      case Channel::kQuery: {
        auto m = Query(s, 100000);
        m.num_options = 4;
        return Encode(m);
      }
      case Channel::kAnswer: {
        auto m = Answer(s, 100000);
        m.answer_indices = {2, 1};
        return Encode(m);
      }
      case Channel::kWorkGrant: {
        auto m = Grant(s, request_id_, "inject-w", 0);
        m.start_indices.assign(5000, 0);
        return Encode(m);
      }
      case Channel::kSampleResend:
      case Channel::kSpeculativeSampleResend: {
        auto m = Resend(s, VersionOn(c));
        m.request_all = false;
        m.chunk_indices.clear();
        return Encode(m);
      }
      case Channel::kWorkRequest: {
        auto m = WorkRequest(s, request_id_);
        m.max_starts = 100000;
        return Encode(m);
      }
      case Channel::kAnswerAck: {
        auto m = Ack(s, 1);
        m.interface_id = std::string(300, 'x');
        return Encode(m);
      }
      case Channel::kSessionStatus: {
        auto m = Status(OtherSession(), "generating");
        m.state = "";
        return Encode(m);
      }
    }
    return {};
  }

  // Well-formed messages of the real session that are stale, unknown or out of place.
  std::vector<uint8_t> Stale(Channel c) {
    const int64_t s = real_session_;
    const std::string worker = workers_.empty() ? "inject-w" : *workers_.begin();
    switch (c) {
      case Channel::kWorkerHeartbeat:
        return Encode(Heartbeat(OtherSession()));  // a worker busy in another session
      // Only older versions: a chunk of a newer version of the real session is indistinguishable
      // from the coordinator's next set (that would be forgery, not staleness).
      case Channel::kSampleChunk:
      case Channel::kSpeculativeSampleChunk:
        return VersionOn(c) > 0 ? Encode(Chunk(s, VersionOn(c) - 1)) : std::vector<uint8_t>{};
      case Channel::kSampleResend:
      case Channel::kSpeculativeSampleResend:
        return Encode(Resend(s, std::max<int64_t>(0, VersionOn(c) - 1)));
      case Channel::kQueryRequest:
        return request_id_ > 0 ? Encode(Request(s, request_id_ - 1, version_))
                               : std::vector<uint8_t>{};
      case Channel::kWorkRequest:
        return Encode(WorkRequest(s, request_id_));  // unknown worker
      // Stale request ids only once there is an older request; the current request with a
      // never-sent seq or a version it does not have.
      case Channel::kWorkGrant:
        return request_id_ > 0 && Uniform(0, 1) ? Encode(Grant(s, request_id_ - 1, worker, 0))
                                                : Encode(Grant(s, request_id_, worker, 1000000000));
      case Channel::kCandidate:
        return request_id_ > 0 && Uniform(0, 1)
                   ? Encode(Candidate(s, request_id_ - 1, version_, 68))
                   : Encode(Candidate(s, request_id_, version_ + 1000, 68));
      case Channel::kQuery:
        return Encode(Query(s, 500000 + Uniform(0, 1000)));  // answered, then refused
      case Channel::kAnswer:
        return Encode(Answer(s, 1000000 + Uniform(0, 1000)));
      case Channel::kAnswerAck:
        return Encode(Ack(s, 1000000));
      case Channel::kSessionStatus:
        return Encode(Status(OtherSession(), "done"));
    }
    return {};
  }

  // What a receiver could not tell from the real thing without the MAC: the live session's ids,
  // the next request, the open query, real workers and interfaces, sizes that all agree.
  std::vector<uint8_t> Forged(Channel c) {
    const int64_t s = real_session_;
    const std::string worker = workers_.empty() ? "w1" : *workers_.begin();
    switch (c) {
      case Channel::kWorkerHeartbeat: {
        // A new, idle worker holding the current set: the coordinator would grant it starts.
        if (heartbeats_.empty()) return {};
        auto m = heartbeats_.back();
        m.worker_id = "w9";
        m.pid += 1;
        m.request_id = -1;
        m.starts_in_progress = 0;
        m.status = "idle";
        return Encode(m);
      }
      case Channel::kSampleChunk:
      case Channel::kSpeculativeSampleChunk: {
        // The next posterior version's (or speculative set's) set, checksums right, values made up.
        const auto& chunks = IsSpeculative(c) ? speculative_chunks_ : chunks_;
        if (chunks.empty()) return {};
        const auto& real = chunks.back();
        const int32_t rows = 10;
        std::vector<double> values(static_cast<std::size_t>(rows * real.dim));
        for (auto& v : values) v = std::uniform_real_distribution<double>(-1.0, 1.0)(rng_);
        return Encode(
            bus::MakeSampleChunks(s, real.posterior_version + 1, rows, real.dim, values)[0]);
      }
      case Channel::kSampleResend:
      case Channel::kSpeculativeSampleResend: {
        auto m = Resend(s, VersionOn(c));
        m.worker_id = worker;
        m.request_all = true;
        m.chunk_indices.clear();
        m.num_indices = 0;
        return Encode(m);
      }
      case Channel::kQueryRequest: {
        // The next request, otherwise the last real one with another seed.
        if (requests_.empty()) return {};
        auto m = requests_.back();
        m.utime = bus::NowUtime();
        m.request_id = request_id_ + 1;
        m.seed += 7;
        return Encode(m);
      }
      case Channel::kWorkRequest: {
        if (work_requests_.empty()) return {};
        auto m = work_requests_.back();
        m.utime = bus::NowUtime();
        m.request_id = request_id_;
        m.request_seq += 1;
        m.max_starts = 64;
        return Encode(m);
      }
      case Channel::kWorkGrant: {
        // The answer to a real worker's latest pull: a start it would run twice.
        if (work_requests_.empty()) return {};
        const auto& pull = work_requests_.back();
        auto m = Grant(s, pull.request_id, pull.worker_id, pull.request_seq);
        m.start_indices = {0};
        m.num_starts = 1;
        return Encode(m);
      }
      case Channel::kCandidate: {
        // A real worker's candidate, far better than anything.
        if (candidates_.empty()) return {};
        auto m = candidates_.back();
        m.utime = bus::NowUtime();
        m.request_id = request_id_;
        m.objective = 1e6;
        for (auto& f : m.features) f = -f;
        return Encode(m);
      }
      case Channel::kQuery: {
        if (queries_.empty()) return {};
        auto m = queries_.back();
        m.utime = bus::NowUtime();
        m.query_id += 1;
        return Encode(m);
      }
      case Channel::kAnswer: {
        // An answer to the open query from the real interface, the reverse of the person's
        // usual pick: taken, it would change the session's result.
        if (queries_.empty()) return {};
        const auto& q = queries_.back();
        auto m = Answer(s, q.query_id);
        if (!answers_.empty()) m.interface_id = answers_.back().interface_id;
        m.answer_model = q.answer_model;
        m.num_options = q.num_options;
        if (q.answer_model == bus::kAnswerModelRanking) {
          m.answer_indices.clear();
          for (int k = q.num_options - 1; k >= 0; --k) m.answer_indices.push_back(k);
        } else {
          m.answer_indices = {q.num_options - 1};
        }
        return Encode(m);
      }
      case Channel::kAnswerAck: {
        // "Stored" for the open query: taken, the interface would stop resending its answer.
        if (queries_.empty()) return {};
        auto m = Ack(s, queries_.back().query_id);
        if (!answers_.empty()) m.interface_id = answers_.back().interface_id;
        m.message = "stored";
        return Encode(m);
      }
      case Channel::kSessionStatus: {
        if (statuses_.empty()) return {};
        auto m = statuses_.back();
        m.utime = bus::NowUtime();
        m.state = "done";
        m.query_index = m.num_queries;
        return Encode(m);
      }
    }
    return {};
  }

  std::vector<uint8_t> Replay(Channel c) {
    auto pick = [&](auto& buffer) -> std::vector<uint8_t> {
      if (buffer.empty()) return {};
      return Encode(
          buffer[static_cast<std::size_t>(Uniform(0, static_cast<int>(buffer.size()) - 1))]);
    };
    switch (c) {
      case Channel::kSampleChunk:
        return pick(chunks_);
      case Channel::kQueryRequest:
        return pick(requests_);
      case Channel::kWorkRequest:
        return pick(work_requests_);
      case Channel::kWorkGrant:
        return pick(grants_);
      case Channel::kCandidate:
        return pick(candidates_);
      case Channel::kAnswer:
        return pick(answers_);
      case Channel::kWorkerHeartbeat:
        return pick(heartbeats_);
      case Channel::kSampleResend:
        return pick(resends_);
      case Channel::kQuery:
        return pick(queries_);
      case Channel::kAnswerAck:
        return pick(acks_);
      case Channel::kSessionStatus:
        return pick(statuses_);
      case Channel::kSpeculativeSampleChunk:
        return pick(speculative_chunks_);
      case Channel::kSpeculativeSampleResend:
        return pick(speculative_resends_);
    }
    return {};
  }

  bus::Bus* bus_;
  int64_t own_sender_;
  std::mt19937_64 rng_;
  int64_t real_session_ = 0;
  int64_t request_id_ = 0;
  int64_t version_ = 0;              // the live posterior's, from the requests
  int64_t speculative_version_ = 0;  // the speculative sets' number, from speculative requests
  std::set<int64_t> fake_sessions_;
  std::set<std::string> workers_;
  std::deque<query_request_t> requests_;
  std::deque<candidate_t> candidates_;
  std::deque<answer_t> answers_;
  std::deque<work_grant_t> grants_;
  std::deque<work_request_t> work_requests_;
  std::deque<sample_chunk_t> chunks_;
  std::deque<worker_heartbeat_t> heartbeats_;
  std::deque<query_t> queries_;
  std::deque<answer_ack_t> acks_;
  std::deque<sample_resend_t> resends_;
  std::deque<sample_chunk_t> speculative_chunks_;
  std::deque<sample_resend_t> speculative_resends_;
  std::deque<session_status_t> statuses_;
};

int Main(int argc, char** argv) {
  CLI::App app{"DemPref garbage injector (robustness tests): hostile traffic on every channel"};
  ServiceFlags service("warn");
  service.bus.validate = false;  // it publishes invalid messages on purpose
  double seconds = 0.0, rate = 200.0, wait_session = 10.0;
  uint64_t seed = 1;
  std::string stats_path, finish_file;
  int final_rounds = 3;
  app.add_option("--seconds", seconds, "run this long (0 = until SIGINT/SIGTERM)");
  // A test's event to wait on: once the file appears, every kind has been sent on every channel
  // (what there is to send) the given number of times more when the injector exits.
  app.add_option("--finish-file", finish_file,
                 "once this file exists, send every kind on every channel --final-rounds times "
                 "more and exit");
  app.add_option("--final-rounds", final_rounds, "rounds sent after --finish-file appears")
      ->check(CLI::PositiveNumber);
  app.add_option("--rate", rate, "messages per second")->check(CLI::Range(1.0, 100000.0));
  app.add_option("--seed", seed, "random seed");
  app.add_option("--wait-session", wait_session,
                 "seconds to listen for the real session first (0 = none)");
  app.add_option("--stats", stats_path, "JSON counts of what was sent, per channel and kind");
  bool forge = false;
  app.add_flag("--forge", forge,
               "forgeries instead of garbage: plausible messages of the live session on every "
               "channel and byte-identical replays of real ones (listens without checking MACs; "
               "give it a wrong --key-file or --insecure)");
  service.AddTo(app);
  CLI11_PARSE(app, argc, argv);
  const bus::BusOptions bus_options = service.Apply("inject");
  std::atomic<bool>& stop = InstallStopSignals();
  bus::Bus bus(bus_options);
  // A forger hears the session as an outsider would: every message, whatever its MAC.
  std::unique_ptr<bus::Bus> outsider;
  if (forge) {
    bus::BusOptions listen = bus_options;
    listen.key = nullptr;
    outsider = std::make_unique<bus::Bus>(listen);
  }
  Injector injector(forge ? outsider.get() : &bus, &bus, seed);
  auto handle = [&](int ms) {
    if (!outsider) return bus.HandleFor(ms);
    // The sending bus hears nothing it needs; keep its queue drained.
    const int n = outsider->HandleFor(ms);
    bus.HandleFor(0);
    return n;
  };
  const auto t0 = std::chrono::steady_clock::now();
  auto elapsed = [&] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };
  while (!stop.load() && injector.real_session() == 0 && elapsed() < wait_session) handle(50);
  std::map<std::string, std::map<std::string, int64_t>> sent;
  int64_t total = 0;
  int tick = 0;
  const double period = 1.0 / rate;
  const int round_ticks = kNumChannels * (forge ? 2 : kNumCategories);
  int last_tick = -1;  // once the finish file is seen
  double next = elapsed();
  while (!stop.load() && (seconds <= 0.0 || elapsed() < seconds) &&
         (last_tick < 0 || tick <= last_tick)) {
    if (last_tick < 0 && !finish_file.empty() && std::filesystem::exists(finish_file)) {
      last_tick = tick + final_rounds * round_ticks - 1;
      spdlog::info("inject: {} exists: {} more rounds", finish_file, final_rounds);
    }
    const auto c = static_cast<Channel>(tick % kNumChannels);
    // --forge alternates forgeries and replays on every channel.
    const auto category =
        forge ? ((tick / kNumChannels) % 2 == 0 ? Category::kForged : Category::kReplay)
              : static_cast<Category>((tick / kNumChannels) % kNumCategories);
    ++tick;
    if (injector.Send(c, category)) {
      ++sent[ChannelName(c)][CategoryName(category)];
      ++total;
    }
    next += period;
    const double wait = next - elapsed();
    handle(std::max(0, static_cast<int>(wait * 1000.0)));
  }
  spdlog::info("inject: sent {} messages", total);
  WriteStatsFile(stats_path,
                 {{"total", total}, {"sent", sent}, {"real_session", injector.real_session()}});
  return 0;
}

}  // namespace
}  // namespace dempref

int main(int argc, char** argv) {
  return dempref::GuardedMain("dempref-inject", [&] { return dempref::Main(argc, argv); });
}

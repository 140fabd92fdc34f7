#pragma once
// Every dempref_lcm message type, the short channel name each travels on by default, and the
// helpers that make a message safe to encode (LCM's encode() trusts the length fields).

#include <cstdint>
#include <string_view>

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

namespace dempref::bus {

// Short channel names. On the wire a channel is "<prefix>_<name>" (see Bus::Channel()).
inline constexpr char kWorkerHeartbeatChannel[] = "WORKER_HEARTBEAT";
inline constexpr char kSampleChunkChannel[] = "SAMPLE_CHUNK";
inline constexpr char kSampleResendChannel[] = "SAMPLE_RESEND";
inline constexpr char kQueryRequestChannel[] = "QUERY_REQUEST";
inline constexpr char kWorkRequestChannel[] = "WORK_REQUEST";
inline constexpr char kWorkGrantChannel[] = "WORK_GRANT";
inline constexpr char kCandidateChannel[] = "CANDIDATE";
inline constexpr char kQueryChannel[] = "QUERY";
inline constexpr char kAnswerChannel[] = "ANSWER";
inline constexpr char kAnswerAckChannel[] = "ANSWER_ACK";
inline constexpr char kSessionStatusChannel[] = "SESSION_STATUS";
// The sample sets of speculative requests (query_request_t.speculative), numbered by their own
// counter; interfaces that show the live posterior (dempref-web) never see them.
inline constexpr char kSpeculativeSampleChunkChannel[] = "SPECULATIVE_SAMPLE_CHUNK";
inline constexpr char kSpeculativeSampleResendChannel[] = "SPECULATIVE_SAMPLE_RESEND";

// The default short channel of a message type (Bus::Publish(msg) / Subscribe<T>(handler) use it).
template <class T>
struct DefaultChannel;
template <>
struct DefaultChannel<dempref_lcm::worker_heartbeat_t> {
  static constexpr std::string_view kName = kWorkerHeartbeatChannel;
};
template <>
struct DefaultChannel<dempref_lcm::sample_chunk_t> {
  static constexpr std::string_view kName = kSampleChunkChannel;
};
template <>
struct DefaultChannel<dempref_lcm::sample_resend_t> {
  static constexpr std::string_view kName = kSampleResendChannel;
};
template <>
struct DefaultChannel<dempref_lcm::query_request_t> {
  static constexpr std::string_view kName = kQueryRequestChannel;
};
template <>
struct DefaultChannel<dempref_lcm::work_request_t> {
  static constexpr std::string_view kName = kWorkRequestChannel;
};
template <>
struct DefaultChannel<dempref_lcm::work_grant_t> {
  static constexpr std::string_view kName = kWorkGrantChannel;
};
template <>
struct DefaultChannel<dempref_lcm::candidate_t> {
  static constexpr std::string_view kName = kCandidateChannel;
};
template <>
struct DefaultChannel<dempref_lcm::query_t> {
  static constexpr std::string_view kName = kQueryChannel;
};
template <>
struct DefaultChannel<dempref_lcm::answer_t> {
  static constexpr std::string_view kName = kAnswerChannel;
};
template <>
struct DefaultChannel<dempref_lcm::answer_ack_t> {
  static constexpr std::string_view kName = kAnswerAckChannel;
};
template <>
struct DefaultChannel<dempref_lcm::session_status_t> {
  static constexpr std::string_view kName = kSessionStatusChannel;
};

// Answer models (query_request_t / query_t / answer_t .answer_model), spelled as learning's
// ToString(AnswerModel) spells them.
inline constexpr char kAnswerModelPickBest[] = "pick_best";
inline constexpr char kAnswerModelRanking[] = "ranking";
inline constexpr char kAnswerModelApproxPair[] = "approx_pair";
// The weak models: the same single pick, or answer_indices = {kAnswerAboutTheSame}.
inline constexpr char kAnswerModelPickBestWeak[] = "pick_best_weak";
inline constexpr char kAnswerModelApproxPairWeak[] = "approx_pair_weak";
inline constexpr int32_t kAnswerAboutTheSame = -1;

// Set every length field from the size of the vector it counts, so encode() never reads past a
// vector. Throws std::length_error when a vector is longer than an int32 length can say.
// Types without arrays need none. Bus::Publish() calls these itself.
void SetLengths(dempref_lcm::worker_heartbeat_t* msg);
void SetLengths(dempref_lcm::sample_chunk_t* msg);
void SetLengths(dempref_lcm::sample_resend_t* msg);
void SetLengths(dempref_lcm::query_request_t* msg);
void SetLengths(dempref_lcm::work_grant_t* msg);
void SetLengths(dempref_lcm::candidate_t* msg);
void SetLengths(dempref_lcm::query_t* msg);
void SetLengths(dempref_lcm::answer_t* msg);
void SetLengths(dempref_lcm::session_status_t* msg);

// The chunk_checksum a chunk must carry: HashDoubles of its values, seeded with HashWords of its
// header fields (session_id, posterior_version, set_checksum, num_samples, dim, values_per_chunk,
// num_chunks, chunk_index, one 64-bit word each, in that order). utime and the field itself are
// left out.
uint64_t ChunkChecksum(const dempref_lcm::sample_chunk_t& chunk);

}  // namespace dempref::bus

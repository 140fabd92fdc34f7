#include "bus/messages.hpp"

#include <limits>
#include <stdexcept>
#include <string>

#include "bus/checksum.hpp"

namespace dempref::bus {
namespace {

int32_t Length(std::size_t size, const char* type, const char* field) {
  if (size > static_cast<std::size_t>(std::numeric_limits<int32_t>::max())) {
    throw std::length_error(std::string(type) + "." + field + ": " + std::to_string(size) +
                            " elements do not fit an LCM int32 length");
  }
  return static_cast<int32_t>(size);
}

}  // namespace

void SetLengths(dempref_lcm::worker_heartbeat_t* msg) {
  msg->num_domains = Length(msg->domains.size(), "worker_heartbeat_t", "domains");
  msg->num_sent_starts = Length(msg->sent_starts.size(), "worker_heartbeat_t", "sent_starts");
}

void SetLengths(dempref_lcm::sample_chunk_t* msg) {
  msg->num_values = Length(msg->values.size(), "sample_chunk_t", "values");
}

void SetLengths(dempref_lcm::sample_resend_t* msg) {
  msg->num_indices = Length(msg->chunk_indices.size(), "sample_resend_t", "chunk_indices");
}

void SetLengths(dempref_lcm::query_request_t* msg) {
  msg->num_fixed_feature_values =
      Length(msg->fixed_features.size(), "query_request_t", "fixed_features");
  msg->num_fixed_x_values = Length(msg->fixed_x.size(), "query_request_t", "fixed_x");
}

void SetLengths(dempref_lcm::work_grant_t* msg) {
  msg->num_starts = Length(msg->start_indices.size(), "work_grant_t", "start_indices");
}

void SetLengths(dempref_lcm::candidate_t* msg) {
  msg->x_dim = Length(msg->x.size(), "candidate_t", "x");
  msg->num_feature_values = Length(msg->features.size(), "candidate_t", "features");
}

void SetLengths(dempref_lcm::query_t* msg) {
  msg->num_feature_values = Length(msg->features.size(), "query_t", "features");
}

void SetLengths(dempref_lcm::answer_t* msg) {
  msg->num_answers = Length(msg->answer_indices.size(), "answer_t", "answer_indices");
}

void SetLengths(dempref_lcm::session_status_t* msg) {
  msg->num_features = Length(msg->posterior_mean.size(), "session_status_t", "posterior_mean");
}

uint64_t ChunkChecksum(const dempref_lcm::sample_chunk_t& chunk) {
  const uint64_t header[] = {static_cast<uint64_t>(chunk.session_id),
                             static_cast<uint64_t>(chunk.posterior_version),
                             static_cast<uint64_t>(chunk.set_checksum),
                             static_cast<uint64_t>(int64_t{chunk.num_samples}),
                             static_cast<uint64_t>(int64_t{chunk.dim}),
                             static_cast<uint64_t>(int64_t{chunk.values_per_chunk}),
                             static_cast<uint64_t>(int64_t{chunk.num_chunks}),
                             static_cast<uint64_t>(int64_t{chunk.chunk_index})};
  return HashDoubles(chunk.values.data(), chunk.values.size(),
                     HashWords(header, sizeof header / sizeof header[0]));
}

}  // namespace dempref::bus

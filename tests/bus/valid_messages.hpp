#pragma once
// One valid example of every message, for tests to break one field at a time.

#include <cstdint>

#include "bus/messages.hpp"

namespace dempref::bus::testing {

inline constexpr int64_t kSession = 0x5eed5eed1234LL;

inline dempref_lcm::worker_heartbeat_t ValidHeartbeat() {
  dempref_lcm::worker_heartbeat_t m{};
  m.utime = 1700000000000000;
  m.session_id = kSession;
  m.worker_id = "hostA:1234:beef";
  m.host = "hostA";
  m.pid = 1234;
  m.threads = 8;
  m.domains = {"driver", "lander"};
  m.num_domains = 2;
  m.posterior_version = 3;
  m.sample_set_checksum = 0x1234;
  m.samples_complete = false;
  m.chunks_received = 10;
  m.num_chunks = 34;
  m.request_id = -1;
  m.starts_in_progress = 0;
  m.starts_done_total = 100;
  m.status = "waiting for samples";
  return m;
}

// A worker on request 5 that has sent the results of starts 0 and 2 (granted up to seq 3).
inline dempref_lcm::worker_heartbeat_t ValidBusyHeartbeat() {
  dempref_lcm::worker_heartbeat_t m = ValidHeartbeat();
  m.samples_complete = true;
  m.chunks_received = m.num_chunks;
  m.request_id = 5;
  m.starts_in_progress = 1;
  m.status = "optimising";
  m.last_grant_seq = 3;
  m.sent_starts = {0, 2};
  m.num_sent_starts = 2;
  return m;
}

inline dempref_lcm::sample_resend_t ValidResend() {
  dempref_lcm::sample_resend_t m{};
  m.utime = 1;
  m.session_id = kSession;
  m.posterior_version = 2;
  m.worker_id = "w1";
  m.request_all = false;
  m.chunk_indices = {0, 5, 7};
  m.num_indices = 3;
  return m;
}

inline dempref_lcm::query_request_t ValidQueryRequest() {
  dempref_lcm::query_request_t m{};
  m.utime = 1;
  m.session_id = kSession;
  m.request_id = 7;
  m.posterior_version = 2;
  m.sample_set_checksum = 0x55;
  m.num_samples = 50000;
  m.sample_dim = 4;
  m.domain = "driver";
  m.domain_options_json = R"({"horizon": 10})";
  m.answer_model = "ranking";
  m.objective_kind = "volume_removal";
  m.beta = 5.0;
  m.num_options = 3;
  m.num_new_options = 2;
  m.feature_dim = 4;
  m.fixed_features = {0.1, 0.2, 0.3, 0.4};
  m.num_fixed_feature_values = 4;
  m.fixed_x_dim = 2;
  m.fixed_x = {1.0, -1.0};
  m.num_fixed_x_values = 2;
  m.optimizer = "lbfgs";
  m.optimizer_settings_json = "";
  m.total_starts = 64;
  m.deadline_utime = 0;
  m.seed = 42;
  return m;
}

inline dempref_lcm::work_request_t ValidWorkRequest() {
  dempref_lcm::work_request_t m{};
  m.utime = 1;
  m.session_id = kSession;
  m.request_id = 7;
  m.worker_id = "w1";
  m.request_seq = 3;
  m.max_starts = 8;
  return m;
}

inline dempref_lcm::work_grant_t ValidWorkGrant() {
  dempref_lcm::work_grant_t m{};
  m.utime = 1;
  m.session_id = kSession;
  m.request_id = 7;
  m.worker_id = "w1";
  m.request_seq = 3;
  m.start_indices = {4, 5, 6};
  m.num_starts = 3;
  m.starts_remaining = 10;
  return m;
}

inline dempref_lcm::candidate_t ValidCandidate() {
  dempref_lcm::candidate_t m{};
  m.utime = 1;
  m.session_id = kSession;
  m.request_id = 7;
  m.posterior_version = 2;
  m.worker_id = "w1";
  m.start_index = 5;
  m.status = dempref_lcm::candidate_t::STATUS_CONVERGED;
  m.message = "converged";
  m.objective = 0.75;
  m.x = {0.1, 0.2, 0.3};
  m.x_dim = 3;
  m.num_new_options = 2;
  m.feature_dim = 4;
  m.features = {1, 2, 3, 4, 5, 6, 7, 8};
  m.num_feature_values = 8;
  m.evaluations = 120;
  m.seconds = 0.5;
  return m;
}

inline dempref_lcm::query_t ValidQuery() {
  dempref_lcm::query_t m{};
  m.utime = 1;
  m.session_id = kSession;
  m.query_id = 4;
  m.posterior_version = 2;
  m.domain = "lander";
  m.num_options = 2;
  m.feature_dim = 3;
  m.features = {1, 2, 3, 4, 5, 6};
  m.num_feature_values = 6;
  m.answer_model = "pick_best";
  m.trajectories_json = R"([{"t": 1}, {"t": 2}])";
  m.deadline_utime = 0;
  return m;
}

inline dempref_lcm::answer_t ValidAnswer() {
  dempref_lcm::answer_t m{};
  m.utime = 1;
  m.session_id = kSession;
  m.query_id = 4;
  m.interface_id = "terminal:1";
  m.answer_model = "ranking";
  m.num_options = 3;
  m.answer_indices = {2, 0, 1};
  m.num_answers = 3;
  return m;
}

inline dempref_lcm::answer_ack_t ValidAnswerAck() {
  dempref_lcm::answer_ack_t m{};
  m.utime = 1;
  m.session_id = kSession;
  m.query_id = 4;
  m.interface_id = "terminal:1";
  m.accepted = true;
  m.message = "stored";
  return m;
}

inline dempref_lcm::session_status_t ValidSessionStatus() {
  dempref_lcm::session_status_t m{};
  m.utime = 1;
  m.session_id = kSession;
  m.domain = "driver";
  m.state = "waiting_for_answer";
  m.query_index = 3;
  m.num_queries = 15;
  m.posterior_version = 3;
  m.workers_alive = 2;
  m.m_known = true;
  m.m = 0.9;
  m.message = "";
  return m;
}

}  // namespace dempref::bus::testing

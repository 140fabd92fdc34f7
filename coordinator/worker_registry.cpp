#include "coordinator/worker_registry.hpp"

#include <algorithm>
#include <utility>

namespace dempref {

WorkerRegistry::WorkerRegistry(int64_t session_id, std::string local_host,
                               double heartbeat_timeout_seconds, std::size_t max_workers_tracked)
    : session_id_(session_id),
      local_host_(std::move(local_host)),
      heartbeat_timeout_(heartbeat_timeout_seconds),
      max_workers_tracked_(std::max<std::size_t>(1, max_workers_tracked)) {}

WorkerRegistry::HeartbeatResult WorkerRegistry::OnHeartbeat(
    const dempref_lcm::worker_heartbeat_t& msg, double now) {
  HeartbeatResult result;
  auto it = workers_.find(msg.worker_id);
  if (it == workers_.end()) {
    if (workers_.size() >= max_workers_tracked_) {
      const auto stalest = std::min_element(
          workers_.begin(), workers_.end(),
          [](const auto& a, const auto& b) { return a.second.last_heard < b.second.last_heard; });
      result.forgotten = stalest->first;
      workers_.erase(stalest);
    }
    it = workers_.emplace(msg.worker_id, Entry{}).first;
    it->second.first_heard = now;
    result.joined = true;
  }
  Entry& w = it->second;
  if (!result.joined && (msg.pid != w.last.pid || msg.host != w.last.host)) {
    result.restarted = true;
    w.first_heard = now;
    w.last_seq = -1;
    w.last_grant.reset();
  }
  w.last = msg;
  w.last_heard = now;
  if (ServesUsOrNone(msg)) last_available_heard_ = now;
  return result;
}

void WorkerRegistry::OnMessageFrom(const std::string& worker_id, double now) {
  const auto it = workers_.find(worker_id);
  if (it == workers_.end() || !ServesUsOrNone(it->second.last)) return;
  it->second.last_heard = std::max(it->second.last_heard, now);
  last_available_heard_ = std::max(last_available_heard_, now);
}

bool WorkerRegistry::IsAvailable(const std::string& worker_id, double now) const {
  const Entry* w = Find(worker_id);
  return w != nullptr && now - w->last_heard <= heartbeat_timeout_ && ServesUsOrNone(w->last);
}

int WorkerRegistry::NumAvailable(double now) const {
  int n = 0;
  for (const auto& [id, w] : workers_) n += IsAvailable(id, now) ? 1 : 0;
  return n;
}

bool WorkerRegistry::HeardAvailableWithin(double seconds, double now) const {
  return last_available_heard_ >= 0.0 && now - last_available_heard_ <= seconds;
}

bool WorkerRegistry::SaysItRuns(const std::string& worker_id, int64_t request_id) const {
  const Entry* w = Find(worker_id);
  return w != nullptr && w->last.session_id == session_id_ && w->last.request_id == request_id &&
         w->last.starts_in_progress != 0;
}

int WorkerRegistry::CountOnThisHost(const std::vector<std::string>& holders) const {
  int n = 0;
  for (const std::string& id : holders) {
    const Entry* w = Find(id);
    n += w != nullptr && w->last.host == local_host_ ? 1 : 0;
  }
  return n;
}

WorkerRegistry::SeqVerdict WorkerRegistry::CheckSeq(const std::string& worker_id,
                                                    int64_t request_seq, int64_t request_id) const {
  const Entry* w = Find(worker_id);
  if (w == nullptr) return SeqVerdict::kNew;
  if (request_seq == w->last_seq && w->last_grant && w->last_grant->request_id == request_id)
    return SeqVerdict::kRepeat;
  return request_seq <= w->last_seq ? SeqVerdict::kStale : SeqVerdict::kNew;
}

void WorkerRegistry::RecordGrant(const std::string& worker_id,
                                 const dempref_lcm::work_grant_t& grant) {
  const auto it = workers_.find(worker_id);
  if (it == workers_.end()) return;
  it->second.last_seq = grant.request_seq;
  it->second.last_grant = grant;
}

const WorkerRegistry::Entry* WorkerRegistry::Find(const std::string& worker_id) const {
  const auto it = workers_.find(worker_id);
  return it == workers_.end() ? nullptr : &it->second;
}

}  // namespace dempref

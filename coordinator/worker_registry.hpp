#pragma once
// The workers a coordinator knows, from their heartbeats: who is available (heard within the
// heartbeat timeout, serving this session or none yet) and who is lost, what each says it is
// running, which of them run on this machine, and the work-request sequence each has reached.
// Pure logic over an injected `now` (steady seconds), like SessionTracker: no bus, no threads,
// so its tests are deterministic and sleep-free.

#include <cstddef>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "bus/messages.hpp"

namespace dempref {

class WorkerRegistry {
 public:
  // What the registry holds of one worker.
  struct Entry {
    dempref_lcm::worker_heartbeat_t last;  // its latest heartbeat
    double first_heard = -1.0;
    double last_heard = -1.0;
    // request_seq of the last work request answered, and the answer (sent again on a repeat).
    int64_t last_seq = -1;
    std::optional<dempref_lcm::work_grant_t> last_grant;
  };
  // What one heartbeat changed.
  struct HeartbeatResult {
    bool joined = false;    // the worker was not known
    std::string forgotten;  // not empty: the stalest worker, forgotten to make room for it
    // A known id with another pid or host: the worker was restarted (a fixed --id). What the old
    // process held is lost; its work-request sequence starts again.
    bool restarted = false;
  };
  // A work request's request_seq against the worker's last answered one.
  enum class SeqVerdict {
    kNew,     // a new request: answer it
    kRepeat,  // the last one again on the same query request: our grant got lost, resend it
    kStale,   // older than the last answered one (a duplicate or a reordering): drop it
  };

  // session_id: this coordinator run's; local_host: this machine as heartbeats name theirs;
  // heartbeat_timeout_seconds > 0; max_workers_tracked >= 1 bounds the registry (a flood of
  // made-up ids cannot grow it).
  WorkerRegistry(int64_t session_id, std::string local_host, double heartbeat_timeout_seconds,
                 std::size_t max_workers_tracked);

  // Records a heartbeat heard at `now`; a new worker beyond max_workers_tracked evicts the
  // stalest one.
  HeartbeatResult OnHeartbeat(const dempref_lcm::worker_heartbeat_t& msg, double now);

  // A work request or candidate of this session from a known worker: proof of life as good as a
  // heartbeat (under loss a worker that talks must not be lost for want of heartbeats). Unknown
  // workers stay unknown: only a heartbeat says what a worker is.
  void OnMessageFrom(const std::string& worker_id, double now);

  // Heard within the heartbeat timeout and serving this session or none. Not available = lost
  // (unknown, silent, or taken by another session).
  bool IsAvailable(const std::string& worker_id, double now) const;
  int NumAvailable(double now) const;
  // Whether any worker that serves this session or none was heard within `seconds` of now (the
  // coordinator optimises in-process when not).
  bool HeardAvailableWithin(double seconds, double now) const;
  // Whether the worker's last heartbeat says it is running starts of this session's request_id
  // (a grant it does not show was lost on the way, or its candidates were).
  bool SaysItRuns(const std::string& worker_id, int64_t request_id) const;
  // How many of `holders` (worker ids, one per start held) are workers on this machine: the
  // cores they keep busy here.
  int CountOnThisHost(const std::vector<std::string>& holders) const;

  // Classifies a work request for query request request_id (the worker must be known).
  SeqVerdict CheckSeq(const std::string& worker_id, int64_t request_seq, int64_t request_id) const;
  // The grant that answered the worker's request grant.request_seq (no-op for an unknown one).
  void RecordGrant(const std::string& worker_id, const dempref_lcm::work_grant_t& grant);

  // nullptr when unknown.
  const Entry* Find(const std::string& worker_id) const;
  const std::map<std::string, Entry>& workers() const { return workers_; }

 private:
  bool ServesUsOrNone(const dempref_lcm::worker_heartbeat_t& msg) const {
    return msg.session_id == 0 || msg.session_id == session_id_;
  }

  const int64_t session_id_;
  const std::string local_host_;
  const double heartbeat_timeout_;
  const std::size_t max_workers_tracked_;
  std::map<std::string, Entry> workers_;
  double last_available_heard_ = -1.0;  // last heartbeat of a worker serving us or none
};

}  // namespace dempref

#pragma once
// The query-optimisation worker: announces itself with heartbeats, follows one session, caches the
// sample set of the current posterior version, pulls start indices of the current query request
// (as many as it has free threads, so a fast machine pulls more), runs them with RunStart on its
// own threads and returns one candidate_t per start.
//
// Threads: Poll()/Run() pump the bus on the calling thread (all handlers run there, and all
// publishing); granted starts queue here and run on up to N threads of the process's Executor (the
// pool every fan-out shares), which put each candidate in an outbox and wake the pump through an
// eventfd; the pump sends the next work request and then the candidates. A newer request, a new
// session or the request's deadline stop running starts through RunStart's stop flag / deadline.

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <random>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "bus/bus.hpp"
#include "bus/sample_set.hpp"
#include "common/executor.hpp"
#include "service/query_task.hpp"
#include "service/session_follower.hpp"
#include "workers/start_time_distribution.hpp"

namespace dempref {

struct WorkerOptions {
  std::string worker_id;           // empty: bus::MakeProcessId() ("host:pid:xxxx")
  int threads = 0;                 // optimisation threads; 0 = std::thread::hardware_concurrency()
  double heartbeat_seconds = 0.5;  // heartbeat period (also sent at once on every state change)
  double session_timeout_seconds = 3.0;  // a silent session may be replaced by another after this
  double work_retry_seconds = 0.25;  // a work_request_t without a grant is sent again after this
  double idle_poll_seconds =
      0.3;                      // after an empty grant, ask again this often (starts can come back)
  double resend_seconds = 0.2;  // sample_resend_t period while the needed set is incomplete
  // Test knob: drop this fraction of the sample chunks that arrive (exercises the resend path).
  double chunk_loss = 0.0;
  // Test knob: wait this long before each start, as a slow machine would (results are unchanged).
  double start_delay_seconds = 0.0;
  // Test knob: each start takes this many times as long as it ran (>= 1; a machine this much
  // slower; results are unchanged).
  double slowdown = 1.0;
  // Test knob: this machine's wall clock is this many seconds ahead (negative: behind). The
  // worker's wall clock only stamps what it sends; deadlines are read relative to the request's
  // own stamp (SteadyDeadlineOf), so an offset must change nothing.
  double clock_offset_seconds = 0.0;
  // SIMULATION (scaling measurements, docs/scaling.md): when set, the worker computes one real
  // candidate per session (the first start it is granted, for real) and answers every other
  // granted start by waiting the time drawn from this distribution (stopped like a real start)
  // and returning that candidate under the granted start's index, its objective re-evaluated on
  // the request's search set. Its heartbeats, logs and stats say SIMULATION.
  std::optional<StartTimeDistribution> simulate;
  std::uint64_t seed = 0;  // for chunk_loss and the simulated start times
  std::string host;        // shown in heartbeats; empty = gethostname()

  bool IsValid(std::string* why) const;
};

// The steady-clock deadline (seconds) of a query request received at steady time `steady_now`:
// what is left of it on the sender's clock (deadline_utime - utime, both the coordinator's), so
// that a worker whose wall clock is off keeps the coordinator's deadline; infinity when the
// request has none (deadline_utime 0).
double SteadyDeadlineOf(const dempref_lcm::query_request_t& msg, double steady_now);

struct WorkerStats {
  int64_t requests_seen = 0;       // distinct query requests followed
  int64_t requests_rejected = 0;   // requests this worker could not run (unknown domain, ...)
  int64_t requests_withdrawn = 0;  // running requests the coordinator withdrew (moot speculation)
  int64_t work_requests_sent = 0;
  int64_t grants_received = 0;  // grants with at least one start
  int64_t starts_received = 0;
  int64_t starts_done = 0;       // starts run to the end (candidate published)
  int64_t starts_cancelled = 0;  // stopped or skipped because a newer request came
  int64_t candidates_published = 0;
  int64_t candidates_resent = 0;  // a start granted again that was done: its candidate was lost
  int64_t sessions_adopted = 0;
  int64_t sample_sets_completed = 0;
  int64_t chunks_dropped_on_purpose = 0;  // chunk_loss
  int64_t resend_requests_sent = 0;
  int64_t simulated_starts = 0;  // SIMULATION: starts answered with the replayed candidate
  int64_t real_starts_for_simulation = 0;  // SIMULATION: starts computed for real to replay
  double simulated_seconds = 0.0;          // SIMULATION: the drawn times waited, summed
};

class Worker {
 public:
  // bus (and executor, when given) must outlive the worker; starts run on `executor`, by default
  // Executor::Shared(). Throws std::invalid_argument for invalid options, std::system_error when
  // the system refuses the threads.
  Worker(bus::Bus* bus, WorkerOptions options, Executor* executor = nullptr);
  ~Worker();
  Worker(const Worker&) = delete;
  Worker& operator=(const Worker&) = delete;

  // Pumps until `stop` becomes true.
  void Run(const std::atomic<bool>& stop);
  // One step: waits up to timeout_ms for a message or a finished start, handles what came, then
  // sends whatever is due (heartbeat, resend request, work request).
  void Poll(int timeout_ms);

  const std::string& id() const { return id_; }
  int threads() const { return num_threads_; }
  int64_t session_id() const { return follower_.current(); }
  WorkerStats stats() const;
  // Stats, the current state and the bus counters, for the --stats file.
  nlohmann::json StatsJson() const;

 private:
  // One query request being followed.
  struct Active {
    dempref_lcm::query_request_t msg;
    std::optional<QueryRequestSpec> spec;  // empty when the request cannot be run
    std::string rejected_why;
    double deadline = 0.0;                  // steady seconds (infinity = none)
    std::shared_ptr<const QueryTask> task;  // built once the sample set is complete
    std::shared_ptr<std::atomic<bool>> stop = std::make_shared<std::atomic<bool>>(false);
    std::set<int> received;  // start indices granted to us
    // Candidates published for this request, by start: sent again when the coordinator grants a
    // start again that was done here (the candidate was lost on the way).
    std::map<int, dempref_lcm::candidate_t> published;
    // The latest starts whose candidates went out (first or again), latest last: the heartbeat's
    // sent_starts, which shows the coordinator a lost candidate at once.
    std::deque<int32_t> sent;
    int64_t outstanding_seq = -1;  // work_request_t waiting for its grant
    double outstanding_since = 0.0;
    double next_pull = 0.0;
    std::set<int64_t> answered_seqs;
  };
  struct Job {
    std::shared_ptr<const QueryTask> task;
    std::shared_ptr<std::atomic<bool>> stop;
    int64_t session_id, request_id, posterior_version;
    double deadline;
    int start;
  };

  void OnQueryRequest(const dempref_lcm::query_request_t& msg);
  void OnGrant(const dempref_lcm::work_grant_t& msg);
  void OnStatus(const dempref_lcm::session_status_t& msg);
  void OnChunk(const dempref_lcm::sample_chunk_t& msg, bus::SampleSetReceiver* receiver);
  // The receiver of the set a request names: the live one, or the speculative sets'.
  bus::SampleSetReceiver& ReceiverOf(const dempref_lcm::query_request_t& msg);
  void AdoptSession(int64_t session_id);
  void CancelActive(const char* why);
  void MaybeBuildTask();
  void MaybePull(double now);
  void MaybeRequestSamples(double now);
  void PublishHeartbeat(double now);
  // The candidate of this start of the active request went out: the next heartbeat lists it.
  void NoteSent(int32_t start);
  // Publishes the candidates the threads finished (the bus is used from the pump only).
  void PublishCandidates();
  // Posts drain runs until min(threads, queued starts) run at once. Needs mutex_ held.
  void StartDrainers();
  // One drain run (on an executor thread): runs queued starts until the queue is empty.
  void DrainQueue();
  void RunJob(const Job& job);
  // SIMULATION: the job's result: the replayed candidate after the drawn wait, or the real start
  // when none fits the job's problem yet.
  StartResult RunSimulatedJob(const Job& job);
  std::string StatusText() const;
  // This machine's wall clock (microseconds since the epoch), clock_offset_seconds included.
  int64_t WallNow() const;

  bus::Bus* bus_;
  WorkerOptions options_;
  std::string id_;
  std::string host_;
  int num_threads_ = 1;
  SessionFollower follower_;
  bus::SampleSetReceiver receiver_;
  bus::SampleSetReceiver speculative_receiver_;  // SPECULATIVE_SAMPLE_CHUNK (speculative requests)
  DomainCache domains_;
  std::optional<Active> active_;
  int64_t withdrawn_through_ = -1;  // the newest request withdrawn (older ones are stale too)
  int64_t next_seq_ = 0;
  double next_heartbeat_ = 0.0;
  double next_resend_ = 0.0;
  std::mt19937_64 loss_rng_;
  std::vector<bus::Bus::SubscriptionId> subscriptions_;

  // Starts: jobs are queued here and run by drain runs on the executor; held_ counts queued +
  // running starts (what heartbeats report).
  struct Drain final : Executor::Job {
    explicit Drain(Worker* w) : worker(w) {}
    void Run() noexcept override { worker->DrainQueue(); }
    Worker* worker;
  };
  Executor& executor_;
  Drain drain_{this};
  mutable std::mutex mutex_;
  std::condition_variable drained_;  // drainers_ fell
  std::deque<Job> queue_;
  int drainers_ = 0;  // drain runs posted and not returned
  bool shutting_down_ = false;
  std::atomic<int> held_{0};
  // Finished candidates, for the pump to publish after its next pull.
  struct Outgoing {
    dempref_lcm::candidate_t candidate;
    std::shared_ptr<std::atomic<bool>> stop;
  };
  std::mutex outbox_mutex_;
  std::deque<Outgoing> outbox_;
  int event_fd_ = -1;

  // SIMULATION: the real candidate replayed, the problem it fits, and the wait's wake-up (a
  // cancelled request notifies it).
  struct Replay {
    int64_t session_id = 0;
    const void* domain = nullptr;
    int x_dim = 0, num_new = 0;
    StartResult result;
  };
  std::mutex replay_mutex_;  // held while the real start runs: one per worker, not one per thread
  std::optional<Replay> replay_;
  std::mutex wait_mutex_;
  std::condition_variable wait_cv_;
  void WakeSimulatedWaits();

  mutable std::mutex stats_mutex_;
  WorkerStats stats_;
  std::atomic<int64_t> starts_done_total_{0};
};

}  // namespace dempref

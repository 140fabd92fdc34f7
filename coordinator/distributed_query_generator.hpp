#pragma once
// QueryGenerator over LCM: the coordinator side of the query-optimisation service. Generate()
// publishes the set the workers search on (the posterior's samples thinned to search_samples rows,
// once per posterior version; 5,000 x F doubles instead of 50,000 x F), a query_request_t naming
// it, hands start indices to the workers that pull them (work_request_t -> work_grant_t), collects
// one candidate_t per start, and returns the best once every start is done or at the deadline.
// Every candidate is scored here on the full sample set with the coordinator's own objective;
// one whose score could be the best is also simulated here (its x), so the answer never rests on a
// worker's word (an honest worker's features are the same bit for bit; a lie can only lose).
//
// Recovery: starts held by a worker whose heartbeats stop, that go overdue, or that the worker's
// heartbeats show it does not hold (a lost grant or candidate) go back into the pool and are
// granted again. With no worker at all, or when nothing moves, the remaining starts run in this
// process ("no worker: optimising in-process"). Start k depends only on (seed, k), so whoever
// runs it gets the same candidate.
//
// Threads: Generate() and WaitForWorkers() pump the bus on the calling thread; the handlers stay
// subscribed between calls (heartbeats are tracked whenever anyone pumps). Candidates are scored on
// as many threads as this machine has cores free of local workers' starts (ScoreCandidates).

#include <Eigen/Core>
#include <cstdint>
#include <deque>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "bus/bus.hpp"
#include "bus/sample_set.hpp"
#include "session/session.hpp"

namespace dempref {

struct DistributedQueryGeneratorOptions {
  double heartbeat_timeout_seconds = 1.5;  // a worker unheard for this long is gone
  // No worker heard for this long: optimise in-process (at a query's start, or during it).
  double no_worker_seconds = 3.0;
  // Starts pending, none held by anyone, nobody asking for this long: the rest runs in-process.
  double stall_seconds = 5.0;
  // A start held longer than this is granted again; 0 = automatic: max(5 s, 4 x the longest
  // start seen so far in this session).
  double grant_timeout_seconds = 0.0;
  // A grant older than this that the worker's heartbeat does not show (idle, or on another request)
  // is granted again.
  double not_held_seconds = 1.0;
  double republish_seconds = 0.25;  // query_request_t re-sent for late joiners
  // Per-query deadline; the smaller of this and QueryOptimizerOptions::deadline_seconds applies.
  double deadline_seconds = std::numeric_limits<double>::infinity();
  // A worker's objective further than this (relative) from the re-score is counted and logged;
  // so are simulated features further than this from the worker's.
  double objective_tolerance = 1e-6;
  // Score candidates only on cores of this machine that no local worker's start holds (workers on
  // this host, by their heartbeats' host name, against hardware_concurrency), so the coordinator
  // never takes a CPU from a worker beside it; what is left is scored once no start is out, on
  // every core. Off: every candidate is scored as it arrives.
  bool score_on_idle_cores = true;
  // Cores of this machine the coordinator may score on at once; 0 = hardware_concurrency.
  int scoring_cores = 0;
  int in_process_threads =
      0;  // threads of the in-process fallback; 0 = QueryOptimizerOptions::threads
  std::size_t max_workers_tracked = 1024;  // the registry forgets the stalest beyond this

  bool IsValid(std::string* why) const;
};

// What happened to one Generate() call.
struct QueryReport {
  int64_t request_id = -1;
  int64_t posterior_version = -1;
  int total_starts = 0;
  int starts_done = 0;
  int starts_in_process = 0;
  std::string in_process_reason;                // empty when no start ran in-process
  std::map<std::string, int> starts_by_worker;  // accepted candidates per worker id
  int starts_granted = 0;                       // grants handed out (re-grants included)
  int starts_regranted = 0;
  std::map<std::string, int> regrant_reasons;  // worker_lost, overdue, not_held, rejected
  int workers_at_start = 0;
  int best_start = -1;
  double best_value = 0.0;
  double seconds = 0.0;
  bool deadline_hit = false;
};

struct DistributedQueryGeneratorStats {
  int64_t queries = 0;
  int64_t queries_all_in_process = 0;
  int64_t sample_sets_published = 0;
  int64_t starts_granted = 0;
  int64_t starts_regranted = 0;
  int64_t candidates_accepted = 0;
  int64_t candidates_dropped = 0;
  int64_t objective_mismatches = 0;
  int64_t feature_mismatches = 0;    // a simulated candidate's features differed from the worker's
  int64_t candidates_simulated = 0;  // candidates the coordinator simulated to check them
  int64_t largest_scoring_round = 0;  // most candidates scored at once (one per thread)
  int64_t workers_seen = 0;
  std::map<std::string, int64_t> starts_by_worker;
  std::map<std::string, int64_t> regrant_reasons;
  std::map<std::string, int64_t> drops;  // reason -> count, all channels this class reads
};

class DistributedQueryGenerator : public QueryGenerator {
 public:
  // bus must outlive the generator; session_id != 0 (bus::NewSessionId()).
  DistributedQueryGenerator(bus::Bus* bus, int64_t session_id,
                            DistributedQueryGeneratorOptions options = {});
  ~DistributedQueryGenerator() override;
  DistributedQueryGenerator(const DistributedQueryGenerator&) = delete;
  DistributedQueryGenerator& operator=(const DistributedQueryGenerator&) = delete;

  // Optional: the matrix the problem's objective is built on (S x F, one sample per row). Without
  // it Generate() sends the objective's own samples (QueryObjective::samples()); with it,
  // Generate() checks that they are the same matrix.
  void set_samples(const Eigen::MatrixXd* samples) { samples_ = samples; }
  // Grants starts to at most n workers per query (the first that ask; a lost one frees its place);
  // 0 = all. Lets a benchmark compare worker counts on one pool, query by query.
  void set_max_workers(int n) { max_workers_ = std::max(0, n); }
  // Called on every pump step; throw from it to abort a Generate() (e.g. on SIGTERM).
  void set_poll_hook(std::function<void()> hook) { poll_hook_ = std::move(hook); }

  QueryOptimizerSummary Generate(const QueryProblem& problem, const QueryOptimizerOptions& options,
                                 int posterior_version) override;

  // Pumps the bus until at least min_workers workers are available (heard recently, serving this
  // session or none) or timeout_seconds pass; returns how many are available.
  int WaitForWorkers(int min_workers, double timeout_seconds);
  // Pumps the bus for `seconds` (heartbeats, acknowledgements of late answers).
  void Pump(double seconds);
  // Workers heard within heartbeat_timeout_seconds that serve this session or none yet.
  int AvailableWorkers() const;

  int64_t session_id() const { return session_id_; }
  const DistributedQueryGeneratorStats& stats() const { return stats_; }
  const std::vector<QueryReport>& reports() const { return reports_; }
  // stats, reports and the known workers as JSON (the coordinator's --result file).
  nlohmann::json StatsJson() const;

 private:
  struct WorkerInfo {
    dempref_lcm::worker_heartbeat_t last;
    double last_heard = -1.0;
    double first_heard = -1.0;
    int64_t last_seq = -1;
    std::optional<dempref_lcm::work_grant_t> last_grant;
  };
  struct Grant {
    std::string worker;
    double when = 0.0;
  };
  // A worker's candidate waiting for ScoreCandidates().
  struct Unscored {
    int start = -1;
    double reported_objective = 0.0;
    std::string worker;
  };
  // One scoring thread's evaluators: the full set, and the search set when that is another one.
  struct Scorer {
    std::unique_ptr<QueryEvaluator> full;
    std::unique_ptr<QueryEvaluator> search;
  };
  // What scoring one candidate found; computed on any thread, applied on the calling one.
  struct ScoreOutcome {
    double value = 0.0;         // full-set score (of the simulated features when simulated)
    double search_value = 0.0;  // score of the reported features on the search set
    bool simulated = false;
    bool features_mismatch = false;  // simulated features beyond objective_tolerance
    std::string error;               // not empty: unscorable
  };
  struct Request {
    int64_t request_id = -1;
    int64_t posterior_version = -1;
    dempref_lcm::query_request_t msg;
    const QueryProblem* problem = nullptr;
    QueryOptimizerOptions options;
    int total_starts = 0;
    std::deque<int> pool;              // not granted (or given back), lowest first
    std::map<int, Grant> outstanding;  // start -> current holder
    std::set<std::string> grantees;    // workers granted a start in this request
    std::vector<char> ever_granted, done;
    std::vector<StartResult> results;           // by start index; x empty = not done or failed
    std::deque<Unscored> unscored;  // recorded with the worker's features, value not known yet
    // The coordinator's own objective (full set) and the workers' one (on the search set sent,
    // when that is not the full set: it checks the objective a worker reports), one pair per
    // scoring thread; scorers[0] always exists.
    bool search_is_full = true;
    std::unique_ptr<QueryObjective> search_objective;
    QueryProblem search_problem;
    std::vector<Scorer> scorers;
    // The best value among candidates whose features the coordinator simulated itself (or ran
    // in-process). A worker's candidate that could reach it is simulated here before it counts.
    // Scoring threads share it under best_mutex.
    double best_simulated = -std::numeric_limits<double>::infinity();
    std::mutex best_mutex;
    Eigen::VectorXd lower, upper;
    double deadline = 0.0;
    double last_publish = 0.0;
    double last_progress = 0.0;
    double no_worker_since = -1.0;
    int done_count = 0;
    bool closed = false;  // past the wait for candidates: no more grants
    QueryReport report;
  };

  void OnHeartbeat(const dempref_lcm::worker_heartbeat_t& msg);
  void OnWorkRequest(const dempref_lcm::work_request_t& msg);
  void OnCandidate(const dempref_lcm::candidate_t& msg);
  void Drop(const char* channel, const std::string& reason, const std::string& detail);
  void GiveBack(int start, const std::string& reason);
  void Reap(double now);
  double GrantTimeout() const;
  void PumpOnce(int timeout_ms);
  // Publishes ThinSamples(samples, search_samples), the set the workers search on.
  void PublishSamples(const Eigen::MatrixXd& samples, int64_t version, int search_samples);
  // Runs the listed starts here (on threads), re-scores and records them.
  void RunInProcess(const std::vector<int>& starts, const std::string& reason);
  void Record(StartResult result, const std::string& who);
  // Scores the unscored candidates, highest reported objective first, in rounds of as many (one
  // per thread) as IdleCoresHere() allows (all cores when !wait_for_idle_core), pumping the bus
  // between rounds; stops when no core is idle. Never called from a bus handler.
  void ScoreCandidates(bool wait_for_idle_core);
  Scorer MakeScorer() const;
  // Thread-safe: touches only the candidate's own result and best_simulated (under its mutex).
  ScoreOutcome ScoreOne(const Unscored& candidate, Scorer& scorer);
  void ApplyScore(const Unscored& candidate, const ScoreOutcome& outcome);
  // Of ScoringCores(), those that no local worker's start holds (all when score_on_idle_cores is
  // off).
  int IdleCoresHere() const;
  int ScoringCores() const;
  bool IsAvailable(const WorkerInfo& w, double now) const;
  QueryOptimizerSummary Finish(double t0);

  bus::Bus* bus_;
  const int64_t session_id_;
  const DistributedQueryGeneratorOptions options_;
  const std::string host_;  // this machine, as workers' heartbeats name theirs
  bus::SampleSetSender sender_;
  const Eigen::MatrixXd* samples_ = nullptr;
  std::function<void()> poll_hook_;
  std::map<std::string, WorkerInfo> workers_;
  double last_available_heard_ = -1.0;
  int64_t next_request_id_ = 0;
  int64_t sent_version_ = -1;
  Eigen::MatrixXd sent_samples_;  // the set of sent_version_ on the bus
  double longest_start_seconds_ = 0.0;
  bool said_in_process_ = false;
  int max_workers_ = 0;
  std::optional<Request> active_;
  std::vector<bus::Bus::SubscriptionId> subscriptions_;
  DistributedQueryGeneratorStats stats_;
  std::vector<QueryReport> reports_;
};

}  // namespace dempref

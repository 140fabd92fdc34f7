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
// The pieces: WorkerRegistry (heartbeats), StartScheduler (the pool and its grants) and
// CandidateScorer (the check of every candidate) are logic without a bus or a clock; this class
// wires them to the bus and to its clock, runs the in-process fallback and keeps the figures.
//
// Threads: Generate() and WaitForWorkers() pump the bus on the calling thread; the handlers stay
// subscribed between calls (heartbeats are tracked whenever anyone pumps). Candidates are scored on
// as many threads as this machine has cores free of local workers' starts (ScoreCandidates).

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "bus/bus.hpp"
#include "bus/sample_set.hpp"
#include "coordinator/candidate_scorer.hpp"
#include "coordinator/cpu_accounting.hpp"
#include "coordinator/start_scheduler.hpp"
#include "coordinator/worker_registry.hpp"
#include "session/session.hpp"

namespace dempref {

struct DistributedQueryGeneratorOptions {
  // What IsValid() accepts (more cores or threads than this is a typo, not a machine), and the
  // registry's default size.
  static constexpr int kMaxScoringCores = 1024;
  static constexpr int kMaxInProcessThreads = 1024;
  static constexpr std::size_t kDefaultMaxWorkersTracked = 1024;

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
  // Cores of this machine the coordinator may score on at once, in [0, kMaxScoringCores];
  // 0 = hardware_concurrency.
  int scoring_cores = 0;
  // Threads of the in-process fallback, in [0, kMaxInProcessThreads]; 0 =
  // QueryOptimizerOptions::threads.
  int in_process_threads = 0;
  // The registry forgets the stalest worker beyond this (>= 1).
  std::size_t max_workers_tracked = kDefaultMaxWorkersTracked;
  // The steady clock (seconds) every timeout above is measured on; empty = SteadyNow(). Tests
  // inject one they advance. The in-process fallback's starts keep SteadyNow() (RunStart's clock).
  std::function<double()> clock;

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
  // The starts' own times as their candidates report them, summed (what W workers would share
  // ideally).
  double start_seconds = 0.0;
  bool deadline_hit = false;
  // When things happened, seconds from the call's start on its clock (−1: never): the request
  // first published (after the sample set), the first start granted, the last candidate
  // received, and the scoring of the last candidate done. seconds − scored_seconds is the finish.
  double request_seconds = -1.0;
  double first_grant_seconds = -1.0;
  double last_candidate_seconds = -1.0;
  double scored_seconds = -1.0;
  bool speculative = false;  // a query for an answer not given yet (GenerateSpeculative)
  bool cancelled = false;    // abandoned before it finished (AbandonRequest)
  // From the call's start to its end: the coordinator's CPU time by activity (thread CPU clocks,
  // scoring threads included), the whole process's CPU time, and the bus traffic per channel.
  CpuTimes cpu;
  double process_cpu_seconds = 0.0;
  BusTraffic traffic;
};

struct DistributedQueryGeneratorStats {
  int64_t queries = 0;
  int64_t queries_all_in_process = 0;
  int64_t sample_sets_published = 0;
  int64_t speculative_sample_sets_published = 0;
  int64_t speculative_queries = 0;
  int64_t requests_cancelled = 0;
  int64_t starts_granted = 0;
  int64_t starts_regranted = 0;
  int64_t candidates_accepted = 0;
  int64_t candidates_dropped = 0;
  int64_t objective_mismatches = 0;
  int64_t feature_mismatches = 0;    // a simulated candidate's features differed from the worker's
  int64_t candidates_simulated = 0;  // candidates the coordinator simulated to check them
  int64_t rollouts_reused =
      0;  // of those, an x already simulated in the request (SIMULATED workers)
  int64_t largest_scoring_round = 0;  // most candidates scored at once (one per thread)
  int64_t workers_seen = 0;
  std::map<std::string, int64_t> starts_by_worker;
  std::map<std::string, int64_t> regrant_reasons;
  std::map<std::string, int64_t> drops;  // reason -> count, all channels this class reads
};

class DistributedQueryGenerator : public QueryGenerator {
 public:
  // bus must outlive the generator; session_id != 0 (bus::NewSessionId()). Throws
  // std::invalid_argument for invalid options.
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
  void set_max_workers(int n) { scheduler_.set_max_workers(n); }
  // The next query request's id (0 at first). A coordinator resuming a session under the same
  // session id starts above every id the crashed run can have used: workers drop a request id
  // below the one they hold as stale.
  void set_next_request_id(int64_t id) { next_request_id_ = id; }
  // Called on every pump step; throw from it to abort a Generate() (e.g. on SIGTERM).
  void set_poll_hook(std::function<void()> hook) { poll_hook_ = std::move(hook); }

  QueryOptimizerSummary Generate(const QueryProblem& problem, const QueryOptimizerOptions& options,
                                 int posterior_version) override;
  // Generate() for a speculative query (the next query for an answer not given yet): its sample
  // set goes out on the speculative channels under the next speculative set number, and the
  // request is marked speculative. The problem's samples need not be set_samples()'s.
  QueryOptimizerSummary GenerateSpeculative(const QueryProblem& problem,
                                            const QueryOptimizerOptions& options,
                                            int posterior_version);
  // After the poll hook threw out of a Generate*(): forgets its request (reported as cancelled).
  // The workers stop its starts when the next request comes. No-op without one.
  void AbandonRequest();
  // Sends `samples` (thinned to search_samples) as the live set of posterior_version, as
  // Generate() does first: for a posterior a speculation computed, whose next query is shown
  // without a Generate().
  void PublishLiveSamples(const Eigen::MatrixXd& samples, int posterior_version,
                          int search_samples);
  // The next speculative set's number (1 at first); a resumed coordinator starts above the
  // crashed run's, as for request ids.
  void set_next_speculative_set(int64_t n) { next_speculative_set_ = n; }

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
  // The query request being served.
  struct Request {
    // Declared so that clang sees Request as default-constructible while this class is still
    // incomplete (std::optional<Request> active_ below asks before the member initialisers).
    Request() {}
    int64_t request_id = -1;
    int64_t posterior_version = -1;
    dempref_lcm::query_request_t msg;
    const QueryProblem* problem = nullptr;
    QueryOptimizerOptions options;     // deadline_seconds: the one that applies
    std::vector<StartResult> results;  // by start index; x empty = not done or failed
    std::unique_ptr<CandidateScorer> scorer;
    Eigen::VectorXd lower, upper;  // the problem's bounds, for the candidates
    double deadline = 0.0;         // on clock_ (infinity = none)
    double last_publish = 0.0;
    double no_worker_since = -1.0;
    QueryReport report;
    bool speculative = false;
    double t0 = 0.0;  // on clock_
    // What the CPU account, the process clock and the bus counters said when the call began.
    CpuTimes cpu_at_start;
    double process_cpu_at_start = 0.0;
    BusTraffic traffic_at_start;
  };
  // The figures a call starts its report from (taken before its sample set goes out).
  struct Baseline {
    CpuTimes cpu;
    double process_cpu = 0.0;
    BusTraffic traffic;
  };
  Baseline TakeBaseline() const;
  // Fills the report's CPU and traffic figures from the request's baseline to now.
  void CloseFigures(Request& r) const;

  void OnHeartbeat(const dempref_lcm::worker_heartbeat_t& msg);
  void OnWorkRequest(const dempref_lcm::work_request_t& msg);
  void OnCandidate(const dempref_lcm::candidate_t& msg);
  void Drop(const char* channel, const std::string& reason, const std::string& detail);
  // Logs and counts starts that went back to the pool.
  void CountGiveBacks(const std::vector<StartScheduler::GivenBack>& back);
  void PumpOnce(int timeout_ms);
  // Publishes ThinSamples(samples, search_samples), the set the workers search on.
  void PublishSamples(const Eigen::MatrixXd& samples, int64_t version, int search_samples);
  // Makes active_ for the problem and the published sample set; the start of its clock is t0.
  // set: the search set sent for it (sent_samples_ or speculative_samples_), named on the wire by
  // wire_version and checksum.
  void BeginRequest(const QueryProblem& problem, const QueryOptimizerOptions& options,
                    int posterior_version, double t0, bool speculative, Baseline baseline);
  // Generate() and GenerateSpeculative() after the samples are sent.
  QueryOptimizerSummary Serve(const QueryProblem& problem, const QueryOptimizerOptions& options,
                              int posterior_version, double t0, bool speculative,
                              Baseline baseline);
  // Pumps the bus, grants, recovers and scores until every start is done, the deadline passes or
  // the rest ran in-process (no worker, or a stall).
  void WaitForCandidates();
  // With no candidate at all by the end, one start runs here under a fresh deadline.
  void RunOneStartIfNothingCame();
  // Runs the listed starts here (on threads), re-scores and records them.
  void RunInProcess(const std::vector<int>& starts, const std::string& reason);
  void Record(StartResult result, const std::string& who);
  // Scores the queued candidates in rounds of as many (one per thread) as IdleCoresHere() allows
  // (all cores when !wait_for_idle_core), pumping the bus between rounds; stops when no core is
  // idle. Never called from a bus handler.
  void ScoreCandidates(bool wait_for_idle_core);
  void CountScore(const CandidateScore& score);
  // Of ScoringCores(), those that no local worker's start holds (all when score_on_idle_cores is
  // off).
  int IdleCoresHere() const;
  int ScoringCores() const;
  QueryOptimizerSummary Finish(double t0);

  bus::Bus* bus_;
  const int64_t session_id_;
  const DistributedQueryGeneratorOptions options_;
  // The CPU account (every Generate*() and every message this bus dispatches) and its figures at
  // construction, for the totals.
  CpuAccount cpu_;
  std::unique_ptr<ChannelCpuObserver> cpu_observer_;
  double process_cpu_at_construction_ = 0.0;
  const std::function<double()> clock_;  // options_.clock, or SteadyNow
  bus::SampleSetSender sender_;
  const Eigen::MatrixXd* samples_ = nullptr;
  std::function<void()> poll_hook_;
  WorkerRegistry registry_;
  StartScheduler scheduler_;
  int64_t next_request_id_ = 0;
  int64_t sent_version_ = -1;
  Eigen::MatrixXd sent_samples_;  // the set of sent_version_ on the bus
  // Speculative sets (SPECULATIVE_SAMPLE_CHUNK): numbered 1, 2, ... by a counter of their own.
  bus::SampleSetSender speculative_sender_;
  int64_t next_speculative_set_ = 1;
  Eigen::MatrixXd speculative_samples_;  // the newest one
  bool said_in_process_ = false;
  std::optional<Request> active_;
  std::vector<bus::Bus::SubscriptionId> subscriptions_;
  DistributedQueryGeneratorStats stats_;
  std::vector<QueryReport> reports_;
};

}  // namespace dempref

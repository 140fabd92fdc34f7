#include "coordinator/distributed_query_generator.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <thread>

#include "bus/ids.hpp"
#include "common/parallel_for.hpp"
#include "optimisation/query_optimizer.hpp"
#include "service/query_task.hpp"
#include "service/service_common.hpp"

namespace dempref {
namespace {

constexpr double kInfinity = std::numeric_limits<double>::infinity();
constexpr char kNoWorkerLog[] = "coordinator: no worker: optimising in-process";

// Why a candidate of the request being served does not fit its problem (drop reason and detail);
// nullopt when it fits: the sizes the problem has, x inside its bounds.
std::optional<std::pair<const char*, std::string>> MisfitOf(const dempref_lcm::candidate_t& msg,
                                                            const QueryProblem& problem,
                                                            const Eigen::VectorXd& lower,
                                                            const Eigen::VectorXd& upper) {
  const int f = problem.domain->FeatureDim();
  if (msg.x_dim != problem.NumVariables() || msg.num_new_options != problem.NumNew() ||
      msg.feature_dim != f) {
    return std::make_pair(
        "bad_shape",
        fmt::format("candidate with x_dim {}, {} new options of {} features; the problem has "
                    "{}, {} of {}",
                    msg.x_dim, msg.num_new_options, msg.feature_dim, problem.NumVariables(),
                    problem.NumNew(), f));
  }
  const double slack = 1e-9;
  for (int i = 0; i < msg.x_dim; ++i) {
    const double x = msg.x[static_cast<std::size_t>(i)];
    const double span = std::max(1.0, upper[i] - lower[i]);
    if (x < lower[i] - slack * span || x > upper[i] + slack * span) {
      return std::make_pair("out_of_bounds",
                            fmt::format("x[{}] = {} outside [{}, {}]", i, x, lower[i], upper[i]));
    }
  }
  return std::nullopt;
}

bus::SampleSetSenderOptions SpeculativeSenderOptions() {
  bus::SampleSetSenderOptions o;
  o.chunk_channel = bus::kSpeculativeSampleChunkChannel;
  o.resend_channel = bus::kSpeculativeSampleResendChannel;
  return o;
}

}  // namespace

bool DistributedQueryGeneratorOptions::IsValid(std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (!(heartbeat_timeout_seconds > 0.0)) return fail("heartbeat_timeout_seconds must be > 0");
  if (!(no_worker_seconds >= 0.0)) return fail("no_worker_seconds must be >= 0");
  if (!(stall_seconds > 0.0)) return fail("stall_seconds must be > 0");
  if (!(grant_timeout_seconds >= 0.0))
    return fail("grant_timeout_seconds must be >= 0 (0 = automatic)");
  if (!(not_held_seconds > 0.0)) return fail("not_held_seconds must be > 0");
  if (!(republish_seconds > 0.0)) return fail("republish_seconds must be > 0");
  if (!(deadline_seconds > 0.0)) return fail("deadline_seconds must be > 0");
  if (!(objective_tolerance >= 0.0)) return fail("objective_tolerance must be >= 0");
  if (scoring_cores < 0 || scoring_cores > kMaxScoringCores)
    return fail(fmt::format("scoring_cores must be in [0, {}] (0 = all)", kMaxScoringCores));
  if (in_process_threads < 0 || in_process_threads > kMaxInProcessThreads)
    return fail(fmt::format("in_process_threads must be in [0, {}]", kMaxInProcessThreads));
  if (max_workers_tracked < 1) return fail("max_workers_tracked must be >= 1");
  return true;
}

DistributedQueryGenerator::DistributedQueryGenerator(bus::Bus* bus, int64_t session_id,
                                                     DistributedQueryGeneratorOptions options)
    : bus_(bus),
      session_id_(session_id),
      options_(std::move(options)),
      clock_(options_.clock ? options_.clock : std::function<double()>(SteadyNow)),
      sender_(bus, session_id),
      registry_(session_id, LocalHostName(), options_.heartbeat_timeout_seconds,
                options_.max_workers_tracked),
      scheduler_(StartSchedulerOptions{options_.grant_timeout_seconds, options_.not_held_seconds,
                                       options_.stall_seconds}),
      speculative_sender_(bus, session_id, SpeculativeSenderOptions()) {
  std::string why;
  if (!options_.IsValid(&why)) throw std::invalid_argument("distributed query generator: " + why);
  process_cpu_at_construction_ = ProcessCpuSeconds();
  cpu_observer_ = std::make_unique<ChannelCpuObserver>(
      bus_, &cpu_,
      std::map<std::string, CpuActivity>{
          {bus::kWorkRequestChannel, CpuActivity::kGrants},
          {bus::kCandidateChannel, CpuActivity::kCandidates},
          {bus::kWorkerHeartbeatChannel, CpuActivity::kHeartbeats},
          {bus::kSampleResendChannel, CpuActivity::kSampleSets},
          {bus::kSpeculativeSampleResendChannel, CpuActivity::kSampleSets}});
  subscriptions_.push_back(bus_->Subscribe<dempref_lcm::worker_heartbeat_t>(
      [this](const dempref_lcm::worker_heartbeat_t& m) { OnHeartbeat(m); }));
  subscriptions_.push_back(bus_->Subscribe<dempref_lcm::work_request_t>(
      [this](const dempref_lcm::work_request_t& m) { OnWorkRequest(m); }));
  subscriptions_.push_back(bus_->Subscribe<dempref_lcm::candidate_t>(
      [this](const dempref_lcm::candidate_t& m) { OnCandidate(m); }));
}

DistributedQueryGenerator::~DistributedQueryGenerator() {
  for (auto id : subscriptions_) bus_->Unsubscribe(id);
}

DistributedQueryGenerator::Baseline DistributedQueryGenerator::TakeBaseline() const {
  return Baseline{cpu_.Snapshot(), ProcessCpuSeconds(), TrafficOf(*bus_)};
}

void DistributedQueryGenerator::CloseFigures(Request& r) const {
  r.report.cpu = cpu_.Snapshot() - r.cpu_at_start;
  r.report.process_cpu_seconds = ProcessCpuSeconds() - r.process_cpu_at_start;
  r.report.traffic = TrafficBetween(r.traffic_at_start, TrafficOf(*bus_));
}

void DistributedQueryGenerator::Drop(const char* channel, const std::string& reason,
                                     const std::string& detail) {
  ++stats_.drops[reason];
  bus_->CountDrop(channel, reason, detail);
}

int DistributedQueryGenerator::AvailableWorkers() const { return registry_.NumAvailable(clock_()); }

void DistributedQueryGenerator::PumpOnce(int timeout_ms) {
  if (poll_hook_) poll_hook_();
  bus_->HandleOnce(std::max(0, timeout_ms));
  bus_->HandleFor(0);
}

void DistributedQueryGenerator::Pump(double seconds) {
  const double end = clock_() + seconds;
  do {
    PumpOnce(static_cast<int>(std::clamp((end - clock_()) * 1000.0, 0.0, 50.0)));
  } while (clock_() < end);
}

int DistributedQueryGenerator::WaitForWorkers(int min_workers, double timeout_seconds) {
  const double end = clock_() + timeout_seconds;
  PumpOnce(0);
  while (AvailableWorkers() < min_workers && clock_() < end) PumpOnce(50);
  return AvailableWorkers();
}

// ---- Bus handlers ----

void DistributedQueryGenerator::OnHeartbeat(const dempref_lcm::worker_heartbeat_t& msg) {
  const double now = clock_();
  const WorkerRegistry::HeartbeatResult heard = registry_.OnHeartbeat(msg, now);
  // A forgotten worker's starts have no holder: the next reap gives them back.
  if (!heard.forgotten.empty()) scheduler_.ForgetHolder(heard.forgotten);
  // A restarted worker (same id, new process) holds nothing the old one was granted.
  if (heard.restarted) {
    spdlog::info("coordinator: worker {} restarted (pid {})", msg.worker_id, msg.pid);
    scheduler_.ForgetHolder(msg.worker_id);
  }
  if (heard.joined) {
    ++stats_.workers_seen;
    // Workers of other sessions are only of interest when debugging.
    const auto level = msg.session_id == 0 || msg.session_id == session_id_ ? spdlog::level::info
                                                                            : spdlog::level::debug;
    spdlog::log(level, "coordinator: worker {} joined (host {}, pid {}, {} thread(s), session {})",
                msg.worker_id, msg.host, msg.pid, msg.threads,
                msg.session_id == 0 ? std::string("none") : bus::Hex(msg.session_id));
  }
  if (!active_) return;
  // Starts whose results the worker sent but which never came: granted again at once (the
  // worker sends the result again).
  if (msg.session_id == session_id_ && msg.request_id == active_->request_id)
    CountGiveBacks(scheduler_.TakeBackSent(msg.worker_id, msg.sent_starts, msg.last_grant_seq));
  // Grants the worker's own state says it does not hold (grant or candidate lost on the way).
  if (!registry_.SaysItRuns(msg.worker_id, active_->request_id))
    CountGiveBacks(scheduler_.TakeBackNotHeld(msg.worker_id, now));
}

void DistributedQueryGenerator::OnWorkRequest(const dempref_lcm::work_request_t& msg) {
  if (msg.session_id != session_id_) {
    Drop(bus::kWorkRequestChannel, "other_session",
         "work request of session " + bus::Hex(msg.session_id));
    return;
  }
  const double now = clock_();
  registry_.OnMessageFrom(msg.worker_id, now);
  if (!registry_.IsAvailable(msg.worker_id, now)) {
    Drop(bus::kWorkRequestChannel, "unknown_worker",
         "work request from " + msg.worker_id + " (no recent heartbeat)");
    return;
  }
  if (!active_ || msg.request_id != active_->request_id) {
    Drop(bus::kWorkRequestChannel, "stale_request",
         "work request for request " + std::to_string(msg.request_id));
    return;
  }
  Request& r = *active_;
  switch (registry_.CheckSeq(msg.worker_id, msg.request_seq, r.request_id)) {
    case WorkerRegistry::SeqVerdict::kRepeat: {
      // The worker did not get our grant: send it again, with only the starts it still holds (one
      // taken back meanwhile, not_held, may be another worker's now).
      dempref_lcm::work_grant_t again = *registry_.Find(msg.worker_id)->last_grant;
      std::vector<int32_t> held;
      for (const int32_t k : again.start_indices) {
        if (scheduler_.HolderOf(k) == msg.worker_id) held.push_back(k);
      }
      if (held.size() != again.start_indices.size()) {
        again.start_indices = std::move(held);
        again.num_starts = static_cast<int32_t>(again.start_indices.size());
        again.starts_remaining = static_cast<int32_t>(scheduler_.pool().size());
      }
      again.utime = bus::NowUtime();
      bus_->Publish(again);
      return;
    }
    case WorkerRegistry::SeqVerdict::kStale:
      Drop(bus::kWorkRequestChannel, "stale_seq",
           "request_seq " + std::to_string(msg.request_seq) + " from " + msg.worker_id + " after " +
               std::to_string(registry_.Find(msg.worker_id)->last_seq));
      return;
    case WorkerRegistry::SeqVerdict::kNew:
      break;
  }
  const StartScheduler::Grant granted = scheduler_.GrantTo(
      msg.worker_id, msg.max_starts, now,
      [&](const std::string& id) { return registry_.IsAvailable(id, now); }, msg.request_seq);
  dempref_lcm::work_grant_t grant{};
  grant.utime = bus::NowUtime();
  grant.session_id = session_id_;
  grant.request_id = r.request_id;
  grant.worker_id = msg.worker_id;
  grant.request_seq = msg.request_seq;
  grant.start_indices.assign(granted.starts.begin(), granted.starts.end());
  grant.num_starts = static_cast<int32_t>(grant.start_indices.size());
  grant.starts_remaining = static_cast<int32_t>(granted.starts_remaining);
  registry_.RecordGrant(msg.worker_id, grant);
  bus_->Publish(grant);
  const int n = grant.num_starts;
  if (n > 0) {
    if (r.report.first_grant_seconds < 0.0) r.report.first_grant_seconds = now - r.t0;
    r.report.starts_granted += n;
    stats_.starts_granted += n;
    spdlog::debug("coordinator: request {}: {} start(s) to {}", r.request_id, n, msg.worker_id);
  }
}

void DistributedQueryGenerator::OnCandidate(const dempref_lcm::candidate_t& msg) {
  auto drop = [&](const char* reason, const std::string& detail) {
    ++stats_.candidates_dropped;
    Drop(bus::kCandidateChannel, reason, detail);
  };
  if (msg.session_id != session_id_)
    return drop("other_session", "candidate of session " + bus::Hex(msg.session_id));
  registry_.OnMessageFrom(msg.worker_id, clock_());
  if (!active_ || msg.request_id != active_->request_id) {
    return drop("stale_request", "candidate for request " + std::to_string(msg.request_id) +
                                     " from " + msg.worker_id);
  }
  Request& r = *active_;
  // The set the request named (a speculative set's number for a speculative request).
  if (msg.posterior_version != r.msg.posterior_version) {
    return drop("stale_version",
                "candidate on posterior version " + std::to_string(msg.posterior_version) +
                    ", the request is on " + std::to_string(r.msg.posterior_version));
  }
  if (!scheduler_.InRange(msg.start_index)) {
    return drop("bad_start", "start " + std::to_string(msg.start_index) + " of " +
                                 std::to_string(scheduler_.total_starts()));
  }
  if (!scheduler_.WasGranted(msg.start_index))
    return drop("not_granted", "start " + std::to_string(msg.start_index) + " was never granted");
  if (scheduler_.IsDone(msg.start_index))
    return drop("duplicate_start",
                "start " + std::to_string(msg.start_index) + " from " + msg.worker_id);
  using C = dempref_lcm::candidate_t;
  if (msg.status == C::STATUS_REJECTED) {
    spdlog::warn("coordinator: {} refused start {}: {}", msg.worker_id, msg.start_index,
                 msg.message);
    if (auto back = scheduler_.TakeBackRejected(msg.start_index, msg.worker_id))
      CountGiveBacks({*back});
    return;
  }
  StartResult result;
  result.start_index = msg.start_index;
  result.evaluations = static_cast<int>(std::min<int64_t>(msg.evaluations, INT32_MAX));
  result.seconds = msg.seconds;
  result.message = msg.message;
  if (msg.status == C::STATUS_FAILED && msg.x_dim == 0) {
    // Starts are deterministic: a start that failed on a worker fails here too.
    result.status = StartStatus::kFailed;
    Record(std::move(result), msg.worker_id);
    return;
  }
  const QueryProblem& problem = *r.problem;
  if (const auto misfit = MisfitOf(msg, problem, r.lower, r.upper))
    return drop(misfit->first, misfit->second);
  using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  result.status = StartStatusOf(msg.status);
  result.value = std::numeric_limits<double>::quiet_NaN();  // set by the scorer
  result.x = Eigen::Map<const Eigen::VectorXd>(msg.x.data(), msg.x_dim);
  result.new_features = Eigen::Map<const RowMajor>(msg.features.data(), problem.NumNew(),
                                                   problem.domain->FeatureDim());
  scheduler_.NoteStartSeconds(msg.seconds);
  r.report.last_candidate_seconds = clock_() - r.t0;
  // Scored by Generate()'s loop (ScoreCandidates), not in this handler: scoring pumps the bus.
  r.scorer->Add({msg.start_index, msg.objective, msg.worker_id});
  Record(std::move(result), msg.worker_id);
}

void DistributedQueryGenerator::CountGiveBacks(const std::vector<StartScheduler::GivenBack>& back) {
  if (back.empty()) return;
  Request& r = *active_;
  for (const StartScheduler::GivenBack& b : back) {
    spdlog::info("coordinator: request {} start {} back in the pool ({}, was held by {})",
                 r.request_id, b.start, b.reason, b.holder.empty() ? std::string("?") : b.holder);
    ++r.report.starts_regranted;
    ++r.report.regrant_reasons[b.reason];
    ++stats_.starts_regranted;
    ++stats_.regrant_reasons[b.reason];
  }
}

// ---- Scoring ----

int DistributedQueryGenerator::ScoringCores() const {
  if (options_.scoring_cores > 0) return options_.scoring_cores;
  return static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
}

int DistributedQueryGenerator::IdleCoresHere() const {
  const int cores = ScoringCores();
  if (!options_.score_on_idle_cores || !active_) return cores;
  return std::max(0, cores - registry_.CountOnThisHost(scheduler_.Holders()));
}

void DistributedQueryGenerator::ScoreCandidates(bool wait_for_idle_core) {
  Request& r = *active_;
  while (!r.scorer->empty()) {
    const int idle = wait_for_idle_core ? IdleCoresHere() : ScoringCores();
    if (idle <= 0) return;
    const std::vector<CandidateScore> round = r.scorer->ScoreRound(idle, &r.results);
    for (const CandidateScore& score : round) CountScore(score);
    r.report.scored_seconds = clock_() - r.t0;
    stats_.largest_scoring_round =
        std::max(stats_.largest_scoring_round, static_cast<int64_t>(round.size()));
    // What came meanwhile: grants go out without waiting for the rest, and a core that a worker
    // has just freed joins the next round.
    bus_->HandleFor(0);
  }
}

void DistributedQueryGenerator::CountScore(const CandidateScore& s) {
  const UnscoredCandidate& c = s.candidate;
  if (s.objective_mismatch) {
    ++stats_.objective_mismatches;
    spdlog::warn(
        "coordinator: {} reported objective {:.12g} for start {}, its features score {:.12g}",
        c.worker, c.reported_objective, c.start, s.search_value);
  }
  stats_.candidates_simulated += s.simulated ? 1 : 0;
  stats_.rollouts_reused += s.rollout_reused ? 1 : 0;
  if (s.features_mismatch) {
    ++stats_.feature_mismatches;
    spdlog::warn("coordinator: {} reported features for start {} that its controls do not give",
                 c.worker, c.start);
  }
  if (!s.error.empty()) {
    ++stats_.candidates_dropped;
    Drop(bus::kCandidateChannel, "unscorable",
         fmt::format("start {} from {}: {}", c.start, c.worker, s.error));
  }
}

// ---- Starts done ----

void DistributedQueryGenerator::Record(StartResult result, const std::string& who) {
  Request& r = *active_;
  const int k = result.start_index;
  if (!scheduler_.MarkDone(k, clock_())) return;
  ++r.report.starts_by_worker[who];
  ++stats_.starts_by_worker[who];
  ++stats_.candidates_accepted;
  r.results[static_cast<std::size_t>(k)] = std::move(result);
}

void DistributedQueryGenerator::RunInProcess(const std::vector<int>& starts,
                                             const std::string& reason) {
  if (starts.empty()) return;
  const CpuAccount::Scope in_process(&cpu_, CpuActivity::kInProcess);
  Request& r = *active_;
  r.report.in_process_reason = reason;
  r.report.starts_in_process += static_cast<int>(starts.size());
  const QueryOptimizerOptions& options = r.options;
  // RunStart's deadline is on its own clock (SteadyNow), whatever clock_ is.
  const double deadline =
      std::isfinite(options.deadline_seconds) ? SteadyNow() + options.deadline_seconds : kInfinity;
  const int threads =
      options_.in_process_threads > 0 ? options_.in_process_threads : options.threads;
  std::vector<StartResult> results(starts.size());
  ParallelFor(threads, static_cast<int>(starts.size()), [&](int i, int) {
    const auto k = static_cast<std::size_t>(i);
    results[k] = RunStart(*r.problem, options, starts[k], deadline);
  });
  for (StartResult& result : results) {
    r.scorer->ScoreTrusted(&result);
    Record(std::move(result), "in-process");
  }
}

// ---- One query ----

void DistributedQueryGenerator::PublishSamples(const Eigen::MatrixXd& samples, int64_t version,
                                               int search_samples) {
  const CpuAccount::Scope sample_sets(&cpu_, CpuActivity::kSampleSets);
  Eigen::MatrixXd search = ThinSamples(samples, search_samples);
  if (version != sent_version_) {
    sent_samples_ = std::move(search);
    sender_.SetSamples(version, sent_samples_);
    sent_version_ = version;
    ++stats_.sample_sets_published;
  } else if (search.rows() != sent_samples_.rows() || search != sent_samples_) {
    // Same version again: it must be the same set, or workers would optimise another posterior.
    throw std::logic_error("distributed query generator: posterior version " +
                           std::to_string(version) +
                           " was sent with other samples (or another search_samples)");
  }
  sender_.PublishAll();
}

void DistributedQueryGenerator::PublishLiveSamples(const Eigen::MatrixXd& samples,
                                                   int posterior_version, int search_samples) {
  PublishSamples(samples, posterior_version, search_samples);
}

void DistributedQueryGenerator::BeginRequest(const QueryProblem& problem,
                                             const QueryOptimizerOptions& options,
                                             int posterior_version, double t0, bool speculative,
                                             Baseline baseline) {
  active_.emplace();
  Request& r = *active_;
  r.cpu_at_start = baseline.cpu;
  r.process_cpu_at_start = baseline.process_cpu;
  r.traffic_at_start = std::move(baseline.traffic);
  r.speculative = speculative;
  r.report.speculative = speculative;
  const Eigen::MatrixXd& set = speculative ? speculative_samples_ : sent_samples_;
  const int64_t wire_version =
      speculative ? speculative_sender_.posterior_version() : int64_t{posterior_version};
  const uint64_t checksum = speculative ? speculative_sender_.checksum() : sender_.checksum();
  r.request_id = next_request_id_++;
  r.posterior_version = posterior_version;
  r.problem = &problem;
  r.options = options;
  r.options.deadline_seconds = std::min(options.deadline_seconds, options_.deadline_seconds);
  scheduler_.Begin(options.num_starts, t0);
  r.results.resize(static_cast<std::size_t>(options.num_starts));
  r.scorer = std::make_unique<CandidateScorer>(problem, set, options_.objective_tolerance, &cpu_);
  problem.Bounds(&r.lower, &r.upper);
  r.deadline =
      std::isfinite(r.options.deadline_seconds) ? t0 + r.options.deadline_seconds : kInfinity;
  // Deadlines travel as wall-clock times.
  const int64_t deadline_utime =
      std::isfinite(r.deadline)
          ? bus::NowUtime() + static_cast<int64_t>(r.options.deadline_seconds * 1e6)
          : 0;
  // The set sent is already the search set: the workers search on all of it.
  QueryOptimizerOptions wire_options = r.options;
  wire_options.search_samples = 0;
  r.msg = MakeQueryRequest(problem, wire_options, session_id_, r.request_id, wire_version, checksum,
                           static_cast<int>(set.rows()), deadline_utime);
  r.msg.speculative = speculative ? 1 : 0;
  r.report.request_id = r.request_id;
  r.report.posterior_version = posterior_version;
  r.report.total_starts = options.num_starts;
  r.report.workers_at_start = registry_.NumAvailable(clock_());
  ++(speculative ? stats_.speculative_queries : stats_.queries);
}

QueryOptimizerSummary DistributedQueryGenerator::Generate(const QueryProblem& problem,
                                                          const QueryOptimizerOptions& options,
                                                          int posterior_version) {
  std::string why;
  if (!problem.IsValid(&why)) throw std::invalid_argument("query problem: " + why);
  if (!options.IsValid(&why)) throw std::invalid_argument("optimizer options: " + why);
  const Eigen::MatrixXd& samples = problem.objective->samples();
  if (samples_ != nullptr && samples_ != &samples) {
    throw std::logic_error(
        "distributed query generator: the problem's objective is not built on the set_samples() "
        "matrix");
  }
  if (posterior_version < 0)
    throw std::invalid_argument("distributed query generator: posterior_version < 0");
  const double t0 = clock_();
  Baseline baseline = TakeBaseline();
  {
    const CpuAccount::Scope other(&cpu_, CpuActivity::kOther);
    // Heartbeats that queued while the caller was busy (sampling) count before anything is
    // decided.
    bus_->HandleFor(0);
  }
  PublishSamples(samples, posterior_version, options.search_samples);
  return Serve(problem, options, posterior_version, t0, /*speculative=*/false, std::move(baseline));
}

QueryOptimizerSummary DistributedQueryGenerator::GenerateSpeculative(
    const QueryProblem& problem, const QueryOptimizerOptions& options, int posterior_version) {
  std::string why;
  if (!problem.IsValid(&why)) throw std::invalid_argument("query problem: " + why);
  if (!options.IsValid(&why)) throw std::invalid_argument("optimizer options: " + why);
  if (posterior_version < 0)
    throw std::invalid_argument("distributed query generator: posterior_version < 0");
  const double t0 = clock_();
  Baseline baseline = TakeBaseline();
  {
    const CpuAccount::Scope other(&cpu_, CpuActivity::kOther);
    bus_->HandleFor(0);
  }
  {
    const CpuAccount::Scope sample_sets(&cpu_, CpuActivity::kSampleSets);
    speculative_samples_ = ThinSamples(problem.objective->samples(), options.search_samples);
    speculative_sender_.SetSamples(next_speculative_set_++, speculative_samples_);
    ++stats_.speculative_sample_sets_published;
    speculative_sender_.PublishAll();
  }
  return Serve(problem, options, posterior_version, t0, /*speculative=*/true, std::move(baseline));
}

void DistributedQueryGenerator::AbandonRequest() {
  if (!active_) return;
  Request& r = *active_;
  scheduler_.Close();
  // Withdrawn (its deadline now): the workers stop its starts at once instead of running them
  // on the cores the live work needs (a lost withdrawal ends at the next request, as before).
  dempref_lcm::query_request_t withdrawn = r.msg;
  withdrawn.utime = bus::NowUtime();
  withdrawn.deadline_utime = withdrawn.utime;
  try {
    bus_->Publish(withdrawn);
  } catch (const std::exception& e) {
    spdlog::warn("coordinator: request {}: withdrawal not sent: {}", r.request_id, e.what());
  }
  r.report.cancelled = true;
  r.report.seconds = clock_() - r.t0;
  CloseFigures(r);
  ++stats_.requests_cancelled;
  spdlog::info("coordinator: request {} cancelled", r.request_id);
  reports_.push_back(r.report);
  active_.reset();
}

QueryOptimizerSummary DistributedQueryGenerator::Serve(const QueryProblem& problem,
                                                       const QueryOptimizerOptions& options,
                                                       int posterior_version, double t0,
                                                       bool speculative, Baseline baseline) {
  {
    const CpuAccount::Scope other(&cpu_, CpuActivity::kOther);
    BeginRequest(problem, options, posterior_version, t0, speculative, std::move(baseline));
  }
  active_->t0 = t0;

  if (!registry_.HeardAvailableWithin(options_.no_worker_seconds, t0)) {
    if (!said_in_process_) spdlog::warn(kNoWorkerLog);
    said_in_process_ = true;
    RunInProcess(scheduler_.NotDone(), "no worker");
    return Finish(t0);
  }
  if (said_in_process_) spdlog::info("coordinator: workers are back: optimising on them");
  said_in_process_ = false;
  WaitForCandidates();
  // What came in is scored now: nothing else is left to do.
  scheduler_.Close();
  {
    const CpuAccount::Scope scoring(&cpu_, CpuActivity::kScoring);
    ScoreCandidates(/*wait_for_idle_core=*/false);
  }
  RunOneStartIfNothingCame();
  return Finish(t0);
}

void DistributedQueryGenerator::WaitForCandidates() {
  Request& r = *active_;
  // Every step of this loop is "other" but for the handlers and scoring inside it.
  std::optional<CpuAccount::Scope> step(std::in_place, &cpu_, CpuActivity::kOther);
  bus_->Publish(r.msg);
  r.last_publish = clock_();
  r.report.request_seconds = r.last_publish - r.t0;
  spdlog::info("coordinator: request {} (posterior version {}, {} starts) to {} worker(s)",
               r.request_id, r.posterior_version, scheduler_.total_starts(),
               r.report.workers_at_start);
  while (!scheduler_.AllDone()) {
    step.reset();  // closed each step, so that the figures are whole whenever the loop ends
    step.emplace(&cpu_, CpuActivity::kOther);
    const double now = clock_();
    if (now >= r.deadline) {
      r.report.deadline_hit = true;
      return;
    }
    CountGiveBacks(scheduler_.Reap(
        now, [&](const std::string& id) { return !registry_.IsAvailable(id, now); }));
    if (registry_.NumAvailable(now) > 0) {
      r.no_worker_since = -1.0;
    } else if (r.no_worker_since < 0.0) {
      r.no_worker_since = now;
    } else if (now - r.no_worker_since > options_.no_worker_seconds) {
      spdlog::warn(kNoWorkerLog);
      said_in_process_ = true;
      RunInProcess(scheduler_.NotDone(), "no worker");
      return;
    }
    if (scheduler_.Stalled(now)) {
      spdlog::warn(
          "coordinator: request {}: no worker took a start for {:.1f} s: optimising the rest "
          "in-process",
          r.request_id, scheduler_.SecondsSinceProgress(now));
      const std::vector<int> rest(scheduler_.pool().begin(), scheduler_.pool().end());
      RunInProcess(rest, "stalled");
      continue;
    }
    if (now - r.last_publish >= options_.republish_seconds) {
      r.msg.utime = bus::NowUtime();
      bus_->Publish(r.msg);
      r.last_publish = now;
    }
    const double wait = std::min({r.deadline - now, options_.republish_seconds, 0.01});
    PumpOnce(static_cast<int>(std::ceil(std::max(0.0, wait) * 1000.0)));
    const CpuAccount::Scope scoring(&cpu_, CpuActivity::kScoring);
    ScoreCandidates(/*wait_for_idle_core=*/true);
  }
}

void DistributedQueryGenerator::RunOneStartIfNothingCame() {
  Request& r = *active_;
  const bool any = std::any_of(r.results.begin(), r.results.end(),
                               [](const StartResult& result) { return result.x.size() > 0; });
  if (any) return;
  // Every start failed (deterministically: they would fail here too) or none came back in time.
  const std::vector<int> rest = scheduler_.NotDone();
  if (rest.empty()) return;
  // One start, under a fresh deadline: a query now beats a better one later.
  spdlog::warn(
      "coordinator: request {}: no candidate by the deadline: optimising start {} in-process",
      r.request_id, rest.front());
  RunInProcess({rest.front()}, "nothing by the deadline");
}

QueryOptimizerSummary DistributedQueryGenerator::Finish(double t0) {
  Request& r = *active_;
  QueryOptimizerSummary summary;
  summary.starts_requested = scheduler_.total_starts();
  for (auto& result : r.results) {
    if (result.start_index < 0) continue;
    ++summary.starts_done;
    summary.evaluations += result.evaluations;
    r.report.start_seconds += result.seconds;
    summary.deadline_hit |= result.status == StartStatus::kDeadline;
    if (result.x.size() > 0 && (summary.best.x.size() == 0 || result.value > summary.best.value)) {
      summary.best = result;
    }
    summary.starts.push_back(result);
  }
  summary.deadline_hit |= summary.starts_done < summary.starts_requested || r.report.deadline_hit;
  summary.seconds = clock_() - t0;
  r.report.starts_done = summary.starts_done;
  r.report.best_start = summary.best.start_index;
  r.report.best_value = summary.best.x.size() > 0 ? summary.best.value : 0.0;
  r.report.seconds = summary.seconds;
  r.report.deadline_hit = summary.deadline_hit;
  if (r.report.starts_in_process == summary.starts_requested && !r.speculative)
    ++stats_.queries_all_in_process;
  CloseFigures(r);
  spdlog::info(
      "coordinator: request {} done in {:.3f} s: {} of {} starts ({} in-process), best start {} "
      "objective {:.6g}{}",
      r.request_id, summary.seconds, summary.starts_done, summary.starts_requested,
      r.report.starts_in_process, summary.best.start_index, r.report.best_value,
      summary.deadline_hit ? " (deadline)" : "");
  reports_.push_back(r.report);
  active_.reset();
  return summary;
}

nlohmann::json DistributedQueryGenerator::StatsJson() const {
  // Live requests in per_query (as without speculation), speculative ones apart.
  nlohmann::json queries = nlohmann::json::array();
  nlohmann::json speculative = nlohmann::json::array();
  for (const QueryReport& q : reports_) {
    (q.speculative ? speculative : queries)
        .push_back({{"request_id", q.request_id},
                    {"posterior_version", q.posterior_version},
                    {"total_starts", q.total_starts},
                    {"starts_done", q.starts_done},
                    {"starts_in_process", q.starts_in_process},
                    {"in_process_reason", q.in_process_reason},
                    {"starts_by_worker", q.starts_by_worker},
                    {"starts_granted", q.starts_granted},
                    {"starts_regranted", q.starts_regranted},
                    {"regrant_reasons", q.regrant_reasons},
                    {"workers_at_start", q.workers_at_start},
                    {"best_start", q.best_start},
                    {"best_value", q.best_value},
                    {"seconds", q.seconds},
                    {"start_seconds", q.start_seconds},
                    {"request_seconds", q.request_seconds},
                    {"first_grant_seconds", q.first_grant_seconds},
                    {"last_candidate_seconds", q.last_candidate_seconds},
                    {"scored_seconds", q.scored_seconds},
                    {"deadline_hit", q.deadline_hit},
                    {"speculative", q.speculative},
                    {"cancelled", q.cancelled},
                    {"cpu_seconds", q.cpu.Json()},
                    {"process_cpu_seconds", q.process_cpu_seconds},
                    {"traffic", TrafficJson(q.traffic)}});
  }
  nlohmann::json workers = nlohmann::json::object();
  const double now = clock_();
  for (const auto& [id, w] : registry_.workers()) {
    workers[id] = {{"host", w.last.host},
                   {"pid", w.last.pid},
                   {"threads", w.last.threads},
                   {"session_id", w.last.session_id},
                   {"starts_done_total", w.last.starts_done_total},
                   {"seconds_since_heard", now - w.last_heard},
                   {"status", w.last.status}};
  }
  const auto sender = sender_.stats();
  return {{"queries", stats_.queries},
          {"queries_all_in_process", stats_.queries_all_in_process},
          {"sample_sets_published", stats_.sample_sets_published},
          {"speculative_sample_sets_published", stats_.speculative_sample_sets_published},
          {"speculative_queries", stats_.speculative_queries},
          {"requests_cancelled", stats_.requests_cancelled},
          {"chunks_published", sender.chunks_published},
          {"resend_requests", sender.resend_requests},
          {"chunks_resent", sender.chunks_resent},
          {"starts_granted", stats_.starts_granted},
          {"starts_regranted", stats_.starts_regranted},
          {"regrant_reasons", stats_.regrant_reasons},
          {"candidates_accepted", stats_.candidates_accepted},
          {"candidates_dropped", stats_.candidates_dropped},
          {"objective_mismatches", stats_.objective_mismatches},
          {"feature_mismatches", stats_.feature_mismatches},
          {"candidates_simulated", stats_.candidates_simulated},
          {"rollouts_reused", stats_.rollouts_reused},
          {"largest_scoring_round", stats_.largest_scoring_round},
          {"workers_seen", stats_.workers_seen},
          {"starts_by_worker", stats_.starts_by_worker},
          {"drops", stats_.drops},
          {"cpu_seconds", cpu_.Snapshot().Json()},
          {"process_cpu_seconds", ProcessCpuSeconds() - process_cpu_at_construction_},
          {"per_query", queries},
          {"speculative_per_query", speculative},
          {"workers", workers}};
}

}  // namespace dempref

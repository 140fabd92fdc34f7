#include "coordinator/distributed_query_generator.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <atomic>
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

// Relative difference, with an absolute floor of 1 (objectives are O(1)).
double RelativeDifference(double a, double b) {
  return std::abs(a - b) / std::max(1.0, std::abs(b));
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
  if (scoring_cores < 0 || scoring_cores > 1024)
    return fail("scoring_cores must be in [0, 1024] (0 = all)");
  if (in_process_threads < 0 || in_process_threads > 1024)
    return fail("in_process_threads must be in [0, 1024]");
  if (max_workers_tracked < 1) return fail("max_workers_tracked must be >= 1");
  return true;
}

DistributedQueryGenerator::DistributedQueryGenerator(bus::Bus* bus, int64_t session_id,
                                                     DistributedQueryGeneratorOptions options)
    : bus_(bus),
      session_id_(session_id),
      options_(std::move(options)),
      host_(LocalHostName()),
      sender_(bus, session_id) {
  std::string why;
  if (!options_.IsValid(&why)) throw std::invalid_argument("distributed query generator: " + why);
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

void DistributedQueryGenerator::Drop(const char* channel, const std::string& reason,
                                     const std::string& detail) {
  ++stats_.drops[reason];
  bus_->CountDrop(channel, reason, detail);
}

bool DistributedQueryGenerator::IsAvailable(const WorkerInfo& w, double now) const {
  return now - w.last_heard <= options_.heartbeat_timeout_seconds &&
         (w.last.session_id == 0 || w.last.session_id == session_id_);
}

int DistributedQueryGenerator::AvailableWorkers() const {
  const double now = SteadyNow();
  int n = 0;
  for (const auto& [id, w] : workers_) n += IsAvailable(w, now) ? 1 : 0;
  return n;
}

void DistributedQueryGenerator::PumpOnce(int timeout_ms) {
  if (poll_hook_) poll_hook_();
  bus_->HandleOnce(std::max(0, timeout_ms));
  bus_->HandleFor(0);
}

void DistributedQueryGenerator::Pump(double seconds) {
  const double end = SteadyNow() + seconds;
  do {
    PumpOnce(static_cast<int>(std::clamp((end - SteadyNow()) * 1000.0, 0.0, 50.0)));
  } while (SteadyNow() < end);
}

int DistributedQueryGenerator::WaitForWorkers(int min_workers, double timeout_seconds) {
  const double end = SteadyNow() + timeout_seconds;
  PumpOnce(0);
  while (AvailableWorkers() < min_workers && SteadyNow() < end) PumpOnce(50);
  return AvailableWorkers();
}

void DistributedQueryGenerator::OnHeartbeat(const dempref_lcm::worker_heartbeat_t& msg) {
  const double now = SteadyNow();
  auto it = workers_.find(msg.worker_id);
  if (it == workers_.end()) {
    if (workers_.size() >= options_.max_workers_tracked) {
      // Forget the stalest entry: a flood of made-up ids cannot grow the registry without bound.
      auto stalest = std::min_element(
          workers_.begin(), workers_.end(),
          [](const auto& a, const auto& b) { return a.second.last_heard < b.second.last_heard; });
      if (active_) {
        for (auto& [start, grant] : active_->outstanding) {
          if (grant.worker == stalest->first) grant.worker.clear();
        }
      }
      workers_.erase(stalest);
    }
    it = workers_.emplace(msg.worker_id, WorkerInfo{}).first;
    it->second.first_heard = now;
    ++stats_.workers_seen;
    // Workers of other sessions are only of interest when debugging.
    const auto level = msg.session_id == 0 || msg.session_id == session_id_ ? spdlog::level::info
                                                                            : spdlog::level::debug;
    spdlog::log(level, "coordinator: worker {} joined (host {}, pid {}, {} thread(s), session {})",
                msg.worker_id, msg.host, msg.pid, msg.threads,
                msg.session_id == 0 ? std::string("none") : bus::Hex(msg.session_id));
  }
  WorkerInfo& w = it->second;
  w.last = msg;
  w.last_heard = now;
  if (msg.session_id == 0 || msg.session_id == session_id_) last_available_heard_ = now;
  if (!active_) return;
  // Grants the worker's own state says it does not hold (grant or candidate lost on the way).
  const bool idle_for_us = msg.session_id != session_id_ || msg.request_id != active_->request_id ||
                           msg.starts_in_progress == 0;
  if (!idle_for_us) return;
  std::vector<int> back;
  for (const auto& [start, grant] : active_->outstanding) {
    if (grant.worker == msg.worker_id && now - grant.when > options_.not_held_seconds)
      back.push_back(start);
  }
  for (int start : back) GiveBack(start, "not_held");
}

void DistributedQueryGenerator::GiveBack(int start, const std::string& reason) {
  Request& r = *active_;
  const auto it = r.outstanding.find(start);
  if (it == r.outstanding.end() || r.done[static_cast<std::size_t>(start)]) return;
  spdlog::info("coordinator: request {} start {} back in the pool ({}, was held by {})",
               r.request_id, start, reason,
               it->second.worker.empty() ? std::string("?") : it->second.worker);
  r.outstanding.erase(it);
  r.pool.push_front(start);
  ++r.report.starts_regranted;
  ++r.report.regrant_reasons[reason];
  ++stats_.starts_regranted;
  ++stats_.regrant_reasons[reason];
}

double DistributedQueryGenerator::GrantTimeout() const {
  if (options_.grant_timeout_seconds > 0.0) return options_.grant_timeout_seconds;
  return std::max(5.0, 4.0 * longest_start_seconds_);
}

void DistributedQueryGenerator::Reap(double now) {
  Request& r = *active_;
  std::vector<std::pair<int, const char*>> back;
  for (const auto& [start, grant] : r.outstanding) {
    const auto w = workers_.find(grant.worker);
    if (w == workers_.end() || now - w->second.last_heard > options_.heartbeat_timeout_seconds ||
        (w->second.last.session_id != 0 && w->second.last.session_id != session_id_)) {
      back.emplace_back(start, "worker_lost");
    } else if (now - grant.when > GrantTimeout()) {
      back.emplace_back(start, "overdue");
    }
  }
  for (const auto& [start, reason] : back) GiveBack(start, reason);
}

void DistributedQueryGenerator::OnWorkRequest(const dempref_lcm::work_request_t& msg) {
  if (msg.session_id != session_id_) {
    Drop(bus::kWorkRequestChannel, "other_session",
         "work request of session " + bus::Hex(msg.session_id));
    return;
  }
  const double now = SteadyNow();
  const auto it = workers_.find(msg.worker_id);
  if (it == workers_.end() || !IsAvailable(it->second, now)) {
    Drop(bus::kWorkRequestChannel, "unknown_worker",
         "work request from " + msg.worker_id + " (no recent heartbeat)");
    return;
  }
  if (!active_ || msg.request_id != active_->request_id) {
    Drop(bus::kWorkRequestChannel, "stale_request",
         "work request for request " + std::to_string(msg.request_id));
    return;
  }
  WorkerInfo& w = it->second;
  Request& r = *active_;
  if (msg.request_seq == w.last_seq && w.last_grant && w.last_grant->request_id == r.request_id) {
    // The worker did not get our grant: send the same one again.
    dempref_lcm::work_grant_t again = *w.last_grant;
    again.utime = bus::NowUtime();
    bus_->Publish(again);
    return;
  }
  if (msg.request_seq <= w.last_seq) {
    Drop(bus::kWorkRequestChannel, "stale_seq",
         "request_seq " + std::to_string(msg.request_seq) + " from " + msg.worker_id + " after " +
             std::to_string(w.last_seq));
    return;
  }
  dempref_lcm::work_grant_t grant{};
  grant.utime = bus::NowUtime();
  grant.session_id = session_id_;
  grant.request_id = r.request_id;
  grant.worker_id = msg.worker_id;
  grant.request_seq = msg.request_seq;
  // Past max_workers, a worker not yet granted anything in this query gets nothing (and is told
  // none are left for it, so it does not ask again at once).
  bool shut_out = r.closed;  // a start granted now would only delay the worker's next query
  if (!shut_out && max_workers_ > 0 && r.grantees.count(msg.worker_id) == 0) {
    int holding = 0;
    for (const std::string& id : r.grantees) {
      const auto g = workers_.find(id);
      holding += g != workers_.end() && IsAvailable(g->second, now) ? 1 : 0;
    }
    shut_out = holding >= max_workers_;
  }
  const int n = shut_out ? 0 : std::min<int>(msg.max_starts, static_cast<int>(r.pool.size()));
  if (n > 0) r.grantees.insert(msg.worker_id);
  for (int i = 0; i < n; ++i) {
    const int start = r.pool.front();
    r.pool.pop_front();
    grant.start_indices.push_back(start);
    r.outstanding[start] = Grant{msg.worker_id, now};
    r.ever_granted[static_cast<std::size_t>(start)] = 1;
  }
  grant.num_starts = static_cast<int32_t>(grant.start_indices.size());
  grant.starts_remaining = shut_out ? 0 : static_cast<int32_t>(r.pool.size());
  w.last_seq = msg.request_seq;
  w.last_grant = grant;
  bus_->Publish(grant);
  if (n > 0) {
    r.last_progress = now;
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
  if (!active_ || msg.request_id != active_->request_id) {
    return drop("stale_request", "candidate for request " + std::to_string(msg.request_id) +
                                     " from " + msg.worker_id);
  }
  Request& r = *active_;
  if (msg.posterior_version != r.posterior_version) {
    return drop("stale_version", "candidate on posterior version " +
                                     std::to_string(msg.posterior_version) +
                                     ", the request is on " + std::to_string(r.posterior_version));
  }
  if (msg.start_index >= r.total_starts) {
    return drop("bad_start", "start " + std::to_string(msg.start_index) + " of " +
                                 std::to_string(r.total_starts));
  }
  const auto k = static_cast<std::size_t>(msg.start_index);
  if (!r.ever_granted[k])
    return drop("not_granted", "start " + std::to_string(msg.start_index) + " was never granted");
  if (r.done[k])
    return drop("duplicate_start",
                "start " + std::to_string(msg.start_index) + " from " + msg.worker_id);
  using C = dempref_lcm::candidate_t;
  if (msg.status == C::STATUS_REJECTED) {
    spdlog::warn("coordinator: {} refused start {}: {}", msg.worker_id, msg.start_index,
                 msg.message);
    const auto it = r.outstanding.find(msg.start_index);
    if (it != r.outstanding.end() && it->second.worker == msg.worker_id)
      GiveBack(msg.start_index, "rejected");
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
  const int f = problem.domain->FeatureDim();
  if (msg.x_dim != problem.NumVariables() || msg.num_new_options != problem.NumNew() ||
      msg.feature_dim != f) {
    return drop(
        "bad_shape",
        fmt::format("candidate with x_dim {}, {} new options of {} features; the problem has "
                    "{}, {} of {}",
                    msg.x_dim, msg.num_new_options, msg.feature_dim, problem.NumVariables(),
                    problem.NumNew(), f));
  }
  const Eigen::Map<const Eigen::VectorXd> x(msg.x.data(), msg.x_dim);
  const double slack = 1e-9;
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    const double span = std::max(1.0, r.upper[i] - r.lower[i]);
    if (x[i] < r.lower[i] - slack * span || x[i] > r.upper[i] + slack * span) {
      return drop("out_of_bounds",
                  fmt::format("x[{}] = {} outside [{}, {}]", i, x[i], r.lower[i], r.upper[i]));
    }
  }
  using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  result.status = StartStatusOf(msg.status);
  result.value = std::numeric_limits<double>::quiet_NaN();  // scored by ScoreCandidate()
  result.x = x;
  result.new_features = Eigen::Map<const RowMajor>(msg.features.data(), problem.NumNew(), f);
  longest_start_seconds_ = std::max(longest_start_seconds_, msg.seconds);
  // Scored by Generate()'s loop (ScoreCandidates), not in this handler: scoring pumps the bus.
  r.unscored.push_back({msg.start_index, msg.objective, msg.worker_id});
  Record(std::move(result), msg.worker_id);
}

int DistributedQueryGenerator::ScoringCores() const {
  if (options_.scoring_cores > 0) return options_.scoring_cores;
  return static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
}

int DistributedQueryGenerator::IdleCoresHere() const {
  const int cores = ScoringCores();
  if (!options_.score_on_idle_cores || !active_) return cores;
  int busy = 0;
  for (const auto& [start, grant] : active_->outstanding) {
    const auto w = workers_.find(grant.worker);
    if (w != workers_.end() && w->second.last.host == host_) ++busy;
  }
  return std::max(0, cores - busy);
}

DistributedQueryGenerator::Scorer DistributedQueryGenerator::MakeScorer() const {
  const Request& r = *active_;
  Scorer scorer;
  scorer.full = std::make_unique<QueryEvaluator>(*r.problem);
  if (!r.search_is_full) scorer.search = std::make_unique<QueryEvaluator>(r.search_problem);
  return scorer;
}

void DistributedQueryGenerator::ScoreCandidates(bool wait_for_idle_core) {
  Request& r = *active_;
  while (!r.unscored.empty()) {
    const int idle = wait_for_idle_core ? IdleCoresHere() : ScoringCores();
    if (idle <= 0) return;
    // Highest reported objective first: once the best is simulated, the others' full-set scores
    // fall below it and need no rollout (a worker's word only sets this order).
    std::stable_sort(r.unscored.begin(), r.unscored.end(), [](const Unscored& a, const Unscored& b) {
      return a.reported_objective > b.reported_objective;
    });
    const auto n = std::min<std::size_t>(static_cast<std::size_t>(idle), r.unscored.size());
    const std::vector<Unscored> round(r.unscored.begin(), r.unscored.begin() + n);
    r.unscored.erase(r.unscored.begin(), r.unscored.begin() + n);
    while (r.scorers.size() < n) r.scorers.push_back(MakeScorer());
    std::vector<ScoreOutcome> outcomes(n);
    ParallelFor(static_cast<int>(n), static_cast<int>(n), [&](int i, int lane) {
      outcomes[static_cast<std::size_t>(i)] =
          ScoreOne(round[static_cast<std::size_t>(i)], r.scorers[static_cast<std::size_t>(lane)]);
    });
    for (std::size_t i = 0; i < n; ++i) ApplyScore(round[i], outcomes[i]);
    stats_.largest_scoring_round =
        std::max(stats_.largest_scoring_round, static_cast<int64_t>(n));
    // What came meanwhile: grants go out without waiting for the rest, and a core that a worker
    // has just freed joins the next round.
    bus_->HandleFor(0);
  }
}

DistributedQueryGenerator::ScoreOutcome DistributedQueryGenerator::ScoreOne(const Unscored& c,
                                                                           Scorer& scorer) {
  Request& r = *active_;
  StartResult& result = r.results[static_cast<std::size_t>(c.start)];
  // Every candidate is scored here on the full sample set (the workers only hold the search
  // set): its features as reported, then, when that score could beat the best checked so far, its
  // x is simulated here too, so the query never rests on a worker's word (an honest worker's
  // features are the coordinator's bit for bit; a worker that under-reports only loses its start).
  ScoreOutcome out;
  Eigen::MatrixXd& features = result.new_features;
  try {
    out.value = scorer.full->Score(features);
    // The worker's objective is its score on the search set.
    out.search_value = scorer.search ? scorer.search->Score(features) : out.value;
    bool could_win;
    {
      std::lock_guard<std::mutex> lock(r.best_mutex);
      could_win = !(out.value < r.best_simulated);
    }
    if (could_win) {
      out.simulated = true;
      const Eigen::MatrixXd simulated = scorer.full->NewFeatures(result.x);
      if (simulated != features) {
        const double scale = std::max(1.0, simulated.cwiseAbs().maxCoeff());
        out.features_mismatch =
            (simulated - features).cwiseAbs().maxCoeff() > options_.objective_tolerance * scale;
        features = simulated;
        out.value = scorer.full->Score(features);
      }
      if (std::isfinite(out.value)) {
        std::lock_guard<std::mutex> lock(r.best_mutex);
        r.best_simulated = std::max(r.best_simulated, out.value);
      }
    }
    if (!std::isfinite(out.value)) throw std::runtime_error("the full-set score is not finite");
  } catch (const std::exception& e) {
    out.error = e.what();
  }
  return out;
}

void DistributedQueryGenerator::ApplyScore(const Unscored& c, const ScoreOutcome& out) {
  Request& r = *active_;
  StartResult& result = r.results[static_cast<std::size_t>(c.start)];
  // A different objective from the worker's means another objective or build (counted; it does
  // not change what the candidate is worth).
  if (out.error.empty() &&
      RelativeDifference(c.reported_objective, out.search_value) > options_.objective_tolerance) {
    ++stats_.objective_mismatches;
    spdlog::warn(
        "coordinator: {} reported objective {:.12g} for start {}, its features score {:.12g}",
        c.worker, c.reported_objective, c.start, out.search_value);
  }
  stats_.candidates_simulated += out.simulated ? 1 : 0;
  if (out.features_mismatch) {
    ++stats_.feature_mismatches;
    spdlog::warn("coordinator: {} reported features for start {} that its controls do not give",
                 c.worker, c.start);
  }
  if (out.error.empty()) {
    result.value = out.value;
    return;
  }
  // Starts are deterministic: another run of this one would not score either.
  ++stats_.candidates_dropped;
  Drop(bus::kCandidateChannel, "unscorable",
       fmt::format("start {} from {}: {}", c.start, c.worker, out.error));
  result.status = StartStatus::kFailed;
  result.message = "unscorable: " + out.error;
  result.x.resize(0);
  result.new_features.resize(0, 0);
  result.value = -std::numeric_limits<double>::infinity();
}

void DistributedQueryGenerator::Record(StartResult result, const std::string& who) {
  Request& r = *active_;
  const auto k = static_cast<std::size_t>(result.start_index);
  if (r.done[k]) return;
  r.done[k] = 1;
  ++r.done_count;
  r.outstanding.erase(result.start_index);
  r.pool.erase(std::remove(r.pool.begin(), r.pool.end(), result.start_index), r.pool.end());
  r.last_progress = SteadyNow();
  ++r.report.starts_by_worker[who];
  ++stats_.starts_by_worker[who];
  ++stats_.candidates_accepted;
  r.results[k] = std::move(result);
}

void DistributedQueryGenerator::PublishSamples(const Eigen::MatrixXd& samples, int64_t version,
                                               int search_samples) {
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

void DistributedQueryGenerator::RunInProcess(const std::vector<int>& starts,
                                             const std::string& reason) {
  if (starts.empty()) return;
  Request& r = *active_;
  r.report.in_process_reason = reason;
  r.report.starts_in_process += static_cast<int>(starts.size());
  QueryOptimizerOptions options = r.options;
  const double deadline =
      std::isfinite(options.deadline_seconds) ? SteadyNow() + options.deadline_seconds : kInfinity;
  const int threads = options_.in_process_threads > 0 ? options_.in_process_threads : options.threads;
  std::vector<StartResult> results(starts.size());
  ParallelFor(threads, static_cast<int>(starts.size()), [&](int i, int) {
    results[static_cast<std::size_t>(i)] = RunStart(*r.problem, options, starts[static_cast<std::size_t>(i)], deadline);
  });
  const int num_new = r.problem->NumNew();
  for (StartResult& result : results) {
    if (result.x.size() > 0) {
      // One objective for every candidate: the score the workers' candidates get. These features
      // were simulated here, so they are trusted.
      QueryEvaluator& evaluator = *r.scorers.front().full;
      result.value = evaluator.Score(result.new_features);
      result.new_features = evaluator.options().bottomRows(num_new);
      if (std::isfinite(result.value)) r.best_simulated = std::max(r.best_simulated, result.value);
    }
    Record(std::move(result), "in-process");
  }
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
  const double t0 = SteadyNow();
  // Heartbeats that queued while the caller was busy (sampling) count before anything is decided.
  bus_->HandleFor(0);
  PublishSamples(samples, posterior_version, options.search_samples);

  active_.emplace();
  Request& r = *active_;
  r.request_id = next_request_id_++;
  r.posterior_version = posterior_version;
  r.problem = &problem;
  r.options = options;
  r.options.deadline_seconds = std::min(options.deadline_seconds, options_.deadline_seconds);
  r.total_starts = options.num_starts;
  for (int k = 0; k < r.total_starts; ++k) r.pool.push_back(k);
  r.ever_granted.assign(static_cast<std::size_t>(r.total_starts), 0);
  r.done.assign(static_cast<std::size_t>(r.total_starts), 0);
  r.results.resize(static_cast<std::size_t>(r.total_starts));
  // The workers search on the set sent (the thinned one) and report their objective on it.
  r.search_is_full = sent_samples_.rows() == samples.rows();
  if (!r.search_is_full) {
    const QueryObjective& full = *problem.objective;
    r.search_objective = std::make_unique<QueryObjective>(full.kind(), full.model(), full.beta(),
                                                          full.num_options(), &sent_samples_);
    r.search_problem = problem;
    r.search_problem.objective = r.search_objective.get();
  }
  r.scorers.push_back(MakeScorer());
  problem.Bounds(&r.lower, &r.upper);
  r.deadline =
      std::isfinite(r.options.deadline_seconds) ? t0 + r.options.deadline_seconds : kInfinity;
  const int64_t deadline_utime =
      std::isfinite(r.deadline)
          ? bus::NowUtime() + static_cast<int64_t>(r.options.deadline_seconds * 1e6)
          : 0;
  // The set sent is already the search set: the workers search on all of it.
  QueryOptimizerOptions wire_options = r.options;
  wire_options.search_samples = 0;
  r.msg = MakeQueryRequest(problem, wire_options, session_id_, r.request_id, posterior_version,
                           sender_.checksum(), static_cast<int>(sent_samples_.rows()),
                           deadline_utime);
  r.report.request_id = r.request_id;
  r.report.posterior_version = posterior_version;
  r.report.total_starts = r.total_starts;
  r.report.workers_at_start = AvailableWorkers();
  r.last_progress = t0;
  ++stats_.queries;

  const bool worker_heard =
      last_available_heard_ >= 0.0 && t0 - last_available_heard_ <= options_.no_worker_seconds;
  if (!worker_heard) {
    if (!said_in_process_) spdlog::warn("coordinator: no worker: optimising in-process");
    said_in_process_ = true;
    std::vector<int> all(r.pool.begin(), r.pool.end());
    RunInProcess(all, "no worker");
    return Finish(t0);
  }
  if (said_in_process_) spdlog::info("coordinator: workers are back: optimising on them");
  said_in_process_ = false;

  bus_->Publish(r.msg);
  r.last_publish = SteadyNow();
  spdlog::info("coordinator: request {} (posterior version {}, {} starts) to {} worker(s)",
               r.request_id, posterior_version, r.total_starts, r.report.workers_at_start);
  while (r.done_count < r.total_starts) {
    const double now = SteadyNow();
    if (now >= r.deadline) {
      r.report.deadline_hit = true;
      break;
    }
    Reap(now);
    if (AvailableWorkers() == 0) {
      if (r.no_worker_since < 0.0) r.no_worker_since = now;
      if (now - r.no_worker_since > options_.no_worker_seconds) {
        spdlog::warn("coordinator: no worker: optimising in-process");
        said_in_process_ = true;
        std::vector<int> rest;
        for (int k = 0; k < r.total_starts; ++k) {
          if (!r.done[static_cast<std::size_t>(k)]) rest.push_back(k);
        }
        RunInProcess(rest, "no worker");
        break;
      }
    } else {
      r.no_worker_since = -1.0;
    }
    if (!r.pool.empty() && r.outstanding.empty() &&
        now - r.last_progress > options_.stall_seconds) {
      spdlog::warn(
          "coordinator: request {}: no worker took a start for {:.1f} s: optimising the rest "
          "in-process",
          r.request_id, now - r.last_progress);
      std::vector<int> rest(r.pool.begin(), r.pool.end());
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
    ScoreCandidates(/*wait_for_idle_core=*/true);
  }
  // What came in is scored now: nothing else is left to do.
  r.closed = true;
  ScoreCandidates(/*wait_for_idle_core=*/false);
  bool any = false;
  for (const auto& result : r.results) any = any || result.x.size() > 0;
  if (!any) {
    // Every start failed (deterministically: they would fail here too) or none came back in time.
    std::vector<int> rest;
    for (int k = 0; k < r.total_starts; ++k) {
      if (!r.done[static_cast<std::size_t>(k)]) rest.push_back(k);
    }
    if (!rest.empty()) {
      // One start, under a fresh deadline: a query now beats a better one later.
      rest.resize(1);
      spdlog::warn(
          "coordinator: request {}: no candidate by the deadline: optimising start {} in-process",
          r.request_id, rest.front());
      RunInProcess(rest, "nothing by the deadline");
    }
  }
  return Finish(t0);
}

QueryOptimizerSummary DistributedQueryGenerator::Finish(double t0) {
  Request& r = *active_;
  QueryOptimizerSummary summary;
  summary.starts_requested = r.total_starts;
  for (auto& result : r.results) {
    if (result.start_index < 0) continue;
    ++summary.starts_done;
    summary.evaluations += result.evaluations;
    summary.deadline_hit |= result.status == StartStatus::kDeadline;
    if (result.x.size() > 0 && (summary.best.x.size() == 0 || result.value > summary.best.value)) {
      summary.best = result;
    }
    summary.starts.push_back(result);
  }
  summary.deadline_hit |= summary.starts_done < summary.starts_requested || r.report.deadline_hit;
  summary.seconds = SteadyNow() - t0;
  r.report.starts_done = summary.starts_done;
  r.report.best_start = summary.best.start_index;
  r.report.best_value = summary.best.x.size() > 0 ? summary.best.value : 0.0;
  r.report.seconds = summary.seconds;
  r.report.deadline_hit = summary.deadline_hit;
  if (r.report.starts_in_process == r.total_starts) ++stats_.queries_all_in_process;
  spdlog::info(
      "coordinator: request {} done in {:.3f} s: {} of {} starts ({} in-process), best start {} "
      "objective {:.6g}{}",
      r.request_id, summary.seconds, summary.starts_done, r.total_starts,
      r.report.starts_in_process, summary.best.start_index, r.report.best_value,
      summary.deadline_hit ? " (deadline)" : "");
  reports_.push_back(r.report);
  active_.reset();
  return summary;
}

nlohmann::json DistributedQueryGenerator::StatsJson() const {
  nlohmann::json queries = nlohmann::json::array();
  for (const QueryReport& q : reports_) {
    queries.push_back({{"request_id", q.request_id},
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
                       {"deadline_hit", q.deadline_hit}});
  }
  nlohmann::json workers = nlohmann::json::object();
  const double now = SteadyNow();
  for (const auto& [id, w] : workers_) {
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
          {"largest_scoring_round", stats_.largest_scoring_round},
          {"workers_seen", stats_.workers_seen},
          {"starts_by_worker", stats_.starts_by_worker},
          {"drops", stats_.drops},
          {"per_query", queries},
          {"workers", workers}};
}

}  // namespace dempref

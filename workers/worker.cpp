#include "workers/worker.hpp"

#include <fmt/format.h>
#include <poll.h>
#include <spdlog/spdlog.h>
#include <sys/eventfd.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "bus/ids.hpp"
#include "service/service_common.hpp"

namespace dempref {
namespace {

constexpr double kInfinity = std::numeric_limits<double>::infinity();

}  // namespace

double SteadyDeadlineOf(const dempref_lcm::query_request_t& msg, double steady_now) {
  if (msg.deadline_utime <= 0) return kInfinity;
  // Both stamps are the coordinator's: this machine's wall clock does not enter (the time on the
  // way, a millisecond on a LAN, is given to the worker).
  return steady_now + static_cast<double>(msg.deadline_utime - msg.utime) * 1e-6;
}

bool WorkerOptions::IsValid(std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (threads < 0 || threads > bus::kMaxThreads) {
    return fail(fmt::format("threads must be in [0, {}] (0 = one per core)", bus::kMaxThreads));
  }
  if (!(heartbeat_seconds > 0.0)) return fail("heartbeat_seconds must be > 0");
  if (!(session_timeout_seconds > 0.0)) return fail("session_timeout_seconds must be > 0");
  if (!(work_retry_seconds > 0.0) || !(idle_poll_seconds > 0.0) || !(resend_seconds > 0.0)) {
    return fail("work_retry_seconds, idle_poll_seconds and resend_seconds must be > 0");
  }
  if (!(chunk_loss >= 0.0 && chunk_loss < 1.0)) return fail("chunk_loss must be in [0, 1)");
  if (!(start_delay_seconds >= 0.0 && start_delay_seconds <= 3600.0)) {
    return fail("start_delay_seconds must be in [0, 3600]");
  }
  if (!(slowdown >= 1.0 && slowdown <= 1000.0)) return fail("slowdown must be in [1, 1000]");
  if (!(std::abs(clock_offset_seconds) <= 1e6)) {
    return fail("clock_offset_seconds must be in [-1e6, 1e6]");
  }
  std::string problem;
  if (!worker_id.empty() &&
      !bus::IsValidText(worker_id, 1, bus::kMaxIdLength, bus::TextRule::kId, &problem)) {
    return fail("worker_id: " + problem);
  }
  return true;
}

Worker::Worker(bus::Bus* bus, WorkerOptions options, Executor* executor)
    : bus_(bus),
      options_(std::move(options)),
      id_(options_.worker_id.empty() ? bus::MakeProcessId() : options_.worker_id),
      follower_("worker " + id_, options_.session_timeout_seconds,
                {[this](int64_t session_id) { AdoptSession(session_id); },
                 [this](int64_t, const std::string&) { CancelActive("session ended"); },
                 [this](std::string_view channel, const std::string& detail) {
                   bus_->CountDrop(channel, "other_session", detail);
                 }}),
      receiver_(nullptr),
      speculative_receiver_(
          nullptr, {bus::kSpeculativeSampleChunkChannel, bus::kSpeculativeSampleResendChannel}),
      loss_rng_(options_.seed),
      executor_(executor != nullptr ? *executor : Executor::Shared()) {
  std::string why;
  if (!bus_) throw std::invalid_argument("worker: needs a bus");
  if (!options_.IsValid(&why)) throw std::invalid_argument("worker options: " + why);
  host_ = options_.host.empty() ? LocalHostName() : options_.host;
  num_threads_ = options_.threads > 0
                     ? options_.threads
                     : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  // The threads are there before the first grant, and a refusal throws here, before anything
  // (the eventfd, the subscriptions) would need undoing.
  executor_.Reserve(num_threads_);
  event_fd_ = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (event_fd_ < 0) throw std::runtime_error("worker: eventfd failed");
  subscriptions_.push_back(bus_->Subscribe<dempref_lcm::query_request_t>(
      [this](const dempref_lcm::query_request_t& m) { OnQueryRequest(m); }));
  subscriptions_.push_back(bus_->Subscribe<dempref_lcm::work_grant_t>(
      [this](const dempref_lcm::work_grant_t& m) { OnGrant(m); }));
  subscriptions_.push_back(bus_->Subscribe<dempref_lcm::session_status_t>(
      [this](const dempref_lcm::session_status_t& m) { OnStatus(m); }));
  subscriptions_.push_back(bus_->Subscribe<dempref_lcm::sample_chunk_t>(
      [this](const dempref_lcm::sample_chunk_t& m) { OnChunk(m, &receiver_); }));
  subscriptions_.push_back(bus_->Subscribe<dempref_lcm::sample_chunk_t>(
      bus::kSpeculativeSampleChunkChannel,
      [this](const dempref_lcm::sample_chunk_t& m) { OnChunk(m, &speculative_receiver_); }));
  spdlog::info("worker {} on {}: {} thread(s), domains {}", id_, host_, num_threads_,
               nlohmann::json(DomainNames()).dump());
  if (options_.simulate) {
    spdlog::warn(
        "worker {}: SIMULATION: starts are not computed: each waits a time drawn from {} (mean "
        "{:.4g} s, seed {}) and returns one real candidate replayed; figures made with this "
        "worker are SIMULATED",
        id_, options_.simulate->name(), options_.simulate->mean(), options_.seed);
  }
}

void Worker::WakeSimulatedWaits() {
  // The stop flag is set before this; taking the mutex orders it before a waiter's check.
  { std::lock_guard<std::mutex> lock(wait_mutex_); }
  wait_cv_.notify_all();
}

Worker::~Worker() {
  {
    std::unique_lock<std::mutex> lock(mutex_);
    shutting_down_ = true;
    if (active_) active_->stop->store(true);
    WakeSimulatedWaits();
    queue_.clear();
    drainers_ -= executor_.Withdraw(&drain_);
    drained_.wait(lock, [this] { return drainers_ == 0; });
  }
  for (auto id : subscriptions_) bus_->Unsubscribe(id);
  if (event_fd_ >= 0) close(event_fd_);
}

WorkerStats Worker::stats() const {
  std::lock_guard<std::mutex> lock(stats_mutex_);
  return stats_;
}

nlohmann::json Worker::StatsJson() const {
  const WorkerStats s = stats();
  return {{"worker_id", id_},
          {"host", host_},
          {"threads", num_threads_},
          {"session_id", follower_.current()},
          {"requests_seen", s.requests_seen},
          {"requests_rejected", s.requests_rejected},
          {"requests_withdrawn", s.requests_withdrawn},
          {"work_requests_sent", s.work_requests_sent},
          {"grants_received", s.grants_received},
          {"starts_received", s.starts_received},
          {"starts_done", s.starts_done},
          {"starts_cancelled", s.starts_cancelled},
          {"candidates_published", s.candidates_published},
          {"candidates_resent", s.candidates_resent},
          {"sessions_adopted", s.sessions_adopted},
          {"sample_sets_completed", s.sample_sets_completed},
          {"chunks_dropped_on_purpose", s.chunks_dropped_on_purpose},
          {"resend_requests_sent", s.resend_requests_sent},
          {"simulation", options_.simulate
                             ? nlohmann::json{{"SIMULATION", true},
                                              {"start_times", options_.simulate->name()},
                                              {"mean_start_seconds", options_.simulate->mean()},
                                              {"simulated_starts", s.simulated_starts},
                                              {"real_starts", s.real_starts_for_simulation},
                                              {"simulated_seconds", s.simulated_seconds}}
                             : nlohmann::json(nullptr)},
          {"bus", BusCountersJson(*bus_)}};
}

void Worker::Run(const std::atomic<bool>& stop) {
  while (!stop.load()) Poll(50);
  PublishCandidates();  // what finished during the last poll still goes out
}

void Worker::Poll(int timeout_ms) {
  double now = SteadyNow();
  // Wake up for the next timer at the latest.
  double next = std::min(next_heartbeat_, next_resend_);
  // A pull is only due when a thread is free (a finished start wakes us through the eventfd).
  if (active_ && active_->task && held_.load() < num_threads_)
    next = std::min(next, active_->next_pull);
  const int wait_ms =
      std::clamp(static_cast<int>(std::ceil((next - now) * 1000.0)), 0, std::max(0, timeout_ms));
  pollfd fds[2] = {{bus_->fileno(), POLLIN, 0}, {event_fd_, POLLIN, 0}};
  const int ready = ::poll(fds, 2, wait_ms);
  if (ready > 0 && (fds[1].revents & POLLIN)) {
    uint64_t value;
    while (read(event_fd_, &value, sizeof value) > 0) {
    }
  }
  if (ready > 0 && (fds[0].revents & POLLIN)) {
    try {
      bus_->HandleFor(0);
    } catch (const std::exception& e) {
      spdlog::error("worker: handling a message failed: {}", e.what());
    }
  }
  now = SteadyNow();
  MaybeBuildTask();
  MaybeRequestSamples(now);
  // The next pull goes out before the candidates that freed the threads: the coordinator scores
  // a candidate (about 2 ms on 50,000 samples) before it reads what came after it, and a pull
  // queued behind it would leave this thread idle that long.
  MaybePull(now);
  PublishCandidates();
  if (now >= next_heartbeat_) PublishHeartbeat(now);
}

void Worker::PublishCandidates() {
  std::deque<Outgoing> out;
  {
    std::lock_guard<std::mutex> lock(outbox_mutex_);
    out.swap(outbox_);
  }
  for (Outgoing& o : out) {
    bool published = false;
    if (!o.stop->load()) {
      try {
        bus_->Publish(o.candidate);
        published = true;
      } catch (const std::exception& e) {
        spdlog::error("worker {}: candidate of start {} not sent: {}", id_, o.candidate.start_index,
                      e.what());
      }
    }
    if (published && active_ && o.candidate.session_id == active_->msg.session_id &&
        o.candidate.request_id == active_->msg.request_id) {
      active_->published[o.candidate.start_index] = o.candidate;
      NoteSent(o.candidate.start_index);
    }
    std::lock_guard<std::mutex> lock(stats_mutex_);
    if (published) {
      ++stats_.starts_done;
      ++stats_.candidates_published;
      ++starts_done_total_;
    } else {
      ++stats_.starts_cancelled;
    }
  }
}

void Worker::AdoptSession(int64_t session_id) {
  CancelActive("new session");
  withdrawn_through_ = -1;
  receiver_.SetSession(session_id);
  speculative_receiver_.SetSession(session_id);
  {
    std::lock_guard<std::mutex> lock(stats_mutex_);
    ++stats_.sessions_adopted;
  }
  next_heartbeat_ = 0.0;
}

void Worker::CancelActive(const char* why) {
  if (!active_) return;
  active_->stop->store(true);
  WakeSimulatedWaits();
  int dropped = 0;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto stop = active_->stop;
    const auto before = queue_.size();
    queue_.erase(
        std::remove_if(queue_.begin(), queue_.end(), [&](const Job& j) { return j.stop == stop; }),
        queue_.end());
    dropped = static_cast<int>(before - queue_.size());
  }
  held_ -= dropped;
  if (dropped > 0) {
    std::lock_guard<std::mutex> lock(stats_mutex_);
    stats_.starts_cancelled += dropped;
  }
  spdlog::debug("worker {}: request {} given up ({})", id_, active_->msg.request_id, why);
  active_.reset();
  next_heartbeat_ = 0.0;
}

void Worker::OnQueryRequest(const dempref_lcm::query_request_t& msg) {
  const double now = SteadyNow();
  if (!follower_.Offer(msg.session_id, now, bus::kQueryRequestChannel, "request")) return;
  // A request whose deadline is its send time is withdrawn: the coordinator gave it up (a moot
  // speculative request), and its starts would only take the cores the live work needs.
  const bool withdrawal = msg.deadline_utime > 0 && msg.deadline_utime <= msg.utime;
  if (withdrawal && msg.request_id == withdrawn_through_) return;  // said again
  if ((active_ && msg.request_id < active_->msg.request_id) ||
      msg.request_id <= withdrawn_through_) {
    bus_->CountDrop(bus::kQueryRequestChannel, "stale_request",
                    "request " + std::to_string(msg.request_id) + " after " +
                        std::to_string(std::max(active_ ? active_->msg.request_id : int64_t{-1},
                                                withdrawn_through_)));
    return;
  }
  if (withdrawal) {
    if (active_) {
      {
        std::lock_guard<std::mutex> lock(stats_mutex_);
        ++stats_.requests_withdrawn;
      }
      CancelActive(active_->msg.request_id == msg.request_id ? "withdrawn by the coordinator"
                                                             : "newer request");
    }
    withdrawn_through_ = msg.request_id;
    return;
  }
  if (active_ && msg.request_id == active_->msg.request_id) return;  // a re-publication
  CancelActive("newer request");
  Active a;
  a.msg = msg;
  a.deadline = SteadyDeadlineOf(msg, now);
  try {
    a.spec = ParseQueryRequest(msg);
  } catch (const std::exception& e) {
    a.rejected_why = e.what();
  }
  active_ = std::move(a);
  {
    std::lock_guard<std::mutex> lock(stats_mutex_);
    ++stats_.requests_seen;
    if (!active_->spec) ++stats_.requests_rejected;
  }
  if (!active_->spec) {
    spdlog::warn("worker {}: cannot run request {}: {}", id_, msg.request_id,
                 active_->rejected_why);
    bus_->CountDrop(bus::kQueryRequestChannel, "cannot_run", active_->rejected_why);
  } else {
    spdlog::info("worker {}: request {} (posterior version {}, {} starts, {} on {})", id_,
                 msg.request_id, msg.posterior_version, msg.total_starts, msg.domain,
                 msg.objective_kind);
    ReceiverOf(msg).Expect(msg.session_id, msg.posterior_version);
    next_resend_ = now + options_.resend_seconds;  // chunks normally arrive before the request
  }
  next_heartbeat_ = 0.0;
  MaybeBuildTask();
  MaybePull(SteadyNow());
}

void Worker::OnGrant(const dempref_lcm::work_grant_t& msg) {
  if (msg.worker_id != id_) return;  // another worker's grant: normal traffic
  if (!follower_.Accept(msg.session_id, bus::kWorkGrantChannel, "grant")) return;
  if (!active_ || msg.request_id != active_->msg.request_id) {
    bus_->CountDrop(bus::kWorkGrantChannel, "stale_request",
                    "grant for request " + std::to_string(msg.request_id));
    return;
  }
  if (msg.request_seq >= next_seq_) {
    bus_->CountDrop(bus::kWorkGrantChannel, "unknown_seq",
                    "request_seq " + std::to_string(msg.request_seq) + " was never sent");
    return;
  }
  if (!active_->answered_seqs.insert(msg.request_seq).second) {
    bus_->CountDrop(bus::kWorkGrantChannel, "duplicate_grant",
                    "request_seq " + std::to_string(msg.request_seq));
    return;
  }
  if (msg.request_seq == active_->outstanding_seq) active_->outstanding_seq = -1;
  const double now = SteadyNow();
  if (msg.start_indices.empty()) {
    active_->next_pull = now + (msg.starts_remaining == 0 ? options_.idle_poll_seconds : 0.0);
    return;
  }
  if (!active_->task) {
    bus_->CountDrop(bus::kWorkGrantChannel, "not_ready", "grant before the task was built");
    return;
  }
  int queued = 0;
  std::vector<const dempref_lcm::candidate_t*> lost;  // done here, granted again
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (int32_t start : msg.start_indices) {
      if (start >= active_->task->total_starts()) continue;
      if (!active_->received.insert(start).second) {
        // Granted again: the coordinator has no result of it. Done here: the candidate was
        // lost, send it again (a duplicate is harmless). Still running: it comes when done.
        const auto done = active_->published.find(start);
        if (done != active_->published.end()) lost.push_back(&done->second);
        continue;
      }
      queue_.push_back(Job{active_->task, active_->stop, msg.session_id, msg.request_id,
                           active_->msg.posterior_version, active_->deadline, start});
      ++queued;
    }
    held_ += queued;
    StartDrainers();
  }
  for (const dempref_lcm::candidate_t* c : lost) {
    dempref_lcm::candidate_t again = *c;
    again.utime = WallNow();
    try {
      bus_->Publish(again);
      NoteSent(again.start_index);
      std::lock_guard<std::mutex> lock(stats_mutex_);
      ++stats_.candidates_resent;
    } catch (const std::exception& e) {
      spdlog::warn("worker {}: candidate of start {} not sent again: {}", id_, c->start_index,
                   e.what());
    }
  }
  {
    std::lock_guard<std::mutex> lock(stats_mutex_);
    ++stats_.grants_received;
    stats_.starts_received += queued;
  }
  active_->next_pull = now;
  next_heartbeat_ = 0.0;
}

void Worker::OnStatus(const dempref_lcm::session_status_t& msg) {
  follower_.OfferStatus(msg, SteadyNow());
}

bus::SampleSetReceiver& Worker::ReceiverOf(const dempref_lcm::query_request_t& msg) {
  return msg.speculative ? speculative_receiver_ : receiver_;
}

void Worker::OnChunk(const dempref_lcm::sample_chunk_t& msg, bus::SampleSetReceiver* receiver) {
  if (options_.chunk_loss > 0.0 &&
      std::uniform_real_distribution<double>(0.0, 1.0)(loss_rng_) < options_.chunk_loss) {
    std::lock_guard<std::mutex> lock(stats_mutex_);
    ++stats_.chunks_dropped_on_purpose;
    return;
  }
  if (!follower_.Accept(msg.session_id, bus::kSampleChunkChannel, "chunk")) return;
  const bus::ChunkResult result = receiver->Accept(msg);
  switch (result) {
    case bus::ChunkResult::kAdded:
    case bus::ChunkResult::kDuplicate:
      break;
    case bus::ChunkResult::kCompleted: {
      std::lock_guard<std::mutex> lock(stats_mutex_);
      ++stats_.sample_sets_completed;
      break;
    }
    default:
      bus_->CountDrop(bus::kSampleChunkChannel, bus::ToString(result),
                      "chunk " + std::to_string(msg.chunk_index) + " of version " +
                          std::to_string(msg.posterior_version));
  }
}

void Worker::MaybeBuildTask() {
  if (!active_ || !active_->spec || active_->task) return;
  const auto set = ReceiverOf(active_->msg).complete_set();
  if (!set || set->session_id != active_->msg.session_id ||
      set->posterior_version != active_->msg.posterior_version) {
    return;
  }
  try {
    if (static_cast<int64_t>(set->checksum) != active_->msg.sample_set_checksum) {
      throw std::invalid_argument("the sample set of version " +
                                  std::to_string(set->posterior_version) +
                                  " does not have the checksum the request names");
    }
    const auto domain = domains_.Get(active_->spec->domain, active_->spec->domain_options);
    active_->task = std::make_shared<const QueryTask>(*active_->spec, domain, set);
    active_->next_pull = SteadyNow();
  } catch (const std::exception& e) {
    active_->rejected_why = e.what();
    active_->spec.reset();
    {
      std::lock_guard<std::mutex> lock(stats_mutex_);
      ++stats_.requests_rejected;
    }
    spdlog::warn("worker {}: cannot run request {}: {}", id_, active_->msg.request_id,
                 active_->rejected_why);
    bus_->CountDrop(bus::kQueryRequestChannel, "cannot_run", active_->rejected_why);
  }
  next_heartbeat_ = 0.0;
}

void Worker::MaybeRequestSamples(double now) {
  if (now < next_resend_) return;
  next_resend_ = now + options_.resend_seconds;
  if (!active_ || !active_->spec || active_->task) return;
  bus::SampleSetReceiver& receiver = ReceiverOf(active_->msg);
  if (receiver.posterior_version() != active_->msg.posterior_version) return;
  const auto request = receiver.MakeResendRequest(id_);
  if (!request) return;
  try {
    if (active_->msg.speculative) {
      bus_->Publish(bus::kSpeculativeSampleResendChannel, *request);
    } else {
      bus_->Publish(*request);
    }
    std::lock_guard<std::mutex> lock(stats_mutex_);
    ++stats_.resend_requests_sent;
  } catch (const std::exception& e) {
    spdlog::warn("worker {}: resend request failed: {}", id_, e.what());
  }
}

void Worker::MaybePull(double now) {
  if (!active_ || !active_->task || now < active_->next_pull || now >= active_->deadline) return;
  if (active_->outstanding_seq >= 0 &&
      now - active_->outstanding_since < options_.work_retry_seconds)
    return;
  const int free = num_threads_ - held_.load();
  if (free <= 0) return;
  dempref_lcm::work_request_t m{};
  m.utime = WallNow();
  m.session_id = active_->msg.session_id;
  m.request_id = active_->msg.request_id;
  m.worker_id = id_;
  // A request still without its grant goes again under its own seq: if the coordinator answered
  // it (the grant was lost), it sends the same grant again instead of granting more starts.
  m.request_seq = active_->outstanding_seq >= 0 ? active_->outstanding_seq : next_seq_++;
  m.max_starts = std::min(free, bus::kMaxStartsPerGrant);
  try {
    bus_->Publish(m);
  } catch (const std::exception& e) {
    spdlog::warn("worker {}: work request failed: {}", id_, e.what());
  }
  active_->outstanding_seq = m.request_seq;
  active_->outstanding_since = now;
  active_->next_pull = now + options_.work_retry_seconds;
  std::lock_guard<std::mutex> lock(stats_mutex_);
  ++stats_.work_requests_sent;
}

int64_t Worker::WallNow() const {
  return bus::NowUtime() + static_cast<int64_t>(options_.clock_offset_seconds * 1e6);
}

std::string Worker::StatusText() const {
  const std::string simulation = options_.simulate ? "SIMULATION: " : "";
  if (!active_) return simulation + (follower_.current() == 0 ? "idle: no session" : "idle");
  if (options_.simulate) {
    if (!active_->spec) return simulation + "cannot run request";
    if (!active_->task) return simulation + "waiting for samples";
    return simulation + (held_.load() > 0 ? "simulating starts" : "waiting for work");
  }
  if (!active_->spec)
    return "cannot run request " + std::to_string(active_->msg.request_id) + ": " +
           active_->rejected_why;
  if (!active_->task) return "waiting for samples";
  return held_.load() > 0 ? "optimising" : "waiting for work";
}

void Worker::PublishHeartbeat(double now) {
  next_heartbeat_ = now + options_.heartbeat_seconds;
  dempref_lcm::worker_heartbeat_t m{};
  m.utime = WallNow();
  m.session_id = follower_.current();
  m.worker_id = id_;
  m.host = host_;
  m.pid = static_cast<int32_t>(getpid());
  m.threads = num_threads_;
  m.domains = DomainNames();
  m.num_domains = static_cast<int32_t>(m.domains.size());
  m.posterior_version = receiver_.posterior_version();
  m.sample_set_checksum = static_cast<int64_t>(receiver_.checksum());
  m.samples_complete = receiver_.complete();
  m.num_chunks = receiver_.num_chunks();
  m.chunks_received = std::min(receiver_.chunks_received(), m.num_chunks);
  m.request_id = active_ ? active_->msg.request_id : -1;
  m.starts_in_progress = std::max(0, held_.load());
  m.starts_done_total = starts_done_total_.load();
  // The latest grant received: the highest seq answered.
  m.last_grant_seq =
      active_ && !active_->answered_seqs.empty() ? *active_->answered_seqs.rbegin() : -1;
  if (active_) m.sent_starts.assign(active_->sent.begin(), active_->sent.end());
  m.status = bus::SanitizeText(StatusText(), bus::kMaxTextLength, bus::TextRule::kMultiline);
  try {
    bus_->Publish(m);
  } catch (const std::exception& e) {
    spdlog::warn("worker {}: heartbeat failed: {}", id_, e.what());
  }
}

void Worker::NoteSent(int32_t start) {
  std::deque<int32_t>& sent = active_->sent;
  sent.erase(std::remove(sent.begin(), sent.end(), start), sent.end());
  sent.push_back(start);
  while (sent.size() > static_cast<std::size_t>(bus::kMaxSentStartsPerHeartbeat)) sent.pop_front();
  next_heartbeat_ = 0.0;  // right behind the candidate, so a lost one is seen at once
}

void Worker::StartDrainers() {
  const int wanted = std::min(num_threads_ - drainers_, static_cast<int>(queue_.size()));
  if (wanted <= 0) return;
  drainers_ += wanted;
  executor_.Post(&drain_, wanted);
}

void Worker::DrainQueue() {
  std::unique_lock<std::mutex> lock(mutex_);
  while (!shutting_down_ && !queue_.empty()) {
    const Job job = std::move(queue_.front());
    queue_.pop_front();
    lock.unlock();
    RunJob(job);
    lock.lock();
  }
  --drainers_;
  drained_.notify_all();  // under the lock: the destructor may go on (and free this) right after
}

void Worker::RunJob(const Job& job) {
  bool queued = false;
  if (!job.stop->load()) {
    spdlog::info("worker {}: request {} start {} begun", id_, job.request_id, job.start);
    for (const double until = SteadyNow() + options_.start_delay_seconds;
         SteadyNow() < until && !job.stop->load();) {
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    StartResult result;
    try {
      result = options_.simulate ? RunSimulatedJob(job)
                                 : RunStart(job.task->problem(), job.task->options(), job.start,
                                            job.deadline, job.stop.get());
    } catch (const std::exception& e) {
      result = StartResult{};
      result.start_index = job.start;
      result.status = StartStatus::kFailed;
      result.message = std::string("start threw: ") + e.what();
    }
    // A slower machine: the start takes slowdown times as long (stopped like the start itself).
    for (const double until = SteadyNow() + (options_.slowdown - 1.0) * result.seconds;
         SteadyNow() < until && !job.stop->load();) {
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    result.seconds *= options_.slowdown;
    if (!job.stop->load()) {
      try {
        std::lock_guard<std::mutex> lock(outbox_mutex_);
        outbox_.push_back(
            {MakeCandidate(result, job.session_id, job.request_id, job.posterior_version, id_),
             job.stop});
        queued = true;
      } catch (const std::exception& e) {
        spdlog::error("worker {}: candidate of start {} not sent: {}", id_, job.start, e.what());
      }
      spdlog::info(
          "worker {}: request {} start {} done{}: {} objective {:.6g} ({} evaluations, {:.3f} s)",
          id_, job.request_id, job.start, options_.simulate ? " (SIMULATED)" : "",
          ToString(result.status), result.value, result.evaluations, result.seconds);
    }
  }
  if (!queued) {
    std::lock_guard<std::mutex> lock(stats_mutex_);
    ++stats_.starts_cancelled;
  }
  --held_;
  const uint64_t one = 1;
  if (write(event_fd_, &one, sizeof one) < 0) {
    // The pump still wakes at its next timer.
  }
}

StartResult Worker::RunSimulatedJob(const Job& job) {
  const QueryProblem& problem = job.task->problem();
  StartResult replayed;
  {
    std::lock_guard<std::mutex> lock(replay_mutex_);
    Eigen::VectorXd lower, upper;
    problem.Bounds(&lower, &upper);
    const bool fits =
        replay_ && replay_->session_id == job.session_id && replay_->domain == problem.domain &&
        replay_->x_dim == problem.NumVariables() && replay_->num_new == problem.NumNew() &&
        (replay_->result.x.array() >= lower.array()).all() &&
        (replay_->result.x.array() <= upper.array()).all();
    if (!fits) {
      // The one real start: its candidate is this start's own, and what later starts replay.
      StartResult real =
          RunStart(problem, job.task->options(), job.start, job.deadline, job.stop.get());
      {
        std::lock_guard<std::mutex> stats(stats_mutex_);
        ++stats_.real_starts_for_simulation;
      }
      if (real.x.size() == 0 || real.status == StartStatus::kFailed) return real;
      replay_ =
          Replay{job.session_id, problem.domain, problem.NumVariables(), problem.NumNew(), real};
      return real;
    }
    replayed = replay_->result;
  }
  // Wait the drawn time (a newer request, a new session or the deadline end it early).
  const double seconds = options_.simulate->Draw(options_.seed, job.request_id, job.start);
  const double begin = SteadyNow();
  const double until = std::min(begin + seconds, job.deadline);
  {
    std::unique_lock<std::mutex> lock(wait_mutex_);
    while (!job.stop->load()) {
      const double left = until - SteadyNow();
      if (left <= 0.0) break;
      wait_cv_.wait_for(lock, std::chrono::duration<double>(left));
    }
  }
  if (job.stop->load()) return replayed;  // cancelled: RunJob drops it
  replayed.start_index = job.start;
  replayed.seconds = SteadyNow() - begin;
  if (job.deadline < begin + seconds) replayed.status = StartStatus::kDeadline;
  // Its objective on this request's search set, as a real start would report it (one evaluation;
  // the coordinator checks it against its own).
  QueryEvaluator evaluator(problem);
  replayed.value = evaluator.Score(replayed.new_features);
  std::lock_guard<std::mutex> stats(stats_mutex_);
  ++stats_.simulated_starts;
  stats_.simulated_seconds += replayed.seconds;
  return replayed;
}

}  // namespace dempref

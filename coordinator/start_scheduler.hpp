#pragma once
// Which worker holds which start of the query request being served. Starts wait in a pool (lowest
// first; one given back goes to the front), go out to the workers that ask for them (at most
// max_workers workers per request), and come back to the pool when their holder is lost, when
// they go overdue, when the holder's heartbeats show it does not hold them or that it sent their
// results (which never came), or when it refuses them. Pure logic over an injected `now` (steady
// seconds), like SessionTracker: no bus, no threads, so its tests are deterministic and sleep-free.
// One scheduler serves a whole session (Begin() starts each request) and remembers the longest
// start seen, which sets the automatic grant timeout.

#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <vector>

namespace dempref {

struct StartSchedulerOptions {
  // A start held longer than this goes back to the pool ("overdue"); 0 = automatic:
  // max(kMinAutomaticGrantTimeout, kAutomaticGrantTimeoutFactor x the longest start seen).
  double grant_timeout_seconds = 0.0;
  // A grant older than this that its holder's heartbeat does not show goes back ("not_held").
  double not_held_seconds = 1.0;
  // Starts pending, none held by anyone, nothing granted or done for this long: Stalled().
  double stall_seconds = 5.0;
};

class StartScheduler {
 public:
  static constexpr double kMinAutomaticGrantTimeout = 5.0;  // seconds
  static constexpr double kAutomaticGrantTimeoutFactor = 4.0;

  // Why a start went back to the pool (the keys of QueryReport::regrant_reasons).
  static constexpr char kWorkerLost[] = "worker_lost";
  static constexpr char kOverdue[] = "overdue";
  static constexpr char kNotHeld[] = "not_held";
  static constexpr char kRejected[] = "rejected";
  static constexpr char kResultLost[] = "result_lost";
  // How often one start of a request may go back as result_lost; past that it waits for the
  // not_held rule (a result the coordinator drops would otherwise go round and round at once).
  static constexpr int kMaxResultLostTakeBacks = 8;

  // A start that went back to the pool.
  struct GivenBack {
    int start = -1;
    const char* reason = "";  // one of the k* reasons above
    std::string holder;       // empty when its holder was forgotten (WorkerRegistry full)
  };
  // What one work request gets.
  struct Grant {
    std::vector<int> starts;   // empty: none for this worker now
    int starts_remaining = 0;  // still in the pool for others; 0 when the worker is shut out
  };
  // Whether a worker id (a holder or a grantee) is still there.
  using WorkerPredicate = std::function<bool(const std::string& worker_id)>;

  explicit StartScheduler(StartSchedulerOptions options = {}) : options_(options) {}

  // A new request of total_starts starts, all in the pool; what the previous one held is
  // forgotten.
  void Begin(int total_starts, double now);

  // Grants starts to at most n workers per request (the first that ask; a lost one frees its
  // place); 0 = all.
  void set_max_workers(int n) { max_workers_ = n > 0 ? n : 0; }
  int max_workers() const { return max_workers_; }

  // Up to max_starts starts from the front of the pool for worker_id, in answer to its work
  // request request_seq (-1: not known; then any heartbeat of the worker counts as having seen the
  // grant). Nothing once the request is closed, or when max_workers other available workers
  // (is_available) already hold grants of it.
  Grant GrantTo(const std::string& worker_id, int max_starts, double now,
                const WorkerPredicate& is_available, int64_t request_seq = -1);
  // Gives back the starts whose holder is lost (is_lost: worker_lost) and those held past
  // GrantTimeout() (overdue), in start order.
  std::vector<GivenBack> Reap(double now, const WorkerPredicate& is_lost);
  // The worker's heartbeat shows no start of this request: its grants older than
  // not_held_seconds go back.
  std::vector<GivenBack> TakeBackNotHeld(const std::string& worker_id, double now);
  // The worker says it sent the results of these starts and received our grants up to
  // last_grant_seq (its heartbeat): those it holds by one of those grants, whose result never
  // came, go back at once (result_lost). A start granted again by a grant still on its way is
  // left alone (the worker has not seen it, so it has not sent the result again yet).
  std::vector<GivenBack> TakeBackSent(const std::string& worker_id,
                                      const std::vector<int32_t>& starts, int64_t last_grant_seq);
  // The worker refused the start: back to the pool when it is the start's holder.
  std::optional<GivenBack> TakeBackRejected(int start, const std::string& worker_id);
  // The worker is gone from the registry: its starts have no holder, so the next Reap() gives
  // them back as worker_lost.
  void ForgetHolder(const std::string& worker_id);

  // A result of the start came (a candidate, a failure, an in-process run): it is done for good.
  // False when it already was.
  bool MarkDone(int start, double now);
  // A worker's start took this long (the automatic grant timeout follows the longest).
  void NoteStartSeconds(double seconds);
  double GrantTimeout() const;

  // Starts wait in the pool, none is held, and nothing was granted or done for stall_seconds.
  bool Stalled(double now) const;
  double SecondsSinceProgress(double now) const { return now - last_progress_; }
  // Past the wait for candidates: no more grants (a start granted now would only delay the
  // worker's next query).
  void Close() { closed_ = true; }
  bool closed() const { return closed_; }

  int total_starts() const { return total_starts_; }
  int done_count() const { return done_count_; }
  bool AllDone() const { return done_count_ >= total_starts_; }
  bool InRange(int start) const { return start >= 0 && start < total_starts_; }
  // For a start InRange().
  bool WasGranted(int start) const { return ever_granted_[static_cast<std::size_t>(start)] != 0; }
  bool IsDone(int start) const { return done_[static_cast<std::size_t>(start)] != 0; }
  // The pool, in the order it is granted.
  const std::deque<int>& pool() const { return pool_; }
  // Every start not done yet, in start order.
  std::vector<int> NotDone() const;
  // The holder of a start held now (empty string: forgotten); nullopt when nobody holds it.
  std::optional<std::string> HolderOf(int start) const;
  // One entry per start held now: its holder.
  std::vector<std::string> Holders() const;

 private:
  struct Held {
    std::string worker;
    double since = 0.0;
    int64_t request_seq = -1;  // of the work request the grant answered
  };
  // Puts a held start back at the front of the pool; nullopt when it is not held (or done).
  std::optional<GivenBack> GiveBack(int start, const char* reason);

  const StartSchedulerOptions options_;
  int max_workers_ = 0;
  double longest_start_seconds_ = 0.0;  // over the whole session
  int total_starts_ = 0;
  std::deque<int> pool_;
  std::map<int, Held> outstanding_;  // start -> current holder
  std::set<std::string> grantees_;   // workers granted a start in this request
  std::vector<char> ever_granted_, done_;
  std::vector<int> result_lost_;  // per start: times given back as result_lost
  int done_count_ = 0;
  double last_progress_ = 0.0;
  bool closed_ = false;
};

}  // namespace dempref

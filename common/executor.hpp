#pragma once
// Executor: the one pool of threads every fan-out of a process runs on (ParallelFor's lanes: query
// starts, demonstration restarts, the in-process fallback, candidate scoring and the domains'
// Jacobian lanes; and the worker's starts). A thread is made when work finds none idle and is then
// kept, so a fan-out costs a wake-up instead of a thread start, and the process never holds more
// threads than its busiest moment asked for. When the system (or max_threads) refuses a thread, the
// work waits for a busy thread to come free; ParallelFor's caller takes it back and runs it itself.

#include <condition_variable>
#include <deque>
#include <limits>
#include <mutex>
#include <thread>
#include <vector>

namespace dempref {

class Executor {
 public:
  // Work for the pool: every copy Post() queues calls Run() once, on some pool thread. Run() must
  // not throw (a copy has no caller to throw to); ParallelFor catches for its bodies.
  class Job {
   public:
    virtual void Run() noexcept = 0;

   protected:
    ~Job() = default;
  };

  static constexpr int kNoThreadLimit = std::numeric_limits<int>::max();

  // max_threads caps the threads this executor ever makes; beyond it, it acts as a system that
  // refuses threads (what tests of that path, and callers with a core budget, need).
  explicit Executor(int max_threads = kNoThreadLimit);
  // Joins the threads once their current runs return; copies nobody began are dropped (their
  // owners withdraw or wait for them before they go, as ParallelFor and the worker do).
  ~Executor();
  Executor(const Executor&) = delete;
  Executor& operator=(const Executor&) = delete;

  // The process's executor, made on first use and never destroyed: its idle threads may still be
  // waiting when static destructors run at exit.
  static Executor& Shared();

  // Queues `copies` runs of job->Run() and wakes or makes a thread for each. `job` must outlive
  // every copy: each one either returns from Run() or is taken back by Withdraw().
  void Post(Job* job, int copies = 1);
  // Takes back the copies of `job` that no thread has begun; returns how many. Begun ones go on.
  int Withdraw(Job* job);
  // Makes threads until the pool holds min(count, max_threads) of them, idle or busy, so that work
  // posted later finds them. Throws std::system_error when the system refuses one.
  void Reserve(int count);

  // Threads made so far (they are kept until the executor goes).
  int threads() const;
  int max_threads() const { return max_threads_; }

 private:
  // Makes one thread; false when max_threads or the system refuses it. Needs mutex_ held.
  bool TryAddThread();
  void ThreadMain();

  const int max_threads_;
  mutable std::mutex mutex_;
  std::condition_variable wake_;
  std::deque<Job*> queue_;  // one entry per copy not begun
  std::vector<std::thread> threads_;
  int idle_ = 0;  // threads waiting for a copy
  bool stopping_ = false;
};

}  // namespace dempref

#pragma once
// ParallelFor: items 0..count-1 on up to `lanes` lanes of an Executor's threads, the calling thread
// being lane 0. Items are pulled one at a time, so long and short ones balance across lanes
// (multi-start optimisation: starts take from a few to many milliseconds; finite-difference
// columns: a column's rollout is as long as what follows its chunk). A lane that no thread took up
// by the time the caller has pulled the last item is taken back, so when the system refuses
// threads, or the pool's threads are all busy, the lanes already running take every item; that
// also makes nested use safe: a body may call ParallelFor on the same executor. The first exception
// a body throws is rethrown on the calling thread once every lane has stopped; items not begun by
// then are skipped.

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <exception>
#include <memory>
#include <mutex>
#include <type_traits>
#include <utility>

#include "common/executor.hpp"

namespace dempref {
namespace internal {

// The part of one ParallelFor call that does not depend on the body's type: its lanes as copies of
// one Executor::Job, the item counter, the first error and the wait for the lanes taken up. It
// lives on the caller's stack: no allocation per call.
class ParallelLoop final : public Executor::Job {
 public:
  using Invoke = void (*)(void* body, int item, int lane);

  ParallelLoop(int count, Invoke invoke, void* body)
      : count_(count), invoke_(invoke), body_(body) {}

  // Runs every item on up to `lanes` lanes of `executor`; returns the lanes that took part.
  int Execute(Executor& executor, int lanes);

 private:
  void Run() noexcept override;  // a helper lane, on a pool thread
  void Pull(int lane) noexcept;

  const int count_;
  const Invoke invoke_;
  void* const body_;
  std::atomic<int> next_item_{0};
  std::atomic<int> next_lane_{1};
  std::mutex mutex_;
  std::condition_variable helper_done_;
  int helpers_done_ = 0;      // guarded by mutex_
  std::exception_ptr error_;  // guarded by mutex_
};

}  // namespace internal

// body(item, lane) with lane in [0, lanes used); returns the number of lanes used (>= 1 when
// count > 0). A lane's items run one after another, so per-lane buffers need no lock.
template <class Body>
int ParallelFor(Executor& executor, int lanes, int count, Body&& body) {
  if (count <= 0) return 0;
  using BodyType = std::remove_reference_t<Body>;
  const internal::ParallelLoop::Invoke invoke = [](void* b, int item, int lane) {
    (*static_cast<BodyType*>(b))(item, lane);
  };
  internal::ParallelLoop loop(count, invoke,
                              const_cast<void*>(static_cast<const void*>(std::addressof(body))));
  return loop.Execute(executor, std::clamp(lanes, 1, count));
}

// The same on the process's shared executor.
template <class Body>
int ParallelFor(int lanes, int count, Body&& body) {
  return ParallelFor(Executor::Shared(), lanes, count, std::forward<Body>(body));
}

}  // namespace dempref

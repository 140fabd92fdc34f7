#include "common/parallel_for.hpp"

namespace dempref {
namespace internal {

int ParallelLoop::Execute(Executor& executor, int lanes) {
  const int helpers = lanes - 1;
  int begun = 0;
  if (helpers > 0) {
    executor.Post(this, helpers);
    Pull(0);
    // Lanes still queued now would find no item: take them back rather than wait for a thread.
    begun = helpers - executor.Withdraw(this);
    std::unique_lock<std::mutex> lock(mutex_);
    helper_done_.wait(lock, [&] { return helpers_done_ == begun; });
  } else {
    Pull(0);
  }
  // Every lane has stopped: nothing touches error_ any more.
  if (error_) std::rethrow_exception(error_);
  return begun + 1;
}

void ParallelLoop::Run() noexcept {
  Pull(next_lane_++);
  std::lock_guard<std::mutex> lock(mutex_);
  ++helpers_done_;
  helper_done_.notify_one();  // under the lock: the caller may return (and free this) right after
}

void ParallelLoop::Pull(int lane) noexcept {
  for (int item = next_item_++; item < count_; item = next_item_++) {
    try {
      invoke_(body_, item, lane);
    } catch (...) {
      std::lock_guard<std::mutex> lock(mutex_);
      if (!error_) error_ = std::current_exception();
      next_item_ = count_;  // the other lanes stop after their current item
    }
  }
}

}  // namespace internal
}  // namespace dempref

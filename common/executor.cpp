#include "common/executor.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>
#include <system_error>

namespace dempref {

Executor::Executor(int max_threads) : max_threads_(max_threads) {
  if (max_threads < 0) {
    throw std::invalid_argument("Executor: max_threads must be >= 0, got " +
                                std::to_string(max_threads));
  }
}

Executor::~Executor() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
    queue_.clear();
  }
  wake_.notify_all();
  for (std::thread& thread : threads_) thread.join();
}

Executor& Executor::Shared() {
  static Executor* const shared = new Executor();
  return *shared;
}

void Executor::Post(Job* job, int copies) {
  if (copies <= 0) return;
  std::lock_guard<std::mutex> lock(mutex_);
  queue_.insert(queue_.end(), static_cast<std::size_t>(copies), job);
  // Every queued copy is matched with an idle thread (woken below) or a new one, while threads
  // can be had.
  while (static_cast<int>(queue_.size()) > idle_ && TryAddThread()) {
  }
  if (copies == 1) {
    wake_.notify_one();
  } else {
    wake_.notify_all();
  }
}

int Executor::Withdraw(Job* job) {
  std::lock_guard<std::mutex> lock(mutex_);
  const auto kept = std::remove(queue_.begin(), queue_.end(), job);
  const auto taken = static_cast<int>(queue_.end() - kept);
  queue_.erase(kept, queue_.end());
  return taken;
}

void Executor::Reserve(int count) {
  std::lock_guard<std::mutex> lock(mutex_);
  const int wanted = std::min(count, max_threads_);
  while (static_cast<int>(threads_.size()) < wanted) {
    threads_.emplace_back([this] { ThreadMain(); });  // std::system_error when refused
    ++idle_;
  }
}

int Executor::threads() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return static_cast<int>(threads_.size());
}

bool Executor::TryAddThread() {
  if (static_cast<int>(threads_.size()) >= max_threads_) return false;
  try {
    threads_.emplace_back([this] { ThreadMain(); });
  } catch (const std::system_error&) {
    return false;  // the copies wait for a busy thread, or for their owner to take them back
  }
  ++idle_;  // counted from birth, so the next Post does not make another thread for this copy
  return true;
}

void Executor::ThreadMain() {
  std::unique_lock<std::mutex> lock(mutex_);
  for (;;) {
    wake_.wait(lock, [this] { return stopping_ || !queue_.empty(); });
    if (stopping_) return;
    Job* job = queue_.front();
    queue_.pop_front();
    --idle_;
    lock.unlock();
    job->Run();
    lock.lock();
    ++idle_;
  }
}

}  // namespace dempref

// Executor: posted copies run on pool threads, threads are made only when none is idle and are
// kept, a refused thread leaves the copy queued for its owner to take back, and Reserve makes the
// threads up front. Every verdict comes from events (gates), never from timing.
#include "common/executor.hpp"

#include <gtest/gtest.h>

#include <condition_variable>
#include <mutex>
#include <set>
#include <stdexcept>
#include <thread>

namespace dempref {
namespace {

// A job that counts its runs and the threads they ran on, and can hold every run at a gate.
class CountingJob final : public Executor::Job {
 public:
  explicit CountingJob(bool gated = false) : gate_open_(!gated) {}

  void Run() noexcept override {
    std::unique_lock<std::mutex> lock(mutex_);
    ++started_;
    changed_.notify_all();
    changed_.wait(lock, [this] { return gate_open_; });
    thread_ids_.insert(std::this_thread::get_id());
    ++finished_;
    changed_.notify_all();
  }
  void Open() {
    std::lock_guard<std::mutex> lock(mutex_);
    gate_open_ = true;
    changed_.notify_all();
  }
  void WaitStarted(int n) {
    std::unique_lock<std::mutex> lock(mutex_);
    changed_.wait(lock, [&] { return started_ >= n; });
  }
  void WaitFinished(int n) {
    std::unique_lock<std::mutex> lock(mutex_);
    changed_.wait(lock, [&] { return finished_ >= n; });
  }
  int finished() {
    std::lock_guard<std::mutex> lock(mutex_);
    return finished_;
  }
  std::set<std::thread::id> thread_ids() {
    std::lock_guard<std::mutex> lock(mutex_);
    return thread_ids_;
  }

 private:
  std::mutex mutex_;
  std::condition_variable changed_;
  bool gate_open_;
  int started_ = 0;
  int finished_ = 0;
  std::set<std::thread::id> thread_ids_;
};

TEST(Executor, RunsEveryPostedCopyOnAPoolThread) {
  Executor executor;
  CountingJob job;
  executor.Post(&job, 3);
  job.WaitFinished(3);
  EXPECT_EQ(job.finished(), 3);
  EXPECT_EQ(job.thread_ids().count(std::this_thread::get_id()), 0U);
  EXPECT_LE(executor.threads(), 3);
  EXPECT_GE(executor.threads(), 1);
}

TEST(Executor, MakesAThreadOnlyWhenNoneIsIdle) {
  Executor executor;
  CountingJob held(/*gated=*/true);
  executor.Post(&held, 2);  // two copies, no idle thread: two threads
  held.WaitStarted(2);
  EXPECT_EQ(executor.threads(), 2);
  held.Open();
  held.WaitFinished(2);
  EXPECT_EQ(held.thread_ids().size(), 2U);
}

TEST(Executor, KeepsItsThreadsForLaterWork) {
  Executor executor(1);
  CountingJob first, second;
  executor.Post(&first);
  first.WaitFinished(1);
  executor.Post(&second);
  second.WaitFinished(1);
  EXPECT_EQ(executor.threads(), 1);
  EXPECT_EQ(first.thread_ids(), second.thread_ids());
}

TEST(Executor, ARefusedThreadLeavesTheCopyQueuedForItsOwnerToTakeBack) {
  Executor executor(0);  // refuses every thread
  CountingJob job;
  executor.Post(&job, 2);
  EXPECT_EQ(executor.threads(), 0);
  EXPECT_EQ(executor.Withdraw(&job), 2);
  EXPECT_EQ(executor.Withdraw(&job), 0);
  EXPECT_EQ(job.finished(), 0);
}

TEST(Executor, WithdrawTakesBackOnlyCopiesNotBegun) {
  Executor executor(1);
  CountingJob job(/*gated=*/true);
  CountingJob other;
  executor.Post(&job);
  job.WaitStarted(1);  // the one thread now holds a copy
  executor.Post(&job, 2);
  executor.Post(&other);
  EXPECT_EQ(executor.Withdraw(&job), 2);
  job.Open();
  job.WaitFinished(1);
  other.WaitFinished(1);  // another owner's copy stayed queued and ran
  EXPECT_EQ(job.finished(), 1);
}

TEST(Executor, ReserveMakesThreadsUpToTheLimit) {
  Executor capped(3);
  capped.Reserve(5);
  EXPECT_EQ(capped.threads(), 3);
  Executor open;
  open.Reserve(2);
  EXPECT_EQ(open.threads(), 2);
  open.Reserve(1);  // already there
  EXPECT_EQ(open.threads(), 2);
  CountingJob job;
  open.Post(&job, 2);  // both find an idle reserved thread
  job.WaitFinished(2);
  EXPECT_EQ(open.threads(), 2);
}

TEST(Executor, DestructionDropsCopiesNobodyBegan) {
  CountingJob job;
  {
    Executor executor(0);
    executor.Post(&job, 3);
  }
  EXPECT_EQ(job.finished(), 0);
  EXPECT_THROW(Executor(-1), std::invalid_argument);
}

}  // namespace
}  // namespace dempref

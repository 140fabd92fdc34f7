// ParallelFor: every item runs once, on a lane of its own range, one item at a time per lane; items
// are pulled by index; refused threads leave the work to the lanes running; nested use on one
// executor finishes; a body's exception reaches the caller after every lane has stopped. Verdicts
// come from events (a gate that opens when enough lanes have arrived), never from timing.
#include "common/parallel_for.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <condition_variable>
#include <mutex>
#include <set>
#include <stdexcept>
#include <thread>
#include <vector>

namespace dempref {
namespace {

// Opens once `needed` distinct lanes have arrived; Arrive() waits for that.
class LaneGate {
 public:
  explicit LaneGate(int needed) : needed_(needed) {}
  void Arrive(int lane) {
    std::unique_lock<std::mutex> lock(mutex_);
    lanes_.insert(lane);
    opened_.notify_all();
    opened_.wait(lock, [this] { return static_cast<int>(lanes_.size()) >= needed_; });
  }

 private:
  const int needed_;
  std::mutex mutex_;
  std::condition_variable opened_;
  std::set<int> lanes_;
};

// The most bodies that ran at once, and whether one lane ever ran two items at once.
struct Concurrency {
  explicit Concurrency(int lanes) : lane_busy(static_cast<std::size_t>(lanes)) {}
  void Enter(int lane) {
    if (lane_busy[static_cast<std::size_t>(lane)].exchange(true)) lane_overlap = true;
    const int now = ++running;
    for (int seen = most.load(); now > seen && !most.compare_exchange_weak(seen, now);) {
    }
  }
  void Leave(int lane) {
    --running;
    lane_busy[static_cast<std::size_t>(lane)] = false;
  }
  std::vector<std::atomic<bool>> lane_busy;
  std::atomic<int> running{0};
  std::atomic<int> most{0};
  std::atomic<bool> lane_overlap{false};
};

TEST(ParallelFor, EveryLaneTakesPartWhenThreadsCanBeHad) {
  Executor executor;
  LaneGate gate(4);
  const int lanes = ParallelFor(executor, 4, 4, [&](int, int lane) { gate.Arrive(lane); });
  EXPECT_EQ(lanes, 4);
  EXPECT_EQ(executor.threads(), 3);  // the caller is lane 0
}

TEST(ParallelFor, RunsEveryItemOnceOneAtATimePerLane) {
  std::vector<std::atomic<int>> runs(200);
  std::vector<int> lane_of(200, -1);
  Concurrency concurrency(4);
  const int lanes = ParallelFor(4, 200, [&](int item, int lane) {
    concurrency.Enter(lane);
    ++runs[static_cast<std::size_t>(item)];
    lane_of[static_cast<std::size_t>(item)] = lane;
    concurrency.Leave(lane);
  });
  EXPECT_GE(lanes, 1);
  EXPECT_LE(lanes, 4);
  EXPECT_FALSE(concurrency.lane_overlap);
  EXPECT_LE(concurrency.most.load(), 4);
  for (int i = 0; i < 200; ++i) {
    EXPECT_EQ(runs[static_cast<std::size_t>(i)].load(), 1) << "item " << i;
    EXPECT_GE(lane_of[static_cast<std::size_t>(i)], 0);
    EXPECT_LT(lane_of[static_cast<std::size_t>(i)], lanes);
  }
}

TEST(ParallelFor, UsesNoMoreLanesThanItems) {
  Executor executor;
  LaneGate gate(3);
  EXPECT_EQ(ParallelFor(executor, 8, 3, [&](int, int lane) { gate.Arrive(lane); }), 3);
  EXPECT_EQ(executor.threads(), 2);  // no thread was asked for a lane beyond the items
  EXPECT_EQ(ParallelFor(executor, 0, 3, [](int, int lane) { EXPECT_EQ(lane, 0); }), 1);
  EXPECT_EQ(ParallelFor(executor, 4, 0, [](int, int) { FAIL() << "no item to run"; }), 0);
}

TEST(ParallelFor, ItemsArePulledSoALongOneDoesNotHoldBackTheRest) {
  // Item 0 waits until every other item is done: only pulling lets the other lane take them all
  // (a fixed share per lane would leave some behind item 0 for ever).
  Executor executor;
  std::mutex mutex;
  std::condition_variable changed;
  int others_done = 0;
  ParallelFor(executor, 2, 10, [&](int item, int) {
    std::unique_lock<std::mutex> lock(mutex);
    if (item == 0) {
      changed.wait(lock, [&] { return others_done == 9; });
    } else {
      ++others_done;
      changed.notify_all();
    }
  });
  EXPECT_EQ(others_done, 9);
}

TEST(ParallelFor, WithEveryThreadRefusedTheCallerRunsEveryItem) {
  Executor executor(0);
  std::set<std::thread::id> threads;
  int count = 0;
  const int lanes = ParallelFor(executor, 4, 20, [&](int, int lane) {
    EXPECT_EQ(lane, 0);
    threads.insert(std::this_thread::get_id());
    ++count;
  });
  EXPECT_EQ(lanes, 1);
  EXPECT_EQ(count, 20);
  EXPECT_EQ(threads, std::set<std::thread::id>{std::this_thread::get_id()});
}

TEST(ParallelFor, WithSomeThreadsRefusedTheRunningLanesTakeTheWork) {
  Executor executor(1);  // one pool thread: at most two lanes run at once
  std::vector<std::atomic<int>> runs(50);
  Concurrency concurrency(4);
  LaneGate gate(2);
  const int lanes = ParallelFor(executor, 4, 50, [&](int item, int lane) {
    if (item < 2) gate.Arrive(lane);  // the pool thread does join in
    concurrency.Enter(lane);
    ++runs[static_cast<std::size_t>(item)];
    concurrency.Leave(lane);
  });
  EXPECT_GE(lanes, 2);
  EXPECT_LE(lanes, 4);  // a lane the one thread took up after its first may still count
  EXPECT_LE(concurrency.most.load(), 2);
  EXPECT_FALSE(concurrency.lane_overlap);
  EXPECT_EQ(executor.threads(), 1);
  for (int i = 0; i < 50; ++i) EXPECT_EQ(runs[static_cast<std::size_t>(i)].load(), 1) << i;
}

TEST(ParallelFor, NestedUseOnOneExecutorFinishes) {
  // Inner loops post lanes while the outer ones hold the pool's threads; with the pool capped
  // (or empty) they must still finish, their callers taking the work.
  for (const int max_threads : {0, 1, 2, Executor::kNoThreadLimit}) {
    Executor executor(max_threads);
    std::vector<std::atomic<int>> runs(4 * 8);
    ParallelFor(executor, 2, 4, [&](int outer, int) {
      ParallelFor(executor, 3, 8, [&](int inner, int lane) {
        EXPECT_LT(lane, 3);
        ++runs[static_cast<std::size_t>(outer * 8 + inner)];
      });
    });
    for (std::size_t i = 0; i < runs.size(); ++i) {
      EXPECT_EQ(runs[i].load(), 1) << "max_threads " << max_threads << ", item " << i;
    }
  }
}

TEST(ParallelFor, RethrowsTheFirstExceptionAndSkipsWhatWasNotBegun) {
  Executor executor(0);  // one lane, so "not begun" is exact
  int ran = 0;
  EXPECT_THROW(ParallelFor(executor, 2, 1000,
                           [&](int item, int) {
                             ++ran;
                             if (item == 3) throw std::runtime_error("item 3");
                           }),
               std::runtime_error);
  EXPECT_EQ(ran, 4);
}

TEST(ParallelFor, AHelperLanesExceptionReachesTheCaller) {
  Executor executor;
  LaneGate gate(2);
  try {
    ParallelFor(executor, 2, 2, [&](int, int lane) {
      gate.Arrive(lane);
      if (lane == 1) throw std::out_of_range("thrown on lane 1");
    });
    ADD_FAILURE() << "nothing thrown";
  } catch (const std::out_of_range& e) {
    EXPECT_STREQ(e.what(), "thrown on lane 1");
  }
  // The loop after it runs normally on the same threads.
  std::atomic<int> count{0};
  ParallelFor(executor, 2, 10, [&](int, int) { ++count; });
  EXPECT_EQ(count.load(), 10);
}

}  // namespace
}  // namespace dempref

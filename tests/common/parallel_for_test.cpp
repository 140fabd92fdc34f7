// ParallelFor: every item runs once, on a lane of its own range, and a body's exception reaches
// the caller after every lane has stopped.
#include "common/parallel_for.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <stdexcept>
#include <thread>
#include <vector>

namespace dempref {
namespace {

TEST(ParallelFor, RunsEveryItemOnceOnTheLanesItReports) {
  std::vector<std::atomic<int>> runs(50);
  std::vector<int> lane_of(50, -1);
  const int lanes = ParallelFor(4, 50, [&](int item, int lane) {
    ++runs[static_cast<std::size_t>(item)];
    lane_of[static_cast<std::size_t>(item)] = lane;
    std::this_thread::sleep_for(std::chrono::microseconds(200));
  });
  EXPECT_EQ(lanes, 4);
  for (int i = 0; i < 50; ++i) {
    EXPECT_EQ(runs[static_cast<std::size_t>(i)].load(), 1) << "item " << i;
    EXPECT_GE(lane_of[static_cast<std::size_t>(i)], 0);
    EXPECT_LT(lane_of[static_cast<std::size_t>(i)], lanes);
  }
}

TEST(ParallelFor, UsesNoMoreLanesThanItems) {
  EXPECT_EQ(ParallelFor(8, 3, [](int, int) {}), 3);
  EXPECT_EQ(ParallelFor(0, 3, [](int, int) {}), 1);
  EXPECT_EQ(ParallelFor(4, 0, [](int, int) { FAIL() << "no item to run"; }), 0);
}

TEST(ParallelFor, RethrowsTheFirstExceptionAndSkipsWhatWasNotBegun) {
  std::atomic<int> ran{0};
  EXPECT_THROW(ParallelFor(2, 1000,
                           [&](int item, int) {
                             ++ran;
                             if (item == 3) throw std::runtime_error("item 3");
                             std::this_thread::sleep_for(std::chrono::microseconds(100));
                           }),
               std::runtime_error);
  EXPECT_LT(ran.load(), 1000);
}

}  // namespace
}  // namespace dempref

#pragma once
// ParallelFor: items 0..count-1 on up to `lanes` threads, the calling thread being lane 0. Items
// are pulled one at a time, so long and short ones balance across lanes (multi-start
// optimisation: starts take from a few to many milliseconds). When the system refuses another
// thread, the lanes already running take every item. The first exception a body throws is
// rethrown on the calling thread once every lane has stopped; items not begun by then are skipped.

#include <algorithm>
#include <atomic>
#include <exception>
#include <mutex>
#include <system_error>
#include <thread>
#include <vector>

namespace dempref {

// body(item, lane) with lane in [0, lanes used); returns the number of lanes used (>= 1 when
// count > 0). A lane's items run one after another, so per-lane buffers need no lock.
template <class Body>
int ParallelFor(int lanes, int count, Body&& body) {
  if (count <= 0) return 0;
  lanes = std::clamp(lanes, 1, count);
  std::atomic<int> next{0};
  std::exception_ptr error;
  std::mutex error_mutex;
  auto run = [&](int lane) {
    for (int item = next++; item < count; item = next++) {
      try {
        body(item, lane);
      } catch (...) {
        std::lock_guard<std::mutex> lock(error_mutex);
        if (!error) error = std::current_exception();
        next = count;  // the other lanes stop after their current item
      }
    }
  };
  std::vector<std::thread> threads;
  threads.reserve(static_cast<std::size_t>(lanes - 1));
  for (int lane = 1; lane < lanes; ++lane) {
    try {
      threads.emplace_back(run, lane);
    } catch (const std::system_error&) {
      break;  // no more threads to be had
    }
  }
  run(0);
  for (std::thread& t : threads) t.join();
  if (error) std::rethrow_exception(error);
  return static_cast<int>(threads.size()) + 1;
}

}  // namespace dempref

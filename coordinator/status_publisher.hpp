#pragma once
// Publishes session_status_t from a thread of its own, twice a second and on every change. It is
// the coordinator's liveness signal: workers and interfaces keep serving a session while they hear
// it, even while the coordinator's main thread is busy sampling the posterior.

#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "bus/bus.hpp"

namespace dempref {

class StatusPublisher {
 public:
  // bus must outlive the publisher; period_seconds > 0.
  StatusPublisher(bus::Bus* bus, int64_t session_id, std::string domain, int num_queries,
                  double period_seconds = 0.5);
  // Publishes the last state once more and stops the thread.
  ~StatusPublisher();
  StatusPublisher(const StatusPublisher&) = delete;
  StatusPublisher& operator=(const StatusPublisher&) = delete;

  // Changes the state ("demonstrations", "generating", "waiting_for_answer", "done", "stopped")
  // and publishes at once.
  void SetState(const std::string& state, const std::string& message = {});
  void SetProgress(int query_index, int64_t posterior_version);
  void SetM(double m);  // the alignment metric, once known
  // The current posterior's mean (normalised); ignored unless every entry is finite.
  void SetPosteriorMean(const std::vector<double>& mean);
  void SetWorkersAlive(int workers);

 private:
  void Loop();
  void PublishLocked();

  bus::Bus* bus_;
  const double period_;
  std::mutex mutex_;
  std::condition_variable cv_;
  dempref_lcm::session_status_t status_{};
  bool dirty_ = true;
  bool stopping_ = false;
  std::thread thread_;
};

}  // namespace dempref

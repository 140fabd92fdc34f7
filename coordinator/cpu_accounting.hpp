#pragma once
// The coordinator's CPU time split by what it was doing (docs/scaling.md), measured with thread
// CPU clocks (CLOCK_THREAD_CPUTIME_ID) on the threads that do the work, the scoring threads too:
// load-independent, unlike wall time. Scopes nest on a thread and are exclusive: a handler that
// runs inside a pump step counts for its own activity, and only the rest of the step for the
// step's.

#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <string>

#include "bus/bus.hpp"

namespace dempref {

enum class CpuActivity : int {
  kGrants = 0,  // work requests and the grants answering them
  kCandidates,  // candidate messages: checks, recording
  kScoring,     // candidates scored on the full set (all scoring threads)
  kRollouts,    // candidates simulated to check their features
  kSampleSets,  // search sets thinned, chunked and sent; resend requests answered
  kHeartbeats,  // worker heartbeats
  kInProcess,   // starts run on the coordinator's own thread (no worker, or a stall)
  kOther,       // the rest: bus receive, MACs and decoding of other channels, the wait loop
};
constexpr int kNumCpuActivities = 8;
const char* ToString(CpuActivity activity);

// Seconds per activity.
struct CpuTimes {
  std::array<double, kNumCpuActivities> seconds{};
  double total() const;
  double operator[](CpuActivity a) const { return seconds[static_cast<std::size_t>(a)]; }
  CpuTimes operator-(const CpuTimes& earlier) const;
  nlohmann::json Json() const;  // {"grants": s, ..., "total": s}
};

// This thread's CPU time, seconds.
double ThreadCpuSeconds();
// This process's CPU time (all threads), seconds.
double ProcessCpuSeconds();

class CpuAccount {
 public:
  // thread_clock: the running thread's CPU seconds (tests inject one).
  explicit CpuAccount(std::function<double()> thread_clock = ThreadCpuSeconds);
  CpuAccount(const CpuAccount&) = delete;
  CpuAccount& operator=(const CpuAccount&) = delete;

  // Opens / closes a scope of `activity` on the calling thread; they must pair up on it (Scope
  // does). The time between them, less that of scopes opened inside, goes to `activity`. End()
  // without this account's Begin() innermost on the thread does nothing and returns false.
  void Begin(CpuActivity activity);
  bool End();
  // What was accounted so far (thread-safe; a scope still open is not in it yet).
  CpuTimes Snapshot() const;

  class Scope {
   public:
    // account may be null: nothing is measured.
    Scope(CpuAccount* account, CpuActivity activity) : account_(account) {
      if (account_) account_->Begin(activity);
    }
    ~Scope() {
      if (account_) account_->End();
    }
    Scope(const Scope&) = delete;
    Scope& operator=(const Scope&) = delete;

   private:
    CpuAccount* account_;
  };

 private:
  void Add(CpuActivity activity, double seconds);
  const std::function<double()> clock_;
  std::array<std::atomic<int64_t>, kNumCpuActivities> nanos_{};
};

// Accounts every message the bus dispatches to the activity of its channel (short names: the
// bus's prefix is taken off); channels not named go to kOther. Installs itself on the bus and
// takes itself off when destroyed.
class ChannelCpuObserver final : public bus::DispatchObserver {
 public:
  ChannelCpuObserver(bus::Bus* bus, CpuAccount* account,
                     const std::map<std::string, CpuActivity>& by_short_channel);
  ~ChannelCpuObserver() override;
  ChannelCpuObserver(const ChannelCpuObserver&) = delete;
  ChannelCpuObserver& operator=(const ChannelCpuObserver&) = delete;
  void BeforeDispatch(const std::string& channel) noexcept override;
  void AfterDispatch(const std::string& channel) noexcept override;
  // The activity a full channel name is accounted to.
  CpuActivity ActivityOf(const std::string& channel) const;

 private:
  bus::Bus* bus_;
  CpuAccount* account_;
  std::map<std::string, CpuActivity, std::less<>> by_channel_;  // full names
};

// Messages and bytes of one channel, sent and received (bus counters).
struct ChannelTraffic {
  int64_t sent = 0, sent_bytes = 0, received = 0, received_bytes = 0;
};
using BusTraffic = std::map<std::string, ChannelTraffic>;
BusTraffic TrafficOf(const bus::Bus& bus);
// later - earlier, channel by channel (channels without traffic in between left out).
BusTraffic TrafficBetween(const BusTraffic& earlier, const BusTraffic& later);
// {"channels": {name: {"sent", "sent_bytes", "received", "received_bytes"}}, "total": {...}}.
nlohmann::json TrafficJson(const BusTraffic& traffic);

}  // namespace dempref

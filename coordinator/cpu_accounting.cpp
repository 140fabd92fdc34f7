#include "coordinator/cpu_accounting.hpp"

#include <time.h>

#include <cmath>
#include <stdexcept>
#include <vector>

namespace dempref {
namespace {

double ClockSeconds(clockid_t id) {
  timespec t{};
  clock_gettime(id, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

// The scopes open on this thread, innermost last.
struct Frame {
  CpuAccount* account;
  CpuActivity activity;
  double begin;     // thread CPU seconds when opened
  double children;  // seconds of the scopes opened inside it
};
thread_local std::vector<Frame> open_frames;

}  // namespace

const char* ToString(CpuActivity activity) {
  switch (activity) {
    case CpuActivity::kGrants:
      return "grants";
    case CpuActivity::kCandidates:
      return "candidates";
    case CpuActivity::kScoring:
      return "scoring";
    case CpuActivity::kRollouts:
      return "rollouts";
    case CpuActivity::kSampleSets:
      return "sample_sets";
    case CpuActivity::kHeartbeats:
      return "heartbeats";
    case CpuActivity::kInProcess:
      return "in_process";
    case CpuActivity::kOther:
      return "other";
  }
  return "?";
}

double CpuTimes::total() const {
  double sum = 0.0;
  for (double s : seconds) sum += s;
  return sum;
}

CpuTimes CpuTimes::operator-(const CpuTimes& earlier) const {
  CpuTimes out;
  for (std::size_t i = 0; i < seconds.size(); ++i) out.seconds[i] = seconds[i] - earlier.seconds[i];
  return out;
}

nlohmann::json CpuTimes::Json() const {
  nlohmann::json out = nlohmann::json::object();
  for (int i = 0; i < kNumCpuActivities; ++i)
    out[ToString(static_cast<CpuActivity>(i))] = seconds[static_cast<std::size_t>(i)];
  out["total"] = total();
  return out;
}

double ThreadCpuSeconds() { return ClockSeconds(CLOCK_THREAD_CPUTIME_ID); }
double ProcessCpuSeconds() { return ClockSeconds(CLOCK_PROCESS_CPUTIME_ID); }

CpuAccount::CpuAccount(std::function<double()> thread_clock) : clock_(std::move(thread_clock)) {
  if (!clock_) throw std::invalid_argument("CpuAccount: needs a clock");
}

void CpuAccount::Begin(CpuActivity activity) {
  open_frames.push_back(Frame{this, activity, clock_(), 0.0});
}

bool CpuAccount::End() {
  if (open_frames.empty() || open_frames.back().account != this) return false;
  const Frame frame = open_frames.back();
  open_frames.pop_back();
  const double elapsed = std::max(0.0, clock_() - frame.begin);
  Add(frame.activity, std::max(0.0, elapsed - frame.children));
  if (!open_frames.empty()) open_frames.back().children += elapsed;
  return true;
}

void CpuAccount::Add(CpuActivity activity, double seconds) {
  nanos_[static_cast<std::size_t>(activity)].fetch_add(std::llround(seconds * 1e9),
                                                       std::memory_order_relaxed);
}

CpuTimes CpuAccount::Snapshot() const {
  CpuTimes out;
  for (std::size_t i = 0; i < nanos_.size(); ++i)
    out.seconds[i] = 1e-9 * static_cast<double>(nanos_[i].load(std::memory_order_relaxed));
  return out;
}

ChannelCpuObserver::ChannelCpuObserver(bus::Bus* bus, CpuAccount* account,
                                       const std::map<std::string, CpuActivity>& by_short_channel)
    : bus_(bus), account_(account) {
  for (const auto& [name, activity] : by_short_channel) by_channel_[bus_->Channel(name)] = activity;
  bus_->set_dispatch_observer(this);
}

ChannelCpuObserver::~ChannelCpuObserver() { bus_->set_dispatch_observer(nullptr); }

CpuActivity ChannelCpuObserver::ActivityOf(const std::string& channel) const {
  const auto it = by_channel_.find(channel);
  return it == by_channel_.end() ? CpuActivity::kOther : it->second;
}

void ChannelCpuObserver::BeforeDispatch(const std::string& channel) noexcept {
  try {
    account_->Begin(ActivityOf(channel));
  } catch (...) {
    // Out of memory for the frame: this message goes unaccounted (AfterDispatch sees no frame).
  }
}

void ChannelCpuObserver::AfterDispatch(const std::string&) noexcept { account_->End(); }

BusTraffic TrafficOf(const bus::Bus& bus) {
  BusTraffic out;
  for (const auto& [channel, c] : bus.AllCounters())
    out[channel] = {c.published, c.published_bytes, c.received, c.received_bytes};
  return out;
}

BusTraffic TrafficBetween(const BusTraffic& earlier, const BusTraffic& later) {
  BusTraffic out;
  for (const auto& [channel, t] : later) {
    ChannelTraffic d = t;
    if (const auto it = earlier.find(channel); it != earlier.end()) {
      d.sent -= it->second.sent;
      d.sent_bytes -= it->second.sent_bytes;
      d.received -= it->second.received;
      d.received_bytes -= it->second.received_bytes;
    }
    if (d.sent != 0 || d.received != 0) out[channel] = d;
  }
  return out;
}

nlohmann::json TrafficJson(const BusTraffic& traffic) {
  nlohmann::json channels = nlohmann::json::object();
  ChannelTraffic total;
  for (const auto& [channel, t] : traffic) {
    channels[channel] = {{"sent", t.sent},
                         {"sent_bytes", t.sent_bytes},
                         {"received", t.received},
                         {"received_bytes", t.received_bytes}};
    total.sent += t.sent;
    total.sent_bytes += t.sent_bytes;
    total.received += t.received;
    total.received_bytes += t.received_bytes;
  }
  return {{"channels", channels},
          {"total",
           {{"sent", total.sent},
            {"sent_bytes", total.sent_bytes},
            {"received", total.received},
            {"received_bytes", total.received_bytes}}}};
}

}  // namespace dempref

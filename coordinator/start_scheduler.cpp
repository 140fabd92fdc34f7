#include "coordinator/start_scheduler.hpp"

#include <algorithm>

namespace dempref {

void StartScheduler::Begin(int total_starts, double now) {
  total_starts_ = std::max(0, total_starts);
  pool_.clear();
  for (int k = 0; k < total_starts_; ++k) pool_.push_back(k);
  outstanding_.clear();
  grantees_.clear();
  ever_granted_.assign(static_cast<std::size_t>(total_starts_), 0);
  done_.assign(static_cast<std::size_t>(total_starts_), 0);
  result_lost_.assign(static_cast<std::size_t>(total_starts_), 0);
  done_count_ = 0;
  last_progress_ = now;
  closed_ = false;
}

StartScheduler::Grant StartScheduler::GrantTo(const std::string& worker_id, int max_starts,
                                              double now, const WorkerPredicate& is_available,
                                              int64_t request_seq) {
  Grant grant;
  // Past max_workers, a worker not yet granted anything in this request gets nothing (and is
  // told none are left for it, so it does not ask again at once).
  bool shut_out = closed_;
  if (!shut_out && max_workers_ > 0 && grantees_.count(worker_id) == 0) {
    int holding = 0;
    for (const std::string& id : grantees_) holding += is_available(id) ? 1 : 0;
    shut_out = holding >= max_workers_;
  }
  const int n = shut_out ? 0 : std::min(max_starts, static_cast<int>(pool_.size()));
  if (n > 0) {
    grantees_.insert(worker_id);
    last_progress_ = now;
  }
  for (int i = 0; i < n; ++i) {
    const int start = pool_.front();
    pool_.pop_front();
    grant.starts.push_back(start);
    outstanding_[start] = Held{worker_id, now, request_seq};
    ever_granted_[static_cast<std::size_t>(start)] = 1;
  }
  grant.starts_remaining = shut_out ? 0 : static_cast<int>(pool_.size());
  return grant;
}

std::optional<StartScheduler::GivenBack> StartScheduler::GiveBack(int start, const char* reason) {
  const auto it = outstanding_.find(start);
  if (it == outstanding_.end() || IsDone(start)) return std::nullopt;
  GivenBack back{start, reason, it->second.worker};
  outstanding_.erase(it);
  pool_.push_front(start);
  return back;
}

std::vector<StartScheduler::GivenBack> StartScheduler::Reap(double now,
                                                            const WorkerPredicate& is_lost) {
  std::vector<std::pair<int, const char*>> due;
  for (const auto& [start, held] : outstanding_) {
    if (is_lost(held.worker)) {
      due.emplace_back(start, kWorkerLost);
    } else if (now - held.since > GrantTimeout()) {
      due.emplace_back(start, kOverdue);
    }
  }
  std::vector<GivenBack> back;
  for (const auto& [start, reason] : due) {
    if (auto b = GiveBack(start, reason)) back.push_back(std::move(*b));
  }
  return back;
}

std::vector<StartScheduler::GivenBack> StartScheduler::TakeBackNotHeld(const std::string& worker_id,
                                                                       double now) {
  std::vector<int> due;
  for (const auto& [start, held] : outstanding_) {
    if (held.worker == worker_id && now - held.since > options_.not_held_seconds)
      due.push_back(start);
  }
  std::vector<GivenBack> back;
  for (int start : due) {
    if (auto b = GiveBack(start, kNotHeld)) back.push_back(std::move(*b));
  }
  return back;
}

std::vector<StartScheduler::GivenBack> StartScheduler::TakeBackSent(
    const std::string& worker_id, const std::vector<int32_t>& starts, int64_t last_grant_seq) {
  std::vector<GivenBack> back;
  for (const int32_t start : starts) {
    if (!InRange(start) || result_lost_[static_cast<std::size_t>(start)] >= kMaxResultLostTakeBacks)
      continue;
    const auto it = outstanding_.find(start);
    if (it == outstanding_.end() || it->second.worker != worker_id ||
        it->second.request_seq > last_grant_seq)
      continue;
    if (auto b = GiveBack(start, kResultLost)) {
      ++result_lost_[static_cast<std::size_t>(start)];
      back.push_back(std::move(*b));
    }
  }
  return back;
}

std::optional<StartScheduler::GivenBack> StartScheduler::TakeBackRejected(
    int start, const std::string& worker_id) {
  const auto it = outstanding_.find(start);
  if (it == outstanding_.end() || it->second.worker != worker_id) return std::nullopt;
  return GiveBack(start, kRejected);
}

void StartScheduler::ForgetHolder(const std::string& worker_id) {
  for (auto& [start, held] : outstanding_) {
    if (held.worker == worker_id) held.worker.clear();
  }
}

bool StartScheduler::MarkDone(int start, double now) {
  if (!InRange(start) || IsDone(start)) return false;
  done_[static_cast<std::size_t>(start)] = 1;
  ++done_count_;
  outstanding_.erase(start);
  pool_.erase(std::remove(pool_.begin(), pool_.end(), start), pool_.end());
  last_progress_ = now;
  return true;
}

void StartScheduler::NoteStartSeconds(double seconds) {
  longest_start_seconds_ = std::max(longest_start_seconds_, seconds);
}

double StartScheduler::GrantTimeout() const {
  if (options_.grant_timeout_seconds > 0.0) return options_.grant_timeout_seconds;
  return std::max(kMinAutomaticGrantTimeout, kAutomaticGrantTimeoutFactor * longest_start_seconds_);
}

bool StartScheduler::Stalled(double now) const {
  return !pool_.empty() && outstanding_.empty() && now - last_progress_ > options_.stall_seconds;
}

std::vector<int> StartScheduler::NotDone() const {
  std::vector<int> rest;
  for (int k = 0; k < total_starts_; ++k) {
    if (!IsDone(k)) rest.push_back(k);
  }
  return rest;
}

std::optional<std::string> StartScheduler::HolderOf(int start) const {
  const auto it = outstanding_.find(start);
  if (it == outstanding_.end()) return std::nullopt;
  return it->second.worker;
}

std::vector<std::string> StartScheduler::Holders() const {
  std::vector<std::string> holders;
  holders.reserve(outstanding_.size());
  for (const auto& [start, held] : outstanding_) holders.push_back(held.worker);
  return holders;
}

}  // namespace dempref

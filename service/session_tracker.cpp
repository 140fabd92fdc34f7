#include "service/session_tracker.hpp"

#include <algorithm>

namespace dempref {

bool SessionTracker::WasEnded(int64_t session_id) const {
  return std::find(ended_ids_.begin(), ended_ids_.end(), session_id) != ended_ids_.end();
}

SessionTracker::Verdict SessionTracker::Offer(int64_t session_id, double now) {
  if (session_id == 0) return Verdict::kOther;
  if (session_id == current_ && !ended_) {
    last_heard_ = now;
    return Verdict::kCurrent;
  }
  if (WasEnded(session_id)) return Verdict::kEnded;
  const bool free = current_ == 0 || ended_ || now - last_heard_ > timeout_;
  if (!free) return Verdict::kOther;
  current_ = session_id;
  last_heard_ = now;
  ended_ = false;
  ++adoptions_;
  return Verdict::kAdopted;
}

void SessionTracker::End(int64_t session_id) {
  if (session_id == 0 || session_id != current_) return;
  ended_ = true;
  if (!WasEnded(session_id)) ended_ids_.push_back(session_id);
  while (ended_ids_.size() > 16) ended_ids_.pop_front();
}

}  // namespace dempref

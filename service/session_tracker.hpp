#pragma once
// Which coordinator run (session_id) a worker or an interface serves. The first session heard is
// adopted; another session is taken over only once the current one has been silent for a timeout
// or said it is done, so a stray message with another session id (a previous run, garbage, a second
// session on the same channels) never pulls a process away from a live session.

#include <cstdint>
#include <deque>

namespace dempref {

class SessionTracker {
 public:
  enum class Verdict {
    kCurrent,  // the session being served
    kAdopted,  // a new session, served from now on (the caller resets its state)
    kOther,    // another session: drop the message
    kEnded,    // a session that said it is done (its last status messages): ignore quietly
  };

  // timeout_seconds > 0: silence after which the current session may be replaced.
  explicit SessionTracker(double timeout_seconds) : timeout_(timeout_seconds) {}

  // For messages that may start a session (query_request_t, session_status_t, query_t); `now` is
  // steady-clock seconds. Refreshes the current session.
  Verdict Offer(int64_t session_id, double now);
  // For the other messages: whether session_id is the session being served (no adoption).
  bool IsCurrent(int64_t session_id) const {
    return session_id != 0 && session_id == current_ && !ended_;
  }
  // The current session said it is done (or stopped): the next session is adopted at once and this
  // one is never adopted again.
  void End(int64_t session_id);

  // 0 = none yet (or the last one ended).
  int64_t current() const { return ended_ ? 0 : current_; }
  int64_t adoptions() const { return adoptions_; }

 private:
  bool WasEnded(int64_t session_id) const;

  double timeout_;
  int64_t current_ = 0;
  double last_heard_ = 0.0;
  bool ended_ = false;
  int64_t adoptions_ = 0;
  std::deque<int64_t> ended_ids_;  // the last few sessions that ended
};

}  // namespace dempref

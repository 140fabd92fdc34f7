#pragma once
// Following one session, as workers and interfaces do: SessionTracker's verdicts turned into what
// the follower does with each message (adopt a new session and reset, drop another session's
// message and count it, ignore an ended session's last messages quietly, leave a session that
// says it is done), with the log lines that go with them. Pure logic over an injected `now` like
// SessionTracker: the owner brings the clock and the effects (hooks), so tests need no bus.

#include <cstdint>
#include <functional>
#include <string>
#include <string_view>

#include "bus/messages.hpp"
#include "service/session_tracker.hpp"

namespace dempref {

// What a follower asks its owner to do; any of them may be empty.
struct SessionFollowerHooks {
  // A new session is served from now on: forget everything of the previous one.
  std::function<void(int64_t session_id)> on_adopt;
  // The session served said it is done (state "done" or "stopped"); once per session.
  std::function<void(int64_t session_id, const std::string& state)> on_end;
  // A message of a session not served: count it (Bus::CountDrop(channel, "other_session", detail)).
  std::function<void(std::string_view channel, const std::string& detail)> on_other_session;
};

class SessionFollower {
 public:
  // owner names the process in log lines ("worker host:12:ab34"); timeout_seconds > 0 is the
  // silence after which another session may take over (SessionTracker).
  SessionFollower(std::string owner, double timeout_seconds, SessionFollowerHooks hooks);

  // A message that may start a session (query_request_t, query_t) heard at steady time `now`:
  // true when it belongs to the session served, adopted first if it is new. `what` names the
  // message in the drop detail ("request", "query").
  bool Offer(int64_t session_id, double now, std::string_view channel, std::string_view what);
  // A session_status_t: Offer(), and for "done" or "stopped" on_end, after which the next session
  // is adopted at once. True when it belongs to the session served (its last status included).
  bool OfferStatus(const dempref_lcm::session_status_t& msg, double now);
  // A message that never starts a session (grant, chunk, acknowledgement): true when it belongs
  // to the session served; otherwise counted as another session's.
  bool Accept(int64_t session_id, std::string_view channel, std::string_view what);

  // The session served; 0 = none (yet, or since the last one ended).
  int64_t current() const { return tracker_.current(); }
  int64_t adoptions() const { return tracker_.adoptions(); }
  // Sessions served that said they are done.
  int64_t sessions_ended() const { return sessions_ended_; }

 private:
  void DropOther(int64_t session_id, std::string_view channel, std::string_view what) const;

  std::string owner_;
  SessionTracker tracker_;
  SessionFollowerHooks hooks_;
  int64_t sessions_ended_ = 0;
};

}  // namespace dempref

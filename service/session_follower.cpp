#include "service/session_follower.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <utility>

#include "bus/ids.hpp"

namespace dempref {

SessionFollower::SessionFollower(std::string owner, double timeout_seconds,
                                 SessionFollowerHooks hooks)
    : owner_(std::move(owner)), tracker_(timeout_seconds), hooks_(std::move(hooks)) {}

void SessionFollower::DropOther(int64_t session_id, std::string_view channel,
                                std::string_view what) const {
  if (!hooks_.on_other_session) return;
  const int64_t current = tracker_.current();
  hooks_.on_other_session(
      channel, fmt::format("{} of session {} while serving {}", what, bus::Hex(session_id),
                           current == 0 ? "none" : bus::Hex(current)));
}

bool SessionFollower::Offer(int64_t session_id, double now, std::string_view channel,
                            std::string_view what) {
  switch (tracker_.Offer(session_id, now)) {
    case SessionTracker::Verdict::kCurrent:
      return true;
    case SessionTracker::Verdict::kAdopted:
      if (hooks_.on_adopt) hooks_.on_adopt(session_id);
      spdlog::info("{}: serving session {}", owner_, bus::Hex(session_id));
      return true;
    case SessionTracker::Verdict::kEnded:
      return false;  // the last messages of a session that said it is done
    case SessionTracker::Verdict::kOther:
      break;
  }
  DropOther(session_id, channel, what);
  return false;
}

bool SessionFollower::OfferStatus(const dempref_lcm::session_status_t& msg, double now) {
  if (!Offer(msg.session_id, now, bus::kSessionStatusChannel, "status")) return false;
  if (msg.state == "done" || msg.state == "stopped") {
    spdlog::info("{}: session {} is {}", owner_, bus::Hex(msg.session_id), msg.state);
    ++sessions_ended_;
    if (hooks_.on_end) hooks_.on_end(msg.session_id, msg.state);
    tracker_.End(msg.session_id);
  }
  return true;
}

bool SessionFollower::Accept(int64_t session_id, std::string_view channel, std::string_view what) {
  if (tracker_.IsCurrent(session_id)) return true;
  DropOther(session_id, channel, what);
  return false;
}

}  // namespace dempref

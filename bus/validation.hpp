#pragma once
// Stateless checks of every message: sizes against declared dimensions, finiteness (NaN and Inf
// are rejected), ranges and text limits, so a hostile or corrupted message is refused with a
// reason before any handler sees it. Each returns false and, when why != nullptr, sets *why to
// "<type>.<field>: <what is wrong>". The ranges are the ones documented in lcmtypes/*.lcm.

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "bus/messages.hpp"

namespace dempref::bus {

// Limits shared by the checks (and by senders that want to stay inside them).
inline constexpr int kMaxIdLength = 128;      // worker_id, interface_id
inline constexpr int kMaxHostLength = 255;    // worker_heartbeat_t.host
inline constexpr int kMaxNameLength = 64;     // domain, optimizer, objective, state
inline constexpr int kMaxTextLength = 4096;   // status and message texts
inline constexpr int kMaxExcerptLength = 64;  // hostile text quoted in a log line or an error
inline constexpr int kMaxSettingsJsonBytes = 1 << 20;       // domain / optimizer options JSON
inline constexpr int kMaxTrajectoriesJsonBytes = 16 << 20;  // query_t.trajectories_json
inline constexpr int kMaxFeatureDim = 1024;
inline constexpr int kMinOptions = 2;
inline constexpr int kMaxOptions = 32;
inline constexpr int kMaxDecisionDim = 1000000;  // x_dim, fixed_x_dim
inline constexpr int kMaxTotalStarts = 1000000;
inline constexpr int kMaxStartsPerGrant = 4096;        // work_request/grant
inline constexpr int kMaxSentStartsPerHeartbeat = 64;  // worker_heartbeat_t.sent_starts
inline constexpr int kMaxValuesPerChunk = 1 << 20;
inline constexpr int kMaxResendIndices = 65536;
inline constexpr int kMaxDomains = 64;
inline constexpr int kMaxThreads = 4096;

// Which bytes a text may hold. The checks below and SanitizeText() use the same rules, so a
// sanitised text always passes the check of its field.
enum class TextRule {
  kId,         // printable ASCII without spaces (worker_id, interface_id)
  kLine,       // no control characters (host, state); bytes >= 0x80 pass
  kMultiline,  // kLine plus '\n', '\r' and '\t' (status and message texts)
  kDisplay,    // printable ASCII on one line: text from elsewhere on its way into a log line or
               // onto a terminal (no escape sequences, no forged lines)
};

// Whether `rule` lets byte c into a text.
bool IsAllowedByte(unsigned char c, TextRule rule);

// The one sanitiser of texts for the wire, logs and terminals: text cut to at most max_bytes
// (a cut text ends in "..." when max_bytes >= 3) with every byte `rule` forbids replaced by '_'
// (kId) or '?' (the others). Use the field's limit above as max_bytes.
std::string SanitizeText(std::string_view text, std::size_t max_bytes, TextRule rule);

// The check SanitizeText() satisfies: length in [min_bytes, max_bytes] and only allowed bytes.
// False with *why (when not null) saying what is wrong, e.g. "control character 0x1b at byte 3".
bool IsValidText(std::string_view text, std::size_t min_bytes, std::size_t max_bytes, TextRule rule,
                 std::string* why);

bool IsValid(const dempref_lcm::worker_heartbeat_t& msg, std::string* why);
// Also recomputes chunk_checksum, so a corrupted chunk is caught here.
bool IsValid(const dempref_lcm::sample_chunk_t& msg, std::string* why);
bool IsValid(const dempref_lcm::sample_resend_t& msg, std::string* why);
bool IsValid(const dempref_lcm::query_request_t& msg, std::string* why);
bool IsValid(const dempref_lcm::work_request_t& msg, std::string* why);
bool IsValid(const dempref_lcm::work_grant_t& msg, std::string* why);
bool IsValid(const dempref_lcm::candidate_t& msg, std::string* why);
bool IsValid(const dempref_lcm::query_t& msg, std::string* why);
bool IsValid(const dempref_lcm::answer_t& msg, std::string* why);
bool IsValid(const dempref_lcm::answer_ack_t& msg, std::string* why);
bool IsValid(const dempref_lcm::session_status_t& msg, std::string* why);

// True for candidate_t statuses that must carry x and features (converged, not converged,
// deadline). STATUS_FAILED may carry them too (the best point a failed solver evaluated).
bool IsUsableStatus(int8_t status);

}  // namespace dempref::bus

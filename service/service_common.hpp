#pragma once
// Small pieces every process of the distributed service shares: bus counters as JSON (for the
// stats files the tests read), stop signals, and the default LCM URL inside a private namespace.

#include <atomic>
#include <map>
#include <nlohmann/json.hpp>
#include <string>

#include "bus/bus.hpp"

namespace dempref {

// {"<full channel>": {"received", "received_bytes", "handled", "decode_failures", "invalid",
// "unauthenticated", "authenticated_senders", "handler_exceptions", "published", "published_bytes",
// "publish_failures", "drops": {reason: n}, "last_problem"}}.
nlohmann::json BusCountersJson(const bus::Bus& bus);

// Sum over channels of every drop the bus counted: decode failures, invalid messages, handler
// exceptions, publish failures and owners' drops (what garbage costs).
int64_t TotalRejected(const bus::Bus& bus);

// Makes SIGINT and SIGTERM set the returned flag instead of killing the process, so services can
// write their stats and leave cleanly. Idempotent.
std::atomic<bool>& InstallStopSignals();

// This machine's name as heartbeats carry it (gethostname through bus::SanitizeText with the host
// field's rule and limit; "unknown" when it cannot be read).
std::string LocalHostName();

// Writes json to path atomically (a temporary file, then rename); empty path = nothing.
void WriteStatsFile(const std::string& path, const nlohmann::json& json);

// Sets up spdlog for a service: "[name] message" on stderr at the given level ("info", "debug",
// "warn"). Throws std::invalid_argument for an unknown level.
void ConfigureServiceLog(const std::string& name, const std::string& level);

}  // namespace dempref

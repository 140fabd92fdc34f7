#pragma once
// Clocks and ids every message needs.

#include <cstdint>
#include <string>

namespace dempref::bus {

// Microseconds since the Unix epoch (the utime of every message).
int64_t NowUtime();

// A random non-zero positive session id for one coordinator run, so messages of another session or
// of a previous run are recognised.
int64_t NewSessionId();

// An id (session ids above all) as every log line and error message writes it: 16 hex digits.
std::string Hex(int64_t id);

// "host:pid:xxxx" (xxxx random hex): unique per process, for worker_id / interface_id.
std::string MakeProcessId();

}  // namespace dempref::bus

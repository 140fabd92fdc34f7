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

// "host:pid:xxxx" (xxxx random hex): unique per process, for worker_id / interface_id.
std::string MakeProcessId();

}  // namespace dempref::bus

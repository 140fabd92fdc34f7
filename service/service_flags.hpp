#pragma once
// What every process on the bus shares at its command line: the bus flags (--url, --prefix,
// --allow-network, --log-level) and the guard around main() that turns an escaped exception into
// "<program>: error: ..." and exit code 2. Header-only, for executables that link CLI11.

#include <CLI/CLI.hpp>
#include <cstdio>
#include <exception>
#include <string>
#include <utility>

#include "bus/bus.hpp"
#include "service/service_common.hpp"

namespace dempref {

struct ServiceFlags {
  // A service never lets a handler's exception end it: the bus counts it and goes on.
  explicit ServiceFlags(std::string default_log_level = "info")
      : log_level(std::move(default_log_level)) {
    bus.rethrow_handler_exceptions = false;
  }

  void AddTo(CLI::App& app) {
    app.add_option("--url", bus.url, "LCM URL (default $LCM_DEFAULT_URL, else LCM's udpm default)");
    app.add_option("--prefix", bus.channel_prefix,
                   "channel prefix (one per session on a shared bus)");
    app.add_flag("--allow-network", allow_network,
                 "allow LCM URLs outside this project's network rule (real multi-machine "
                 "deployments)");
    app.add_option("--log-level", log_level, "trace, debug, info, warn, error");
  }

  // After parsing: sets up the log as `service` and returns the bus options, with the network rule
  // enforced unless --allow-network was given.
  bus::BusOptions Apply(const std::string& service) {
    ConfigureServiceLog(service, log_level);
    bus.enforce_network_policy = !allow_network;
    return bus;
  }

  bus::BusOptions bus;
  bool allow_network = false;
  std::string log_level;
};

// Runs body(); an exception that escapes it is printed on stderr and gives exit code 2.
template <typename Body>
int GuardedMain(const char* program, Body&& body) {
  try {
    return body();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: error: %s\n", program, e.what());
    return 2;
  }
}

}  // namespace dempref

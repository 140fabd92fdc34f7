#pragma once
// What every process on the bus shares at its command line: the bus flags (--url, --prefix,
// --allow-network, --key-file, --insecure, --log-level) and the guard around main() that turns an
// escaped exception into
// "<program>: error: ..." and exit code 2. Header-only, for executables that link CLI11.

#include <CLI/CLI.hpp>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <memory>
#include <stdexcept>
#include <string>
#include <utility>

#include "bus/bus.hpp"
#include "bus/net_policy.hpp"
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
    app.add_option("--key-file", key_file,
                   "deployment key (`dempref keygen PATH`; default $" +
                       std::string(bus::kKeyFileEnv) +
                       "): sign every message, accept only ones signed with it");
    app.add_flag("--insecure", insecure,
                 "run without a key: messages go out unsigned and any message is believed");
    app.add_option("--log-level", log_level, "trace, debug, info, warn, error");
  }

  // After parsing: sets up the log as `service` and returns the bus options, with the network rule
  // enforced unless --allow-network was given and the key read (--key-file, else $DEMPREF_KEY_FILE)
  // unless --insecure was (or the URL is memq://, in-process only). Throws std::invalid_argument
  // when neither gives a key, and std::runtime_error for a key file that is missing, malformed or
  // readable by others.
  bus::BusOptions Apply(const std::string& service) {
    ConfigureServiceLog(service, log_level);
    bus.enforce_network_policy = !allow_network;
    if (insecure && !key_file.empty()) {
      throw std::invalid_argument("--key-file and --insecure contradict each other: give one");
    }
    if (!insecure) {
      const char* env = std::getenv(bus::kKeyFileEnv);
      const std::string path = !key_file.empty() ? key_file : (env != nullptr ? env : "");
      // memq:// never leaves the process: nobody else can send on it, so it needs no key.
      if (path.empty() && bus::EffectiveLcmUrl(bus.url).rfind("memq://", 0) == 0) return bus;
      if (path.empty()) {
        throw std::invalid_argument(
            std::string("no key: give --key-file PATH (make one with `dempref keygen PATH`) or "
                        "set ") +
            bus::kKeyFileEnv + "; --insecure runs without authentication (a private bus only)");
      }
      bus.key = std::make_shared<const bus::AuthKey>(bus::AuthKey::ReadFile(path));
    }
    return bus;
  }

  bus::BusOptions bus;
  bool allow_network = false;
  std::string key_file;
  bool insecure = false;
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

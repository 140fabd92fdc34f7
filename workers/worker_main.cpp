// dempref-worker: a query-optimisation worker of the distributed service (see the README section
// "The distributed service"). Runs until SIGINT/SIGTERM, then writes --stats and exits 0.

#include <spdlog/spdlog.h>

#include <CLI/CLI.hpp>
#include <cstdio>

#include "bus/bus.hpp"
#include "workers/service_common.hpp"
#include "workers/worker.hpp"

namespace dempref {
namespace {

int Main(int argc, char** argv) {
  CLI::App app{"DemPref query-optimisation worker (LCM)"};
  bus::BusOptions bus_options;
  bus_options.rethrow_handler_exceptions = false;
  WorkerOptions options;
  std::string stats_path, log_level = "info";
  bool allow_network = false;
  app.add_option("--url", bus_options.url,
                 "LCM URL (default $LCM_DEFAULT_URL, else LCM's udpm default)");
  app.add_option("--prefix", bus_options.channel_prefix,
                 "channel prefix (one per session on a shared bus)");
  app.add_option("--id", options.worker_id, "worker id (default host:pid:random)");
  app.add_option("--threads", options.threads, "optimisation threads (0 = one per core)");
  app.add_option("--heartbeat", options.heartbeat_seconds, "heartbeat period, seconds");
  app.add_option("--session-timeout", options.session_timeout_seconds,
                 "seconds of silence after which another session may be served");
  app.add_option("--chunk-loss", options.chunk_loss,
                 "test knob: drop this fraction of sample chunks");
  app.add_option("--seed", options.seed, "seed of --chunk-loss");
  app.add_option("--start-delay", options.start_delay_seconds,
                 "test knob: seconds to wait before each start, like a slow machine");
  app.add_option("--host", options.host, "host name shown in heartbeats");
  app.add_option("--stats", stats_path, "JSON stats file written on exit");
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error");
  app.add_flag(
      "--allow-network", allow_network,
      "allow LCM URLs outside this project's network rule (real multi-machine deployments)");
  CLI11_PARSE(app, argc, argv);
  ConfigureServiceLog("worker", log_level);
  bus_options.enforce_network_policy = !allow_network;
  std::atomic<bool>& stop = InstallStopSignals();
  bus::Bus bus(bus_options);
  Worker worker(&bus, options);
  spdlog::info("worker {} listening on {} (prefix '{}')", worker.id(), bus.url(),
               bus_options.channel_prefix);
  worker.Run(stop);
  spdlog::info("worker {} stopping: {} starts done", worker.id(), worker.stats().starts_done);
  WriteStatsFile(stats_path, worker.StatsJson());
  return 0;
}

}  // namespace
}  // namespace dempref

int main(int argc, char** argv) {
  try {
    return dempref::Main(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "dempref-worker: error: %s\n", e.what());
    return 2;
  }
}

// dempref-worker: a query-optimisation worker of the distributed service (see the README section
// "The distributed service"). Runs until SIGINT/SIGTERM, then writes --stats and exits 0.

#include <spdlog/spdlog.h>

#include <CLI/CLI.hpp>
#include <cstdio>

#include "bus/bus.hpp"
#include "service/service_common.hpp"
#include "service/service_flags.hpp"
#include "workers/worker.hpp"

namespace dempref {
namespace {

int Main(int argc, char** argv) {
  CLI::App app{"DemPref query-optimisation worker (LCM)"};
  ServiceFlags service;
  WorkerOptions options;
  std::string stats_path;
  service.AddTo(app);
  app.add_option("--id", options.worker_id, "worker id (default host:pid:random)");
  app.add_option("--threads", options.threads, "optimisation threads (0 = one per core)");
  app.add_option("--heartbeat", options.heartbeat_seconds, "heartbeat period, seconds");
  app.add_option("--session-timeout", options.session_timeout_seconds,
                 "seconds of silence after which another session may be served");
  app.add_option("--chunk-loss", options.chunk_loss,
                 "test knob: drop this fraction of sample chunks");
  app.add_option("--seed", options.seed, "seed of --chunk-loss and of the simulated start times");
  std::string simulate, start_times = DefaultStartTimesPath();
  app.add_option("--simulate-start-seconds", simulate,
                 "SIMULATION for scaling measurements (docs/scaling.md): compute nothing; each "
                 "start waits this long and returns one real candidate replayed. A number "
                 "(seconds), a domain (its measured start times in --start-times) or FILE:DOMAIN");
  app.add_option("--start-times", start_times,
                 "measured start times for --simulate-start-seconds DOMAIN")
      ->capture_default_str();
  app.add_option("--start-delay", options.start_delay_seconds,
                 "test knob: seconds to wait before each start, like a slow machine");
  app.add_option("--slowdown", options.slowdown,
                 "test knob: each start takes this many times as long, like a slower machine");
  app.add_option("--test-clock-offset", options.clock_offset_seconds,
                 "test knob: this machine's wall clock is this many seconds ahead (< 0: behind)");
  app.add_option("--host", options.host, "host name shown in heartbeats");
  app.add_option("--stats", stats_path, "JSON stats file written on exit");
  CLI11_PARSE(app, argc, argv);
  const bus::BusOptions bus_options = service.Apply("worker");
  if (!simulate.empty()) options.simulate = StartTimeDistribution::Parse(simulate, start_times);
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
  return dempref::GuardedMain("dempref-worker", [&] { return dempref::Main(argc, argv); });
}

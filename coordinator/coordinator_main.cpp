// dempref-coordinator: runs a learning session whose queries are optimised by dempref-worker
// processes and answered by an interface process (dempref-human, dempref-terminal), all over LCM.
// See the README section "The distributed service".

#include <spdlog/spdlog.h>

#include <CLI/CLI.hpp>
#include <cstdio>
#include <memory>
#include <stdexcept>

#include "bus/bus.hpp"
#include "bus/ids.hpp"
#include "coordinator/distributed_query_generator.hpp"
#include "coordinator/lcm_answer_source.hpp"
#include "coordinator/status_publisher.hpp"
#include "domains/trajectory_io.hpp"
#include "service/service_common.hpp"
#include "service/service_flags.hpp"
#include "session/session.hpp"
#include "session/session_flags.hpp"

namespace dempref {
namespace {

// Thrown from the pump loops when SIGINT/SIGTERM arrived.
struct Interrupted : std::runtime_error {
  Interrupted() : std::runtime_error("interrupted by a signal") {}
};

int Main(int argc, char** argv) {
  CLI::App app{
      "DemPref coordinator: a learning session over LCM (workers optimise, an interface answers)"};
  std::string result_path, interface = "lcm";
  SessionFlags flags;
  bool in_process = false;
  int wait_workers = 0;
  double wait_seconds = 10.0, linger_seconds = 1.0, deadline = 0.0;
  ServiceFlags service;
  DistributedQueryGeneratorOptions generator_options;
  LcmAnswerSourceOptions answer_options;

  flags.AddTo(&app);  // --threads: in-process optimisation (fallback, --in-process)
  app.add_option("--deadline", deadline, "per-query optimisation deadline, seconds (0 = none)");
  app.add_option("--result", result_path,
                 "JSON result: records, generator and answer counters, bus counters");
  app.add_option("--interface", interface,
                 "lcm (an interface process answers) or simulated (in this process)")
      ->check(CLI::IsMember({"lcm", "simulated"}));
  app.add_flag("--in-process", in_process, "optimise queries in this process (no workers)");
  app.add_option("--wait-workers", wait_workers,
                 "before the first query, wait for this many workers");
  app.add_option("--wait-seconds", wait_seconds, "how long --wait-workers waits at most");
  app.add_option("--heartbeat-timeout", generator_options.heartbeat_timeout_seconds,
                 "seconds without a heartbeat after which a worker's starts are granted again");
  app.add_option("--no-worker-seconds", generator_options.no_worker_seconds,
                 "seconds without any worker after which queries are optimised in-process");
  app.add_option("--stall-seconds", generator_options.stall_seconds,
                 "seconds of pending starts nobody takes before they run in-process");
  app.add_option("--grant-timeout", generator_options.grant_timeout_seconds,
                 "seconds after which a held start is granted again (0 = automatic)");
  app.add_option("--answer-timeout", answer_options.timeout_seconds,
                 "seconds to wait for an answer (0 = forever)");
  app.add_option("--linger", linger_seconds,
                 "seconds to keep acknowledging late answers at the end");
  service.AddTo(app);
  CLI11_PARSE(app, argc, argv);
  const bus::BusOptions bus_options = service.Apply("coordinator");
  if (deadline > 0.0) generator_options.deadline_seconds = deadline;

  const SessionOptions options = flags.Options();

  std::atomic<bool>& stop = InstallStopSignals();
  auto check_stop = [&stop]() {
    if (stop.load()) throw Interrupted();
  };
  bus::Bus bus(bus_options);
  const int64_t session_id = bus::NewSessionId();
  spdlog::info(
      "coordinator: session {} on {} (prefix '{}'): {} on {}, {} queries of {} options, {} "
      "samples, "
      "{} starts",
      bus::Hex(session_id), bus.url(), bus_options.channel_prefix, ToString(options.objective),
      options.domain, options.num_queries, options.num_options, options.sampler.num_samples,
      options.optimizer.num_starts);
  StatusPublisher status(&bus, session_id, options.domain, options.num_queries);

  std::unique_ptr<DistributedQueryGenerator> distributed;
  InProcessQueryGenerator local;
  QueryGenerator* generator = &local;
  if (!in_process) {
    distributed = std::make_unique<DistributedQueryGenerator>(&bus, session_id, generator_options);
    distributed->set_poll_hook(check_stop);
    generator = distributed.get();
  }
  std::unique_ptr<LcmAnswerSource> lcm_answers;
  std::unique_ptr<AnswerSource> simulated;
  AnswerSource* answer_source = nullptr;
  const Eigen::VectorXd w_true = options.w_true.size() > 0
                                     ? Eigen::VectorXd(options.w_true.normalized())
                                     : DefaultTrueWeight(options.domain);
  if (interface == "lcm") {
    lcm_answers = std::make_unique<LcmAnswerSource>(&bus, session_id, options.domain,
                                                    options.domain_options, answer_options);
    lcm_answers->set_poll_hook(check_stop);
    lcm_answers->set_on_ask([&status](const ShownQuery& q) {
      status.SetState("waiting_for_answer", "query " + std::to_string(q.query_index));
    });
    answer_source = lcm_answers.get();
  } else {
    simulated = MakeSimulatedAnswerSource(options, w_true);
    answer_source = simulated.get();
  }

  Session session(options, generator, answer_source);
  if (distributed) distributed->set_samples(&session.samples());
  nlohmann::json result = {
      {"session_id", session_id}, {"options", options.ToJson()}, {"completed", false}};
  auto write_result = [&](const std::string& error) {
    if (result_path.empty()) return;
    result["records"] = IterationRecordsJson(session.records());
    result["w_true"] = VectorToJson(session.w_true());
    if (distributed) result["generator"] = distributed->StatsJson();
    if (lcm_answers) result["answers"] = lcm_answers->StatsJson();
    result["bus"] = BusCountersJson(bus);
    result["error"] = error;
    WriteStatsFile(result_path, result);
  };
  auto print = [](const IterationRecord& r) {
    std::printf("%5d %7.4f %9.3f %9.4f %6d  %s\n", r.iteration, r.m, r.query_seconds, r.objective,
                r.starts_done, FormatAnswer(r.answer).c_str());
    std::fflush(stdout);
  };

  int exit_code = 0;
  try {
    status.SetState("demonstrations");
    session.Start();
    std::printf("%5s %7s %9s %9s %6s  %s\n", "query", "m", "query_s", "objective", "starts",
                "answer");
    print(session.records().back());
    status.SetM(session.records().back().m);
    status.SetProgress(0, 0);
    if (distributed && wait_workers > 0) {
      status.SetState("waiting_for_workers");
      const int n = distributed->WaitForWorkers(wait_workers, wait_seconds);
      if (n < wait_workers) {
        spdlog::warn("coordinator: {} of {} worker(s) after {:.1f} s; going on", n, wait_workers,
                     wait_seconds);
      } else {
        spdlog::info("coordinator: {} worker(s) ready", n);
      }
    }
    for (int q = 0; q < options.num_queries; ++q) {
      check_stop();
      status.SetState("generating", "query " + std::to_string(q + 1));
      if (distributed) status.SetWorkersAlive(distributed->AvailableWorkers());
      const IterationRecord& r = session.Step();
      print(r);
      status.SetM(r.m);
      status.SetProgress(r.iteration, r.iteration);
    }
    const IterationRecord& last = session.records().back();
    std::printf("result: m = %.4f after %d queries (session %s)\n", last.m, last.iteration,
                bus::Hex(session_id).c_str());
    std::fflush(stdout);
    result["completed"] = true;
    status.SetState("done");
    // Late resends of the last answer still get their acknowledgement.
    if (distributed) {
      distributed->Pump(linger_seconds);
    } else {
      const double end = SteadyNow() + linger_seconds;
      while (SteadyNow() < end) bus.HandleOnce(50);
    }
    write_result("");
  } catch (const Interrupted& e) {
    spdlog::warn("coordinator: {}", e.what());
    status.SetState("stopped", e.what());
    write_result(e.what());
    exit_code = 130;
  } catch (const std::exception& e) {
    spdlog::error("coordinator: {}", e.what());
    status.SetState("stopped", e.what());
    write_result(e.what());
    exit_code = 1;
  }
  return exit_code;
}

}  // namespace
}  // namespace dempref

int main(int argc, char** argv) {
  return dempref::GuardedMain("dempref-coordinator", [&] { return dempref::Main(argc, argv); });
}

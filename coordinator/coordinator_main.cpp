// dempref-coordinator: runs a learning session whose queries are optimised by dempref-worker
// processes and answered by an interface process (dempref-human, dempref-terminal), all over LCM.
// See the README section "The distributed service".

#include <signal.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cstdio>
#include <functional>
#include <memory>
#include <optional>
#include <stdexcept>
#include <vector>

#include "bus/bus.hpp"
#include "bus/ids.hpp"
#include "coordinator/distributed_query_generator.hpp"
#include "coordinator/lcm_answer_source.hpp"
#include "coordinator/speculator.hpp"
#include "coordinator/status_publisher.hpp"
#include "domains/trajectory_io.hpp"
#include "service/service_common.hpp"
#include "service/service_flags.hpp"
#include "session/session.hpp"
#include "session/session_flags.hpp"
#include "session/session_journal.hpp"

namespace dempref {
namespace {

// --test-crash-at POINT:QUERY: the process kills itself with SIGKILL at that named point of the
// session (Session::set_crash_hook), for the crash-and-resume tests.
std::function<void(const char*, int)> CrashHook(const std::string& spec) {
  const auto colon = spec.rfind(':');
  int query = -1;
  try {
    if (colon == std::string::npos) throw std::invalid_argument("");
    query = std::stoi(spec.substr(colon + 1));
  } catch (const std::exception&) {
    throw std::invalid_argument("--test-crash-at \"" + spec +
                                "\": expected POINT:QUERY, e.g. answer_journaled:2");
  }
  const std::string point = spec.substr(0, colon);
  const std::vector<std::string> points = {"query_journaled", "answer_torn", "answer_journaled",
                                           "answered", "posterior_journaled"};
  if (std::find(points.begin(), points.end(), point) == points.end()) {
    throw std::invalid_argument("--test-crash-at: unknown point \"" + point +
                                "\" (query_journaled, answer_torn, answer_journaled, answered, "
                                "posterior_journaled)");
  }
  return [point, query](const char* at, int k) {
    if (k != query || point != at) return;
    std::fprintf(stderr, "coordinator: test crash at %s of query %d\n", at, k);
    std::fflush(stderr);
    ::kill(::getpid(), SIGKILL);
  };
}

// Thrown from the pump loops when SIGINT/SIGTERM arrived.
struct Interrupted : std::runtime_error {
  Interrupted() : std::runtime_error("interrupted by a signal") {}
};

int Main(int argc, char** argv) {
  CLI::App app{
      "DemPref coordinator: a learning session over LCM (workers optimise, an interface answers)"};
  std::string result_path, interface = "lcm", resume_path, crash_at;
  SessionFlags flags;
  bool in_process = false;
  int wait_workers = 0;
  double wait_seconds = 10.0, linger_seconds = 1.0, deadline = 0.0;
  ServiceFlags service;
  DistributedQueryGeneratorOptions generator_options;
  LcmAnswerSourceOptions answer_options;
  bool no_speculate = false;
  SpeculatorOptions speculator_options;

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
  app.add_flag("--no-speculate", no_speculate,
               "optimise each query only once its answer is in (the cold path; default: while the "
               "person answers, prepare the next query for the most probable answers)");
  app.add_option("--speculate-budget", speculator_options.budget,
                 "answers per query to prepare the next query for, most probable first")
      ->check(CLI::Range(0, 100000));
  app.add_option("--resume", resume_path,
                 "go on with the session of this journal (written with --journal) after a crash: "
                 "its settings, answers and session id; no -c or session flags");
  app.add_option("--test-crash-at", crash_at,
                 "tests only: SIGKILL this process at POINT:QUERY (e.g. answer_journaled:2)");
  service.AddTo(app);
  CLI11_PARSE(app, argc, argv);
  const bus::BusOptions bus_options = service.Apply("coordinator");
  if (deadline > 0.0) generator_options.deadline_seconds = deadline;

  const std::optional<SessionJournal> journal =
      ReadJournalToResume(resume_path, flags.ToJson() != nlohmann::json::object());
  if (journal && !journal->torn.empty()) spdlog::warn("coordinator: {}", journal->torn);
  const SessionOptions options = journal ? journal->options : flags.Options();

  std::atomic<bool>& stop = InstallStopSignals();
  auto check_stop = [&stop]() {
    if (stop.load()) throw Interrupted();
  };
  bus::Bus bus(bus_options);
  // A crashed session resumes under its id, so that workers and interfaces follow it at once (and
  // an interface's unacknowledged answer is taken by the resumed run). One that was stopped told
  // them it is over, and they never take that id again: it goes on under a new one.
  const int64_t journaled_id =
      journal && !journal->stopped ? journal->meta.value("session_id", int64_t{0}) : int64_t{0};
  const int64_t session_id = journaled_id != 0 ? journaled_id : bus::NewSessionId();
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
    // Run r of a session numbers its requests from r * 2^32, above every id of the runs before.
    if (journal) {
      distributed->set_next_request_id(int64_t{journal->resumes + 1} << 32);
      distributed->set_next_speculative_set((int64_t{journal->resumes + 1} << 32) + 1);
    }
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
  session.set_journal_meta({{"session_id", session_id}});
  if (!crash_at.empty()) session.set_crash_hook(CrashHook(crash_at));
  if (lcm_answers) {
    lcm_answers->set_on_accept([&session](int64_t query_id, const Answer& a) {
      session.CommitAnswer(static_cast<int>(query_id), a);
    });
    if (journal) {
      for (const auto& q : journal->queries)
        if (q.answer) lcm_answers->RestoreAnswered(q.shown.query_index, *q.answer);
    }
  }
  if (distributed) distributed->set_samples(&session.samples());
  // Speculation needs an answer that comes while this process works: an interface over LCM.
  std::unique_ptr<SpeculativeQueryGenerator> speculative_generator;
  std::unique_ptr<Speculator> speculator;
  if (!no_speculate && lcm_answers && speculator_options.budget > 0) {
    QueryGenerator* spec_generator = &local;
    Speculator::Hooks hooks;
    if (distributed) {
      speculative_generator = std::make_unique<SpeculativeQueryGenerator>(distributed.get());
      spec_generator = speculative_generator.get();
      hooks.abandon = [&distributed] { distributed->AbandonRequest(); };
      const int search_samples = options.optimizer.search_samples;
      hooks.publish_live = [&distributed, search_samples](const Eigen::MatrixXd& samples,
                                                          int version) {
        distributed->PublishLiveSamples(samples, version, search_samples);
      };
    }
    hooks.pump = [&bus, check_stop] {
      check_stop();
      bus.HandleFor(0);
    };
    speculator = std::make_unique<Speculator>(&session, spec_generator, speculator_options,
                                              std::move(hooks));
    Speculator* spec = speculator.get();
    if (distributed) {
      distributed->set_poll_hook([check_stop, spec] {
        check_stop();
        spec->CheckCancel();
      });
    }
    lcm_answers->set_idle_work([spec] { return spec->Work(); });
    lcm_answers->set_on_ask([&status, spec](const ShownQuery& q) {
      // The status says how ready this query was when the last answer came.
      const std::string outcome = spec->LastOutcome();
      status.SetState("waiting_for_answer",
                      "query " + std::to_string(q.query_index) +
                          (outcome.empty() ? "" : " (speculation: " + outcome + ")"));
      spec->OnAsk(q);
    });
    lcm_answers->set_on_accept([&session, spec](int64_t query_id, const Answer& a) {
      session.CommitAnswer(static_cast<int>(query_id), a);
      spec->OnAnswer(static_cast<int>(query_id), a);
    });
    session.set_branch_source([spec](const Answer& a) { return spec->Take(a); });
  }
  nlohmann::json result = {
      {"session_id", session_id}, {"options", options.ToJson()}, {"completed", false}};
  if (journal) {
    result["resumed"] = {{"journal", journal->path},
                         {"answers", journal->answers()},
                         {"resumes_before", journal->resumes},
                         {"torn", journal->torn}};
  }
  auto write_result = [&](const std::string& error) {
    if (result_path.empty()) return;
    result["records"] = IterationRecordsJson(session.records());
    result["w_true"] = VectorToJson(session.w_true());
    if (distributed) result["generator"] = distributed->StatsJson();
    if (lcm_answers) result["answers"] = lcm_answers->StatsJson();
    result["speculation"] = speculator ? speculator->StatsJson() : nlohmann::json(nullptr);
    result["bus"] = BusCountersJson(bus);
    result["error"] = error;
    WriteStatsFile(result_path, result);
  };
  auto print = [](const IterationRecord& r) {
    std::printf("%5d %7.4f %9.3f %9.4f %6d  %s\n", r.iteration, r.m, r.query_seconds, r.objective,
                r.starts_done, FormatAnswer(r.answer).c_str());
    std::fflush(stdout);
  };

  auto journal_stopped = [&session](const std::string& why) {
    try {
      session.JournalStopped(why);
    } catch (const std::exception& e) {
      spdlog::error("coordinator: journal: {}", e.what());
    }
  };
  int exit_code = 0;
  try {
    std::printf("%5s %7s %9s %9s %6s  %s\n", "query", "m", "query_s", "objective", "starts",
                "answer");
    if (journal) {
      status.SetState("resuming");
      session.Resume(*journal);
      spdlog::info("coordinator: resumed session {} from {}: {} answer(s), going on at query {}",
                   bus::Hex(session_id), journal->path, journal->answers(),
                   session.records().size());
      for (const auto& r : session.records()) print(r);
    } else {
      status.SetState("demonstrations");
      session.Start();
      print(session.records().back());
    }
    // What the session has learned so far, for the monitors and the interfaces.
    auto report = [&status](const IterationRecord& r) {
      status.SetM(r.m);
      status.SetPosteriorMean(std::vector<double>(r.mean.data(), r.mean.data() + r.mean.size()));
      status.SetProgress(r.iteration, r.iteration);
    };
    report(session.records().back());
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
    while (!session.Finished()) {
      check_stop();
      status.SetState("generating", "query " + std::to_string(session.records().size()));
      if (distributed) status.SetWorkersAlive(distributed->AvailableWorkers());
      const IterationRecord& r = session.Step();
      print(r);
      report(r);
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
    journal_stopped(e.what());
    status.SetState("stopped", e.what());
    write_result(e.what());
    exit_code = 130;
  } catch (const std::exception& e) {
    spdlog::error("coordinator: {}", e.what());
    journal_stopped(e.what());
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

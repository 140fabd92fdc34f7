// dempref-web: the interface for a person in a browser. Follows one session like dempref-terminal
// (InterfaceClient: query_t in, answer_t out, resent until answer_ack_t), rolls every option out
// again with the real domain for the page, and serves the page, its JSON API and an event stream
// (WebServer). Prints the URL to open; exits 0 once the session is done (after --linger seconds,
// so open pages see "finished"), or on SIGINT/SIGTERM.
//
// --demonstrate FILE first lets the person demonstrate in the page (DemonstrationRecorder): every
// kept demonstration goes to FILE, every take to FILE's .takes.json, and once the person is done
// --session-out gets the session JSON that starts the coordinator from FILE (scripts/launch.sh
// --demonstrate waits for it). When the session is done, the page shows what the robot does now:
// the trajectory best under the newest posterior mean (the simulated demonstrator's optimiser),
// beside the person's demonstration.
//
// --netns PATH binds the HTTP socket first and then moves the process into the network namespace
// at PATH (/proc/PID/ns/net of a process of the session): the page stays on this namespace's
// 127.0.0.1 while LCM's multicast stays inside the session's namespace.

#include <fcntl.h>
#include <poll.h>
#include <sched.h>
#include <signal.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <thread>

#include "bus/bus.hpp"
#include "bus/ids.hpp"
#include "bus/sample_set.hpp"
#include "domains/trajectory_io.hpp"
#include "interface/interface_client.hpp"
#include "interface/web/demonstration_recorder.hpp"
#include "interface/web/learning_view.hpp"
#include "interface/web/page_query.hpp"
#include "interface/web/web_server.hpp"
#include "optimisation/demonstrations.hpp"
#include "optimisation/query_optimizer.hpp"
#include "service/service_common.hpp"
#include "service/service_flags.hpp"

#ifndef DEMPREF_WEB_ASSETS_DIR
#define DEMPREF_WEB_ASSETS_DIR "interface/web"
#endif

namespace dempref {
namespace {

// "ADDR:PORT" (ADDR may be [v6]); throws std::invalid_argument saying what is wrong.
void ParseListen(const std::string& text, std::string* host, int* port) {
  const auto colon = text.rfind(':');
  if (colon == std::string::npos || colon + 1 == text.size())
    throw std::invalid_argument("--listen \"" + text +
                                "\": expected ADDR:PORT, e.g. 127.0.0.1:8765");
  std::string h = text.substr(0, colon);
  if (h.size() >= 2 && h.front() == '[' && h.back() == ']') h = h.substr(1, h.size() - 2);
  const std::string p = text.substr(colon + 1);
  std::size_t used = 0;
  int value = -1;
  try {
    value = std::stoi(p, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != p.size() || value < 0 || value > 65535)
    throw std::invalid_argument("--listen \"" + text + "\": the port must be a number 0..65535");
  if (h.empty()) throw std::invalid_argument("--listen \"" + text + "\": the address is empty");
  *host = h;
  *port = value;
}

// Moves this (still single-threaded) process into the network namespace at `path`, and marks it
// as inside a namespace made by scripts/netns/ for the bus's network rule.
void JoinNetns(const std::string& path) {
  const int fd = open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0)
    throw std::runtime_error("--netns " + path + ": cannot open it: " + std::strerror(errno));
  const int rc = setns(fd, CLONE_NEWNET);
  const int error = errno;
  close(fd);
  if (rc != 0) {
    throw std::runtime_error("--netns " + path + ": cannot join it: " + std::strerror(error) +
                             " (needs root, or the namespace's own user namespace)");
  }
  const std::string netns = std::filesystem::read_symlink("/proc/self/ns/net").string();
  setenv("DEMPREF_NETNS", netns.c_str(), 1);
}

nlohmann::json StatusJson(const dempref_lcm::session_status_t& m) {
  return {{"state", m.state},
          {"domain", m.domain},
          {"query_index", m.query_index},
          {"num_queries", m.num_queries},
          {"posterior_version", m.posterior_version},
          {"workers_alive", m.workers_alive},
          {"m_known", m.m_known},
          {"m", m.m},
          {"message", m.message}};
}

void WriteTextAtomically(const std::string& path, const std::string& text) {
  const std::string temporary = path + ".tmp";
  {
    std::ofstream out(temporary, std::ios::trunc);
    out << text;
    if (!out) throw std::runtime_error("cannot write " + temporary);
  }
  std::filesystem::rename(temporary, path);
}

// The session JSON the coordinator starts from once the person has demonstrated: the given config
// (or {}) with this domain and the demonstrations file.
nlohmann::json SessionWithDemonstrations(const std::string& config, const std::string& domain,
                                         const std::string& demonstrations_path) {
  nlohmann::json session = config.empty() ? nlohmann::json::object() : ReadJsonFile(config);
  session["domain"] = domain;
  session.erase("num_demonstrations");
  session["demonstrations_path"] = std::filesystem::absolute(demonstrations_path).string();
  return session;
}

// "What the robot does now": the demonstration-horizon trajectory best under `mean`, by the
// optimiser that simulates demonstrations (Driver's MPC, multi-start elsewhere), shown beside the
// person's demonstration. Runs on a thread of its own; the result goes to the page.
struct RobotNow {
  nlohmann::json view;   // {"robot": viewer, "demonstration": viewer or null, ...}
  nlohmann::json robot;  // for the download
};
RobotNow ComputeRobotNow(const std::string& domain_name, const nlohmann::json& domain_options,
                         const Eigen::VectorXd& mean, int64_t posterior_version,
                         const DemonstrationOptions& search,
                         const std::optional<Trajectory>& demonstration) {
  const auto session_domain = MakeDomain(domain_name, domain_options);
  const auto domain = MakeDomain(domain_name, session_domain->DemonstrationOptions());
  const double start = SteadyNow();
  const Trajectory robot = SimulateDemonstration(*domain, mean, search);
  RobotNow out;
  out.robot = TrajectoryToJson(robot);
  out.robot["weights"] = VectorToJson(mean);
  out.robot["posterior_version"] = posterior_version;
  out.robot["seconds"] = SteadyNow() - start;
  out.view = {{"domain", domain_name},
              {"feature_names", domain->FeatureNames()},
              {"weights", VectorToJson(mean)},
              {"posterior_version", posterior_version},
              {"robot",
               {{"viewer", domain->ViewerJson(robot)},
                {"features", VectorToJson(robot.features)},
                {"reward", mean.dot(robot.features)}}},
              {"demonstration", nullptr}};
  if (demonstration) {
    out.view["demonstration"] = {{"viewer", domain->ViewerJson(*demonstration)},
                                 {"features", VectorToJson(demonstration->features)},
                                 {"reward", mean.dot(demonstration->features)}};
  }
  return out;
}

int Main(int argc, char** argv) {
  CLI::App app{"DemPref web interface: answer queries in a browser"};
  ServiceFlags service("info");
  InterfaceClientOptions client_options;
  WebServerOptions web;
  web.assets_dir = DEMPREF_WEB_ASSETS_DIR;
  std::string listen = "127.0.0.1:8765", netns, config, domain, domain_options_text, url_file,
              stats_path;
  std::string demonstrate_path, session_out;
  // What the robot does now must show in seconds: Fetch's finite-difference rollouts cost about
  // 0.2 s per evaluation here, so it searches less (Driver's MPC ignores both).
  DemonstrationOptions robot_search;
  robot_search.num_starts = -1;
  robot_search.max_evaluations = -1;
  double robot_wait_seconds = 120.0;
  bool require_token = false, stay = false;
  double linger_seconds = 2.0;
  app.add_option("--listen", listen,
                 "ADDR:PORT of the page (default 127.0.0.1:8765; port 0 = any free one); any "
                 "address but 127.0.0.1 requires the access token");
  app.add_flag("--require-token", require_token, "require the access token on 127.0.0.1 too");
  app.add_option("--assets", web.assets_dir, "the page's folder (default: the source tree's)");
  app.add_option("--netns", netns,
                 "after binding the page's socket, join this network namespace "
                 "(/proc/PID/ns/net of a process of the session)");
  app.add_option("-c,--config", config,
                 "session JSON: its domain and domain_options are what the options are rolled out "
                 "with (as the coordinator does)");
  app.add_option("--domain", domain, "domain the --domain-options are for (default: -c's)");
  app.add_option("--domain-options", domain_options_text, "domain options as JSON");
  app.add_option("--url-file", url_file, "write the page's URL to this file once it serves");
  app.add_option("--id", client_options.interface_id, "interface id (default host:pid:random)");
  app.add_option("--linger", linger_seconds, "seconds to keep serving once the session is done")
      ->check(CLI::NonNegativeNumber);
  app.add_flag("--stay", stay, "keep serving after the session is done (until stopped)");
  app.add_option("--stats", stats_path, "JSON stats file written on exit");
  app.add_option("--demonstrate", demonstrate_path,
                 "first let the person demonstrate in the page; the kept demonstrations go to "
                 "this demonstrations file (takes to FILE.takes.json)");
  app.add_option("--session-out", session_out,
                 "with --demonstrate: once the person is done, write the session JSON (-c's, with "
                 "demonstrations_path) to this file");
  app.add_option("--robot-starts", robot_search.num_starts,
                 "starts of the search for what the robot does now (default 4; Fetch 2)")
      ->check(CLI::Range(1, 100));
  app.add_option("--robot-evaluations", robot_search.max_evaluations,
                 "evaluations per start of that search (default 100; Fetch 10)")
      ->check(CLI::Range(1, 10000));
  app.add_option("--robot-wait", robot_wait_seconds,
                 "seconds to wait for what the robot does now before leaving without it (120)")
      ->check(CLI::NonNegativeNumber);
  service.AddTo(app);
  CLI11_PARSE(app, argc, argv);

  std::map<std::string, nlohmann::json> domain_options;
  if (!config.empty()) {
    const nlohmann::json session = ReadJsonFile(config);
    if (domain.empty() && session.contains("domain") && session["domain"].is_string())
      domain = session["domain"].get<std::string>();
    if (session.contains("domain_options"))
      domain_options[domain.empty() ? "driver" : domain] = session["domain_options"];
  }
  if (!domain_options_text.empty()) {
    nlohmann::json parsed;
    try {
      parsed = nlohmann::json::parse(domain_options_text);
    } catch (const std::exception& e) {
      throw std::invalid_argument("--domain-options is not JSON: " + std::string(e.what()));
    }
    if (!parsed.is_object()) throw std::invalid_argument("--domain-options must be a JSON object");
    if (domain.empty()) throw std::invalid_argument("--domain-options needs --domain (or -c)");
    domain_options[domain] = parsed;
  }
  for (const auto& [name, options] : domain_options) MakeDomain(name, options);  // fail early
  if (domain.empty()) domain = "driver";  // the coordinator's default
  if (robot_search.num_starts < 0) robot_search.num_starts = domain == "fetch" ? 2 : 4;
  if (robot_search.max_evaluations < 0) robot_search.max_evaluations = domain == "fetch" ? 10 : 100;
  const nlohmann::json session_domain_options =
      domain_options.count(domain) ? domain_options[domain] : nlohmann::json::object();
  std::unique_ptr<DemonstrationRecorder> recorder;
  if (!demonstrate_path.empty()) {
    recorder = std::make_unique<DemonstrationRecorder>(DemonstrationRecorderOptions{
        domain, session_domain_options, demonstrate_path, demonstrate_path + ".takes.json"});
  } else if (!session_out.empty()) {
    throw std::invalid_argument("--session-out needs --demonstrate");
  }
  // The demonstration the final view shows when the person gives none here: the config's file.
  std::optional<Trajectory> config_demonstration;
  if (!config.empty()) {
    const nlohmann::json session = ReadJsonFile(config);
    if (session.contains("demonstrations_path") && session["demonstrations_path"].is_string()) {
      try {
        const DemonstrationSet set =
            LoadDemonstrations(session["demonstrations_path"].get<std::string>());
        if (!set.demonstrations.empty()) config_demonstration = set.demonstrations.front();
      } catch (const std::exception& e) {
        spdlog::warn("web: the config's demonstrations cannot be shown: {}", e.what());
      }
    }
  }

  ParseListen(listen, &web.host, &web.port);
  if (require_token || web.host != "127.0.0.1") web.token = MakeAccessToken();
  const bus::BusOptions bus_options = service.Apply("web");
  // A peer that closes its connection mid-write must not end the process.
  signal(SIGPIPE, SIG_IGN);
  WebServer server(web);  // binds here, in the namespace we started in
  if (recorder) {
    nlohmann::json kept = nlohmann::json::array();
    for (const Trajectory& t : recorder->Kept()) kept.push_back(TrajectoryToJson(t));
    server.Update([&](WebState& s) { s.SetDemonstrations(std::move(kept)); });
    server.SetRecorder(std::move(recorder));
  }
  if (!netns.empty()) JoinNetns(netns);
  std::atomic<bool>& stop = InstallStopSignals();
  bus::Bus bus(bus_options);
  InterfaceClient client(&bus, client_options);
  PageQueryBuilder builder(domain_options);
  LearningView learning;
  const auto show_learning = [&] {
    server.Update([&](WebState& s) { s.SetLearning(learning.Json(bus::NowUtime())); });
  };
  // Listens to the search sets the coordinator sends the workers (never asks for resends: a
  // version that misses a chunk is just not shown).
  bus::SampleSetReceiver samples(&bus);
  samples.SetOnComplete([&](std::shared_ptr<const bus::SampleSet> set) {
    learning.OnSampleSet(set->session_id, set->posterior_version, set->samples);
    show_learning();
  });

  client.set_on_query([&](const ReceivedQuery& q) {
    const int64_t received = bus::NowUtime();
    nlohmann::json page = builder.Build(q);
    // Where the time between query_t and the drawn page goes (the page adds its own stamps).
    page["received_utime"] = received;
    page["ready_utime"] = bus::NowUtime();
    for (const auto& w : page["warnings"])
      spdlog::warn("web: query {}: {}", q.query_id, w.get<std::string>());
    server.Update([&](WebState& s) { s.SetQuery(q, std::move(page)); });
    learning.OnQuery(q.session_id, q.query_id, q.utime);
    show_learning();
    spdlog::info("web: showing query {} ({} options)", q.query_id, q.features.rows());
  });
  client.set_on_ack([&](int64_t query_id, bool accepted, const std::string& message) {
    server.Update([&](WebState& s) { s.OnAck(query_id, accepted, message); });
    if (accepted) {
      learning.OnAnswerSaved(query_id, bus::NowUtime());
      show_learning();
    }
    spdlog::info("web: answer to query {} {}: {}", query_id, accepted ? "saved" : "refused",
                 message);
  });
  const auto status_subscription =
      bus.Subscribe<dempref_lcm::session_status_t>([&](const dempref_lcm::session_status_t& m) {
        server.Update([&](WebState& s) { s.SetSessionStatus(m.session_id, StatusJson(m)); });
        learning.OnStatus(m);
        show_learning();
      });
  const auto heartbeat_subscription =
      bus.Subscribe<dempref_lcm::worker_heartbeat_t>([&](const dempref_lcm::worker_heartbeat_t& m) {
        learning.OnHeartbeat(m, bus::NowUtime());
        show_learning();
      });

  // The HTTP threads must leave SIGINT/SIGTERM to this thread's poll loop.
  sigset_t stop_signals, previous;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGINT);
  sigaddset(&stop_signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &stop_signals, &previous);
  server.Start();
  pthread_sigmask(SIG_SETMASK, &previous, nullptr);
  const std::string url = server.Url();
  if (!url_file.empty()) WriteTextAtomically(url_file, url + "\n");
  std::printf("dempref-web: open %s\n", url.c_str());
  std::fflush(stdout);
  spdlog::info("web: serving {}:{} ({}), session on {}", web.host, server.port(),
               web.token.empty() ? "no token" : "token required", bus.url());

  double done_since = -1.0;
  bool session_written = false;
  // What the robot does now: computed once the session is done, on a thread of its own that
  // owns what it touches (it is left behind if it takes longer than --robot-wait).
  struct RobotJob {
    std::atomic<bool> done{false};
    RobotNow result;
    std::string error;
  };
  auto robot_job = std::make_shared<RobotJob>();
  std::thread robot_thread;
  const auto start_robot_now = [&] {
    Eigen::VectorXd mean;
    int64_t version = -1;
    if (!learning.LatestMean(&mean, &version) || mean.norm() == 0.0) {
      robot_job->error = "no posterior was heard";
      robot_job->done = true;
      return;
    }
    std::optional<Trajectory> demonstration = config_demonstration;
    server.UpdateRecorder([&](DemonstrationRecorder* r) {
      if (r && !r->Kept().empty()) demonstration = r->Kept().front();
    });
    server.Update([](WebState& s) { s.SetFinal("computing"); });
    robot_thread = std::thread([job = robot_job, domain, session_domain_options, mean, version,
                                robot_search, demonstration] {
      try {
        job->result = ComputeRobotNow(domain, session_domain_options, mean, version, robot_search,
                                      demonstration);
      } catch (const std::exception& e) {
        job->error = e.what();
      }
      job->done = true;  // the poll loop looks at least every 100 ms
    });
  };
  bool robot_shown = false;
  int kept_shown = -1;
  while (!stop.load()) {
    if (client.session_done()) {
      server.Update([](WebState& s) { s.SetDone(); });
      if (done_since < 0.0) {
        done_since = SteadyNow();
        start_robot_now();
      }
      const bool gave_up = !robot_shown && SteadyNow() - done_since > robot_wait_seconds;
      if ((robot_job->done || gave_up) && !robot_shown) {
        robot_shown = true;
        if (!robot_job->done) {
          spdlog::warn("web: what the robot does now took over {} s: leaving without it",
                       robot_wait_seconds);
          server.Update([&](WebState& s) { s.SetFinal("failed: not ready in time"); });
        } else if (robot_job->error.empty()) {
          spdlog::info("web: what the robot does now: {:.2f} s",
                       robot_job->result.robot["seconds"].get<double>());
          server.Update([&](WebState& s) {
            s.SetFinal("ready", robot_job->result.view, robot_job->result.robot);
          });
        } else {
          spdlog::warn("web: what the robot does now: {}", robot_job->error);
          server.Update([&](WebState& s) { s.SetFinal("failed: " + robot_job->error); });
        }
        done_since = SteadyNow();  // the page gets linger seconds with it
      }
      if (!stay && robot_shown && client.pending_answers() == 0 &&
          SteadyNow() - done_since >= linger_seconds)
        break;
    }
    // A live take steps at its domain's rate; otherwise the loop waits for LCM or the page.
    int timeout_ms = 100;
    std::optional<nlohmann::json> kept_now;
    server.UpdateRecorder([&](DemonstrationRecorder* r) {
      if (!r) return;
      if (static_cast<int>(r->Kept().size()) != kept_shown) {
        kept_shown = static_cast<int>(r->Kept().size());
        kept_now = nlohmann::json::array();
        for (const Trajectory& t : r->Kept()) kept_now->push_back(TrajectoryToJson(t));
      }
      const bool was_recording = r->recording();
      try {
        r->Advance(SteadyNow());
      } catch (const std::exception& e) {
        // The take is finished in memory and shown; only its file could not be written.
        spdlog::error("web: a finished take could not be saved: {}", e.what());
      }
      if (was_recording && !r->recording()) {
        const nlohmann::json state = r->StateJson();
        spdlog::info("web: take {} finished after {} frames", state["take"].dump(),
                     state["frame"].dump());
      }
      if (r->recording())
        timeout_ms = std::max(1, static_cast<int>(r->frame_seconds() * 1000.0 / 4.0));
      if (r->finished() && !session_written && !session_out.empty()) {
        WriteJsonFile(session_out, SessionWithDemonstrations(config, domain, demonstrate_path));
        session_written = true;
        spdlog::info("web: the person kept {} demonstration(s); session JSON in {}",
                     r->Kept().size(), session_out);
      }
    });
    if (kept_now) server.Update([&](WebState& s) { s.SetDemonstrations(std::move(*kept_now)); });
    pollfd fds[2] = {{client.fileno(), POLLIN, 0}, {server.wake_fd(), POLLIN, 0}};
    ::poll(fds, 2, timeout_ms);
    if (fds[1].revents & POLLIN) server.DrainWake();
    for (const WebOutgoingAnswer& out : server.TakeOutbox()) {
      try {
        client.SendAnswer(out.query, out.answer);
        spdlog::info("web: query {} answered", out.query.query_id);
      } catch (const std::exception& e) {
        server.Update([&](WebState& s) { s.OnSendFailed(out.query.query_id, e.what()); });
      }
    }
    client.Service();
  }
  // Give the last answer's acknowledgement a moment.
  for (int i = 0; i < 20 && client.pending_answers() > 0; ++i) client.Poll(100);
  if (robot_thread.joinable()) {
    if (robot_job->done) {
      robot_thread.join();
    } else {
      robot_thread.detach();  // still searching: the process ends without it
    }
  }
  bus.Unsubscribe(status_subscription);
  bus.Unsubscribe(heartbeat_subscription);
  server.Stop();
  nlohmann::json stats = client.StatsJson();
  stats["web"] = server.StatsJson();
  stats["bus"] = BusCountersJson(bus);
  WriteStatsFile(stats_path, stats);
  return 0;
}

}  // namespace
}  // namespace dempref

int main(int argc, char** argv) {
  return dempref::GuardedMain("dempref-web", [&] { return dempref::Main(argc, argv); });
}

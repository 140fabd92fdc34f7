// dempref-terminal: the interface for a person at a terminal. Shows each query (every option's
// features and a text sketch of the trajectories), reads the ranking (or the one pick) from stdin,
// says what is wrong with an invalid one and asks again, and resends the answer until the
// coordinator acknowledges it. Exits 0 when the session is done, 3 when stdin closes while a query
// still needs an answer.

#include <poll.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <cerrno>
#include <cstdio>
#include <deque>
#include <string>

#include "bus/bus.hpp"
#include "interface/interface_client.hpp"
#include "optimisation/query_optimizer.hpp"
#include "service/service_common.hpp"
#include "service/service_flags.hpp"

namespace dempref {
namespace {

void Say(const std::string& text) {
  std::fputs(text.c_str(), stdout);
  std::fflush(stdout);
}

std::string Prompt(const ReceivedQuery& q) {
  const int n = static_cast<int>(q.features.rows());
  if (q.model == AnswerModel::kRanking) {
    std::string example;
    for (int i = n; i >= 1; --i) example += std::to_string(i) + (i > 1 ? " " : "");
    return "Rank the options, best first (e.g. \"" + example + "\"): ";
  }
  if (AllowsAboutTheSame(q.model)) {
    return "Which option is best? (1.." + std::to_string(n) +
           ", or s if they are about the same): ";
  }
  return "Which option is best? (1.." + std::to_string(n) + "): ";
}

int Main(int argc, char** argv) {
  CLI::App app{"DemPref terminal interface: answer queries as a person"};
  ServiceFlags service("warn");
  InterfaceClientOptions options;
  std::string stats_path;
  app.add_option("--id", options.interface_id, "interface id (default host:pid:random)");
  app.add_option("--stats", stats_path, "JSON stats file written on exit");
  service.AddTo(app);
  CLI11_PARSE(app, argc, argv);
  const bus::BusOptions bus_options = service.Apply("terminal");
  std::atomic<bool>& stop = InstallStopSignals();
  bus::Bus bus(bus_options);
  InterfaceClient client(&bus, options);
  std::deque<ReceivedQuery> queries;
  bool shown = false;
  client.set_on_query([&](const ReceivedQuery& q) { queries.push_back(q); });
  client.set_on_ack([&](int64_t query_id, bool accepted, const std::string& message) {
    Say(accepted
            ? "(answer to query " + std::to_string(query_id) + " stored)\n"
            : "(answer to query " + std::to_string(query_id) + " refused: " +
                  bus::SanitizeText(message, bus::kMaxTextLength, bus::TextRule::kDisplay) + ")\n");
  });
  Say("Waiting for queries (session on " + bus.url() + ")...\n");
  std::string input;
  std::deque<std::string> lines;
  bool eof = false;
  int exit_code = 0;
  int64_t invalid_inputs = 0;
  while (!stop.load()) {
    if (client.session_done() && client.pending_answers() == 0) {
      Say("The session is finished. Thank you.\n");
      break;
    }
    if (!queries.empty() && !shown) {
      Say("\n" + FormatQuery(queries.front()) + Prompt(queries.front()));
      shown = true;
    }
    if (!queries.empty() && !lines.empty()) {
      const std::string line = lines.front();
      lines.pop_front();
      const ReceivedQuery& q = queries.front();
      try {
        const Answer answer = ParseAnswerText(line, q.model, static_cast<int>(q.features.rows()));
        client.SendAnswer(q, answer);
        queries.pop_front();
        shown = false;
      } catch (const std::exception& e) {
        ++invalid_inputs;
        Say(std::string("Not a valid answer: ") + e.what() + "\n" + Prompt(q));
      }
      continue;
    }
    if (eof && lines.empty() && !queries.empty()) {
      Say("\nInput closed while query " + std::to_string(queries.front().query_id) +
          " waits for an answer.\n");
      exit_code = 3;
      break;
    }
    pollfd fds[2] = {{client.fileno(), POLLIN, 0}, {eof ? -1 : STDIN_FILENO, POLLIN, 0}};
    ::poll(fds, 2, 100);
    if (!eof && (fds[1].revents & (POLLIN | POLLHUP))) {
      char buffer[1024];
      const ssize_t n = read(STDIN_FILENO, buffer, sizeof buffer);
      if (n <= 0 && !(n < 0 && errno == EINTR)) {
        eof = true;
      } else if (n > 0) {
        input.append(buffer, static_cast<std::size_t>(n));
      }
      for (std::size_t pos; (pos = input.find('\n')) != std::string::npos;) {
        lines.push_back(input.substr(0, pos));
        input.erase(0, pos + 1);
      }
      if (eof && !input.empty()) {
        lines.push_back(input);
        input.clear();
      }
    }
    client.Service();
  }
  // Give the last answer's acknowledgement a moment.
  for (int i = 0; i < 20 && client.pending_answers() > 0; ++i) client.Poll(100);
  nlohmann::json stats = client.StatsJson();
  stats["invalid_inputs"] = invalid_inputs;
  stats["bus"] = BusCountersJson(bus);
  WriteStatsFile(stats_path, stats);
  return exit_code;
}

}  // namespace
}  // namespace dempref

int main(int argc, char** argv) {
  return dempref::GuardedMain("dempref-terminal", [&] { return dempref::Main(argc, argv); });
}

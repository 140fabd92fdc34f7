// dempref-hub: the LCM tcpq hub (hub/tcpq_hub.hpp) for deployments without multicast: every process
// of a session points at it with --url tcpq://HOST:PORT. Runs until SIGINT/SIGTERM, then writes
// --stats and exits 0.

#include <spdlog/spdlog.h>

#include <CLI/CLI.hpp>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "bus/net_policy.hpp"
#include "hub/tcpq_hub.hpp"
#include "service/service_common.hpp"
#include "service/service_flags.hpp"

namespace dempref {
namespace {

nlohmann::json StatsJson(const hub::TcpqHub& hub) {
  const hub::HubStats s = hub.Stats();
  return {{"listen", hub.host() + ":" + std::to_string(hub.port())},
          {"clients_accepted", s.clients_accepted},
          {"clients_now", s.clients_now},
          {"subscriptions_now", s.subscriptions_now},
          {"messages_received", s.messages_received},
          {"bytes_received", s.bytes_received},
          {"deliveries", s.deliveries},
          {"bytes_delivered", s.bytes_delivered},
          {"clients_closed", s.closed},
          {"bad_patterns", s.bad_patterns},
          {"last_problem", s.last_problem}};
}

int Main(int argc, char** argv) {
  CLI::App app{
      "dempref-hub: relays LCM's tcpq protocol between the processes of a session (clients use "
      "--url tcpq://HOST:PORT). Unlike LCM's Java TCPService it sends every message at once "
      "(TCP_NODELAY, one write), and drops a client that stops reading instead of stalling the "
      "others."};
  std::string listen = "127.0.0.1:7700";
  bool allow_network = false;
  std::string stats_path;
  std::string port_file;
  std::string log_level = "info";
  hub::HubOptions options;
  app.add_option(
      "--listen", listen,
      "IPv4 address and port to listen on (port 0: any free one; default 127.0.0.1:7700)");
  app.add_flag("--allow-network", allow_network,
               "allow an address other than 127.0.0.1 outside this project's private namespaces "
               "(real multi-machine deployments; firewall the port to your hosts)");
  app.add_option("--max-message-bytes", options.max_message_bytes,
                 "longest message a client may publish (a longer one closes it)");
  app.add_option("--max-queued-bytes", options.max_queued_bytes,
                 "bytes queued for one client beyond which it is dropped");
  app.add_option("--stats", stats_path, "JSON stats file written on exit");
  app.add_option("--port-file", port_file, "file to write the port to once listening");
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error");
  CLI11_PARSE(app, argc, argv);
  ConfigureServiceLog("hub", log_level);

  const auto colon = listen.rfind(':');
  if (colon == std::string::npos) {
    throw std::invalid_argument("--listen '" + listen + "': expected HOST:PORT");
  }
  options.host = listen.substr(0, colon);
  const std::string port = listen.substr(colon + 1);
  if (port.empty() || port.find_first_not_of("0123456789") != std::string::npos ||
      port.size() > 5) {
    throw std::invalid_argument("--listen '" + listen + "': port '" + port + "' is not a number");
  }
  options.port = std::stoi(port);
  const bool loopback = options.host == "localhost" || options.host.rfind("127.", 0) == 0;
  if (!loopback && !allow_network && !bus::InPrivateNetns()) {
    throw std::invalid_argument("--listen " + listen +
                                ": only 127.0.0.1 is allowed outside this project's private "
                                "namespaces; give --allow-network for a real deployment");
  }

  std::atomic<bool>& stop = InstallStopSignals();
  hub::TcpqHub hub(options);
  spdlog::info("listening on {}:{} (clients: --url tcpq://{}:{})", hub.host(), hub.port(),
               hub.host(), hub.port());
  if (!port_file.empty()) {
    std::ofstream(port_file) << hub.port() << "\n";
  }
  while (!stop && hub.PollOnce(500)) {
  }
  const hub::HubStats s = hub.Stats();
  spdlog::info("stopping: {} clients served, {} messages in, {} deliveries out", s.clients_accepted,
               s.messages_received, s.deliveries);
  WriteStatsFile(stats_path, StatsJson(hub));
  return 0;
}

}  // namespace
}  // namespace dempref

int main(int argc, char** argv) {
  return dempref::GuardedMain("dempref-hub", [&] { return dempref::Main(argc, argv); });
}

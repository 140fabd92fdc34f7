#include "service/service_common.hpp"

#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <csignal>
#include <stdexcept>

#include "domains/trajectory_io.hpp"

namespace dempref {
namespace {

std::atomic<bool> g_stop{false};

extern "C" void OnStopSignal(int) { g_stop.store(true); }

}  // namespace

std::string LocalHostName() {
  char host[256] = {0};
  if (gethostname(host, sizeof host - 1) != 0) return "unknown";
  return bus::SanitizeText(host, bus::kMaxHostLength, bus::TextRule::kLine);
}

nlohmann::json BusCountersJson(const bus::Bus& bus) {
  nlohmann::json out = nlohmann::json::object();
  for (const auto& [channel, c] : bus.AllCounters()) {
    nlohmann::json drops = nlohmann::json::object();
    for (const auto& [reason, n] : c.drops) drops[reason] = n;
    out[channel] = {{"published", c.published},
                    {"published_bytes", c.published_bytes},
                    {"publish_failures", c.publish_failures},
                    {"received", c.received},
                    {"received_bytes", c.received_bytes},
                    {"handled", c.handled},
                    {"decode_failures", c.decode_failures},
                    {"invalid", c.invalid},
                    {"unauthenticated", c.unauthenticated},
                    {"authenticated_senders", c.authenticated_senders},
                    {"handler_exceptions", c.handler_exceptions},
                    {"drops", drops},
                    {"last_problem", c.last_problem}};
  }
  return out;
}

int64_t TotalRejected(const bus::Bus& bus) {
  int64_t total = 0;
  for (const auto& [channel, c] : bus.AllCounters()) {
    for (const auto& [reason, n] : c.drops) total += n;
  }
  return total;
}

std::atomic<bool>& InstallStopSignals() {
  struct sigaction action {};
  action.sa_handler = OnStopSignal;
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);
  return g_stop;
}

void WriteStatsFile(const std::string& path, const nlohmann::json& json) {
  if (path.empty()) return;
  WriteJsonFile(path, json);
}

void ConfigureServiceLog(const std::string& name, const std::string& level) {
  const auto parsed = spdlog::level::from_str(level);
  if (parsed == spdlog::level::off && level != "off") {
    throw std::invalid_argument("log level \"" + level +
                                "\" is not one of trace, debug, info, warn, error, off");
  }
  auto logger = spdlog::stderr_color_mt(name);
  logger->set_pattern("%H:%M:%S.%e [" + name + "] %^%l%$ %v");
  logger->set_level(parsed);
  spdlog::set_default_logger(logger);
  spdlog::flush_on(spdlog::level::info);
}

}  // namespace dempref

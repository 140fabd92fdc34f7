// bench_auth: what message authentication costs, on a real session's traffic. Reads an LCM log
// (scripts/launch.sh --log), and for every channel times signing and verifying each logged
// message as the Bus does it (HMAC-SHA512-256 over channel and encoding), and the bare encoding
// copy, per message and per query. Figures: docs/authentication.md.

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <lcm/lcm-cpp.hpp>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "bus/auth.hpp"
#include "service/service_common.hpp"
#include "service/service_flags.hpp"

namespace dempref {
namespace {

struct ChannelTraffic {
  std::vector<std::vector<uint8_t>> messages;
  int64_t bytes = 0;
};

using Clock = std::chrono::steady_clock;

// The 1, 5 and 15 minute load averages, for the record next to every timing.
std::string ReadLoadAverage() {
  std::ifstream in("/proc/loadavg");
  std::string a, b, c;
  in >> a >> b >> c;
  return a + " " + b + " " + c;
}

// Seconds per pass of f over all messages, the best of `repeats` passes (the least disturbed).
template <class F>
double BestPass(int repeats, F&& f) {
  double best = 1e30;
  for (int r = 0; r < repeats; ++r) {
    const auto t0 = Clock::now();
    f();
    best = std::min(best, std::chrono::duration<double>(Clock::now() - t0).count());
  }
  return best;
}

int Main(int argc, char** argv) {
  CLI::App app{"Cost of message authentication on a recorded session's traffic"};
  std::string log_path, json_path;
  int queries = 0, repeats = 5;
  app.add_option("--log", log_path, "LCM log of a session (scripts/launch.sh --log FILE)")
      ->required();
  app.add_option("--queries", queries, "queries the session had (for the per-query figures)")
      ->required()
      ->check(CLI::PositiveNumber);
  app.add_option("--repeats", repeats, "timed passes over the log (the best counts)")
      ->check(CLI::PositiveNumber);
  app.add_option("--json", json_path, "write the figures as JSON");
  CLI11_PARSE(app, argc, argv);

  lcm::LogFile file(log_path, "r");
  if (!file.good()) throw std::runtime_error(log_path + ": cannot read the log");
  std::map<std::string, ChannelTraffic> traffic;
  for (const lcm::LogEvent* e = file.readNextEvent(); e != nullptr; e = file.readNextEvent()) {
    if (e->channel == "LCM_SELF_TEST" || e->datalen < bus::kAuthTrailerBytes) continue;
    const auto* data = static_cast<const uint8_t*>(e->data);
    auto& t = traffic[e->channel];
    t.messages.emplace_back(data, data + e->datalen);
    t.bytes += e->datalen;
  }
  const bus::MessageAuthenticator auth(bus::AuthKey::Generate());
  std::printf("bench_auth: %s, %d queries, load %s\n", log_path.c_str(), queries,
              ReadLoadAverage().c_str());
  std::printf("%-26s %8s %10s %12s %12s %12s %12s\n", "channel", "messages", "mean B",
              "sign us/msg", "verify us", "copy us", "ms/query");
  nlohmann::json out = {
      {"log", log_path}, {"queries", queries}, {"channels", nlohmann::json::object()}};
  double total_seconds = 0.0, total_copy = 0.0;
  int64_t total_messages = 0, total_bytes = 0;
  volatile int sink = 0;
  for (auto& [channel, t] : traffic) {
    auto messages = t.messages;  // signed in place
    int64_t counter = 0;
    const double sign = BestPass(repeats, [&] {
      for (auto& m : messages)
        auth.Sign(channel, 1, ++counter, m.data(), static_cast<int>(m.size()));
    });
    const double verify = BestPass(repeats, [&] {
      for (const auto& m : messages)
        sink += static_cast<int>(auth.Verify(channel, m.data(), static_cast<int>(m.size())));
    });
    // What the Bus already does per message without a key: one copy of the encoding.
    const double copy = BestPass(repeats, [&] {
      for (const auto& m : t.messages) {
        std::vector<uint8_t> c(m);
        sink += c[c.size() / 2];
      }
    });
    const auto n = static_cast<double>(t.messages.size());
    const double per_query_ms = (sign + verify) / queries * 1e3;
    std::printf("%-26s %8zu %10.0f %12.2f %12.2f %12.2f %12.3f\n", channel.c_str(),
                t.messages.size(), static_cast<double>(t.bytes) / n, sign / n * 1e6,
                verify / n * 1e6, copy / n * 1e6, per_query_ms);
    out["channels"][channel] = {
        {"messages", t.messages.size()}, {"mean_bytes", static_cast<double>(t.bytes) / n},
        {"sign_us", sign / n * 1e6},     {"verify_us", verify / n * 1e6},
        {"copy_us", copy / n * 1e6},     {"sign_and_verify_ms_per_query", per_query_ms}};
    total_seconds += sign + verify;
    total_copy += copy;
    total_messages += static_cast<int64_t>(t.messages.size());
    total_bytes += t.bytes;
  }
  std::printf(
      "%-26s %8lld %10.0f %12s %12s %12s %12.3f\n", "all", static_cast<long long>(total_messages),
      static_cast<double>(total_bytes) / static_cast<double>(std::max<int64_t>(1, total_messages)),
      "", "", "", total_seconds / queries * 1e3);
  std::printf("per query: %.1f messages, %.0f kB, sign + one verification %.3f ms (copy %.3f ms)\n",
              static_cast<double>(total_messages) / queries,
              static_cast<double>(total_bytes) / queries / 1e3, total_seconds / queries * 1e3,
              total_copy / queries * 1e3);
  out["per_query"] = {{"messages", static_cast<double>(total_messages) / queries},
                      {"bytes", static_cast<double>(total_bytes) / queries},
                      {"sign_and_verify_ms", total_seconds / queries * 1e3},
                      {"copy_ms", total_copy / queries * 1e3}};
  out["load"] = ReadLoadAverage();
  WriteStatsFile(json_path, out);
  return sink == -1 ? 1 : 0;
}

}  // namespace
}  // namespace dempref

int main(int argc, char** argv) {
  return dempref::GuardedMain("bench_auth", [&] { return dempref::Main(argc, argv); });
}

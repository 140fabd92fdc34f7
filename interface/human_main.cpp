// dempref-human: a simulated person behind the LCM interface protocol, for experiments and tests.
// Answers every query of the session it serves (optimal: by w_true; noisy: sampling the answer
// model with its own beta), resends each answer until acknowledged, and exits when the session is
// done.

#include <spdlog/spdlog.h>

#include <CLI/CLI.hpp>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <sstream>
#include <thread>

#include "bus/bus.hpp"
#include "interface/interface_client.hpp"
#include "learning/simulated_human.hpp"
#include "optimisation/random.hpp"
#include "service/service_common.hpp"
#include "service/service_flags.hpp"
#include "session/session.hpp"

namespace dempref {
namespace {

Eigen::VectorXd ParseWeights(const std::string& text) {
  std::string cleaned = text;
  for (char& c : cleaned) c = c == ',' ? ' ' : c;
  std::istringstream in(cleaned);
  std::vector<double> values;
  double v;
  while (in >> v) values.push_back(v);
  if (!in.eof() || values.empty())
    throw std::invalid_argument("--w-true \"" + text +
                                "\": expected numbers like 0.5,-0.2,0.2,-0.7");
  Eigen::VectorXd w =
      Eigen::Map<Eigen::VectorXd>(values.data(), static_cast<Eigen::Index>(values.size()));
  if (!w.allFinite() || w.norm() == 0.0)
    throw std::invalid_argument("--w-true must be finite and not all zero");
  return w.normalized();
}

int Main(int argc, char** argv) {
  CLI::App app{"DemPref simulated person (LCM interface)"};
  ServiceFlags service;
  InterfaceClientOptions options;
  std::string domain = "driver", w_text, kind = "optimal", stats_path;
  double beta = 5.0, think_seconds = 0.0, same_threshold = 0.0;
  std::uint64_t seed = 0;
  bool stay = false;
  int64_t hold_query = 0;
  std::string release_file;
  app.add_option("--domain", domain,
                 "domain whose default true weight is used (and whose queries are answered)");
  app.add_option("--w-true", w_text, "true weight, e.g. 0.5,-0.2,0.2,-0.7 (default: the domain's)");
  app.add_option("--human", kind, "optimal or noisy")->check(CLI::IsMember({"optimal", "noisy"}));
  app.add_option("--beta", beta, "the noisy person's rationality")->check(CLI::PositiveNumber);
  app.add_option("--seed", seed, "the noisy (and unsure) person's seed");
  app.add_option("--same-threshold", same_threshold,
                 "options whose rewards differ by less are about the same (a weak answer, or a "
                 "random choice where the query allows none); 0 = never")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--think", think_seconds, "seconds to wait before answering");
  app.add_option("--id", options.interface_id, "interface id (default host:pid:random)");
  app.add_flag("--stay", stay, "keep running after the session is done");
  app.add_option("--stats", stats_path, "JSON stats file written on exit");
  // For tests that must see something happen while the session is still open (the injectors'
  // traffic reaching every receiver): they hold the last answer back until they are done.
  auto* hold = app.add_option("--hold", hold_query,
                              "answer this query (its index) only once the --release file exists")
                   ->check(CLI::PositiveNumber);
  auto* release = app.add_option("--release", release_file, "the file --hold waits for");
  hold->needs(release);
  release->needs(hold);
  service.AddTo(app);
  CLI11_PARSE(app, argc, argv);
  const bus::BusOptions bus_options = service.Apply("human");

  const Eigen::VectorXd w_true = w_text.empty() ? DefaultTrueWeight(domain) : ParseWeights(w_text);
  std::unique_ptr<SimulatedHuman> person;
  if (kind == "noisy") {
    person = std::make_unique<NoisyHuman>(w_true, beta, seed);
  } else {
    person = std::make_unique<OptimalHuman>(w_true);
  }
  if (same_threshold > 0.0) {
    person =
        std::make_unique<UnsureHuman>(std::move(person), w_true, same_threshold, MixSeed(seed, 1));
  }
  std::atomic<bool>& stop = InstallStopSignals();
  bus::Bus bus(bus_options);
  InterfaceClient client(&bus, options);
  int64_t dropped_queries = 0;
  std::vector<ReceivedQuery> waiting;
  bool hold_logged = false;
  client.set_on_query([&](const ReceivedQuery& q) {
    if (q.domain != domain || q.features.cols() != w_true.size()) {
      ++dropped_queries;
      bus.CountDrop(
          bus::kQueryChannel, "other_domain",
          "query on " + q.domain + " with " + std::to_string(q.features.cols()) + " features");
      return;
    }
    waiting.push_back(q);
  });
  client.set_on_ack([&](int64_t query_id, bool accepted, const std::string& message) {
    spdlog::info("human {}: query {} {}: {}", client.id(), query_id,
                 accepted ? "acknowledged" : "refused",
                 bus::SanitizeText(message, bus::kMaxTextLength, bus::TextRule::kDisplay));
  });
  spdlog::info("human {} ({}) on {} with w_true of {} values", client.id(), kind, bus.url(),
               w_true.size());
  while (!stop.load() && !(client.session_done() && client.pending_answers() == 0 && !stay)) {
    client.Poll(50);
    std::vector<ReceivedQuery> held;
    for (const ReceivedQuery& q : waiting) {
      // Once the session said it is done no query of it is open: whatever still comes (a late
      // copy, or a forgery with the session's id) would only leave an answer nobody acknowledges,
      // and the loop waits for acknowledgements before it ends.
      if (client.session_done()) break;
      if (q.query_id == hold_query && !std::filesystem::exists(release_file)) {
        if (held.empty() || held.back().query_id != q.query_id) held.push_back(q);
        if (!hold_logged)
          spdlog::info("human {}: query {} held until {} exists", client.id(), q.query_id,
                       release_file);
        hold_logged = true;
        continue;
      }
      if (think_seconds > 0.0)
        std::this_thread::sleep_for(std::chrono::duration<double>(think_seconds));
      try {
        const Answer answer = person->Respond(q.features, q.model);
        client.SendAnswer(q, answer);
        spdlog::info("human {}: query {} answered {}", client.id(), q.query_id,
                     FormatAnswer(answer));
      } catch (const std::exception& e) {
        bus.CountDrop(bus::kQueryChannel, "unanswerable", e.what());
      }
    }
    waiting = std::move(held);
  }
  nlohmann::json stats = client.StatsJson();
  stats["queries_of_other_domains"] = dropped_queries;
  stats["bus"] = BusCountersJson(bus);
  WriteStatsFile(stats_path, stats);
  return 0;
}

}  // namespace
}  // namespace dempref

int main(int argc, char** argv) {
  return dempref::GuardedMain("dempref-human", [&] { return dempref::Main(argc, argv); });
}

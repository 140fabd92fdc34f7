// bench_service: query latency of the distributed service against in-process optimisation and the
// paper-style baseline. The posterior is the domain's demonstration posterior (as bench_query); the
// problem is a query of --options options with the IC incumbent. Each distributed repetition uses
// a new posterior version, so its latency includes sending the sample set to the workers.
// Run it where workers are up (scripts/bench.sh starts them inside a private network namespace).

#include <spdlog/spdlog.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cstdio>
#include <map>
#include <memory>

#include "bus/bus.hpp"
#include "bus/ids.hpp"
#include "coordinator/distributed_query_generator.hpp"
#include "coordinator/status_publisher.hpp"
#include "domains/trajectory_io.hpp"
#include "service/service_common.hpp"
#include "service/service_flags.hpp"
#include "session/session.hpp"

namespace dempref {
namespace {

double Percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const double pos = p * static_cast<double>(v.size() - 1);
  const size_t lo = static_cast<size_t>(pos);
  const size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (pos - static_cast<double>(lo)) * (v[hi] - v[lo]);
}

struct Series {
  std::string name;
  std::vector<double> seconds, objectives;
  std::vector<Eigen::VectorXd> best_x;
  nlohmann::json Json() const {
    return {{"name", name},
            {"repeats", seconds.size()},
            {"median_seconds", Percentile(seconds, 0.5)},
            {"p95_seconds", Percentile(seconds, 0.95)},
            {"median_objective", Percentile(objectives, 0.5)},
            {"seconds", seconds},
            {"objectives", objectives}};
  }
  void Print() const {
    std::printf(
        "  %-34s median %7.4f s  p95 %7.4f s  objective median %.5f (min %.5f, max %.5f)  n=%zu\n",
        name.c_str(), Percentile(seconds, 0.5), Percentile(seconds, 0.95),
        Percentile(objectives, 0.5),
        objectives.empty() ? 0.0 : *std::min_element(objectives.begin(), objectives.end()),
        objectives.empty() ? 0.0 : *std::max_element(objectives.begin(), objectives.end()),
        seconds.size());
    std::fflush(stdout);
  }
};

// Where a distributed query's wall time goes (medians over the queries, docs/benchmarks.md): until
// the request is out (sample set), until the first grant (the workers build the task), the starts
// until the last candidate, its scoring, the finish; beside the ideal (start seconds / workers)
// and the coordinator's CPU by activity.
nlohmann::json PrintBreakdown(const std::vector<QueryReport>& reports, int workers) {
  std::map<std::string, std::vector<double>> v;
  for (const QueryReport& q : reports) {
    v["request"].push_back(q.request_seconds);
    v["first_grant"].push_back(q.first_grant_seconds - q.request_seconds);
    v["starts"].push_back(q.last_candidate_seconds - q.first_grant_seconds);
    v["last_scoring"].push_back(q.scored_seconds - q.last_candidate_seconds);
    v["finish"].push_back(q.seconds - q.scored_seconds);
    v["total"].push_back(q.seconds);
    v["ideal_starts"].push_back(q.start_seconds / workers);
    for (int a = 0; a < kNumCpuActivities; ++a) {
      v[std::string("cpu_") + ToString(static_cast<CpuActivity>(a))].push_back(q.cpu.seconds[a]);
    }
    v["cpu_total"].push_back(q.cpu.total());
  }
  nlohmann::json out;
  std::printf("    breakdown, median ms a query:");
  for (const char* key :
       {"request", "first_grant", "starts", "last_scoring", "finish", "total", "ideal_starts"}) {
    out[key] = Percentile(v[key], 0.5);
    std::printf(" %s %.1f", key, 1e3 * Percentile(v[key], 0.5));
  }
  std::printf("\n    coordinator CPU, median ms a query:");
  for (auto& [key, values] : v) {
    if (key.rfind("cpu_", 0) != 0) continue;
    out[key] = Percentile(values, 0.5);
    std::printf(" %s %.1f", key.c_str() + 4, 1e3 * Percentile(values, 0.5));
  }
  std::printf("\n");
  return out;
}

int Main(int argc, char** argv) {
  CLI::App app{
      "Latency of the distributed query service vs in-process and the paper-style baseline"};
  std::string domain_name = "driver", objective_name = "information_gain", json_path;
  const QueryOptimizerOptions defaults;
  int samples = 50000, repeats = 10, options = 3, workers = 0;
  int starts = defaults.num_starts, evaluations = defaults.max_evaluations_per_start;
  int candidates = defaults.start_candidates, search_samples = defaults.search_samples;
  int baseline_repeats = 3;
  std::vector<int> in_process_threads{1, 2};
  double wait_seconds = 30.0;
  ServiceFlags service("warn");
  std::string config;
  app.add_option(
      "-c,--config", config,
      "session JSON (e.g. configs/fetch.json: domain, demonstrations, optimizer budget); "
      "the flags below override it");
  auto* domain_flag = app.add_option("--domain", domain_name, "any domain MakeDomain knows");
  auto* samples_flag = app.add_option("--samples", samples, "posterior samples");
  auto* starts_flag = app.add_option("--starts", starts, "starts per query");
  auto* evaluations_flag =
      app.add_option("--evaluations", evaluations, "max evaluations per start");
  auto* candidates_flag =
      app.add_option("--candidates", candidates, "random candidates screened per start");
  auto* search_flag = app.add_option("--search-samples", search_samples,
                                     "thinned samples the local search uses (0 = all)");
  auto* options_flag =
      app.add_option("--options", options, "options per query (one is the IC incumbent)");
  auto* objective_flag =
      app.add_option("--objective", objective_name, "information_gain or volume_removal");
  app.add_option("--repeats", repeats, "queries timed per configuration");
  app.add_option("--workers", workers, "workers to wait for (0 = no distributed runs)");
  app.add_option("--wait-seconds", wait_seconds, "how long to wait for them");
  bool no_in_process = false, interleave = false;
  app.add_flag("--interleave", interleave,
               "with N >= 2 workers: time every query on 1 of them, then on all N, back to back "
               "(same starts; the ratio then shares the machine's moods)");
  app.add_option("--in-process-threads", in_process_threads,
                 "thread counts of the in-process runs");
  app.add_flag("--no-in-process", no_in_process, "skip the in-process runs");
  // The last one wins, so scripts/bench.sh can turn the baseline off after the first run.
  app.add_option("--baseline-repeats", baseline_repeats,
                 "repetitions of the paper-style baseline (0 = none)")
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
  app.add_option("--json", json_path, "write the figures as JSON");
  service.AddTo(app);
  CLI11_PARSE(app, argc, argv);
  const bus::BusOptions bus_options = service.Apply("bench");
  if (no_in_process) in_process_threads.clear();

  // Without a config: the flags' defaults. With one: the config, and only the flags given.
  const bool all = config.empty();
  SessionOptions so = all ? SessionOptions{} : SessionOptions::FromJson(ReadJsonFile(config));
  if (all || domain_flag->count() > 0) so.domain = domain_name;
  if (all || samples_flag->count() > 0) so.sampler.num_samples = samples;
  if (all || options_flag->count() > 0) so.num_options = options;
  if (all || objective_flag->count() > 0) so.objective = ObjectiveKindFromString(objective_name);
  if (all || starts_flag->count() > 0) so.optimizer.num_starts = starts;
  if (all || evaluations_flag->count() > 0) so.optimizer.max_evaluations_per_start = evaluations;
  if (all || candidates_flag->count() > 0) so.optimizer.start_candidates = candidates;
  if (all || search_flag->count() > 0) so.optimizer.search_samples = search_samples;
  so.num_queries = 0;
  so.csv_path.clear();
  so.answers_path.clear();
  so.journal_path.clear();
  domain_name = so.domain;
  objective_name = ToString(so.objective);
  samples = so.sampler.num_samples;
  options = so.num_options;
  starts = so.optimizer.num_starts;
  evaluations = so.optimizer.max_evaluations_per_start;
  candidates = so.optimizer.start_candidates;
  search_samples = so.optimizer.search_samples;
  InProcessQueryGenerator unused_generator;
  auto human = MakeSimulatedAnswerSource(so, DefaultTrueWeight(so.domain));
  Session session(so, &unused_generator, human.get());
  session.Start();
  const QueryObjective objective(so.objective, so.answer_model, so.beta_pref, so.num_options,
                                 &session.samples());
  QueryProblem problem;
  problem.domain = &session.domain();
  problem.objective = &objective;
  if (!session.incumbents().empty())
    problem.fixed_options = session.incumbents()[0].features.transpose();
  QueryOptimizerOptions base = so.optimizer;
  base.threads = 1;

  std::printf(
      "bench_service domain=%s objective=%s samples=%d options=%d (IC) starts=%d evaluations=%d "
      "candidates=%d search_samples=%d repeats=%d\n",
      domain_name.c_str(), objective_name.c_str(), samples, options, starts, evaluations,
      candidates, search_samples, repeats);
  std::vector<Series> series;
  nlohmann::json out = {{"domain", domain_name},
                        {"samples", samples},
                        {"options", options},
                        {"starts", starts},
                        {"evaluations", evaluations},
                        {"candidates", candidates},
                        {"search_samples", search_samples}};

  std::unique_ptr<bus::Bus> bus;
  std::unique_ptr<StatusPublisher> status;
  std::unique_ptr<DistributedQueryGenerator> generator;
  if (workers > 0) {
    bus = std::make_unique<bus::Bus>(bus_options);
    const int64_t session_id = bus::NewSessionId();
    status = std::make_unique<StatusPublisher>(bus.get(), session_id, domain_name, repeats);
    status->SetState("generating", "benchmark");
    DistributedQueryGeneratorOptions go;
    go.no_worker_seconds = wait_seconds;
    generator = std::make_unique<DistributedQueryGenerator>(bus.get(), session_id, go);
    generator->set_samples(&session.samples());
    const int ready = generator->WaitForWorkers(workers, wait_seconds);
    if (ready < workers)
      throw std::runtime_error(std::to_string(ready) + " of " + std::to_string(workers) +
                               " workers");
    QueryOptimizerOptions warm = base;
    warm.seed = 999999;
    generator->Generate(problem, warm, 0);  // workers build their domain and objective caches
    Series s{"distributed, " + std::to_string(workers) + " worker(s)", {}, {}, {}};
    Series one{"distributed, 1 of " + std::to_string(workers) + " worker(s)", {}, {}, {}};
    const bool both = interleave && workers >= 2;
    std::vector<double> ratios;
    std::vector<QueryReport> reports;
    for (int r = 0; r < repeats; ++r) {
      QueryOptimizerOptions o = base;
      o.seed = static_cast<std::uint64_t>(r + 1);
      if (both) {
        generator->set_max_workers(1);
        const QueryOptimizerSummary sum = generator->Generate(problem, o, r + 1);
        one.seconds.push_back(sum.seconds);
        one.objectives.push_back(sum.best.value);
        one.best_x.push_back(sum.best.x);
        generator->set_max_workers(0);
      }
      const QueryOptimizerSummary sum = generator->Generate(problem, o, r + 1);
      s.seconds.push_back(sum.seconds);
      s.objectives.push_back(sum.best.value);
      s.best_x.push_back(sum.best.x);
      reports.push_back(generator->reports().back());
      if (both) ratios.push_back(one.seconds.back() / sum.seconds);
    }
    out["breakdown"] = PrintBreakdown(reports, workers);
    if (both) {
      one.Print();
      out["distributed_one_worker"] = one.Json();
      const auto median = [](std::vector<double> v) { return Percentile(std::move(v), 0.5); };
      const double speedup = median(one.seconds) / median(s.seconds);
      std::printf(
          "    %d workers vs 1 on the same starts: %.2fx (median of per-query ratios %.2fx)\n",
          workers, speedup, median(ratios));
      out["speedup_vs_one_worker"] = speedup;
      out["median_per_query_speedup"] = median(ratios);
    }
    s.Print();
    out["distributed"] = s.Json();
    out["workers"] = workers;
    out["in_process_starts"] = generator->stats().starts_by_worker.count("in-process")
                                   ? generator->stats().starts_by_worker.at("in-process")
                                   : 0;
    series.push_back(s);
    status->SetState("done");
  }
  for (int threads : in_process_threads) {
    Series s{"in-process, " + std::to_string(threads) + " thread(s)", {}, {}, {}};
    for (int r = 0; r < repeats; ++r) {
      QueryOptimizerOptions o = base;
      o.seed = static_cast<std::uint64_t>(r + 1);
      o.threads = threads;
      const QueryOptimizerSummary sum = OptimizeQuery(problem, o);
      s.seconds.push_back(sum.seconds);
      s.objectives.push_back(sum.best.value);
      s.best_x.push_back(sum.best.x);
    }
    s.Print();
    out["in_process_" + std::to_string(threads)] = s.Json();
    if (!series.empty() && series.front().name.rfind("distributed", 0) == 0) {
      int same = 0;
      for (int r = 0; r < repeats; ++r) same += series.front().best_x[r] == s.best_x[r] ? 1 : 0;
      std::printf("    same best candidate as the distributed run: %d of %d queries\n", same,
                  repeats);
      out["same_best_as_distributed_" + std::to_string(threads)] = same;
    }
    series.push_back(s);
  }
  if (baseline_repeats > 0) {
    Series s{"paper-style baseline (1 start, FD)", {}, {}, {}};
    for (int r = 0; r < baseline_repeats; ++r) {
      QueryOptimizerOptions o = base;
      o.seed = static_cast<std::uint64_t>(r + 1);
      o.num_starts = 1;
      o.max_evaluations_per_start = 15000;
      o.start_candidates = 1;
      o.search_samples = 0;  // the paper searches on every sample
      o.gradient = GradientMode::kFiniteDifferenceObjective;
      const QueryOptimizerSummary sum = OptimizeQuery(problem, o);
      s.seconds.push_back(sum.seconds);
      s.objectives.push_back(sum.best.value);
    }
    s.Print();
    out["paper_baseline"] = s.Json();
  }
  if (!json_path.empty()) WriteJsonFile(json_path, out);
  return 0;
}

}  // namespace
}  // namespace dempref

int main(int argc, char** argv) {
  return dempref::GuardedMain("bench_service", [&] { return dempref::Main(argc, argv); });
}

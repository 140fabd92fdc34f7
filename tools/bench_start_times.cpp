// bench_start_times: the thread CPU time of real query-optimisation starts, per domain, at the
// budgets of configs/DOMAIN.json, on the set the workers search on (the demonstration posterior
// thinned to search_samples): what the SIMULATED workers of the scaling measurements draw from
// (dempref-worker --simulate-start-seconds DOMAIN; docs/scaling.md). Thread CPU time does not
// depend on what else the machine runs; wall time does.
//
//   bench_start_times --starts 40 -c configs/driver.json -c configs/lander.json --out FILE

#include <time.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <numeric>

#include "domains/trajectory_io.hpp"
#include "session/session.hpp"

namespace dempref {
namespace {

double ThreadCpu() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

double Percentile(std::vector<double> v, double p) {
  std::sort(v.begin(), v.end());
  const double pos = p * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<std::size_t>(pos);
  const std::size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (pos - static_cast<double>(lo)) * (v[hi] - v[lo]);
}

nlohmann::json Measure(const std::string& config, int starts) {
  SessionOptions so = SessionOptions::FromJson(ReadJsonFile(config));
  so.num_queries = 0;
  so.csv_path.clear();
  so.answers_path.clear();
  so.journal_path.clear();
  InProcessQueryGenerator unused_generator;
  auto human = MakeSimulatedAnswerSource(so, DefaultTrueWeight(so.domain));
  Session session(so, &unused_generator, human.get());
  session.Start();
  // The workers' problem: the objective on the search set.
  const Eigen::MatrixXd search = ThinSamples(session.samples(), so.optimizer.search_samples);
  const QueryObjective objective(so.objective, so.answer_model, so.beta_pref, so.num_options,
                                 &search);
  QueryProblem problem;
  problem.domain = &session.domain();
  problem.objective = &objective;
  if (!session.incumbents().empty())
    problem.fixed_options = session.incumbents()[0].features.transpose();
  QueryOptimizerOptions options = so.optimizer;
  options.threads = 1;
  std::vector<double> seconds;
  for (int k = 0; k < starts; ++k) {
    const double begin = ThreadCpu();
    const StartResult r = RunStart(problem, options, k, std::numeric_limits<double>::infinity());
    seconds.push_back(ThreadCpu() - begin);
    std::printf("  %s start %d: %.4f s thread CPU (%s)\n", so.domain.c_str(), k, seconds.back(),
                ToString(r.status).c_str());
    std::fflush(stdout);
  }
  return {{"config", config},
          {"clock", "thread_cpu"},
          {"starts", starts},
          {"mean", std::accumulate(seconds.begin(), seconds.end(), 0.0) /
                       static_cast<double>(seconds.size())},
          {"p50", Percentile(seconds, 0.5)},
          {"p95", Percentile(seconds, 0.95)},
          {"seconds", seconds}};
}

int Main(int argc, char** argv) {
  CLI::App app{"Thread CPU time of real starts per domain (for SIMULATED workers)"};
  std::vector<std::string> configs;
  int starts = 40;
  std::string out_path, note;
  app.add_option("-c,--config", configs, "session JSON, one per domain")->required();
  app.add_option("--starts", starts, "starts measured per domain")->check(CLI::Range(1, 10000));
  app.add_option("--out", out_path, "the start-times file to write")->required();
  app.add_option("--note", note, "where and under what load it was measured");
  CLI11_PARSE(app, argc, argv);
  nlohmann::json domains = nlohmann::json::object();
  for (const std::string& config : configs) {
    const std::string domain = SessionOptions::FromJson(ReadJsonFile(config)).domain;
    domains[domain] = Measure(config, starts);
  }
  char date[64];
  const std::time_t now = std::time(nullptr);
  std::strftime(date, sizeof date, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&now));
  const nlohmann::json doc = {
      {"format", "dempref-start-times-1"},
      {"measured",
       {{"when", date},
        {"how",
         "build/tools/bench_start_times: starts 0..N-1 of each config's first query (the "
         "demonstration posterior thinned to search_samples, the IC incumbent), one at a time, "
         "CLOCK_THREAD_CPUTIME_ID around RunStart"},
        {"note", note}}},
      {"domains", domains}};
  std::ofstream out(out_path);
  out << doc.dump(1) << "\n";
  if (!out) {
    std::fprintf(stderr, "bench_start_times: cannot write %s\n", out_path.c_str());
    return 1;
  }
  std::printf("wrote %s\n", out_path.c_str());
  return 0;
}

}  // namespace
}  // namespace dempref

int main(int argc, char** argv) { return dempref::Main(argc, argv); }

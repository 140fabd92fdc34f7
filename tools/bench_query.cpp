// bench_query: how long one query takes to optimise in this process, and how good it is.
// The posterior is the demonstration posterior of the domain's simulated demonstration; every
// repetition optimises a fresh query (new seed) on the same samples.

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cstdio>

#include "learning/sampler.hpp"
#include "session/session.hpp"

namespace dempref {
namespace {

double Percentile(std::vector<double> v, double p) {
  std::sort(v.begin(), v.end());
  const double pos = p * static_cast<double>(v.size() - 1);
  const size_t lo = static_cast<size_t>(pos);
  const size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (pos - static_cast<double>(lo)) * (v[hi] - v[lo]);
}

int Main(int argc, char** argv) {
  CLI::App app{"Benchmark of one query optimisation in this process"};
  std::string domain_name = "driver", optimizer = "lbfgs", objective_name = "information_gain";
  int samples = 50000, starts = 4, repeats = 7, threads = 1, options = 3, evaluations = 60,
      candidates = 1, search_samples = 0;
  std::string demonstrations;
  bool baseline = false;
  app.add_option("--domain", domain_name, "driver, lander or fetch");
  app.add_option("--samples", samples, "posterior samples");
  app.add_option("--starts", starts, "starts per query");
  app.add_option("--evaluations", evaluations, "max evaluations per start");
  app.add_option("--candidates", candidates, "random candidates screened per start");
  app.add_option("--search-samples", search_samples,
                 "thinned samples the local search uses (0 = all)");
  app.add_option("--demonstrations", demonstrations, "demonstrations file (default: simulate one)");
  app.add_option("--repeats", repeats, "queries to time");
  app.add_option("--threads", threads, "threads");
  app.add_option("--options", options, "options per query (one is the IC incumbent)");
  app.add_option("--optimizer", optimizer, "lbfgs, slsqp, mma or ipopt");
  app.add_option("--objective", objective_name, "information_gain or volume_removal");
  app.add_flag("--paper-baseline", baseline,
               "optimise like the paper: one start, finite differences over the whole objective");
  CLI11_PARSE(app, argc, argv);

  SessionOptions so;
  so.domain = domain_name;
  so.sampler.num_samples = samples;
  so.num_options = options;
  so.optimizer.num_starts = baseline ? 1 : starts;
  so.optimizer.max_evaluations_per_start = baseline ? 15000 : evaluations;
  so.optimizer.threads = threads;
  so.optimizer.start_candidates = baseline ? 1 : candidates;
  so.optimizer.search_samples = baseline ? 0 : search_samples;
  so.demonstrations_path = demonstrations;
  so.demonstrations.num_starts = 4;
  so.demonstrations.max_evaluations = 30;
  so.objective = ObjectiveKindFromString(objective_name);
  so.optimizer.optimizer = LocalOptimizerFromString(optimizer);
  if (baseline) so.optimizer.gradient = GradientMode::kFiniteDifferenceObjective;
  so.num_queries = 0;
  InProcessQueryGenerator generator;
  auto human = MakeSimulatedAnswerSource(so, DefaultTrueWeight(so.domain));
  Session session(so, &generator, human.get());
  session.Start();

  const QueryObjective objective(so.objective, so.answer_model, so.beta_pref, so.num_options,
                                 &session.samples());
  QueryProblem problem;
  problem.domain = &session.domain();
  problem.objective = &objective;
  if (!session.incumbents().empty())
    problem.fixed_options = session.incumbents()[0].features.transpose();

  std::vector<double> seconds, values;
  long total_evaluations = 0;
  for (int r = 0; r < repeats; ++r) {
    QueryOptimizerOptions o = so.optimizer;
    o.seed = static_cast<std::uint64_t>(r + 1);
    const QueryOptimizerSummary s = OptimizeQuery(problem, o);
    seconds.push_back(s.seconds);
    values.push_back(s.best.value);
    total_evaluations += s.evaluations;
  }
  std::printf(
      "bench_query domain=%s objective=%s samples=%d options=%d starts=%d threads=%d optimizer=%s "
      "gradient=%s\n",
      domain_name.c_str(), objective_name.c_str(), samples, options, so.optimizer.num_starts,
      threads, optimizer.c_str(), baseline ? "finite_difference(objective)" : "analytic");
  std::printf("  seconds per query: median %.4f  p95 %.4f  (repeats %d)\n",
              Percentile(seconds, 0.5), Percentile(seconds, 0.95), repeats);
  std::printf("  objective: median %.5f  min %.5f  max %.5f\n", Percentile(values, 0.5),
              *std::min_element(values.begin(), values.end()),
              *std::max_element(values.begin(), values.end()));
  std::printf("  evaluations per query: %.1f (candidates per start %d, search samples %d)\n",
              static_cast<double>(total_evaluations) / repeats, so.optimizer.start_candidates,
              so.optimizer.search_samples);
  return 0;
}

}  // namespace
}  // namespace dempref

int main(int argc, char** argv) {
  try {
    return dempref::Main(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_query: error: %s\n", e.what());
    return 2;
  }
}

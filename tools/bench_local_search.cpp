// bench_local_search: the objective a query search reaches against the CPU time it spends, for
// several search methods on the same queries (docs/local_search.md).
//
// A session of the config's domain runs with cheap screening queries (so its posteriors come from
// real answers to real incumbents); at the posteriors after each --answers count it stops and runs
// every method of --methods on that query problem (the session's own incumbent as the fixed
// option), for --seeds query seeds, on one thread. Each row of the CSV is one (posterior, seed,
// method) query: CPU seconds, rollouts, evaluations and the objective on the full sample set.
// With --profile it also times the pieces of one evaluation (rollouts, Jacobians, objective on the
// search and the full set).

#include <CLI/CLI.hpp>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <set>
#include <sstream>

#include "session/session.hpp"
#include "session/session_flags.hpp"

namespace dempref {
namespace {

double CpuNow() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

struct Method {
  std::string label;
  QueryOptimizerOptions options;
};

// [{"label": "...", "optimizer": {...keys over the config's optimizer...}}, ...]
std::vector<Method> ReadMethods(const std::string& path, const QueryOptimizerOptions& base) {
  const nlohmann::json json = ReadJsonFile(path);
  if (!json.is_array()) throw std::invalid_argument(path + ": expected an array of methods");
  std::vector<Method> methods;
  for (size_t i = 0; i < json.size(); ++i) {
    const std::string where = path + "[" + std::to_string(i) + "]";
    const nlohmann::json& m = json[i];
    if (!m.is_object() || !m.contains("label") || !m.at("label").is_string() ||
        !m.contains("optimizer") || !m.at("optimizer").is_object() || m.size() != 2) {
      throw std::invalid_argument(where + ": expected {\"label\": string, \"optimizer\": {...}}");
    }
    const std::string label = m.at("label").get<std::string>();
    if (label.find_first_of(",\"\n\r") != std::string::npos) {
      // It is a column of the CSV, written as it is.
      throw std::invalid_argument(where + ".label \"" + label +
                                  "\" must not hold a comma, a quote or a line break");
    }
    nlohmann::json options = base.ToJson();
    options.update(m.at("optimizer"));
    methods.push_back({label, QueryOptimizerOptions::FromJson(options, where + ".optimizer")});
  }
  return methods;
}

// The rollouts one start of `o` simulates at most (screening, then the solver's evaluations: a
// value costs one rollout per new option, a Jacobian 1 + ControlDim perturbed ones per option).
long RolloutsOf(const QueryOptimizerSummary& s, const QueryOptimizerOptions& o,
                const QueryProblem& problem) {
  const long per_value = problem.NumNew();
  if (IsDerivativeFree(o.optimizer) || o.max_evaluations_per_start <= 1)
    return s.evaluations * per_value;
  long rollouts = 0;
  for (const StartResult& r : s.starts) {
    const long screening = std::min<long>(r.evaluations, o.start_candidates);
    const long solver = r.evaluations - screening;
    // Every solver evaluation but the budget's last computes Jacobians.
    const long with_gradient = std::max<long>(0, solver - 1);
    rollouts +=
        (screening + solver) * per_value + with_gradient * per_value * problem.domain->ControlDim();
  }
  return rollouts;
}

// Wraps the in-process generator: at the chosen posterior versions, runs every method first.
class SweepGenerator : public QueryGenerator {
 public:
  SweepGenerator(std::set<int> versions, std::vector<Method> methods, int seeds, bool profile,
                 std::FILE* csv, std::string domain)
      : versions_(std::move(versions)),
        methods_(std::move(methods)),
        seeds_(seeds),
        profile_(profile),
        csv_(csv),
        domain_(std::move(domain)) {}

  QueryOptimizerSummary Generate(const QueryProblem& problem, const QueryOptimizerOptions& options,
                                 int posterior_version) override {
    if (versions_.count(posterior_version)) Sweep(problem, posterior_version);
    return inner_.Generate(problem, options, posterior_version);
  }

 private:
  void Sweep(const QueryProblem& problem, int answers) {
    if (profile_) Profile(problem, answers);
    for (int s = 0; s < seeds_; ++s) {
      for (const Method& m : methods_) {
        QueryOptimizerOptions o = m.options;
        o.threads = 1;
        o.seed = 1000 + static_cast<std::uint64_t>(s);
        const double c0 = CpuNow();
        const QueryOptimizerSummary r = OptimizeQuery(problem, o);
        const double cpu = CpuNow() - c0;
        std::fprintf(csv_, "%s,%d,%d,%s,%.4f,%.4f,%ld,%ld,%.6f\n", domain_.c_str(), answers, s,
                     m.label.c_str(), cpu, r.seconds, RolloutsOf(r, o, problem), r.evaluations,
                     r.best.value);
        std::fflush(csv_);
        std::fprintf(stderr, "answers %d seed %d %-24s cpu %.3f s objective %.5f\n", answers, s,
                     m.label.c_str(), cpu, r.best.value);
      }
    }
  }

  // CPU seconds per call of each piece of an evaluation, on random points.
  void Profile(const QueryProblem& problem, int answers) {
    const int n = 8;
    const QueryOptimizerOptions o = methods_.front().options;
    const Eigen::MatrixXd thinned = ThinSamples(problem.objective->samples(), o.search_samples);
    const QueryObjective& full = *problem.objective;
    const QueryObjective search(full.kind(), full.model(), full.beta(), full.num_options(),
                                &thinned);
    QueryProblem search_problem = problem;
    search_problem.objective = &search;
    QueryEvaluator on_search(search_problem), on_full(problem);
    const Domain& domain = *problem.domain;
    auto ws = domain.MakeWorkspace();
    Eigen::VectorXd features(domain.FeatureDim());
    Eigen::MatrixXd d_s(domain.FeatureDim(), domain.ScenarioDim()),
        d_c(domain.FeatureDim(), domain.ControlDim());
    double rollout = 0, jacobian = 0, score_search = 0, score_full = 0;
    for (int i = 0; i < n; ++i) {
      const Eigen::VectorXd x = StartingPoint(problem, 77, i);
      double c0 = CpuNow();
      const Eigen::MatrixXd f = on_search.NewFeatures(x);
      rollout += CpuNow() - c0;
      c0 = CpuNow();
      domain.FeaturesAndJacobians(*ws, problem.ScenarioOf(x), problem.ControlsOf(x, 0), features,
                                  d_s, d_c);
      jacobian += CpuNow() - c0;
      c0 = CpuNow();
      on_search.Score(f);
      score_search += CpuNow() - c0;
      c0 = CpuNow();
      on_full.Score(f);
      score_full += CpuNow() - c0;
    }
    std::printf(
        "profile %s answers=%d: per call, CPU ms: rollout of one option %.3f, its Jacobian %.3f, "
        "objective on %ld search samples %.3f, on %ld samples %.3f (new options per query %d)\n",
        domain_.c_str(), answers, 1e3 * rollout / (n * problem.NumNew()), 1e3 * jacobian / n,
        static_cast<long>(thinned.rows()), 1e3 * score_search / n,
        static_cast<long>(full.samples().rows()), 1e3 * score_full / n, problem.NumNew());
    std::fflush(stdout);
  }

  InProcessQueryGenerator inner_;
  std::set<int> versions_;
  std::vector<Method> methods_;
  int seeds_;
  bool profile_;
  std::FILE* csv_;
  std::string domain_;
};

int Main(int argc, char** argv) {
  CLI::App app{"Objective reached against CPU time for query search methods"};
  std::string config, methods_path, csv_path = "-", answers_text = "0,5,15";
  int seeds = 3, session_seed = 0, samples = 50000;
  bool profile = false;
  app.add_option("-c,--config", config, "session config (configs/lander.json)")->required();
  app.add_option("--methods", methods_path, "methods JSON: [{label, optimizer}]")->required();
  app.add_option("--answers", answers_text, "posteriors after these answer counts (0,5,15)");
  app.add_option("--seeds", seeds, "query seeds per posterior and method");
  app.add_option("--session-seed", session_seed, "seed of the session that makes the posteriors");
  app.add_option("--samples", samples, "posterior samples");
  app.add_option("--csv", csv_path, "output CSV (- = stdout)");
  app.add_flag("--profile", profile, "time the pieces of one evaluation at each posterior");
  CLI11_PARSE(app, argc, argv);

  SessionOptions so = SessionOptions::FromJson(ReadJsonFile(config));
  const std::vector<Method> methods = ReadMethods(methods_path, so.optimizer);
  if (methods.empty()) throw std::invalid_argument(methods_path + ": no methods");
  std::set<int> versions;
  std::stringstream list(answers_text);
  for (std::string item; std::getline(list, item, ',');) versions.insert(std::stoi(item));
  so.num_queries = *versions.rbegin() + 1;
  so.seed = static_cast<std::uint64_t>(session_seed);
  so.sampler.num_samples = samples;
  // The session's own queries: cheap screening (2 starts x 4 candidates).
  so.optimizer.optimizer = LocalOptimizer::kNloptLbfgs;
  so.optimizer.num_starts = 2;
  so.optimizer.start_candidates = 4;
  so.optimizer.max_evaluations_per_start = 1;
  so.csv_path.clear();
  so.journal_path.clear();

  std::FILE* csv = csv_path == "-" ? stdout : std::fopen(csv_path.c_str(), "w");
  if (!csv) throw std::runtime_error("cannot write " + csv_path);
  std::fprintf(csv,
               "domain,answers,seed,method,cpu_seconds,wall_seconds,rollouts,evaluations,"
               "objective\n");
  SweepGenerator generator(versions, methods, seeds, profile, csv, so.domain);
  auto human =
      MakeSimulatedAnswerSource(so, so.w_true.size() ? so.w_true : DefaultTrueWeight(so.domain));
  Session session(so, &generator, human.get());
  session.Start();
  while (!session.Finished()) session.Step();
  if (csv != stdout) std::fclose(csv);
  return 0;
}

}  // namespace
}  // namespace dempref

int main(int argc, char** argv) {
  try {
    return dempref::Main(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_local_search: error: %s\n", e.what());
    return 2;
  }
}

// `dempref`: the user-facing tool. Every subcommand reads and writes JSON files (see the README).

#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cerrno>
#include <climits>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iostream>
#include <optional>

#include "bus/auth.hpp"
#include "domains/trajectory_io.hpp"
#include "learning/posterior_summary.hpp"
#include "optimisation/random.hpp"
#include "session/demonstration_quality.hpp"
#include "session/session.hpp"
#include "session/session_flags.hpp"
#include "session/session_journal.hpp"
#include "tools/cli_json.hpp"

namespace dempref {
namespace {

void Emit(const nlohmann::json& json, const std::string& path) {
  if (path.empty() || path == "-") {
    std::cout << json.dump(1) << std::endl;
  } else {
    WriteJsonFile(path, json);
  }
}

nlohmann::json ReadInput(const std::string& path) {
  if (path == "-") {
    try {
      return nlohmann::json::parse(std::cin);
    } catch (const nlohmann::json::parse_error& e) {
      throw std::runtime_error(std::string("standard input: invalid JSON: ") + e.what());
    }
  }
  return ReadJsonFile(path);
}

// Where messages say a value sits: the file's name, or "stdin".
std::string Where(const std::string& path) { return path == "-" ? "stdin" : path; }

// evaluate: {"domain", "domain_options"?, "scenario"?, "controls"} -> trajectory + viewer geometry.
int Evaluate(const std::string& input, const std::string& output) {
  const std::string where = Where(input);
  // Held by value: ExpectJsonObject returns a reference to its argument.
  const nlohmann::json read = ReadInput(input);
  const nlohmann::json& in = ExpectJsonObject(read, where);
  CheckKnownKeys(in, where, {"domain", "domain_options", "scenario", "controls"});
  if (!in.contains("domain")) throw std::invalid_argument(where + ": needs \"domain\"");
  const std::string name = ReadDomainName(in["domain"], JsonPath(where, "domain"));
  const nlohmann::json options = in.value("domain_options", nlohmann::json::object());
  CheckDomainOptions(name, options, JsonPath(where, "domain_options"));
  const auto domain = MakeDomain(name, options);
  const Eigen::VectorXd scenario = in.contains("scenario")
                                       ? VectorFromJson(in["scenario"], JsonPath(where, "scenario"))
                                       : domain->DefaultScenario();
  if (!in.contains("controls")) throw std::invalid_argument(where + ": needs \"controls\"");
  const Eigen::VectorXd controls = VectorFromJson(in["controls"], JsonPath(where, "controls"));
  if (scenario.size() != domain->ScenarioDim() || controls.size() != domain->ControlDim()) {
    throw std::invalid_argument(
        where + ": " + domain->Name() + " needs " + std::to_string(domain->ScenarioDim()) +
        " scenario values and " + std::to_string(domain->ControlDim()) + " controls, got " +
        std::to_string(scenario.size()) + " and " + std::to_string(controls.size()));
  }
  auto ws = domain->MakeWorkspace();
  const Trajectory t = domain->Rollout(*ws, scenario, controls);
  nlohmann::json out = TrajectoryToJson(t);
  out["feature_names"] = domain->FeatureNames();
  out["viewer"] = domain->ViewerJson(t);
  Emit(out, output);
  return 0;
}

// posterior: a PosteriorSpec -> summary (mean, variance, m, acceptance rate, ESS).
int Posterior(const std::string& input, const std::string& output) {
  const PosteriorSpec spec = PosteriorSpecFromJson(ReadInput(input), Where(input));
  SamplerSummary summary;
  const Eigen::MatrixXd samples = SamplePosterior(spec.model, spec.sampler, &summary);
  Emit(PosteriorSummaryJson(samples, summary, spec.w_true), output);
  return 0;
}

// query: a QuerySpec (a PosteriorSpec plus the query to optimise) -> the options to show.
int Query(const std::string& input, const std::string& output) {
  const std::string where = Where(input);
  const QuerySpec spec = QuerySpecFromJson(ReadInput(input), where);
  const auto domain = MakeDomain(spec.domain, spec.domain_options);
  SamplerSummary sampler_summary;
  const Eigen::MatrixXd samples =
      SamplePosterior(spec.posterior.model, spec.posterior.sampler, &sampler_summary);
  const QueryObjective objective(spec.objective, spec.answer_model, spec.posterior.model.beta_pref,
                                 spec.num_options, &samples);
  QueryProblem problem;
  problem.domain = domain.get();
  problem.objective = &objective;
  std::vector<Trajectory> shown;
  if (!spec.incumbent.is_null()) {
    const std::string incumbent_where = JsonPath(where, "incumbent");
    Trajectory inc = TrajectoryFromJson(spec.incumbent, incumbent_where);
    ValidateTrajectory(*domain, inc, incumbent_where);
    problem.fixed_options = inc.features.transpose();
    shown.push_back(inc);
  }
  std::string why;
  if (!problem.IsValid(&why)) throw std::invalid_argument(where + ": " + why);
  const QueryOptimizerSummary result = OptimizeQuery(problem, spec.optimizer);
  auto ws = domain->MakeWorkspace();
  const Eigen::VectorXd scenario = problem.ScenarioOf(result.best.x);
  for (int j = 0; j < problem.NumNew(); ++j)
    shown.push_back(domain->Rollout(*ws, scenario, problem.ControlsOf(result.best.x, j)));
  nlohmann::json options_json = nlohmann::json::array();
  for (const auto& t : shown) options_json.push_back(TrajectoryToJson(t));
  Emit({{"options", options_json},
        {"objective", result.best.value},
        {"objective_kind", ToString(spec.objective)},
        {"answer_model", ToString(spec.answer_model)},
        {"evaluations", result.evaluations},
        {"starts_done", result.starts_done},
        {"seconds", result.seconds},
        {"posterior", PosteriorSummaryJson(samples, sampler_summary, spec.posterior.w_true)}},
       output);
  return 0;
}

std::string Format(const Eigen::VectorXd& v) {
  std::string s = "(";
  for (Eigen::Index i = 0; i < v.size(); ++i) {
    char buf[24];
    std::snprintf(buf, sizeof buf, "%s%+.3f", i ? ", " : "", v[i]);
    s += buf;
  }
  return s + ")";
}

// simulate: a whole session with a simulated person, printing per-query progress.
int Simulate(const SessionFlags& flags, const std::string& resume_path,
             const std::string& result_path) {
  const std::optional<SessionJournal> journal =
      ReadJournalToResume(resume_path, flags.ToJson() != nlohmann::json::object());
  if (journal && !journal->torn.empty())
    std::fprintf(stderr, "dempref: %s\n", journal->torn.c_str());
  const SessionOptions options = journal ? journal->options : flags.Options();
  InProcessQueryGenerator generator;
  const Eigen::VectorXd w_true = options.w_true.size() > 0
                                     ? Eigen::VectorXd(options.w_true.normalized())
                                     : DefaultTrueWeight(options.domain);
  auto human = MakeSimulatedAnswerSource(options, w_true);
  Session session(options, &generator, human.get());
  std::printf(
      "DemPref simulated session: domain %s, %d demonstration(s), %d queries of %d options (%s, "
      "%s%s), "
      "%d samples, %d starts, seed %llu\n",
      options.domain.c_str(), options.num_demonstrations, options.num_queries, options.num_options,
      ToString(options.answer_model).c_str(), ToString(options.objective).c_str(),
      options.iterated_correction ? ", iterated correction" : "", options.sampler.num_samples,
      options.optimizer.num_starts, static_cast<unsigned long long>(options.seed));
  std::printf("%5s %7s %9s %9s %7s %7s  %s\n", "query", "m", "query_s", "objective", "accept",
              "ess", "answer");
  auto print = [](const IterationRecord& r) {
    std::printf("%5d %7.4f %9.3f %9.4f %7.3f %7.0f  %s\n", r.iteration, r.m, r.query_seconds,
                r.objective, r.acceptance_rate, r.effective_sample_size,
                FormatAnswer(r.answer).c_str());
    std::fflush(stdout);
  };
  if (journal) {
    session.Resume(*journal);
    std::printf("resumed from %s: %d answer(s)\n", journal->path.c_str(), journal->answers());
    for (const auto& r : session.records()) print(r);
    while (!session.Finished()) print(session.Step());
  } else {
    session.Run(print);
  }
  const IterationRecord& last = session.records().back();
  std::printf("result: m = %.4f after %d queries; posterior mean %s; true weight %s\n", last.m,
              last.iteration, Format(last.mean).c_str(), Format(session.w_true()).c_str());
  if (!result_path.empty()) {
    WriteJsonFile(result_path, {{"options", options.ToJson()},
                                {"w_true", VectorToJson(session.w_true())},
                                {"records", IterationRecordsJson(session.records())}});
  }
  return 0;
}

// experiment: the same session for seeds s..s+n-1 (s: the session seed, 0 by default); the mean m
// per iteration (the paper's curves).
int Experiment(SessionOptions options, int seeds, const std::string& csv_path) {
  // A per-session file from a config (-c) would be overwritten, or refused, by the next seed.
  for (const auto& [key, path] : {std::pair{"csv_path", options.csv_path},
                                  {"answers_path", options.answers_path},
                                  {"journal_path", options.journal_path}}) {
    if (!path.empty()) {
      throw std::invalid_argument(
          std::string("experiment: the session sets ") + key + " (\"" + path +
          "\"), a file of one session, which does not fit " + std::to_string(seeds) +
          " sessions; remove it (--mean-csv writes the mean curve; dempref simulate --seed N runs "
          "one session with its files)");
    }
  }
  std::vector<std::vector<double>> m;  // [seed][iteration]
  std::vector<double> query_seconds;
  const std::uint64_t first_seed = options.seed;
  for (int k = 0; k < seeds; ++k) {
    options.seed = first_seed + static_cast<std::uint64_t>(k);
    InProcessQueryGenerator generator;
    const Eigen::VectorXd w_true = options.w_true.size() > 0
                                       ? Eigen::VectorXd(options.w_true.normalized())
                                       : DefaultTrueWeight(options.domain);
    auto human = MakeSimulatedAnswerSource(options, w_true);
    Session session(options, &generator, human.get());
    session.Run();
    m.emplace_back();
    for (const auto& r : session.records()) {
      m.back().push_back(r.m);
      if (r.iteration > 0) query_seconds.push_back(r.query_seconds);
    }
    std::printf("seed %llu: m after %d queries = %.4f\n",
                static_cast<unsigned long long>(options.seed), options.num_queries,
                m.back().back());
    std::fflush(stdout);
  }
  std::FILE* csv = csv_path.empty() ? nullptr : std::fopen(csv_path.c_str(), "w");
  if (!csv_path.empty() && !csv) throw std::runtime_error(csv_path + ": cannot open for writing");
  if (csv) std::fprintf(csv, "iteration,mean_m,min_m,max_m\n");
  std::printf("%5s %8s %8s %8s\n", "query", "mean_m", "min_m", "max_m");
  for (size_t it = 0; it < m.front().size(); ++it) {
    double sum = 0, lo = 1e9, hi = -1e9;
    for (const auto& run : m) {
      sum += run[it];
      lo = std::min(lo, run[it]);
      hi = std::max(hi, run[it]);
    }
    std::printf("%5zu %8.4f %8.4f %8.4f\n", it, sum / seeds, lo, hi);
    if (csv) std::fprintf(csv, "%zu,%.6f,%.6f,%.6f\n", it, sum / seeds, lo, hi);
  }
  if (csv) std::fclose(csv);
  std::sort(query_seconds.begin(), query_seconds.end());
  if (!query_seconds.empty()) {
    std::printf("median query optimisation time: %.3f s over %zu queries\n",
                query_seconds[query_seconds.size() / 2], query_seconds.size());
  }
  return 0;
}

// demonstrate: simulated demonstrations, for one weight or for `count` random weights in [-1, 1]^F.
int Demonstrate(const std::string& domain_name, const std::vector<double>& weight, int count,
                int starts, int threads, std::uint64_t seed, const std::string& output) {
  const auto query_domain = MakeDomain(domain_name);
  const auto demo_domain = MakeDomain(domain_name, query_domain->DemonstrationOptions());
  DemonstrationSet set{domain_name, demo_domain->Options(), {}};
  nlohmann::json weights = nlohmann::json::array();
  SplitMix64 rng(MixSeed(seed, 77));
  for (int i = 0; i < count; ++i) {
    Eigen::VectorXd w(demo_domain->FeatureDim());
    if (!weight.empty()) {
      if (static_cast<int>(weight.size()) != w.size()) {
        throw std::invalid_argument("--weight needs " + std::to_string(w.size()) + " values for " +
                                    domain_name);
      }
      w = Eigen::Map<const Eigen::VectorXd>(weight.data(), w.size());
    } else {
      for (Eigen::Index k = 0; k < w.size(); ++k) w[k] = 2.0 * rng.Uniform() - 1.0;
    }
    DemonstrationOptions o;
    o.num_starts = starts;
    o.threads = threads;
    o.seed = MixSeed(seed, static_cast<std::uint64_t>(i));
    set.demonstrations.push_back(SimulateDemonstration(*demo_domain, w, o));
    weights.push_back(VectorToJson(w));
    std::fprintf(stderr, "demonstration %d/%d done\n", i + 1, count);
  }
  SaveDemonstrations(output, set);
  std::printf("wrote %d demonstration(s) of %s to %s\n", count, domain_name.c_str(),
              output.c_str());
  return 0;
}

// select-demos: the worst, median and best demonstration of a file by their posterior's m.
int SelectDemos(const std::string& input, const std::vector<double>& weight, int samples,
                const std::string& output) {
  const DemonstrationSet set = LoadDemonstrations(input);
  const auto domain = MakeDomain(set.domain, set.domain_options);
  for (size_t i = 0; i < set.demonstrations.size(); ++i) {
    ValidateTrajectory(*domain, set.demonstrations[i],
                       input + ".demonstrations[" + std::to_string(i) + "]");
  }
  const Eigen::VectorXd w_true =
      weight.empty()
          ? DefaultTrueWeight(set.domain)
          : Eigen::VectorXd(Eigen::Map<const Eigen::VectorXd>(weight.data(), weight.size()));
  SamplerOptions sampler;
  sampler.num_samples = samples;
  const DemonstrationSelection sel = SelectDemonstrations(set.demonstrations, w_true, 0.1, sampler);
  nlohmann::json scores = nlohmann::json::array();
  for (const auto& s : sel.scores) scores.push_back({{"index", s.index}, {"m", s.m}});
  auto pick = [&](int i) { return TrajectoryToJson(set.demonstrations[static_cast<size_t>(i)]); };
  Emit({{"domain", set.domain},
        {"w_true", VectorToJson(w_true)},
        {"scores", scores},
        {"worst", {{"index", sel.worst}, {"demonstration", pick(sel.worst)}}},
        {"median", {{"index", sel.median}, {"demonstration", pick(sel.median)}}},
        {"best", {{"index", sel.best}, {"demonstration", pick(sel.best)}}}},
       output);
  return 0;
}

// reproduce: scripts/reproduce.py with every argument, told where this binary is so that its runs
// use the same build. Debian's python3, the one its python3-matplotlib is for (a python3 earlier
// on PATH, such as pyenv's, does not see it).
int Reproduce(const std::vector<std::string>& args) {
  char self[PATH_MAX];
  const ssize_t n = ::readlink("/proc/self/exe", self, sizeof self - 1);
  if (n <= 0) throw std::runtime_error("reproduce: cannot find this binary (/proc/self/exe)");
  self[n] = '\0';
  const std::string script = DEMPREF_REPRODUCE_SCRIPT;
  if (::access(script.c_str(), R_OK) != 0)
    throw std::runtime_error("reproduce: " + script + ": " + std::strerror(errno));
  const char* python = "/usr/bin/python3";
  std::vector<std::string> argv_strings = {python, script, std::string("--dempref=") + self};
  argv_strings.insert(argv_strings.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& a : argv_strings) argv.push_back(a.data());
  argv.push_back(nullptr);
  ::execv(python, argv.data());
  throw std::runtime_error(std::string("reproduce: cannot run ") + python + ": " +
                           std::strerror(errno) + " (scripts/install-deps.sh installs it)");
}

int Main(int argc, char** argv) {
  CLI::App app{"DemPref: learn a reward function from demonstrations and ranked queries"};
  app.require_subcommand(1);
  std::string input = "-", output = "-";

  auto* evaluate = app.add_subcommand("evaluate", "Roll out controls: states and features out");
  evaluate
      ->add_option("-i,--input", input, "JSON file ({domain, controls, scenario?}); - for stdin")
      ->required();
  evaluate->add_option("-o,--output", output, "JSON file to write; - for stdout");

  auto* posterior =
      app.add_subcommand("posterior", "Sample the posterior of demonstrations and answers");
  posterior->add_option("-i,--input", input, "JSON posterior specification; - for stdin")
      ->required();
  posterior->add_option("-o,--output", output, "JSON summary to write; - for stdout");

  auto* query = app.add_subcommand("query", "Optimise one query for a posterior");
  query->add_option("-i,--input", input, "JSON query request; - for stdin")->required();
  query->add_option("-o,--output", output, "JSON file to write; - for stdout");

  auto* simulate = app.add_subcommand("simulate", "Run a simulated learning session");
  SessionFlags flags;
  std::string result, resume;
  flags.AddTo(simulate);
  simulate->add_option("--result", result, "JSON result to write");
  simulate->add_option("--resume", resume,
                       "go on with the session of this journal (--journal) after a crash");

  auto* experiment =
      app.add_subcommand("experiment", "Run the session for seeds s..s+n-1 and average m");
  int seeds = 8;
  std::string experiment_csv;
  SessionFlags experiment_flags;
  // One CSV or journal per session does not fit n sessions (--mean-csv writes the curve).
  experiment_flags.AddTo(experiment, {"--csv", "--journal"});
  experiment
      ->add_option("--seeds", seeds,
                   "number of seeds n: sessions with seeds s..s+n-1, s = the session seed (0)")
      ->check(CLI::PositiveNumber);
  experiment->add_option("--mean-csv", experiment_csv, "CSV of the mean m per iteration");

  auto* demonstrate =
      app.add_subcommand("demonstrate", "Simulate demonstrations into a demonstrations file");
  std::vector<double> weight;
  std::string domain;
  int demo_count = 1, demo_starts = 20, threads = 1;
  long long seed = 0;
  std::string demo_output;
  demonstrate->add_option("--domain", domain, "driver, lander or fetch")->required();
  demonstrate->add_option("--weight", weight,
                          "the demonstrator's weight (default: random in [-1,1]^F each)");
  demonstrate->add_option("--count", demo_count, "demonstrations to make")
      ->check(CLI::PositiveNumber);
  demonstrate->add_option("--starts", demo_starts, "multi-start restarts (Lander, Fetch)");
  demonstrate->add_option("--threads", threads, "threads");
  demonstrate->add_option("--seed", seed, "seed");
  demonstrate->add_option("-o,--output", demo_output, "demonstrations file to write")->required();

  auto* select =
      app.add_subcommand("select-demos", "Pick the worst, median and best demonstration by m");
  int select_samples = 50000;
  select->add_option("-i,--input", input, "demonstrations file")->required();
  select->add_option("--w-true", weight, "true weight (default: the domain's)");
  select->add_option("--samples", select_samples, "posterior samples per demonstration");
  select->add_option("-o,--output", output, "JSON to write; - for stdout");

  auto* reproduce = app.add_subcommand(
      "reproduce",
      "The paper's simulation experiments: every condition, CSVs, figures, report (--help: its "
      "options)");
  reproduce->set_help_flag();  // --help goes to the script, which has the options
  reproduce->allow_extras();
  reproduce->prefix_command();

  auto* keygen = app.add_subcommand(
      "keygen", "Write a fresh deployment key (owner-only) for the services' --key-file");
  std::string key_path;
  keygen->add_option("path", key_path, "key file to create (never overwritten)")->required();

  CLI11_PARSE(app, argc, argv);
  if (reproduce->parsed()) return Reproduce(reproduce->remaining());
  if (keygen->parsed()) {
    bus::AuthKey::WriteNewFile(key_path);
    std::fprintf(stderr, "dempref keygen: wrote a new key to %s (mode 0600)\n", key_path.c_str());
    return 0;
  }
  if (demonstrate->parsed()) {
    return Demonstrate(domain, weight, demo_count, demo_starts, std::max(1, threads),
                       static_cast<std::uint64_t>(std::max(0LL, seed)), demo_output);
  }
  if (select->parsed()) return SelectDemos(input, weight, select_samples, output);
  if (evaluate->parsed()) return Evaluate(input, output);
  if (posterior->parsed()) return Posterior(input, output);
  if (query->parsed()) return Query(input, output);

  if (experiment->parsed()) return Experiment(experiment_flags.Options(), seeds, experiment_csv);
  return Simulate(flags, resume, result);
}

}  // namespace
}  // namespace dempref

int main(int argc, char** argv) {
  try {
    return dempref::Main(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "dempref: error: %s\n", e.what());
    return 2;
  }
}

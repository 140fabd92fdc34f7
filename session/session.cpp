#include "session/session.hpp"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <stdexcept>

#include "domains/trajectory_io.hpp"
#include "learning/posterior_summary.hpp"
#include "learning/simulated_human.hpp"
#include "optimisation/random.hpp"

namespace dempref {
namespace {

// Seed streams, so that each part of a session draws independent numbers from one session seed.
enum SeedStream : std::uint64_t {
  kHumanStream = 1,
  kIncumbentStream = 2,
  kDemonstrationStream = 3,
  kUnsureStream = 4,
  kSamplerStream = 1000,
  kQueryStream = 1000000,
};

std::string Number(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.10g", x);
  return buf;
}

std::string Join(const Eigen::VectorXd& v) {
  std::string s;
  for (Eigen::Index i = 0; i < v.size(); ++i) s += (i ? ";" : "") + Number(v[i]);
  return s;
}

}  // namespace

const std::vector<std::pair<std::string, AnswerModel>>& AnswerModelNames() {
  static const auto names =
      NamesByToString({AnswerModel::kRanking, AnswerModel::kPickBest, AnswerModel::kApproxPair,
                       AnswerModel::kPickBestWeak, AnswerModel::kApproxPairWeak});
  return names;
}

const std::vector<std::pair<std::string, ObjectiveKind>>& ObjectiveKindNames() {
  static const auto names =
      NamesByToString({ObjectiveKind::kInformationGain, ObjectiveKind::kVolumeRemoval});
  return names;
}

const JsonFields<SamplerOptions>& SessionSamplerFields() {
  static const JsonFields<SamplerOptions> fields =
      JsonFields<SamplerOptions>("sampler")
          .Integer("num_samples", &SamplerOptions::num_samples, 1, 10000000)
          .Integer("burn_in", &SamplerOptions::burn_in, 0, 10000000);
  return fields;
}

const JsonFields<SessionOptions>& SessionOptionsFields() {
  using O = SessionOptions;
  static const JsonFields<O> fields =
      JsonFields<O>("session")
          .Custom(
              "domain",
              [](const nlohmann::json& v, const std::string& path, O* o) {
                o->domain = ReadDomainName(v, path);
              },
              [](const O& o) { return nlohmann::json(o.domain); },
              [](const O& o) -> std::string {
                try {
                  CheckDomainName(o.domain);
                  return "";
                } catch (const std::invalid_argument& e) {
                  return std::string("domain: ") + e.what();
                }
              })
          .Object("domain_options", &O::domain_options)
          .Custom(
              "w_true",
              [](const nlohmann::json& v, const std::string& path, O* o) {
                o->w_true = VectorFromJson(v, path);
                if (o->w_true.size() == 0 || o->w_true.norm() == 0.0) {
                  throw std::invalid_argument(path + " must not be empty or all zero");
                }
              },
              [](const O& o) {
                return o.w_true.size() > 0 ? VectorToJson(o.w_true) : nlohmann::json();
              },
              [](const O& o) -> std::string {
                if (o.w_true.size() == 0 || (o.w_true.allFinite() && o.w_true.norm() > 0.0))
                  return "";
                return "w_true must be finite and not all zero";
              })
          .Integer("num_demonstrations", &O::num_demonstrations, 0, 100000)
          .Text("demonstrations_path", &O::demonstrations_path)
          .Integer("num_queries", &O::num_queries, 0, 1000000)
          .Integer("num_options", &O::num_options, 2, kMaxQueryOptions)
          .Choice("answer_model", &O::answer_model, AnswerModelNames())
          .Choice("objective", &O::objective, ObjectiveKindNames())
          .Flag("iterated_correction", &O::iterated_correction)
          .Number("beta_demo", &O::beta_demo, Interval::AtLeast(0.0))
          .Number("beta_pref", &O::beta_pref, Interval::Above(0.0))
          .Text("human", &O::human, {"optimal", "noisy"})
          .Number("human_beta", &O::human_beta, Interval::Above(0.0))
          .Number("human_same_threshold", &O::human_same_threshold, Interval::AtLeast(0.0))
          .Nested("sampler", &O::sampler, SessionSamplerFields())
          // The session seed sets every query's optimiser seed.
          .Nested("optimizer", &O::optimizer, QueryOptimizerOptionsFields().Without({"seed"}))
          .Integer(
              "demonstration_starts", [](auto& o) -> auto& { return o.demonstrations.num_starts; },
              1, 100000)
          .Integer(
              "demonstration_evaluations",
              [](auto& o) -> auto& { return o.demonstrations.max_evaluations; }, 1, 100000000)
          .Integer("seed", &O::seed)
          .Text("csv_path", &O::csv_path)
          .Text("answers_path", &O::answers_path);
  return fields;
}

bool SessionOptions::IsValid(std::string* why) const {
  if (!SessionOptionsFields().Check(*this, why)) return false;
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (StrictModel(answer_model) == AnswerModel::kApproxPair && num_options != 2) {
    return fail("the " + ToString(answer_model) + " answer model needs num_options = 2, got " +
                std::to_string(num_options));
  }
  std::string sub;
  if (!sampler.IsValid(&sub)) return fail("sampler: " + sub);
  if (!demonstrations.IsValid(&sub)) return fail("demonstrations: " + sub);
  return true;
}

nlohmann::json SessionOptions::ToJson() const { return SessionOptionsFields().ToJson(*this); }

SessionOptions SessionOptions::FromJson(const nlohmann::json& json) {
  const std::string path = SessionOptionsFields().owner();
  SessionOptions o = SessionOptionsFields().FromJson(json, path);
  CheckDomainOptions(o.domain, o.domain_options, JsonPath(path, "domain_options"));
  std::string why;
  if (!o.IsValid(&why)) throw std::invalid_argument(path + ": " + why);
  return o;
}

QueryOptimizerSummary InProcessQueryGenerator::Generate(const QueryProblem& problem,
                                                        const QueryOptimizerOptions& options, int) {
  return OptimizeQuery(problem, options);
}

namespace {

// A simulated person behind the AnswerSource interface.
class SimulatedAnswerSource : public AnswerSource {
 public:
  explicit SimulatedAnswerSource(std::unique_ptr<SimulatedHuman> human)
      : human_(std::move(human)) {}
  Answer Ask(const ShownQuery& query) override {
    return human_->Respond(query.features, query.model);
  }

 private:
  std::unique_ptr<SimulatedHuman> human_;
};

}  // namespace

std::unique_ptr<AnswerSource> MakeSimulatedAnswerSource(const SessionOptions& options,
                                                        const Eigen::VectorXd& w_true) {
  std::unique_ptr<SimulatedHuman> person;
  if (options.human == "noisy") {
    person = std::make_unique<NoisyHuman>(w_true, options.human_beta,
                                          MixSeed(options.seed, kHumanStream));
  } else {
    person = std::make_unique<OptimalHuman>(w_true);
  }
  if (options.human_same_threshold > 0.0) {
    person = std::make_unique<UnsureHuman>(std::move(person), w_true, options.human_same_threshold,
                                           MixSeed(options.seed, kUnsureStream));
  }
  return std::make_unique<SimulatedAnswerSource>(std::move(person));
}

Session::Session(SessionOptions options, QueryGenerator* generator, AnswerSource* answers)
    : options_(std::move(options)), generator_(generator), answers_(answers) {
  std::string why;
  if (!options_.IsValid(&why)) throw std::invalid_argument("session: " + why);
  if (!generator_ || !answers_)
    throw std::invalid_argument("session: needs a query generator and an answer source");
  domain_ = MakeDomain(options_.domain, options_.domain_options);
  workspace_ = domain_->MakeWorkspace();
  w_true_ = options_.w_true.size() > 0 ? options_.w_true.normalized()
                                       : DefaultTrueWeight(options_.domain);
  if (w_true_.size() != domain_->FeatureDim()) {
    throw std::invalid_argument("session: w_true has " + std::to_string(w_true_.size()) +
                                " values, the domain has " + std::to_string(domain_->FeatureDim()) +
                                " features");
  }
  posterior_ = PosteriorModel(domain_->FeatureDim());
  posterior_.beta_demo = options_.beta_demo;
  posterior_.beta_pref = options_.beta_pref;
}

void Session::Resample(IterationRecord* record) {
  SamplerOptions sampler = options_.sampler;
  sampler.seed =
      MixSeed(options_.seed, kSamplerStream + static_cast<std::uint64_t>(record->iteration));
  SamplerSummary summary;
  samples_ = SamplePosterior(posterior_, sampler, &summary);
  const PosteriorSummary s = SummarizeSamples(samples_);
  record->m = ExpectedCosine(samples_, w_true_);
  record->mean = s.mean;
  record->variance = s.variance;
  record->acceptance_rate = summary.acceptance_rate;
  record->effective_sample_size = summary.effective_sample_size;
  record->sample_seconds = summary.seconds;
}

const IterationRecord& Session::Start() {
  records_.clear();
  demonstrations_.clear();
  if (!options_.demonstrations_path.empty()) {
    DemonstrationSet set = LoadDemonstrations(options_.demonstrations_path);
    const auto demo_domain = MakeDomain(set.domain, set.domain_options);
    if (set.domain != options_.domain) {
      throw std::invalid_argument(options_.demonstrations_path + ": demonstrations are for \"" +
                                  set.domain + "\", the session is on \"" + options_.domain + "\"");
    }
    for (size_t i = 0; i < set.demonstrations.size(); ++i) {
      const std::string where =
          options_.demonstrations_path + ".demonstrations[" + std::to_string(i) + "]";
      ValidateTrajectory(*demo_domain, set.demonstrations[i], where);
      demonstrations_.push_back(set.demonstrations[i]);
    }
  } else if (options_.num_demonstrations > 0) {
    const auto demo_domain = MakeDomain(options_.domain, domain_->DemonstrationOptions());
    DemonstrationOptions demo = options_.demonstrations;
    demo.seed = MixSeed(options_.seed, kDemonstrationStream);
    const Trajectory d = SimulateDemonstration(*demo_domain, w_true_, demo);
    // Simulated demonstrations are deterministic given the seed: n copies, as in the reference.
    for (int i = 0; i < options_.num_demonstrations; ++i) demonstrations_.push_back(d);
  }
  incumbents_.clear();
  for (const auto& d : demonstrations_) {
    posterior_.AddDemonstration(d.features);
    if (options_.iterated_correction)
      incumbents_.push_back(domain_->IncumbentFromDemonstration(*workspace_, d));
  }
  IterationRecord record;
  record.iteration = 0;
  Resample(&record);
  records_.push_back(record);
  if (!options_.csv_path.empty()) {
    std::ofstream out(options_.csv_path, std::ios::trunc);
    if (!out) throw std::runtime_error(options_.csv_path + ": cannot open for writing");
    out << "iteration,m,mean,variance,acceptance_rate,effective_sample_size,sample_seconds,query_"
           "seconds,"
           "objective,evaluations,starts_done,answer\n";
  }
  AppendCsv(records_.back());
  return records_.back();
}

const IterationRecord& Session::Step() {
  if (records_.empty()) throw std::logic_error("session: Start() must come before Step()");
  const int iteration = static_cast<int>(records_.size());
  const int posterior_version = iteration - 1;

  // IC: one option is a stored trajectory (drawn at random among the demonstrations' slots).
  int slot = -1;
  QueryProblem problem;
  problem.domain = domain_.get();
  if (options_.iterated_correction && !incumbents_.empty()) {
    SplitMix64 rng(MixSeed(MixSeed(options_.seed, kIncumbentStream), incumbent_draws_++));
    slot = static_cast<int>(rng.Next() % incumbents_.size());
    problem.fixed_options = incumbents_[static_cast<size_t>(slot)].features.transpose();
  }
  const QueryObjective objective(options_.objective, options_.answer_model, options_.beta_pref,
                                 options_.num_options, &samples_);
  problem.objective = &objective;
  QueryOptimizerOptions optimizer = options_.optimizer;
  optimizer.seed = MixSeed(options_.seed, kQueryStream + static_cast<std::uint64_t>(iteration));
  const QueryOptimizerSummary result = generator_->Generate(problem, optimizer, posterior_version);
  if (result.best.x.size() == 0) throw std::runtime_error("session: no query candidate came back");

  ShownQuery shown;
  shown.query_index = iteration;
  shown.posterior_version = posterior_version;
  shown.model = options_.answer_model;
  if (slot >= 0) shown.options.push_back(incumbents_[static_cast<size_t>(slot)]);
  const Eigen::VectorXd scenario = problem.ScenarioOf(result.best.x);
  for (int j = 0; j < problem.NumNew(); ++j) {
    shown.options.push_back(
        domain_->Rollout(*workspace_, scenario, problem.ControlsOf(result.best.x, j)));
  }
  shown.features.resize(static_cast<Eigen::Index>(shown.options.size()), domain_->FeatureDim());
  for (size_t i = 0; i < shown.options.size(); ++i) {
    shown.features.row(static_cast<Eigen::Index>(i)) = shown.options[i].features.transpose();
  }

  const Answer answer = answers_->Ask(shown);
  ValidateAnswer(options_.answer_model, options_.num_options, answer);
  JournalAnswer(shown, answer);
  posterior_.AddAnswer({shown.features, answer, options_.answer_model});
  // IC keeps the stored trajectory when the person found the options about the same.
  if (options_.iterated_correction && answer.front() != kAboutTheSame) {
    const Trajectory& chosen = shown.options[static_cast<size_t>(answer.front())];
    if (slot >= 0)
      incumbents_[static_cast<size_t>(slot)] = chosen;
    else
      incumbents_.push_back(chosen);  // no demonstration: the first pick becomes the stored one
  }

  IterationRecord record;
  record.iteration = iteration;
  record.query_seconds = result.seconds;
  record.objective = result.best.value;
  record.evaluations = result.evaluations;
  record.starts_done = result.starts_done;
  record.answer = answer;
  Resample(&record);
  records_.push_back(record);
  AppendCsv(records_.back());
  return records_.back();
}

void Session::Run(const std::function<void(const IterationRecord&)>& progress) {
  Start();
  if (progress) progress(records_.back());
  for (int q = 0; q < options_.num_queries; ++q) {
    Step();
    if (progress) progress(records_.back());
  }
}

void Session::AppendCsv(const IterationRecord& r) const {
  if (options_.csv_path.empty()) return;
  std::ofstream out(options_.csv_path, std::ios::app);
  if (!out) throw std::runtime_error(options_.csv_path + ": cannot open for appending");
  out << r.iteration << ',' << Number(r.m) << ',' << Join(r.mean) << ',' << Join(r.variance) << ','
      << Number(r.acceptance_rate) << ',' << Number(r.effective_sample_size) << ','
      << Number(r.sample_seconds) << ',' << Number(r.query_seconds) << ',' << Number(r.objective)
      << ',' << r.evaluations << ',' << r.starts_done << ',' << FormatAnswer(r.answer, ';') << '\n';
}

void Session::JournalAnswer(const ShownQuery& query, const Answer& answer) const {
  if (options_.answers_path.empty()) return;
  std::ofstream out(options_.answers_path, std::ios::app);
  if (!out) throw std::runtime_error(options_.answers_path + ": cannot open for appending");
  const nlohmann::json line = {{"query_index", query.query_index},
                               {"posterior_version", query.posterior_version},
                               {"model", ToString(query.model)},
                               {"options", MatrixToJson(query.features)},
                               {"answer", answer}};
  out << line.dump() << '\n';
  out.flush();
  if (!out) throw std::runtime_error(options_.answers_path + ": write failed");
}

nlohmann::json IterationRecordsJson(const std::vector<IterationRecord>& records) {
  nlohmann::json out = nlohmann::json::array();
  for (const IterationRecord& r : records) {
    out.push_back({{"iteration", r.iteration},
                   {"m", r.m},
                   {"mean", VectorToJson(r.mean)},
                   {"variance", VectorToJson(r.variance)},
                   {"query_seconds", r.query_seconds},
                   {"objective", r.objective},
                   {"evaluations", r.evaluations},
                   {"starts_done", r.starts_done},
                   {"answer", r.answer}});
  }
  return out;
}

}  // namespace dempref

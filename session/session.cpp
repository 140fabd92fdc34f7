#include "session/session.hpp"

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <stdexcept>

#include "domains/trajectory_io.hpp"
#include "learning/posterior_summary.hpp"
#include "learning/simulated_human.hpp"
#include "optimisation/random.hpp"
#include "session/session_journal.hpp"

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

// A simulated demonstration depends only on the demonstration domain, w_true, the budget and the
// seed, so sessions that share these (the conditions of one seed in `dempref reproduce`) can make
// it once: it is kept in `folder` under a hash of that key, and the key stored beside it is
// checked on reading (a damaged or colliding file is made again).
Trajectory CachedDemonstration(const std::string& folder, const Domain& demo_domain,
                               const Eigen::VectorXd& w_true, const DemonstrationOptions& demo) {
  const nlohmann::json key = {{"domain", demo_domain.Name()},
                              {"domain_options", demo_domain.Options()},
                              {"w_true", VectorToJson(w_true)},
                              {"num_starts", demo.num_starts},
                              {"max_evaluations", demo.max_evaluations},
                              {"seed", demo.seed}};
  std::uint64_t hash = 1469598103934665603ull;  // FNV-1a: stable across builds and runs
  for (const unsigned char c : key.dump()) hash = (hash ^ c) * 1099511628211ull;
  char name[48];
  std::snprintf(name, sizeof name, "demonstration-%016llx.json",
                static_cast<unsigned long long>(hash));
  const std::string path = folder + "/" + name;
  if (std::ifstream in(path); in) {
    try {
      const nlohmann::json stored = nlohmann::json::parse(in);
      if (stored.at("key") == key) {
        Trajectory t = TrajectoryFromJson(stored.at("demonstration"), path);
        ValidateTrajectory(demo_domain, t, path);
        return t;
      }
    } catch (const std::exception&) {
      // Not a whole cache entry (an interrupted writer cannot leave one, but a person might).
    }
  }
  const Trajectory made = SimulateDemonstration(demo_domain, w_true, demo);
  std::error_code error;
  std::filesystem::create_directories(folder, error);
  // A name of this process's own: sessions running side by side may make the same entry.
  const std::string tmp = path + "." + std::to_string(::getpid()) + ".tmp";
  {
    std::ofstream out(tmp, std::ios::trunc);
    out << nlohmann::json({{"key", key}, {"demonstration", TrajectoryToJson(made)}}).dump() << '\n';
    out.flush();
    if (!out) throw std::runtime_error("session.demonstration_cache: cannot write " + tmp);
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0)
    throw std::runtime_error("session.demonstration_cache: cannot rename " + tmp + " to " + path);
  return made;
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
          .Text("demonstration_cache", &O::demonstration_cache)
          .Text("csv_path", &O::csv_path)
          .Text("answers_path", &O::answers_path)
          .Text("journal_path", &O::journal_path);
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
  void Replay(const ShownQuery& query, const Answer& answer) override {
    // The same draw as before the crash, so the next answers are the ones it would have given.
    const Answer again = human_->Respond(query.features, query.model);
    if (again != answer) {
      throw std::runtime_error("resume: the simulated person answers query " +
                               std::to_string(query.query_index) + " with " + FormatAnswer(again) +
                               ", the journal says " + FormatAnswer(answer) +
                               " (another person, w_true or seed?)");
    }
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

void Session::Resample(IterationRecord* record) { samples_ = SampleOf(posterior_, record); }

Eigen::MatrixXd Session::SampleOf(const PosteriorModel& posterior, IterationRecord* record,
                                  const std::function<void()>& poll) const {
  SamplerOptions sampler = options_.sampler;
  sampler.poll = poll;
  sampler.seed =
      MixSeed(options_.seed, kSamplerStream + static_cast<std::uint64_t>(record->iteration));
  SamplerSummary summary;
  Eigen::MatrixXd samples = SamplePosterior(posterior, sampler, &summary);
  const PosteriorSummary s = SummarizeSamples(samples);
  record->m = ExpectedCosine(samples, w_true_);
  record->mean = s.mean;
  record->variance = s.variance;
  record->acceptance_rate = summary.acceptance_rate;
  record->effective_sample_size = summary.effective_sample_size;
  record->sample_seconds = summary.seconds;
  return samples;
}

struct Session::OpenQuery {
  JournaledQuery query;
};

Session::~Session() = default;

void Session::AppendJournal(const nlohmann::json& payload) {
  if (journal_) journal_->Append(payload);
}

void Session::JournalPosterior(const IterationRecord& record) {
  AppendJournal({{"type", "posterior"},
                 {"version", record.iteration},
                 {"record", IterationRecordToJson(record)}});
}

const IterationRecord& Session::Start() {
  if (journal_) throw std::logic_error("session: Start() runs once with a journal");
  if (!options_.journal_path.empty())
    journal_ = std::make_unique<JournalWriter>(JournalWriter::Create(options_.journal_path));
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
    const Trajectory d =
        options_.demonstration_cache.empty()
            ? SimulateDemonstration(*demo_domain, w_true_, demo)
            : CachedDemonstration(options_.demonstration_cache, *demo_domain, w_true_, demo);
    // Simulated demonstrations are deterministic given the seed: n copies, as in the reference.
    for (int i = 0; i < options_.num_demonstrations; ++i) demonstrations_.push_back(d);
  }
  incumbents_.clear();
  for (const auto& d : demonstrations_) {
    posterior_.AddDemonstration(d.features);
    if (options_.iterated_correction)
      incumbents_.push_back(domain_->IncumbentFromDemonstration(*workspace_, d));
  }
  if (journal_) {
    nlohmann::json demonstrations = nlohmann::json::array();
    for (const auto& d : demonstrations_) demonstrations.push_back(TrajectoryToJson(d));
    AppendJournal({{"type", "session"},
                   {"options", options_.ToJson()},
                   {"meta", journal_meta_},
                   {"demonstrations", demonstrations}});
  }
  IterationRecord record;
  record.iteration = 0;
  Resample(&record);
  records_.push_back(record);
  JournalPosterior(record);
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

int Session::IncumbentSlotOf(std::uint64_t draw, std::size_t n) const {
  SplitMix64 rng(MixSeed(MixSeed(options_.seed, kIncumbentStream), draw));
  return static_cast<int>(rng.Next() % n);
}

int Session::DrawIncumbentSlot() {
  // IC: one option is a stored trajectory (drawn at random among the demonstrations' slots).
  if (!options_.iterated_correction || incumbents_.empty()) return -1;
  return IncumbentSlotOf(incumbent_draws_++, incumbents_.size());
}

void Session::Learn(const ShownQuery& shown, int slot, const Answer& answer) {
  LearnInto(shown, slot, answer, &posterior_, &incumbents_);
}

void Session::LearnInto(const ShownQuery& shown, int slot, const Answer& answer,
                        PosteriorModel* posterior, std::vector<Trajectory>* incumbents) const {
  posterior->AddAnswer({shown.features, answer, options_.answer_model});
  // IC keeps the stored trajectory when the person found the options about the same.
  if (options_.iterated_correction && answer.front() != kAboutTheSame) {
    const Trajectory& chosen = shown.options[static_cast<size_t>(answer.front())];
    if (slot >= 0)
      (*incumbents)[static_cast<size_t>(slot)] = chosen;
    else
      incumbents->push_back(chosen);  // no demonstration: the first pick becomes the stored one
  }
}

PreparedQuery Session::MakeQuery(int iteration, int slot, const std::vector<Trajectory>& incumbents,
                                 const Eigen::MatrixXd& samples, QueryGenerator* generator) const {
  PreparedQuery q;
  q.incumbent_slot = slot;
  QueryProblem problem;
  problem.domain = domain_.get();
  if (slot >= 0) problem.fixed_options = incumbents[static_cast<size_t>(slot)].features.transpose();
  const QueryObjective objective(options_.objective, options_.answer_model, options_.beta_pref,
                                 options_.num_options, &samples);
  problem.objective = &objective;
  QueryOptimizerOptions optimizer = options_.optimizer;
  optimizer.seed = MixSeed(options_.seed, kQueryStream + static_cast<std::uint64_t>(iteration));
  const int posterior_version = iteration - 1;
  const QueryOptimizerSummary result = generator->Generate(problem, optimizer, posterior_version);
  if (result.best.x.size() == 0) throw std::runtime_error("session: no query candidate came back");
  q.query_seconds = result.seconds;
  q.objective = result.best.value;
  q.evaluations = result.evaluations;
  q.starts_done = result.starts_done;

  ShownQuery& shown = q.shown;
  shown.query_index = iteration;
  shown.posterior_version = posterior_version;
  shown.model = options_.answer_model;
  if (slot >= 0) shown.options.push_back(incumbents[static_cast<size_t>(slot)]);
  const Eigen::VectorXd scenario = problem.ScenarioOf(result.best.x);
  for (int j = 0; j < problem.NumNew(); ++j) {
    shown.options.push_back(
        domain_->Rollout(*workspace_, scenario, problem.ControlsOf(result.best.x, j)));
  }
  shown.features.resize(static_cast<Eigen::Index>(shown.options.size()), domain_->FeatureDim());
  for (size_t i = 0; i < shown.options.size(); ++i) {
    shown.features.row(static_cast<Eigen::Index>(i)) = shown.options[i].features.transpose();
  }
  return q;
}

std::unique_ptr<SessionBranch> Session::Branch(const Answer& answer,
                                               const std::function<void()>& poll) const {
  if (!asking_query_) throw std::logic_error("session: Branch() while no query is being asked");
  ValidateAnswer(options_.answer_model, options_.num_options, answer);
  const JournaledQuery& q = *asking_query_;
  auto branch = std::make_unique<SessionBranch>();
  branch->answer = answer;
  branch->posterior = posterior_;
  branch->incumbents = incumbents_;
  LearnInto(q.shown, q.incumbent_slot, answer, &branch->posterior, &branch->incumbents);
  IterationRecord& record = branch->record;
  record.iteration = q.shown.query_index;
  record.query_seconds = q.query_seconds;
  record.objective = q.objective;
  record.evaluations = q.evaluations;
  record.starts_done = q.starts_done;
  record.answer = answer;
  branch->samples = SampleOf(branch->posterior, &record, poll);
  return branch;
}

void Session::PrepareNext(SessionBranch* branch, QueryGenerator* generator) const {
  const int iteration = branch->record.iteration + 1;
  if (iteration > options_.num_queries) return;
  // The draw the next Step() makes: the session's next one, if the branch has incumbents.
  const bool drew = options_.iterated_correction && !branch->incumbents.empty();
  const int slot = drew ? IncumbentSlotOf(incumbent_draws_, branch->incumbents.size()) : -1;
  auto next = std::make_unique<PreparedQuery>(
      MakeQuery(iteration, slot, branch->incumbents, branch->samples, generator));
  next->drew_slot = drew;
  branch->next = std::move(next);
}

const IterationRecord& Session::Step() {
  if (records_.empty()) throw std::logic_error("session: Start() must come before Step()");
  if (Finished()) throw std::logic_error("session: every query is answered");
  const int iteration = static_cast<int>(records_.size());
  const int posterior_version = iteration - 1;

  JournaledQuery q;
  if (resumed_query_) {
    // The query the person had in front of them when the session crashed: shown again as it was.
    q = std::move(resumed_query_->query);
    resumed_query_.reset();
  } else {
    PreparedQuery p;
    if (prepared_) {
      // A speculation made it, from the inputs the lines below would use.
      p = std::move(*prepared_);
      prepared_.reset();
      if (p.drew_slot) ++incumbent_draws_;
    } else {
      const int slot = DrawIncumbentSlot();
      p = MakeQuery(iteration, slot, incumbents_, samples_, generator_);
    }
    const int slot = p.incumbent_slot;
    q.shown = std::move(p.shown);
    q.incumbent_slot = slot;
    q.query_seconds = p.query_seconds;
    q.objective = p.objective;
    q.evaluations = p.evaluations;
    q.starts_done = p.starts_done;
    const ShownQuery& shown = q.shown;
    if (journal_) {
      // Journaled before it is shown: what the person sees can always be shown again.
      nlohmann::json options = nlohmann::json::array();
      for (const auto& t : shown.options) options.push_back(TrajectoryToJson(t));
      AppendJournal({{"type", "query"},
                     {"query_index", iteration},
                     {"posterior_version", posterior_version},
                     {"incumbent_slot", slot},
                     {"options", options},
                     {"query_seconds", q.query_seconds},
                     {"objective", q.objective},
                     {"evaluations", q.evaluations},
                     {"starts_done", q.starts_done}});
    }
    Crash("query_journaled", iteration);
  }

  asking_ = &q.shown;
  asking_query_ = &q;
  Answer answer;
  std::unique_ptr<SessionBranch> branch;
  try {
    answer = answers_->Ask(q.shown);
    if (committed_query_ != iteration) CommitAnswer(iteration, answer);
    if (branch_source_) branch = branch_source_(answer);
  } catch (...) {
    asking_ = nullptr;
    asking_query_ = nullptr;
    throw;
  }
  asking_ = nullptr;
  asking_query_ = nullptr;
  Crash("answered", iteration);

  IterationRecord record;
  if (branch && branch->answer == answer && branch->record.iteration == iteration) {
    // Speculated: the same Learn and Resample, done while the person was answering.
    posterior_ = std::move(branch->posterior);
    incumbents_ = std::move(branch->incumbents);
    samples_ = std::move(branch->samples);
    record = std::move(branch->record);
    prepared_ = std::move(branch->next);
  } else {
    Learn(q.shown, q.incumbent_slot, answer);
    record.iteration = iteration;
    record.query_seconds = q.query_seconds;
    record.objective = q.objective;
    record.evaluations = q.evaluations;
    record.starts_done = q.starts_done;
    record.answer = answer;
    Resample(&record);
  }
  records_.push_back(record);
  JournalPosterior(record);
  Crash("posterior_journaled", iteration);
  AppendCsv(records_.back());
  return records_.back();
}

void Session::JournalStopped(const std::string& why) {
  AppendJournal({{"type", "stopped"}, {"reason", why}});
}

void Session::CommitAnswer(int query_index, const Answer& answer) {
  if (!asking_ || asking_->query_index != query_index) {
    throw std::logic_error("session: an answer to query " + std::to_string(query_index) +
                           ", which is not being asked");
  }
  ValidateAnswer(options_.answer_model, options_.num_options, answer);
  if (committed_query_ == query_index) return;
  JournalAnswer(*asking_, answer);
  if (journal_) {
    const nlohmann::json payload = {
        {"type", "answer"}, {"query_index", query_index}, {"answer", answer}};
    if (crash_hook_) {
      journal_->Append(payload, [&] { Crash("answer_torn", query_index); });
    } else {
      journal_->Append(payload);
    }
  }
  committed_query_ = query_index;
  Crash("answer_journaled", query_index);
}

const IterationRecord& Session::Resume(const SessionJournal& journal) {
  if (!records_.empty() || journal_) throw std::logic_error("session: Resume() instead of Start()");
  auto comparable = [](SessionOptions o) {
    o.journal_path.clear();
    return o.ToJson();
  };
  if (comparable(options_) != comparable(journal.options)) {
    throw std::invalid_argument("session: resumed with options other than the journal's " +
                                journal.path);
  }
  demonstrations_ = journal.demonstrations;
  incumbents_.clear();
  for (const auto& d : demonstrations_) {
    posterior_.AddDemonstration(d.features);
    if (options_.iterated_correction)
      incumbents_.push_back(domain_->IncumbentFromDemonstration(*workspace_, d));
  }
  const int answered = journal.answers();
  // The record of posterior version v: the journal's, or sampled again where the crash came
  // before it was written (the last version only); the last one is sampled again in any case,
  // for the samples the next query needs, and must equal what the journal says.
  std::vector<IterationRecord> missing;
  auto record_of = [&](int version, IterationRecord record) {
    const auto it = journal.posteriors.find(version);
    if (version == answered) {
      Resample(&record);
      if (it != journal.posteriors.end() &&
          (it->second.m != record.m || it->second.mean != record.mean)) {
        throw std::runtime_error(journal.path + ": posterior version " + std::to_string(version) +
                                 " sampled again gives m = " + Number(record.m) +
                                 ", the journal says " + Number(it->second.m) +
                                 " (written by another build?)");
      }
      if (it == journal.posteriors.end()) missing.push_back(record);
      return record;
    }
    if (it != journal.posteriors.end()) return it->second;
    Resample(&record);  // not journaled: only the last version's record can be missing
    return record;
  };
  IterationRecord first;
  first.iteration = 0;
  records_.push_back(record_of(0, first));
  for (const JournaledQuery& q : journal.queries) {
    const int slot = DrawIncumbentSlot();
    if (slot != q.incumbent_slot) {
      throw std::runtime_error(journal.path + ": query " + std::to_string(q.shown.query_index) +
                               " used IC slot " + std::to_string(q.incumbent_slot) +
                               ", the session draws " + std::to_string(slot));
    }
    if (!q.answer) {
      resumed_query_ = std::make_unique<OpenQuery>(OpenQuery{q});
      break;
    }
    answers_->Replay(q.shown, *q.answer);
    Learn(q.shown, slot, *q.answer);
    IterationRecord record;
    record.iteration = q.shown.query_index;
    record.query_seconds = q.query_seconds;
    record.objective = q.objective;
    record.evaluations = q.evaluations;
    record.starts_done = q.starts_done;
    record.answer = *q.answer;
    records_.push_back(record_of(record.iteration, record));
  }
  committed_query_ = answered;
  options_.journal_path = journal.path;
  journal_ =
      std::make_unique<JournalWriter>(JournalWriter::Reopen(journal.path, journal.valid_bytes));
  AppendJournal(
      {{"type", "resume"}, {"meta", journal_meta_}, {"answers", answered}, {"torn", journal.torn}});
  for (const auto& r : missing) JournalPosterior(r);
  if (!options_.csv_path.empty()) {
    // The CSV is rewritten whole: the crashed run's may end in the middle of a line.
    std::ofstream out(options_.csv_path, std::ios::trunc);
    if (!out) throw std::runtime_error(options_.csv_path + ": cannot open for writing");
    out << "iteration,m,mean,variance,acceptance_rate,effective_sample_size,sample_seconds,query_"
           "seconds,objective,evaluations,starts_done,answer\n";
    out.close();
    for (const auto& r : records_) AppendCsv(r);
  }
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

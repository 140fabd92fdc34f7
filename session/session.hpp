#pragma once
// A learning session (paper §V): demonstrations give the prior; then each iteration samples the
// posterior, optimises a query, shows it, and learns from the answer. Query optimisation and the
// person are behind interfaces: in-process or over LCM, a simulated person or a real one.

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "common/json_option.hpp"
#include "domains/domain.hpp"
#include "learning/posterior.hpp"
#include "learning/query_objective.hpp"
#include "learning/sampler.hpp"
#include "optimisation/demonstrations.hpp"
#include "optimisation/query_optimizer.hpp"

namespace dempref {

// Options per query at most: a ranking query of n options has n! answers (7! = 5,040).
constexpr int kMaxQueryOptions = 7;

struct SessionOptions {
  std::string domain = "driver";
  nlohmann::json domain_options = nlohmann::json::object();  // the query-horizon domain's options
  Eigen::VectorXd w_true;  // the simulated person's weight; empty = the domain's default
  int num_demonstrations = 1;
  std::string demonstrations_path;  // load demonstrations from this file instead of simulating them
  int num_queries = 10;
  int num_options = 3;  // options shown per query, the incumbent included
  AnswerModel answer_model = AnswerModel::kRanking;
  // Information gain by default: the volume-removal maximum is reached by identical options (every
  // answer then has probability 1/n), which multi-start optimisation finds; measured on Driver it
  // learns less per query (see the README).
  ObjectiveKind objective = ObjectiveKind::kInformationGain;
  bool iterated_correction = true;
  double beta_demo = 0.1;
  double beta_pref = 5.0;
  std::string human = "optimal";  // "optimal" or "noisy" (simulated people)
  double human_beta = 5.0;        // the noisy person's rationality
  // The simulated person cannot tell options apart whose true rewards all lie within this: they
  // answer "about the same" where the answer model allows it, else choose at random (UnsureHuman).
  // 0 = never.
  double human_same_threshold = 0.0;
  SamplerOptions sampler;
  QueryOptimizerOptions optimizer;
  DemonstrationOptions demonstrations;
  std::uint64_t seed = 0;
  // A folder that keeps simulated demonstrations by what they depend on, so that sessions sharing
  // them make them once (`dempref reproduce`); empty = none. Results are the same either way.
  std::string demonstration_cache;
  std::string csv_path;      // per-iteration records; empty = none
  std::string answers_path;  // every answer appended as it arrives (JSON lines); empty = none
  // The crash-safe session journal (session_journal.hpp) to create; empty = none. A session
  // resumed from a journal goes on writing to it.
  std::string journal_path;

  // Every value in its field's range (SessionOptionsFields) and the rules between fields.
  bool IsValid(std::string* why) const;
  nlohmann::json ToJson() const;  // every key; FromJson reads it back to the same options
  // Missing keys keep their defaults. Unknown keys, bad values and bad domain options are
  // std::invalid_argument naming the key's path ("session.sampler.num_samples must be ...").
  static SessionOptions FromJson(const nlohmann::json& json);
};

// The session JSON's keys (the README's session section) with their types and ranges. The
// optimizer and sampler seeds are not among them: both come from the session seed.
const JsonFields<SessionOptions>& SessionOptionsFields();
// The keys of "sampler" in a session: num_samples and burn_in.
const JsonFields<SamplerOptions>& SessionSamplerFields();
// The JSON names of the answer models and objectives ("ranking", "information_gain", ...).
const std::vector<std::pair<std::string, AnswerModel>>& AnswerModelNames();
const std::vector<std::pair<std::string, ObjectiveKind>>& ObjectiveKindNames();

// A query as shown to the person.
struct ShownQuery {
  int query_index = 0;
  int posterior_version = 0;
  AnswerModel model = AnswerModel::kRanking;
  std::vector<Trajectory> options;  // option i is trajectories[i]
  Eigen::MatrixXd features;         // one row per option
};

// Where queries are optimised: in this process, or by workers over LCM.
class QueryGenerator {
 public:
  virtual ~QueryGenerator() = default;
  virtual QueryOptimizerSummary Generate(const QueryProblem& problem,
                                         const QueryOptimizerOptions& options,
                                         int posterior_version) = 0;
};

class InProcessQueryGenerator : public QueryGenerator {
 public:
  QueryOptimizerSummary Generate(const QueryProblem& problem, const QueryOptimizerOptions& options,
                                 int posterior_version) override;
};

// Who answers: a simulated person here; a terminal or an LCM interface elsewhere.
class AnswerSource {
 public:
  virtual ~AnswerSource() = default;
  virtual Answer Ask(const ShownQuery& query) = 0;
  // An answer given before a crash, met again while a session resumes from its journal: a
  // simulated person draws what it drew then (its random stream goes on where it was).
  virtual void Replay(const ShownQuery& query, const Answer& answer) {
    (void)query;
    (void)answer;
  }
};

// Makes the simulated person SessionOptions asks for.
std::unique_ptr<AnswerSource> MakeSimulatedAnswerSource(const SessionOptions& options,
                                                        const Eigen::VectorXd& w_true);

struct IterationRecord {
  int iteration = 0;  // 0 = after the demonstrations, k = after k answers
  double m = 0.0;     // E[cos(w, w_true)]
  Eigen::VectorXd mean, variance;
  double acceptance_rate = 0.0;
  double effective_sample_size = 0.0;
  double sample_seconds = 0.0;
  double query_seconds = 0.0;  // optimisation wall time of the query answered in this iteration
  double objective = 0.0;
  long evaluations = 0;
  int starts_done = 0;
  Answer answer;
};

// [{"iteration", "m", "mean", "variance", "query_seconds", "objective", "evaluations",
//   "starts_done", "answer"} per record]: the records of a session's result file.
nlohmann::json IterationRecordsJson(const std::vector<IterationRecord>& records);

// A query optimised and rolled out, not yet shown (Step() shows it; a speculation prepares one).
struct PreparedQuery {
  ShownQuery shown;
  int incumbent_slot = -1;  // the IC slot of option 0; -1 = no stored option
  bool drew_slot = false;   // whether choosing the slot took one of the session's IC draws
  double query_seconds = 0.0;
  double objective = 0.0;
  long evaluations = 0;
  int starts_done = 0;
};

// What the session becomes after one answer to the query being asked, computed before that
// answer comes (speculation: coordinator/speculator.hpp) from exactly the inputs Step() uses
// after it: the posterior with the answer, its samples and record, and perhaps the next query.
struct SessionBranch {
  Answer answer;
  PosteriorModel posterior;
  std::vector<Trajectory> incumbents;
  Eigen::MatrixXd samples;
  IterationRecord record;               // the record Step() would make for the answer
  std::unique_ptr<PreparedQuery> next;  // null until PrepareNext (or when no query follows)
};

struct SessionJournal;
struct JournaledQuery;
class JournalWriter;

class Session {
 public:
  // The generator and answer source must outlive the session.
  Session(SessionOptions options, QueryGenerator* generator, AnswerSource* answers);
  ~Session();

  // Makes (or loads) the demonstrations, samples the demonstration posterior: iteration 0.
  const IterationRecord& Start();
  // One query: optimise, ask, learn, re-sample. Returns the new record.
  const IterationRecord& Step();
  // Start() then num_queries Step()s; `progress` (may be empty) sees each record.
  void Run(const std::function<void(const IterationRecord&)>& progress = {});
  // Instead of Start(): rebuilds the session a journal recorded (the same options: a session
  // made from journal.options), so that it goes on exactly as the uncrashed one would have: the
  // demonstrations, every answer, the IC incumbents and draws, the answer source's stream
  // (Replay), the records. A query shown but not answered is shown again by the next Step().
  // Goes on writing to the journal. Returns the last record.
  const IterationRecord& Resume(const SessionJournal& journal);
  // Every query answered.
  bool Finished() const { return static_cast<int>(records_.size()) > options_.num_queries; }
  // Journals the answer to the query being asked (fsync) before anyone is told it is stored: an
  // answer source that acknowledges answers (over LCM) calls this first; Step() calls it for the
  // others. Throws std::invalid_argument for an answer that does not fit, std::logic_error when
  // query_index is not the query being asked, std::runtime_error when the journal cannot be
  // written (then nothing may be acknowledged).
  void CommitAnswer(int query_index, const Answer& answer);
  // Journals that the session was stopped on purpose (a signal, an error), so that a resumed run
  // knows the others were told it is over (SessionJournal::stopped). No-op without a journal.
  void JournalStopped(const std::string& why);
  // The owner's JSON kept in the journal (the coordinator's session id); set before Start().
  void set_journal_meta(nlohmann::json meta) { journal_meta_ = std::move(meta); }
  // Tests: called at named points of each query ("query_journaled", "answer_torn" (half the
  // answer record written), "answer_journaled", "answered", "posterior_journaled"), so a test can
  // kill the process exactly there.
  void set_crash_hook(std::function<void(const char* point, int query_index)> hook) {
    crash_hook_ = std::move(hook);
  }

  // Speculation. While Ask() is out: the branch of `answer` to the query being asked (Learn and
  // Resample on copies). `poll` (may be empty) is called every thousand or so sampler iterations;
  // what it throws leaves Branch() and the session as it was. Throws std::logic_error when no
  // query is being asked, std::invalid_argument for an answer that does not fit.
  std::unique_ptr<SessionBranch> Branch(const Answer& answer,
                                        const std::function<void()>& poll = {}) const;
  // Optimises (on `generator`) and rolls out the query that follows the branch's answer, as Step()
  // would; no-op when that answer is the last. Whatever the generator throws leaves the session
  // and the branch as they were.
  void PrepareNext(SessionBranch* branch, QueryGenerator* generator) const;
  // Asked by Step() once an answer is committed: the branch computed for that answer, or null
  // (then Step() learns and samples itself). A branch's next query is shown by the next Step().
  void set_branch_source(std::function<std::unique_ptr<SessionBranch>(const Answer&)> source) {
    branch_source_ = std::move(source);
  }

  const std::vector<IterationRecord>& records() const { return records_; }
  const Eigen::MatrixXd& samples() const { return samples_; }
  const PosteriorModel& posterior() const { return posterior_; }
  const std::vector<Trajectory>& demonstrations() const { return demonstrations_; }
  const std::vector<Trajectory>& incumbents() const { return incumbents_; }
  const Eigen::VectorXd& w_true() const { return w_true_; }
  const Domain& domain() const { return *domain_; }
  const SessionOptions& options() const { return options_; }

 private:
  void Resample(IterationRecord* record);
  // Resample's draw for `posterior`, without touching the session.
  Eigen::MatrixXd SampleOf(const PosteriorModel& posterior, IterationRecord* record,
                           const std::function<void()>& poll = {}) const;
  // Learn's update, on the given posterior and incumbents.
  void LearnInto(const ShownQuery& shown, int slot, const Answer& answer, PosteriorModel* posterior,
                 std::vector<Trajectory>* incumbents) const;
  // The IC slot of draw number `draw` among n incumbents.
  int IncumbentSlotOf(std::uint64_t draw, std::size_t n) const;
  // Optimises and rolls out query `iteration` on these incumbents and samples.
  PreparedQuery MakeQuery(int iteration, int slot, const std::vector<Trajectory>& incumbents,
                          const Eigen::MatrixXd& samples, QueryGenerator* generator) const;
  void AppendCsv(const IterationRecord& record) const;
  void JournalAnswer(const ShownQuery& query, const Answer& answer) const;
  int DrawIncumbentSlot();
  void Learn(const ShownQuery& shown, int slot, const Answer& answer);
  void AppendJournal(const nlohmann::json& payload);
  void JournalPosterior(const IterationRecord& record);
  void Crash(const char* point, int query_index) const {
    if (crash_hook_) crash_hook_(point, query_index);
  }
  struct OpenQuery;

  SessionOptions options_;
  QueryGenerator* generator_;
  AnswerSource* answers_;
  std::unique_ptr<Domain> domain_;
  std::unique_ptr<DomainWorkspace> workspace_;
  Eigen::VectorXd w_true_;
  PosteriorModel posterior_;
  Eigen::MatrixXd samples_;
  std::vector<Trajectory> demonstrations_;
  std::vector<Trajectory> incumbents_;  // IC: one stored trajectory per demonstration
  std::vector<IterationRecord> records_;
  std::uint64_t incumbent_draws_ = 0;
  std::unique_ptr<JournalWriter> journal_;
  nlohmann::json journal_meta_ = nlohmann::json::object();
  std::function<void(const char*, int)> crash_hook_;
  std::unique_ptr<OpenQuery> resumed_query_;      // shown before the crash, unanswered: shown again
  const ShownQuery* asking_ = nullptr;            // the query Ask() is out with
  const JournaledQuery* asking_query_ = nullptr;  // ... with its slot and figures
  std::unique_ptr<PreparedQuery> prepared_;       // a speculation's query: the next one shown
  std::function<std::unique_ptr<SessionBranch>(const Answer&)> branch_source_;
  int committed_query_ = 0;  // the last query whose answer is journaled
};

}  // namespace dempref

#pragma once
// The query request on the wire and the runnable task a worker makes of it. The coordinator encodes
// (QueryProblem, QueryOptimizerOptions) into a query_request_t; a worker decodes it, adds the
// sample set the request names and gets the same QueryProblem, so RunStart(k) gives bit for bit
// the candidate the coordinator would get in-process (start k depends only on (seed, k)).

#include <Eigen/Core>
#include <cstdint>
#include <map>
#include <memory>
#include <string>

#include "bus/messages.hpp"
#include "bus/sample_set.hpp"
#include "domains/domain.hpp"
#include "learning/query_objective.hpp"
#include "optimisation/query_optimizer.hpp"

namespace dempref {

// Everything a query_request_t says about the problem, decoded (the samples travel separately).
struct QueryRequestSpec {
  std::string domain;
  nlohmann::json domain_options = nlohmann::json::object();
  ObjectiveKind objective = ObjectiveKind::kInformationGain;
  AnswerModel model = AnswerModel::kRanking;
  double beta = 5.0;
  int num_options = 3;
  Eigen::MatrixXd fixed_options;  // (num_options - new options) x F
  bool optimize_scenario = true;
  Eigen::VectorXd scenario;         // used when the scenario is not optimised (empty = default)
  QueryOptimizerOptions optimizer;  // seed from the message; deadline_seconds left infinite
  int total_starts = 1;
  int num_samples = 0;
  int feature_dim = 0;
};

// The wire text of a query's settings (query_request_t.optimizer_settings_json).
std::string OptimizerSettingsJson(const QueryProblem& problem,
                                  const QueryOptimizerOptions& options);

// The request for `problem` optimised with `options` on the set (posterior_version, checksum,
// num_samples rows). deadline_utime 0 = none. Throws std::invalid_argument for an invalid problem.
dempref_lcm::query_request_t MakeQueryRequest(const QueryProblem& problem,
                                              const QueryOptimizerOptions& options,
                                              int64_t session_id, int64_t request_id,
                                              int64_t posterior_version, uint64_t sample_checksum,
                                              int num_samples, int64_t deadline_utime);

// Decodes a request that passed bus validation. Throws std::invalid_argument naming the field when
// a name or a setting is not one this build knows (unknown objective, optimiser, bad JSON keys).
QueryRequestSpec ParseQueryRequest(const dempref_lcm::query_request_t& msg);

// Domains made by MakeDomain, kept by (name, options JSON) so a worker builds each once.
class DomainCache {
 public:
  explicit DomainCache(std::size_t capacity = 8) : capacity_(capacity) {}
  // Throws what MakeDomain throws (unknown name, bad options).
  std::shared_ptr<const Domain> Get(const std::string& name, const nlohmann::json& options);
  std::size_t size() const { return domains_.size(); }

 private:
  std::size_t capacity_;
  std::map<std::string, std::shared_ptr<const Domain>> domains_;
};

// A request made runnable: the domain, the objective on the request's sample set and the problem.
// Immutable after construction; any number of threads may run starts on it at once.
class QueryTask {
 public:
  // Throws std::invalid_argument when the spec and the domain or the samples disagree.
  QueryTask(const QueryRequestSpec& spec, std::shared_ptr<const Domain> domain,
            std::shared_ptr<const bus::SampleSet> samples);
  QueryTask(const QueryTask&) = delete;
  QueryTask& operator=(const QueryTask&) = delete;

  const QueryProblem& problem() const { return problem_; }
  const QueryOptimizerOptions& options() const { return options_; }
  int total_starts() const { return total_starts_; }

 private:
  std::shared_ptr<const Domain> domain_;
  std::shared_ptr<const bus::SampleSet> samples_;
  std::unique_ptr<QueryObjective> objective_;
  QueryProblem problem_;
  QueryOptimizerOptions options_;
  int total_starts_ = 1;
};

// candidate_t.status of a start's result, and back.
int8_t CandidateStatus(StartStatus status);
StartStatus StartStatusOf(int8_t candidate_status);

// The candidate_t reporting `result` of (session, request, version) from worker_id. A start without
// a point travels as STATUS_FAILED with empty x and features; a failed start that has one (its
// solver stopped with an error after evaluating) as STATUS_FAILED with x and features.
dempref_lcm::candidate_t MakeCandidate(const StartResult& result, int64_t session_id,
                                       int64_t request_id, int64_t posterior_version,
                                       const std::string& worker_id);

}  // namespace dempref

#include "service/query_task.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>

#include "bus/ids.hpp"
#include "bus/validation.hpp"
#include "domains/trajectory_io.hpp"

namespace dempref {
namespace {}  // namespace

namespace {

// query_request_t.optimizer_settings_json, decoded: the optimiser options (without the seed and
// deadline, which travel in fields of their own, and the threads, which are the worker's business)
// and the scenario.
struct WireSettings {
  QueryOptimizerOptions options;
  bool optimize_scenario = true;
  Eigen::VectorXd scenario;  // empty: the domain's default (or optimised)
};

const JsonFields<WireSettings>& WireSettingsFields() {
  static const JsonFields<WireSettings> fields =
      JsonFields<WireSettings>("query_request_t.optimizer_settings_json")
          .Nested("options", &WireSettings::options,
                  QueryOptimizerOptionsFields().Without({"seed", "deadline_seconds", "threads"}))
          .Flag("optimize_scenario", &WireSettings::optimize_scenario)
          .Custom(
              "scenario",
              [](const nlohmann::json& v, const std::string& path, WireSettings* out) {
                out->scenario = VectorFromJson(v, path);
              },
              [](const WireSettings& w) {
                return w.scenario.size() > 0 ? VectorToJson(w.scenario) : nlohmann::json();
              });
  return fields;
}

}  // namespace

std::string OptimizerSettingsJson(const QueryProblem& problem,
                                  const QueryOptimizerOptions& options) {
  return WireSettingsFields().ToJson({options, problem.optimize_scenario, problem.scenario}).dump();
}

dempref_lcm::query_request_t MakeQueryRequest(const QueryProblem& problem,
                                              const QueryOptimizerOptions& options,
                                              int64_t session_id, int64_t request_id,
                                              int64_t posterior_version, uint64_t sample_checksum,
                                              int num_samples, int64_t deadline_utime) {
  std::string why;
  if (!problem.IsValid(&why)) throw std::invalid_argument("query request: " + why);
  if (!options.IsValid(&why))
    throw std::invalid_argument("query request: optimizer options: " + why);
  const QueryObjective& objective = *problem.objective;
  const int f = problem.domain->FeatureDim();
  dempref_lcm::query_request_t m{};
  m.utime = bus::NowUtime();
  m.session_id = session_id;
  m.request_id = request_id;
  m.posterior_version = posterior_version;
  m.sample_set_checksum = static_cast<int64_t>(sample_checksum);
  m.num_samples = num_samples;
  m.sample_dim = f;
  m.domain = problem.domain->Name();
  m.domain_options_json = problem.domain->Options().dump();
  m.answer_model = ToString(objective.model());
  m.objective_kind = ToString(objective.kind());
  m.beta = objective.beta();
  m.num_options = objective.num_options();
  m.num_new_options = problem.NumNew();
  m.feature_dim = f;
  const Eigen::Index fixed = problem.fixed_options.rows();
  m.fixed_features.reserve(static_cast<std::size_t>(fixed * f));
  for (Eigen::Index r = 0; r < fixed; ++r) {
    for (int c = 0; c < f; ++c) m.fixed_features.push_back(problem.fixed_options(r, c));
  }
  m.num_fixed_feature_values = static_cast<int32_t>(m.fixed_features.size());
  m.fixed_x_dim = 0;
  m.num_fixed_x_values = 0;
  m.optimizer = ToString(options.optimizer);
  m.optimizer_settings_json = OptimizerSettingsJson(problem, options);
  m.total_starts = options.num_starts;
  m.deadline_utime = deadline_utime;
  m.seed = static_cast<int64_t>(options.seed);
  return m;
}

QueryRequestSpec ParseQueryRequest(const dempref_lcm::query_request_t& msg) {
  QueryRequestSpec spec;
  spec.domain = msg.domain;
  auto parse_json = [](const std::string& text, const char* field) {
    if (text.empty()) return nlohmann::json::object();
    try {
      return nlohmann::json::parse(text);
    } catch (const std::exception& e) {
      throw std::invalid_argument(std::string("query_request_t.") + field + ": " + e.what());
    }
  };
  spec.domain_options = parse_json(msg.domain_options_json, "domain_options_json");
  if (!spec.domain_options.is_object()) {
    throw std::invalid_argument("query_request_t.domain_options_json: expected a JSON object");
  }
  try {
    spec.objective = ObjectiveKindFromString(msg.objective_kind);
  } catch (const std::exception& e) {
    throw std::invalid_argument(std::string("query_request_t.objective_kind: ") + e.what());
  }
  try {
    spec.model = AnswerModelFromString(msg.answer_model);
  } catch (const std::exception& e) {
    throw std::invalid_argument(std::string("query_request_t.answer_model: ") + e.what());
  }
  spec.beta = msg.beta;
  spec.num_options = msg.num_options;
  spec.feature_dim = msg.feature_dim;
  spec.num_samples = msg.num_samples;
  spec.total_starts = msg.total_starts;
  const int fixed = msg.num_options - msg.num_new_options;
  spec.fixed_options.resize(fixed, msg.feature_dim);
  for (int r = 0; r < fixed; ++r) {
    for (int c = 0; c < msg.feature_dim; ++c) {
      spec.fixed_options(r, c) =
          msg.fixed_features[static_cast<std::size_t>(r * msg.feature_dim + c)];
    }
  }
  if (msg.fixed_x_dim != 0) {
    throw std::invalid_argument(
        "query_request_t.fixed_x_dim: fixed decision variables are not supported (" +
        std::to_string(msg.fixed_x_dim) + ")");
  }
  const WireSettings settings = WireSettingsFields().FromJson(
      parse_json(msg.optimizer_settings_json, "optimizer_settings_json"));
  spec.optimizer = settings.options;
  spec.optimize_scenario = settings.optimize_scenario;
  spec.scenario = settings.scenario;
  LocalOptimizer named;
  try {
    named = LocalOptimizerFromString(msg.optimizer);
  } catch (const std::exception& e) {
    throw std::invalid_argument(std::string("query_request_t.optimizer: ") + e.what());
  }
  if (named != spec.optimizer.optimizer) {
    throw std::invalid_argument("query_request_t.optimizer: \"" + msg.optimizer +
                                "\" but the settings say \"" + ToString(spec.optimizer.optimizer) +
                                "\"");
  }
  spec.optimizer.seed = static_cast<std::uint64_t>(msg.seed);
  spec.optimizer.num_starts = msg.total_starts;
  spec.optimizer.threads = 1;
  spec.optimizer.deadline_seconds = std::numeric_limits<double>::infinity();
  ValidateNumOptions(spec.model, spec.num_options, "query_request_t");
  return spec;
}

std::shared_ptr<const Domain> DomainCache::Get(const std::string& name,
                                               const nlohmann::json& options) {
  const std::string key = name + "\n" + options.dump();
  const auto it = domains_.find(key);
  if (it != domains_.end()) return it->second;
  std::shared_ptr<const Domain> domain = MakeDomain(name, options);
  if (domains_.size() >= capacity_) domains_.clear();
  domains_.emplace(key, domain);
  return domain;
}

QueryTask::QueryTask(const QueryRequestSpec& spec, std::shared_ptr<const Domain> domain,
                     std::shared_ptr<const bus::SampleSet> samples)
    : domain_(std::move(domain)),
      samples_(std::move(samples)),
      options_(spec.optimizer),
      total_starts_(spec.total_starts) {
  if (!domain_ || !samples_)
    throw std::invalid_argument("query task: needs a domain and a sample set");
  if (domain_->FeatureDim() != spec.feature_dim) {
    throw std::invalid_argument("query task: the request has " + std::to_string(spec.feature_dim) +
                                " features, domain \"" + domain_->Name() + "\" has " +
                                std::to_string(domain_->FeatureDim()));
  }
  if (samples_->samples.cols() != spec.feature_dim ||
      samples_->samples.rows() != spec.num_samples) {
    throw std::invalid_argument(
        "query task: the sample set is " + std::to_string(samples_->samples.rows()) + " x " +
        std::to_string(samples_->samples.cols()) + ", the request names " +
        std::to_string(spec.num_samples) + " x " + std::to_string(spec.feature_dim));
  }
  objective_ = std::make_unique<QueryObjective>(spec.objective, spec.model, spec.beta,
                                                spec.num_options, &samples_->samples);
  problem_.domain = domain_.get();
  problem_.objective = objective_.get();
  problem_.fixed_options = spec.fixed_options;
  problem_.optimize_scenario = spec.optimize_scenario;
  problem_.scenario = spec.scenario;
  std::string why;
  if (!problem_.IsValid(&why)) throw std::invalid_argument("query task: " + why);
  if (!options_.IsValid(&why)) throw std::invalid_argument("query task: optimizer options: " + why);
}

int8_t CandidateStatus(StartStatus status) {
  using C = dempref_lcm::candidate_t;
  switch (status) {
    case StartStatus::kConverged:
      return C::STATUS_CONVERGED;
    case StartStatus::kEvaluationLimit:
      return C::STATUS_NOT_CONVERGED;
    case StartStatus::kDeadline:
      return C::STATUS_DEADLINE;
    case StartStatus::kFailed:
      return C::STATUS_FAILED;
  }
  return C::STATUS_FAILED;
}

StartStatus StartStatusOf(int8_t candidate_status) {
  using C = dempref_lcm::candidate_t;
  switch (candidate_status) {
    case C::STATUS_CONVERGED:
      return StartStatus::kConverged;
    case C::STATUS_NOT_CONVERGED:
      return StartStatus::kEvaluationLimit;
    case C::STATUS_DEADLINE:
      return StartStatus::kDeadline;
    default:
      return StartStatus::kFailed;
  }
}

dempref_lcm::candidate_t MakeCandidate(const StartResult& result, int64_t session_id,
                                       int64_t request_id, int64_t posterior_version,
                                       const std::string& worker_id) {
  dempref_lcm::candidate_t m{};
  m.utime = bus::NowUtime();
  m.session_id = session_id;
  m.request_id = request_id;
  m.posterior_version = posterior_version;
  m.worker_id = worker_id;
  m.start_index = result.start_index;
  // A start whose solver failed may still have evaluated points: the best of them travels with it
  // (status FAILED, x present), as OptimizeQuery would also consider it.
  const bool has_point = result.x.size() > 0 && std::isfinite(result.value) &&
                         result.x.allFinite() && result.new_features.size() > 0 &&
                         result.new_features.allFinite();
  m.status = has_point ? CandidateStatus(result.status) : dempref_lcm::candidate_t::STATUS_FAILED;
  m.message = bus::SanitizeText(result.message, bus::kMaxTextLength, bus::TextRule::kMultiline);
  m.evaluations = result.evaluations;
  m.seconds = std::isfinite(result.seconds) && result.seconds >= 0.0 ? result.seconds : 0.0;
  if (!has_point) {
    m.objective = 0.0;
    return m;
  }
  m.objective = result.value;
  m.x.assign(result.x.data(), result.x.data() + result.x.size());
  m.x_dim = static_cast<int32_t>(m.x.size());
  m.num_new_options = static_cast<int32_t>(result.new_features.rows());
  m.feature_dim = static_cast<int32_t>(result.new_features.cols());
  for (Eigen::Index r = 0; r < result.new_features.rows(); ++r) {
    for (Eigen::Index c = 0; c < result.new_features.cols(); ++c)
      m.features.push_back(result.new_features(r, c));
  }
  m.num_feature_values = static_cast<int32_t>(m.features.size());
  return m;
}

}  // namespace dempref

#include "tools/cli_json.hpp"

#include <stdexcept>

#include "domains/trajectory_io.hpp"
#include "learning/posterior_summary.hpp"

namespace dempref {
namespace {

// Every key of a query request as written; a posterior specification is the same without the
// query's own keys. Values that depend on the feature dimension are checked after reading.
struct SpecInput {
  QuerySpec query;
  int feature_dim = 0;  // 0: the domain's
  nlohmann::json demonstrations = nlohmann::json::array();
  nlohmann::json queries = nlohmann::json::array();
};

// What a trajectory may hold, as `dempref evaluate` writes it (TrajectoryToJson plus the names of
// the features and the viewer's geometry).
const std::vector<std::string> kQueryOnlyKeys = {"num_options", "answer_model", "objective",
                                                 "incumbent", "optimizer"};

JsonFields<SpecInput>::Reader ArrayReader(nlohmann::json SpecInput::*member) {
  return [member](const nlohmann::json& v, const std::string& path, SpecInput* out) {
    if (!v.is_array())
      throw std::invalid_argument(path + " must be an array, got " + JsonWritten(v));
    out->*member = v;
  };
}

nlohmann::json NotWritten(const SpecInput&) { return nlohmann::json(); }  // inputs are only read

const JsonFields<SpecInput>& QueryInputFields() {
  static const JsonFields<SpecInput> fields =
      JsonFields<SpecInput>("query")
          .Integer("feature_dim", &SpecInput::feature_dim, 1, 1000)
          .Custom(
              "domain",
              [](const nlohmann::json& v, const std::string& path, SpecInput* out) {
                out->query.domain = ReadDomainName(v, path);
              },
              NotWritten)
          .Object(
              "domain_options", [](auto& s) -> auto& { return s.query.domain_options; })
          .Custom("demonstrations", ArrayReader(&SpecInput::demonstrations), NotWritten)
          .Custom("queries", ArrayReader(&SpecInput::queries), NotWritten)
          .Number(
              "beta_demo", [](auto& s) -> auto& { return s.query.posterior.model.beta_demo; },
              Interval::AtLeast(0.0))
          .Number(
              "beta_pref", [](auto& s) -> auto& { return s.query.posterior.model.beta_pref; },
              Interval::Above(0.0))
          .Nested(
              "sampler", [](auto& s) -> auto& { return s.query.posterior.sampler; },
              JsonFields<SamplerOptions>(SessionSamplerFields())
                  .Integer("seed", &SamplerOptions::seed))
          .Custom(
              "w_true",
              [](const nlohmann::json& v, const std::string& path, SpecInput* out) {
                out->query.posterior.w_true = VectorFromJson(v, path);
              },
              NotWritten)
          .Integer(
              "num_options", [](auto& s) -> auto& { return s.query.num_options; }, 2,
              kMaxQueryOptions)
          .Choice(
              "answer_model", [](auto& s) -> auto& { return s.query.answer_model; },
              AnswerModelNames())
          .Choice(
              "objective", [](auto& s) -> auto& { return s.query.objective; }, ObjectiveKindNames())
          .Object(
              "incumbent", [](auto& s) -> auto& { return s.query.incumbent; })
          .Nested(
              "optimizer", [](auto& s) -> auto& { return s.query.optimizer; },
              QueryOptimizerOptionsFields());
  return fields;
}

const JsonFields<SpecInput>& PosteriorInputFields() {
  static const JsonFields<SpecInput> fields = QueryInputFields().Without(kQueryOnlyKeys);
  return fields;
}

// The feature dimension, the demonstrations and answered queries, and the checks that need them.
void BuildPosterior(SpecInput* in, const std::string& where) {
  PosteriorSpec& spec = in->query.posterior;
  int dim = in->feature_dim;
  if (dim == 0) {
    if (in->query.domain.empty())
      throw std::invalid_argument(where + ": needs \"feature_dim\" or \"domain\"");
    CheckDomainOptions(in->query.domain, in->query.domain_options,
                       JsonPath(where, "domain_options"));
    dim = MakeDomain(in->query.domain, in->query.domain_options)->FeatureDim();
  }
  PosteriorModel model(dim);
  model.beta_demo = spec.model.beta_demo;
  model.beta_pref = spec.model.beta_pref;
  spec.model = model;
  const std::string demos_path = JsonPath(where, "demonstrations");
  for (std::size_t i = 0; i < in->demonstrations.size(); ++i) {
    const std::string w = JsonPath(demos_path, i);
    const nlohmann::json& demo = ExpectJsonObject(in->demonstrations[i], w);
    CheckKnownKeys(demo, w, kTrajectoryKeys);
    if (!demo.contains("features")) throw std::invalid_argument(w + ": needs \"features\"");
    const Eigen::VectorXd f = VectorFromJson(demo["features"], JsonPath(w, "features"));
    if (f.size() != dim) {
      throw std::invalid_argument(JsonPath(w, "features") + ": needs " + std::to_string(dim) +
                                  " values, got " + std::to_string(f.size()));
    }
    spec.model.AddDemonstration(f);
  }
  const std::string queries_path = JsonPath(where, "queries");
  for (std::size_t i = 0; i < in->queries.size(); ++i) {
    const std::string w = JsonPath(queries_path, i);
    const nlohmann::json& q = ExpectJsonObject(in->queries[i], w);
    CheckKnownKeys(q, w, {"options", "answer", "model"});
    if (!q.contains("options") || !q.contains("answer")) {
      throw std::invalid_argument(w + ": needs \"options\" and \"answer\"");
    }
    AnsweredQuery a;
    a.options = MatrixFromJson(q["options"], JsonPath(w, "options"));
    if (a.options.cols() != dim) {
      throw std::invalid_argument(JsonPath(w, "options") + ": rows need " + std::to_string(dim) +
                                  " values");
    }
    const std::string answer_path = JsonPath(w, "answer");
    if (!q["answer"].is_array()) {
      throw std::invalid_argument(answer_path + " must be an array of option indices, got " +
                                  JsonWritten(q["answer"]));
    }
    for (std::size_t j = 0; j < q["answer"].size(); ++j) {
      const int last = static_cast<int>(a.options.rows()) - 1;
      a.answer.push_back(
          ReadJsonInteger(q["answer"][j], JsonPath(answer_path, j), 0, std::max(0, last)));
    }
    a.model = q.contains("model")
                  ? ReadJsonChoice(q["model"], JsonPath(w, "model"), AnswerModelNames())
                  : AnswerModel::kRanking;
    try {
      spec.model.AddAnswer(a);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(w + ": " + e.what());
    }
  }
  std::string why;
  if (!spec.sampler.IsValid(&why))
    throw std::invalid_argument(JsonPath(where, "sampler") + ": " + why);
  if (!spec.model.IsValid(&why)) throw std::invalid_argument(where + ": " + why);
  if (spec.w_true.size() > 0 && (spec.w_true.size() != dim || spec.w_true.norm() == 0.0)) {
    throw std::invalid_argument(JsonPath(where, "w_true") + ": needs " + std::to_string(dim) +
                                " values, not all zero, got " + std::to_string(spec.w_true.size()));
  }
}

}  // namespace

PosteriorSpec PosteriorSpecFromJson(const nlohmann::json& json, const std::string& where) {
  SpecInput in;
  PosteriorInputFields().Read(ExpectJsonObject(json, where), where, &in);
  BuildPosterior(&in, where);
  return in.query.posterior;
}

QuerySpec QuerySpecFromJson(const nlohmann::json& json, const std::string& where) {
  SpecInput in;
  QueryInputFields().Read(ExpectJsonObject(json, where), where, &in);
  if (in.query.domain.empty())
    throw std::invalid_argument(where + ": needs \"domain\" (the query's domain)");
  BuildPosterior(&in, where);
  if (!in.query.incumbent.is_null())
    CheckKnownKeys(in.query.incumbent, JsonPath(where, "incumbent"), kTrajectoryKeys);
  ValidateNumOptions(in.query.answer_model, in.query.num_options, JsonPath(where, "num_options"));
  return in.query;
}

nlohmann::json PosteriorSummaryJson(const Eigen::MatrixXd& samples, const SamplerSummary& summary,
                                    const Eigen::VectorXd& w_true) {
  const PosteriorSummary s = SummarizeSamples(samples);
  nlohmann::json out = {{"mean", VectorToJson(s.mean)},
                        {"variance", VectorToJson(s.variance)},
                        {"num_samples", samples.rows()},
                        {"acceptance_rate", summary.acceptance_rate},
                        {"effective_sample_size", summary.effective_sample_size},
                        {"sampler_seconds", summary.seconds}};
  if (w_true.size() > 0) out["m"] = ExpectedCosine(samples, w_true);
  return out;
}

}  // namespace dempref

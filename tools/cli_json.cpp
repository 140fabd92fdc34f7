#include "tools/cli_json.hpp"

#include <stdexcept>

#include "domains/trajectory_io.hpp"
#include "learning/posterior_summary.hpp"

namespace dempref {

PosteriorSpec PosteriorSpecFromJson(const nlohmann::json& json, const std::string& where) {
  if (!json.is_object()) throw std::invalid_argument(where + ": expected a JSON object");
  int dim = 0;
  if (json.contains("feature_dim")) {
    if (!json["feature_dim"].is_number_integer()) throw std::invalid_argument(where + ".feature_dim: expected an integer");
    dim = json["feature_dim"].get<int>();
  } else if (json.contains("domain")) {
    if (!json["domain"].is_string()) throw std::invalid_argument(where + ".domain: expected a string");
    dim = MakeDomain(json["domain"].get<std::string>(), json.value("domain_options", nlohmann::json::object()))
              ->FeatureDim();
  } else {
    throw std::invalid_argument(where + ": needs \"feature_dim\" or \"domain\"");
  }
  if (dim < 1 || dim > 1000) throw std::invalid_argument(where + ".feature_dim: must be in [1, 1000]");
  PosteriorSpec spec{PosteriorModel(dim), SamplerOptions{}, Eigen::VectorXd()};
  spec.model.beta_demo = json.value("beta_demo", 0.1);
  spec.model.beta_pref = json.value("beta_pref", 5.0);
  if (json.contains("demonstrations")) {
    const auto& demos = json["demonstrations"];
    if (!demos.is_array()) throw std::invalid_argument(where + ".demonstrations: expected an array");
    for (size_t i = 0; i < demos.size(); ++i) {
      const std::string w = where + ".demonstrations[" + std::to_string(i) + "]";
      if (!demos[i].is_object() || !demos[i].contains("features")) {
        throw std::invalid_argument(w + ": needs \"features\"");
      }
      const Eigen::VectorXd f = VectorFromJson(demos[i]["features"], w + ".features");
      if (f.size() != dim) throw std::invalid_argument(w + ".features: needs " + std::to_string(dim) + " values");
      spec.model.AddDemonstration(f);
    }
  }
  if (json.contains("queries")) {
    const auto& queries = json["queries"];
    if (!queries.is_array()) throw std::invalid_argument(where + ".queries: expected an array");
    for (size_t i = 0; i < queries.size(); ++i) {
      const std::string w = where + ".queries[" + std::to_string(i) + "]";
      const auto& q = queries[i];
      if (!q.is_object() || !q.contains("options") || !q.contains("answer")) {
        throw std::invalid_argument(w + ": needs \"options\" and \"answer\"");
      }
      AnsweredQuery a;
      a.options = MatrixFromJson(q["options"], w + ".options");
      if (a.options.cols() != dim) throw std::invalid_argument(w + ".options: rows need " + std::to_string(dim) + " values");
      if (!q["answer"].is_array()) throw std::invalid_argument(w + ".answer: expected an array of indices");
      for (const auto& v : q["answer"]) {
        if (!v.is_number_integer()) throw std::invalid_argument(w + ".answer: indices must be integers");
        a.answer.push_back(v.get<int>());
      }
      a.model = AnswerModelFromString(q.value("model", std::string("ranking")));
      try {
        spec.model.AddAnswer(a);
      } catch (const std::invalid_argument& e) {
        throw std::invalid_argument(w + ": " + e.what());
      }
    }
  }
  if (json.contains("sampler")) {
    const auto& s = json["sampler"];
    if (!s.is_object()) throw std::invalid_argument(where + ".sampler: expected an object");
    spec.sampler.num_samples = s.value("num_samples", spec.sampler.num_samples);
    spec.sampler.burn_in = s.value("burn_in", spec.sampler.burn_in);
    spec.sampler.seed = s.value("seed", spec.sampler.seed);
  }
  std::string why;
  if (!spec.sampler.IsValid(&why)) throw std::invalid_argument(where + ".sampler: " + why);
  if (!spec.model.IsValid(&why)) throw std::invalid_argument(where + ": " + why);
  if (json.contains("w_true")) {
    spec.w_true = VectorFromJson(json["w_true"], where + ".w_true");
    if (spec.w_true.size() != dim || spec.w_true.norm() == 0.0) {
      throw std::invalid_argument(where + ".w_true: needs " + std::to_string(dim) + " values, not all zero");
    }
  }
  return spec;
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

#pragma once
// JSON input formats of the `dempref` tool (documented in the README): posterior specifications and
// query requests. Unknown keys and bad values are errors that name the file and the key's path.

#include <string>

#include "learning/posterior.hpp"
#include "learning/sampler.hpp"
#include "session/session.hpp"

namespace dempref {

// {"feature_dim" | "domain", "domain_options", "demonstrations": [{"features": [...]} |
// trajectory...],
//  "queries": [{"options": [[...]...], "answer": [...], "model": "ranking"}], "beta_demo",
//  "beta_pref", "sampler": {"num_samples", "burn_in", "seed"}, "w_true": [...]}
struct PosteriorSpec {
  PosteriorModel model;
  SamplerOptions sampler;
  Eigen::VectorXd w_true;  // empty when not given
};
// `where` (the file name) starts every path in messages.
PosteriorSpec PosteriorSpecFromJson(const nlohmann::json& json, const std::string& where);

// A posterior specification plus {"domain" (required), "domain_options", "num_options" (3),
// "answer_model" ("ranking"), "objective" ("information_gain"), "incumbent", "optimizer"}.
struct QuerySpec {
  PosteriorSpec posterior;
  std::string domain;
  nlohmann::json domain_options = nlohmann::json::object();
  int num_options = 3;
  AnswerModel answer_model = AnswerModel::kRanking;
  ObjectiveKind objective = ObjectiveKind::kInformationGain;  // as a session's default
  nlohmann::json incumbent;  // a trajectory as `dempref evaluate` writes it; null = none
  QueryOptimizerOptions optimizer;
};
QuerySpec QuerySpecFromJson(const nlohmann::json& json, const std::string& where);

// Summary of a sample set as JSON (mean, variance, m when w_true is given, sampler figures).
nlohmann::json PosteriorSummaryJson(const Eigen::MatrixXd& samples, const SamplerSummary& summary,
                                    const Eigen::VectorXd& w_true);

}  // namespace dempref

#pragma once
// JSON input formats of the `dempref` tool (documented in the README): posterior specifications and
// query requests. Errors name the file and the field.

#include <string>

#include "session/session.hpp"
#include "learning/posterior.hpp"
#include "learning/sampler.hpp"

namespace dempref {

// {"feature_dim" | "domain", "demonstrations": [{"features": [...]} | trajectory...],
//  "queries": [{"options": [[...]...], "answer": [...], "model": "ranking"}], "beta_demo", "beta_pref",
//  "sampler": {"num_samples", "burn_in", "seed"}, "w_true": [...]}
struct PosteriorSpec {
  PosteriorModel model;
  SamplerOptions sampler;
  Eigen::VectorXd w_true;  // empty when not given
};
PosteriorSpec PosteriorSpecFromJson(const nlohmann::json& json, const std::string& where);

// Summary of a sample set as JSON (mean, variance, m when w_true is given, sampler figures).
nlohmann::json PosteriorSummaryJson(const Eigen::MatrixXd& samples, const SamplerSummary& summary,
                                    const Eigen::VectorXd& w_true);

}  // namespace dempref

// The dempref tool's input formats: posterior specifications and query requests are read strictly,
// unknown keys are named with the valid ones, and a query's objective defaults to information gain.

#include "tools/cli_json.hpp"

#include <gtest/gtest.h>

#include <functional>
#include <string>

#include "../error_of.hpp"

namespace dempref {
namespace {

using nlohmann::json;

using testing::ErrorOf;

std::string PosteriorError(const json& spec) {
  return ErrorOf([&] { PosteriorSpecFromJson(spec, "spec.json"); });
}

std::string QueryError(const json& spec) {
  return ErrorOf([&] { QuerySpecFromJson(spec, "query.json"); });
}

TEST(CliJson, PosteriorSpecReadsEveryDocumentedKey) {
  const json spec = json::parse(R"({
      "feature_dim": 4,
      "demonstrations": [{"features": [49.9, -11.3, 49.9, -48.5]}],
      "queries": [{"options": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0]], "answer": [2, 0, 1], "model": "ranking"},
                  {"options": [[1, 0, 0, 0], [0, 1, 0, 0]], "answer": [1], "model": "pick_best"}],
      "beta_demo": 0.2, "beta_pref": 4.0,
      "sampler": {"num_samples": 500, "burn_in": 100, "seed": 3},
      "w_true": [0.5, -0.2, 0.2, -0.7]})");
  const PosteriorSpec s = PosteriorSpecFromJson(spec, "spec.json");
  EXPECT_EQ(s.model.dim, 4);
  EXPECT_EQ(s.model.beta_demo, 0.2);
  EXPECT_EQ(s.model.beta_pref, 4.0);
  EXPECT_EQ(s.model.demo_feature_sum, Eigen::Vector4d(49.9, -11.3, 49.9, -48.5));
  EXPECT_EQ(s.sampler.num_samples, 500);
  EXPECT_EQ(s.sampler.burn_in, 100);
  EXPECT_EQ(s.sampler.seed, 3U);
  EXPECT_EQ(s.w_true.size(), 4);
  // The feature dimension may come from a domain instead.
  EXPECT_EQ(PosteriorSpecFromJson({{"domain", "fetch"}}, "spec.json").model.dim, 3);
}

TEST(CliJson, UnknownKeysAreNamedWithTheValidOnes) {
  EXPECT_EQ(PosteriorError({{"feature_dim", 4}, {"bogus", 1}}),
            "spec.json: unknown key \"bogus\" (valid keys: feature_dim, domain, domain_options, "
            "demonstrations, "
            "queries, beta_demo, beta_pref, sampler, w_true)");
  // A query's own keys are not a posterior's.
  EXPECT_NE(PosteriorError({{"feature_dim", 4}, {"optimizer", json::object()}})
                .find("unknown key \"optimizer\""),
            std::string::npos);
  EXPECT_EQ(PosteriorError({{"feature_dim", 4}, {"sampler", {{"num_sample", 10}}}}),
            "spec.json.sampler: unknown key \"num_sample\", did you mean \"num_samples\"? (valid "
            "keys: num_samples, "
            "burn_in, seed)");
  EXPECT_EQ(PosteriorError({{"feature_dim", 4}, {"demonstrations", {{{"featurs", {1, 2, 3, 4}}}}}}),
            "spec.json.demonstrations[0]: unknown key \"featurs\", did you mean \"features\"? "
            "(valid keys: domain, "
            "scenario, controls, states, features, feature_names, viewer)");
  EXPECT_NE(
      PosteriorError(
          {{"feature_dim", 2},
           {"queries", {{{"options", {{1, 0}, {0, 1}}}, {"answer", {0}}, {"modl", "pick_best"}}}}})
          .find("spec.json.queries[0]: unknown key \"modl\""),
      std::string::npos);
  EXPECT_NE(
      QueryError({{"domain", "driver"}, {"optimizer", {{"num_startz", 2}}}})
          .find("query.json.optimizer: unknown key \"num_startz\", did you mean \"num_starts\"?"),
      std::string::npos);
  EXPECT_NE(QueryError({{"domain", "driver"},
                        {"incumbent", {{"domain", "driver"}, {"control", json::array()}}}})
                .find("query.json.incumbent: unknown key \"control\""),
            std::string::npos);
  EXPECT_NE(QueryError({{"domain", "driver"}, {"domain_options", {{"stepz", 2}}}})
                .find("query.json.domain_options: unknown key \"stepz\""),
            std::string::npos);
}

TEST(CliJson, BadValuesNameTheirPathAndTheValueAsWritten) {
  EXPECT_EQ(PosteriorError({{"feature_dim", 4}, {"sampler", {{"num_samples", 1e12}}}}),
            "spec.json.sampler.num_samples must be an integer in [1, 10000000], got 1e12");
  EXPECT_EQ(PosteriorError({{"feature_dim", 4294967300LL}}),
            "spec.json.feature_dim must be an integer in [1, 1000], got 4294967300");
  EXPECT_EQ(PosteriorError({{"feature_dim", 4}, {"beta_pref", "high"}}),
            "spec.json.beta_pref must be a number > 0, got \"high\"");
  EXPECT_EQ(PosteriorError({{"domain", "nope"}}),
            "spec.json.domain: unknown domain \"nope\" (known: driver, lander, fetch)");
  EXPECT_EQ(PosteriorError(json::object()), "spec.json: needs \"feature_dim\" or \"domain\"");
  EXPECT_EQ(PosteriorError({{"feature_dim", 2},
                            {"queries", {{{"options", {{1, 0}, {0, 1}}}, {"answer", {0, 2}}}}}}),
            "spec.json.queries[0].answer[1] must be an integer in [0, 1], got 2");
  EXPECT_EQ(
      PosteriorError(
          {{"feature_dim", 2},
           {"queries", {{{"options", {{1, 0}, {0, 1}}}, {"answer", {1}}, {"model", "best"}}}}}),
      "spec.json.queries[0].model must be one of \"ranking\", \"pick_best\", \"approx_pair\", "
      "\"pick_best_weak\", \"approx_pair_weak\", got "
      "\"best\"");
  EXPECT_EQ(PosteriorError({{"feature_dim", 4}, {"demonstrations", json::object()}}),
            "spec.json.demonstrations must be an array, got {}");
  EXPECT_EQ(PosteriorError({{"feature_dim", 4}, {"w_true", {1, 0}}}),
            "spec.json.w_true: needs 4 values, not all zero, got 2");
  EXPECT_EQ(QueryError({{"domain", "driver"}, {"num_options", 9}}),
            "query.json.num_options must be an integer in [2, 7], got 9");
  EXPECT_EQ(QueryError({{"domain", "driver"}, {"answer_model", "approx_pair"}}),
            "query.json.num_options: the approx_pair model needs exactly 2 options, got 3");
  EXPECT_EQ(QueryError({{"feature_dim", 4}}), "query.json: needs \"domain\" (the query's domain)");
}

TEST(CliJson, AQueryDefaultsToInformationGainAndRanking) {
  const QuerySpec q = QuerySpecFromJson({{"domain", "driver"}}, "query.json");
  EXPECT_EQ(q.objective, ObjectiveKind::kInformationGain);
  EXPECT_EQ(q.objective, SessionOptions{}.objective);  // the README's default, everywhere
  EXPECT_EQ(q.answer_model, AnswerModel::kRanking);
  EXPECT_EQ(q.num_options, 3);
  EXPECT_EQ(q.posterior.model.dim, 4);
  EXPECT_TRUE(q.incumbent.is_null());
  const QuerySpec v = QuerySpecFromJson({{"domain", "driver"},
                                         {"objective", "volume_removal"},
                                         {"optimizer", {{"num_starts", 2}, {"seed", 5}}}},
                                        "query.json");
  EXPECT_EQ(v.objective, ObjectiveKind::kVolumeRemoval);
  EXPECT_EQ(v.optimizer.num_starts, 2);
  EXPECT_EQ(v.optimizer.seed, 5U);
}

}  // namespace
}  // namespace dempref

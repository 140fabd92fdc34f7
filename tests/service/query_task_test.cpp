// The query request codec and the worker's task: a request built from a problem decodes back to the
// same problem, and a start run on the decoded task gives bit for bit the in-process candidate.

#include "service/query_task.hpp"

#include <gtest/gtest.h>

#include <limits>

#include "../error_of.hpp"
#include "bus/validation.hpp"
#include "service_fixtures.hpp"

namespace dempref {
namespace {

using testing::DriverProblem;

std::shared_ptr<const bus::SampleSet> SetOf(const Eigen::MatrixXd& samples) {
  auto set = std::make_shared<bus::SampleSet>();
  set->session_id = 5;
  set->posterior_version = 3;
  set->samples = samples;
  return set;
}

using testing::ErrorOf;

TEST(QueryTask, RequestIsValidOnTheWireAndDecodesToTheSameProblem) {
  DriverProblem p;
  const auto msg = MakeQueryRequest(p.problem, p.options, 5, 9, 3, 0x1234, 2000, 0);
  std::string why;
  EXPECT_TRUE(bus::IsValid(msg, &why)) << why;
  EXPECT_EQ(msg.answer_model, "ranking");
  EXPECT_EQ(msg.optimizer, "lbfgs");
  EXPECT_EQ(msg.total_starts, 4);
  EXPECT_EQ(msg.num_new_options, 2);
  const QueryRequestSpec spec = ParseQueryRequest(msg);
  EXPECT_EQ(spec.domain, "driver");
  EXPECT_EQ(spec.objective, ObjectiveKind::kInformationGain);
  EXPECT_EQ(spec.model, AnswerModel::kRanking);
  EXPECT_EQ(spec.num_options, 3);
  EXPECT_EQ(spec.fixed_options, p.problem.fixed_options);
  EXPECT_EQ(spec.optimizer.seed, 11U);
  EXPECT_EQ(spec.optimizer.max_evaluations_per_start, 25);
  EXPECT_EQ(spec.optimizer.relative_tolerance, p.options.relative_tolerance);
  EXPECT_EQ(spec.optimizer.optimizer, LocalOptimizer::kNloptLbfgs);
}

TEST(QueryTask, StartOnTheDecodedTaskEqualsTheInProcessStart) {
  DriverProblem p;
  const auto msg = MakeQueryRequest(p.problem, p.options, 5, 9, 3, 0x1234, 2000, 0);
  DomainCache cache;
  const auto spec = ParseQueryRequest(msg);
  const QueryTask task(spec, cache.Get(spec.domain, spec.domain_options), SetOf(p.samples));
  for (int k : {0, 3}) {
    const StartResult here =
        RunStart(p.problem, p.options, k, std::numeric_limits<double>::infinity());
    const StartResult there =
        RunStart(task.problem(), task.options(), k, std::numeric_limits<double>::infinity());
    ASSERT_GT(here.x.size(), 0);
    EXPECT_EQ(here.x, there.x) << "start " << k;
    EXPECT_EQ(here.value, there.value);
    EXPECT_EQ(here.new_features, there.new_features);
  }
}

TEST(QueryTask, UnknownNamesAndSettingsAreRefusedByName) {
  DriverProblem p;
  auto msg = MakeQueryRequest(p.problem, p.options, 5, 9, 3, 1, 2000, 0);
  auto bad = msg;
  bad.objective_kind = "mystery";
  EXPECT_NE(ErrorOf([&] { ParseQueryRequest(bad); }).find("objective_kind"), std::string::npos);
  bad = msg;
  bad.optimizer = "lbfgsb";
  EXPECT_NE(ErrorOf([&] { ParseQueryRequest(bad); }).find("optimizer"), std::string::npos);
  bad = msg;
  bad.optimizer = "slsqp";  // differs from the settings' optimizer
  EXPECT_NE(ErrorOf([&] { ParseQueryRequest(bad); }).find("settings"), std::string::npos);
  bad = msg;
  bad.optimizer_settings_json = R"({"options": {}, "colour": 3})";
  EXPECT_NE(ErrorOf([&] { ParseQueryRequest(bad); }).find("colour"), std::string::npos);
  bad = msg;
  bad.optimizer_settings_json = R"({"options": {"num_starts": -2}})";
  EXPECT_NE(ErrorOf([&] { ParseQueryRequest(bad); }).find("num_starts"), std::string::npos);
  bad = msg;
  bad.domain_options_json = "[1, 2]";
  EXPECT_NE(ErrorOf([&] { ParseQueryRequest(bad); }).find("domain_options_json"),
            std::string::npos);
  DomainCache cache;
  EXPECT_THROW(cache.Get("no_such_domain", nlohmann::json::object()), std::invalid_argument);
}

TEST(QueryTask, SettingsJsonIsReadStrictlyWithItsPath) {
  DriverProblem p;
  p.problem.optimize_scenario = false;
  p.problem.scenario = p.problem.domain->DefaultScenario();
  const auto msg = MakeQueryRequest(p.problem, p.options, 5, 9, 3, 1, 2000, 0);
  const nlohmann::json settings = nlohmann::json::parse(msg.optimizer_settings_json);
  // The seed and the deadline travel in fields of their own, the threads are the worker's business.
  EXPECT_FALSE(settings.at("options").contains("seed"));
  EXPECT_FALSE(settings.at("options").contains("threads"));
  EXPECT_EQ(settings.at("optimize_scenario"), false);
  const QueryRequestSpec spec = ParseQueryRequest(msg);
  EXPECT_FALSE(spec.optimize_scenario);
  EXPECT_EQ(spec.scenario, p.problem.scenario);
  auto bad = msg;
  bad.optimizer_settings_json = R"({"options": {"num_starts": -2}})";
  EXPECT_EQ(ErrorOf([&] { ParseQueryRequest(bad); }),
            "query_request_t.optimizer_settings_json.options.num_starts must be an integer in [1, "
            "1000000], got -2");
  bad.optimizer_settings_json = R"({"options": {"seed": 3}})";
  EXPECT_EQ(ErrorOf([&] { ParseQueryRequest(bad); })
                .rfind("query_request_t.optimizer_settings_json.options: unknown key \"seed\" "
                       "(valid keys: optimizer, ",
                       0),
            0U);
  bad.optimizer_settings_json = R"({"optimize_scenario": 1})";
  EXPECT_EQ(
      ErrorOf([&] { ParseQueryRequest(bad); }),
      "query_request_t.optimizer_settings_json.optimize_scenario must be true or false, got 1");
  bad.optimizer_settings_json = "[1]";
  EXPECT_EQ(ErrorOf([&] { ParseQueryRequest(bad); }),
            "query_request_t.optimizer_settings_json must be a JSON object, got [1]");
  bad.optimizer_settings_json = "{\"\\u0007bell\": 1}";  // a hostile key is escaped in the message
  EXPECT_EQ(ErrorOf([&] { ParseQueryRequest(bad); }).find('\a'), std::string::npos);
}

TEST(QueryTask, TaskRefusesASampleSetOfAnotherShape) {
  DriverProblem p;
  const auto spec = ParseQueryRequest(MakeQueryRequest(p.problem, p.options, 5, 9, 3, 1, 2000, 0));
  DomainCache cache;
  const auto domain = cache.Get("driver", nlohmann::json::object());
  EXPECT_NE(
      ErrorOf([&] { QueryTask(spec, domain, SetOf(p.samples.topRows(100))); }).find("sample set"),
      std::string::npos);
  EXPECT_EQ(cache.Get("driver", nlohmann::json::object()), domain);  // cached, not rebuilt
}

TEST(QueryTask, CandidatesOfUsableAndFailedStartsAreValidMessages) {
  DriverProblem p;
  const StartResult r = RunStart(p.problem, p.options, 1, std::numeric_limits<double>::infinity());
  auto c = MakeCandidate(r, 5, 9, 3, "w1");
  std::string why;
  bus::SetLengths(&c);
  EXPECT_TRUE(bus::IsValid(c, &why)) << why;
  EXPECT_TRUE(bus::IsUsableStatus(c.status));
  EXPECT_EQ(c.x_dim, p.problem.NumVariables());
  EXPECT_EQ(c.num_new_options, 2);
  EXPECT_EQ(c.objective, r.value);
  StartResult failed;
  failed.start_index = 2;
  failed.status = StartStatus::kFailed;
  failed.message = "nlopt: \x01 broke";
  auto f = MakeCandidate(failed, 5, 9, 3, "w1");
  bus::SetLengths(&f);
  EXPECT_TRUE(bus::IsValid(f, &why)) << why;
  EXPECT_EQ(f.status, dempref_lcm::candidate_t::STATUS_FAILED);
  EXPECT_EQ(f.x_dim, 0);
  EXPECT_EQ(StartStatusOf(CandidateStatus(StartStatus::kEvaluationLimit)),
            StartStatus::kEvaluationLimit);
  // A solver that failed after evaluating still reports its best point, as OptimizeQuery uses it.
  StartResult failed_with_point = r;
  failed_with_point.status = StartStatus::kFailed;
  auto p2 = MakeCandidate(failed_with_point, 5, 9, 3, "w1");
  bus::SetLengths(&p2);
  EXPECT_TRUE(bus::IsValid(p2, &why)) << why;
  EXPECT_EQ(p2.status, dempref_lcm::candidate_t::STATUS_FAILED);
  EXPECT_EQ(p2.x_dim, p.problem.NumVariables());
  EXPECT_EQ(p2.objective, r.value);
}

}  // namespace
}  // namespace dempref

// A short session on every domain: demonstration, ranked queries with IC, the optimal person; the
// posterior must move towards the true weight.

#include <gtest/gtest.h>

#include "session/session.hpp"

namespace dempref {
namespace {

class SessionOnEveryDomain : public ::testing::TestWithParam<std::string> {};

TEST_P(SessionOnEveryDomain, RunsAndLearns) {
  SessionOptions o;
  o.domain = GetParam();
  // A full Fetch rollout is 3000 physics steps; a shorter horizon keeps this test to seconds.
  if (GetParam() == "fetch") o.domain_options = {{"steps", 25}};
  o.num_queries = 4;
  o.sampler.num_samples = 4000;
  o.optimizer.num_starts = 2;
  o.optimizer.max_evaluations_per_start = 12;
  o.optimizer.threads = 2;
  o.demonstrations.num_starts = 2;
  o.demonstrations.max_evaluations = 20;
  o.demonstrations.threads = 2;
  o.seed = 1;
  InProcessQueryGenerator generator;
  auto human = MakeSimulatedAnswerSource(o, DefaultTrueWeight(o.domain));
  Session session(o, &generator, human.get());
  session.Run();
  const auto& r = session.records();
  ASSERT_EQ(r.size(), 5u);
  for (const auto& rec : r) {
    EXPECT_TRUE(std::isfinite(rec.m));
    EXPECT_GT(rec.acceptance_rate, 0.0);
  }
  EXPECT_GT(r.back().m, r.front().m) << "m did not rise on " << GetParam();
  EXPECT_EQ(session.posterior().queries.size(), 4u);
  EXPECT_EQ(session.incumbents().size(), 1u);
}

INSTANTIATE_TEST_SUITE_P(Domains, SessionOnEveryDomain, ::testing::ValuesIn(DomainNames()),
                         [](const ::testing::TestParamInfo<std::string>& info) {
                           return info.param;
                         });

}  // namespace
}  // namespace dempref

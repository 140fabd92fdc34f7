// Which answers are speculated on, in which order, and what an answer does to that work, on
// made-up times: no bus, no session, no clock.

#include "coordinator/speculation_plan.hpp"

#include <gtest/gtest.h>

namespace dempref {
namespace {

using Stage = SpeculationPlan::Stage;

const std::vector<Answer> kRankings = AllAnswers(AnswerModel::kRanking, 3);
// P of the six rankings of 3 options, in AllAnswers order; 3 and 5 tie.
const std::vector<double> kP = {0.05, 0.30, 0.10, 0.20, 0.15, 0.20};

// Runs the plan's work until `steps` steps are done (or nothing is left); returns them.
std::vector<SpeculationPlan::Work> RunSteps(SpeculationPlan* plan, int steps, double now) {
  std::vector<SpeculationPlan::Work> done;
  for (int i = 0; i < steps; ++i) {
    const auto w = plan->Next();
    if (!w) break;
    plan->Started(*w);
    plan->Done(*w, now);
    done.push_back(*w);
  }
  return done;
}

TEST(SpeculationPlan, KeepsTheBudgetMostProbableAnswersMostProbableFirstTiesInAnswerOrder) {
  SpeculationPlan plan;
  plan.Begin(1, kRankings, kP, 4, true, 0.0);
  ASSERT_EQ(plan.branches().size(), 4U);
  EXPECT_EQ(plan.branches()[0].answer, kRankings[1]);  // 0.30
  EXPECT_EQ(plan.branches()[1].answer, kRankings[3]);  // 0.20, before the equal 5
  EXPECT_EQ(plan.branches()[2].answer, kRankings[5]);  // 0.20
  EXPECT_EQ(plan.branches()[3].answer, kRankings[4]);  // 0.15
  EXPECT_EQ(plan.Find(kRankings[0]), -1);              // the least probable wait beyond the budget
  EXPECT_EQ(plan.Find(kRankings[4]), 3);
}

TEST(SpeculationPlan, AllAnswersWhenTheBudgetCoversThemAndNoneForABudgetOfZero) {
  SpeculationPlan plan;
  plan.Begin(1, kRankings, kP, 100, true, 0.0);
  EXPECT_EQ(plan.branches().size(), 6U);
  plan.Begin(2, kRankings, kP, 0, true, 0.0);
  EXPECT_TRUE(plan.branches().empty());
  EXPECT_FALSE(plan.Next().has_value());
  EXPECT_EQ(plan.Answered(kRankings[1], 1.0), SpeculationOutcome::kMiss);
}

TEST(SpeculationPlan, WorksBranchByBranchUpdateThenQueryAndOneAtATime) {
  SpeculationPlan plan;
  plan.Begin(1, kRankings, kP, 2, true, 0.0);
  auto w = plan.Next();
  ASSERT_TRUE(w);
  EXPECT_EQ(w->branch, 0);
  EXPECT_TRUE(w->sample);
  plan.Started(*w);
  EXPECT_EQ(plan.branches()[0].stage, Stage::kSampling);
  EXPECT_FALSE(plan.Next().has_value());  // one piece of work at a time
  plan.Done(*w, 1.0);
  EXPECT_EQ(plan.branches()[0].stage, Stage::kSampled);
  w = plan.Next();
  ASSERT_TRUE(w);
  EXPECT_EQ(w->branch, 0);
  EXPECT_FALSE(w->sample);
  plan.Started(*w);
  EXPECT_EQ(plan.branches()[0].stage, Stage::kQuerying);
  plan.Done(*w, 2.5);
  EXPECT_EQ(plan.branches()[0].stage, Stage::kReady);
  EXPECT_EQ(plan.branches()[0].ready_at, 2.5);
  w = plan.Next();
  ASSERT_TRUE(w);
  EXPECT_EQ(w->branch, 1);  // the next answer's turn
  EXPECT_TRUE(w->sample);
  EXPECT_EQ(RunSteps(&plan, 10, 3.0).size(), 2U);
  EXPECT_FALSE(plan.Next().has_value());  // every branch ready
}

TEST(SpeculationPlan, WithoutANextQueryABranchIsReadyOnceSampled) {
  SpeculationPlan plan;
  plan.Begin(5, kRankings, kP, 3, /*with_queries=*/false, 0.0);
  const auto steps = RunSteps(&plan, 10, 1.0);
  ASSERT_EQ(steps.size(), 3U);
  for (const auto& s : steps) EXPECT_TRUE(s.sample);
  for (const auto& b : plan.branches()) EXPECT_EQ(b.stage, Stage::kReady);
  EXPECT_EQ(plan.Answered(kRankings[5], 2.0), SpeculationOutcome::kHit);
}

TEST(SpeculationPlan, AnAnswerWhoseNextQueryIsReadyIsAHitAndStopsTheRest) {
  SpeculationPlan plan;
  plan.Begin(1, kRankings, kP, 6, true, 0.0);
  RunSteps(&plan, 2, 1.0);  // branch 0 ready
  EXPECT_EQ(plan.Answered(kRankings[1], 4.0), SpeculationOutcome::kHit);
  EXPECT_TRUE(plan.answered());
  EXPECT_EQ(plan.answered_at(), 4.0);
  EXPECT_FALSE(plan.Next().has_value());
  EXPECT_FALSE(plan.IsMoot(0));
  for (int b = 1; b < 6; ++b) EXPECT_TRUE(plan.IsMoot(b)) << b;
  // A second word on it changes nothing.
  EXPECT_EQ(plan.Answered(kRankings[3], 5.0), SpeculationOutcome::kHit);
  EXPECT_FALSE(plan.IsMoot(0));
}

TEST(SpeculationPlan, AnAnswerWhileItsBranchIsInProgressIsPartialAndItsWorkIsNotMoot) {
  for (const int steps : {0, 1}) {  // in its update, or in its query
    SpeculationPlan plan;
    plan.Begin(1, kRankings, kP, 6, true, 0.0);
    RunSteps(&plan, steps, 1.0);
    const auto w = plan.Next();
    ASSERT_TRUE(w);
    plan.Started(*w);
    EXPECT_EQ(plan.Answered(kRankings[1], 2.0), SpeculationOutcome::kPartial) << steps;
    EXPECT_FALSE(plan.IsMoot(w->branch));  // the winner's work goes on
    plan.Done(*w, 3.0);
    EXPECT_FALSE(plan.Next().has_value());  // and nothing else starts
  }
  // Sampled, its query not begun: partial too (the update is kept).
  SpeculationPlan plan;
  plan.Begin(1, kRankings, kP, 6, true, 0.0);
  RunSteps(&plan, 1, 1.0);
  EXPECT_EQ(plan.Answered(kRankings[1], 2.0), SpeculationOutcome::kPartial);
}

TEST(SpeculationPlan, AnotherAnswerMakesTheWorkInProgressMootAndIsAMissWhenNotBegun) {
  SpeculationPlan plan;
  plan.Begin(1, kRankings, kP, 6, true, 0.0);
  RunSteps(&plan, 2, 1.0);     // branch 0 ready
  const auto w = plan.Next();  // branch 1's update
  ASSERT_TRUE(w);
  plan.Started(*w);
  // The least probable answer came: its turn had not come.
  EXPECT_EQ(plan.Answered(kRankings[0], 2.0), SpeculationOutcome::kMiss);
  EXPECT_TRUE(plan.IsMoot(w->branch));
  plan.Cancelled(w->branch);
  EXPECT_EQ(plan.branches()[static_cast<std::size_t>(w->branch)].stage, Stage::kCancelled);
  EXPECT_FALSE(plan.Next().has_value());
}

TEST(SpeculationPlan, AnAnswerBeyondTheBudgetIsAMissAndACancelledBranchToo) {
  SpeculationPlan plan;
  plan.Begin(1, kRankings, kP, 2, true, 0.0);
  EXPECT_EQ(plan.Answered(kRankings[2], 0.5), SpeculationOutcome::kMiss);
  for (int b = 0; b < 2; ++b) EXPECT_TRUE(plan.IsMoot(b));

  plan.Begin(2, kRankings, kP, 2, true, 1.0);  // a new query starts over
  EXPECT_FALSE(plan.answered());
  EXPECT_EQ(plan.query_index(), 2);
  const auto w = plan.Next();
  plan.Started(*w);
  plan.Cancelled(w->branch);  // its work failed
  EXPECT_EQ(plan.Answered(plan.branches()[0].answer, 2.0), SpeculationOutcome::kMiss);
}

TEST(SpeculationPlan, RefusesMismatchedInputs) {
  SpeculationPlan plan;
  EXPECT_THROW(plan.Begin(1, kRankings, {0.5, 0.5}, 6, true, 0.0), std::invalid_argument);
  EXPECT_THROW(plan.Begin(1, kRankings, kP, -1, true, 0.0), std::invalid_argument);
}

}  // namespace
}  // namespace dempref
